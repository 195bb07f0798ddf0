<mujoco model="pa10-7c">
  <!--
    Mitsubishi PA10-7C, kinematics from the standard DH table (all a_i = 0):
      alpha = (-90, 90, -90, 90, -90, 90, 0) deg, d = (0.317, 0, 0.45, 0, 0.48, 0, 0.07) m.
    Body link<i> is DH frame i-1 turned by theta_i about its z axis; its child sits at
    (0, 0, d_i) turned by alpha_i about x.  Sources of every number: README.md in this folder.
  -->
  <compiler angle="degree" autolimits="true"/>

  <!-- 1 ms physics step: one step per control tick at the paper-style 1 kHz control rate. -->
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="pa10">
      <joint type="hinge" axis="0 0 1" armature="0.05" damping="0"/>
      <velocity kv="400"/>
      <default class="visual">
        <geom type="sphere" contype="0" conaffinity="0" group="2" rgba="0.85 0.85 0.88 1"/>
      </default>
      <default class="collision">
        <!-- Arm geoms: contype 2 / conaffinity 1, so arm links never collide with each other
             but do collide with obstacles and the floor (contype 1 / conaffinity 2). -->
        <geom type="capsule" contype="2" conaffinity="1" group="2" rgba="0.95 0.95 0.97 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="pa10">
      <geom name="base_pedestal" type="cylinder" fromto="0 0 0 0 0 0.2" size="0.09" mass="10"
        contype="2" conaffinity="1" rgba="0.3 0.3 0.35 1"/>
      <body name="link1" gravcomp="1">
        <joint name="j1" range="-177 177"/>
        <geom name="column" class="collision" fromto="0 0 0.2 0 0 0.317" size="0.07" mass="5"/>
        <body name="link2" gravcomp="1" pos="0 0 0.317" axisangle="1 0 0 -90">
          <joint name="j2" range="-94 94"/>
          <geom name="shoulder_housing" class="visual" size="0.075" mass="3"/>
          <body name="link3" gravcomp="1" axisangle="1 0 0 90">
            <joint name="j3" range="-174 174"/>
            <site name="shoulder" size="0.01"/>
            <geom name="upper_arm" class="collision" fromto="0 0 0 0 0 0.45" size="0.04" mass="6"/>
            <body name="link4" gravcomp="1" pos="0 0 0.45" axisangle="1 0 0 -90">
              <joint name="j4" range="-137 137"/>
              <geom name="elbow_housing" class="visual" size="0.055" mass="2"/>
              <body name="link5" gravcomp="1" axisangle="1 0 0 90">
                <joint name="j5" range="-255 255"/>
                <site name="elbow" size="0.01"/>
                <geom name="forearm" class="collision" fromto="0 0 0 0 0 0.48" size="0.035" mass="3"/>
                <body name="link6" gravcomp="1" pos="0 0 0.48" axisangle="1 0 0 -90">
                  <joint name="j6" range="-165 165"/>
                  <geom name="wrist_housing" class="visual" size="0.045" mass="1"/>
                  <body name="link7" gravcomp="1" axisangle="1 0 0 90">
                    <joint name="j7" range="-255 255"/>
                    <site name="wrist" size="0.01"/>
                    <geom name="hand" class="collision" fromto="0 0 0 0 0 0.07" size="0.03" mass="0.5"/>
                    <site name="ee" pos="0 0 0.07" size="0.012" rgba="1 0.3 0.1 1"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Velocity servos; ctrlrange = joint velocity limits (1, 1, 2, 2, 2pi, 2pi, 2pi) rad/s. -->
    <velocity class="pa10" name="a1" joint="j1" ctrlrange="-1 1"/>
    <velocity class="pa10" name="a2" joint="j2" ctrlrange="-1 1"/>
    <velocity class="pa10" name="a3" joint="j3" ctrlrange="-2 2"/>
    <velocity class="pa10" name="a4" joint="j4" ctrlrange="-2 2"/>
    <velocity class="pa10" name="a5" joint="j5" ctrlrange="-6.283185307179586 6.283185307179586"/>
    <velocity class="pa10" name="a6" joint="j6" ctrlrange="-6.283185307179586 6.283185307179586"/>
    <velocity class="pa10" name="a7" joint="j7" ctrlrange="-6.283185307179586 6.283185307179586"/>
  </actuator>

  <keyframe>
    <!-- theta(0) = (0, -pi/4, 0, pi/2, 0, -pi/4, 0) of the paper's scenario. -->
    <key name="home" qpos="0 -0.7853981633974483 0 1.5707963267948966 0 -0.7853981633974483 0"/>
  </keyframe>
</mujoco>
