<mujoco model="pa10-7c scene">
  <include file="pa10.xml"/>

  <statistic center="-0.2 0 0.5" extent="1.0"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="150" elevation="-20" offwidth="1280" offheight="960"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
      rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
      reflectance="0.2"/>
  </asset>

  <worldbody>
    <light pos="0 0 2.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="1"
      conaffinity="2"/>
    <camera name="front" pos="0.9 -1.2 1.2" xyaxes="0.766 0.643 0 -0.222 0.264 0.939"/>
    <camera name="side" pos="-0.2 -1.6 0.8" xyaxes="1 0 0 0 0.117 0.993"/>
  </worldbody>
</mujoco>
