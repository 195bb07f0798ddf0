"""A body that holds a single sphere geom is a sphere link (a point piece), not a segment.

The arm here is seven hinge joints with capsule links and a wrist that is one sphere; the
controller's distance to the sphere is checked against MuJoCo's ``mj_geomDistance`` between the
sphere geom itself and the obstacle.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import neuroavoid
from neuroavoid import GeometryError, LinkSpec
from neuroavoid.sim.obstacles import ObstacleSpec

WRIST_RADIUS = 0.05  # [m]

ARM = f"""
<mujoco>
  <compiler angle="radian"/>
  <option timestep="0.001" gravity="0 0 0"/>
  <worldbody>
    <body name="l1" pos="0 0 0.1">
      <joint name="j1" axis="0 0 1" range="-3 3"/>
      <geom name="g1" type="capsule" fromto="0 0 0 0 0 0.2" size="0.05"/>
      <body name="l2" pos="0 0 0.2">
        <joint name="j2" axis="0 1 0" range="-2 2"/>
        <geom name="g2" type="capsule" fromto="0 0 0 0 0 0.3" size="0.045"/>
        <body name="l3" pos="0 0 0.3">
          <joint name="j3" axis="0 0 1" range="-3 3"/>
          <geom name="g3" type="capsule" fromto="0 0 0 0 0 0.1" size="0.04"/>
          <body name="l4" pos="0 0 0.1">
            <joint name="j4" axis="0 1 0" range="-2.5 2.5"/>
            <geom name="g4" type="capsule" fromto="0 0 0 0.25 0 0" size="0.04"/>
            <body name="l5" pos="0.25 0 0">
              <joint name="j5" axis="1 0 0" range="-3 3"/>
              <geom name="g5" type="capsule" fromto="0 0 0 0.1 0 0" size="0.035"/>
              <body name="l6" pos="0.1 0 0">
                <joint name="j6" axis="0 1 0" range="-2 2"/>
                <geom name="g6" type="capsule" fromto="0 0 0 0.08 0 0" size="0.03"/>
                <body name="wrist" pos="0.13 0 0">
                  <joint name="j7" axis="1 0 0" range="-3 3"/>
                  <geom name="wrist_ball" type="sphere" size="{WRIST_RADIUS}"/>
                  <site name="tcp" pos="0 0 0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="box" mocap="true" pos="0.58 0 0.45">
      <geom name="box_geom" type="box" size="0.03 0.03 0.03" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    {"".join(f'<velocity joint="j{i}" kv="50" ctrlrange="-2 2"/>' for i in range(1, 8))}
  </actuator>
</mujoco>
"""


def _model() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(ARM)
    data = mujoco.MjData(model)
    data.qpos[:] = [0.0, 0.3, 0.0, -0.6, 0.0, 0.3, 0.0]
    mujoco.mj_forward(model, data)
    return model, data


#: The wrist's piece: the fitted capsule of its body (a sphere: a point piece), or its geom.
WRIST = {"capsules": "wrist", "geoms": "wrist_ball"}


@pytest.mark.parametrize("links", list(WRIST))
def test_a_body_holding_one_sphere_is_a_sphere_link(links):
    model, _ = _model()
    ctrl = neuroavoid.Controller(model, "tcp", ["box_geom"], links=links)
    names = list(ctrl.arm.link_names)
    wrist = names.index(WRIST[links])
    assert ctrl.arm.links[wrist].end is None and ctrl.arm.link_point[wrist]
    assert ctrl.arm.radii[wrist] == pytest.approx(WRIST_RADIUS, abs=1e-12)
    assert not ctrl.arm.link_point[[i for i in range(len(names)) if i != wrist]].any()


@pytest.mark.parametrize("links", list(WRIST))
def test_the_distance_to_a_sphere_link_is_mujocos(links):
    """Box 0.03 m half size near the wrist ball: the controller's certified distance to the
    ball (segment distance: to its centre) is never above MuJoCo's distance from the ball geom
    plus its radius, and equals it once the network has converged (the box is held still)."""
    model, data = _model()
    wrist_ball, box = model.geom("wrist_ball").id, model.geom("box_geom").id
    tcp = data.site("tcp").xpos.copy()
    data.mocap_pos[0] = tcp + [0.03, 0.04, 0.1]
    mujoco.mj_forward(model, data)
    ctrl = neuroavoid.Controller(model, "tcp", ["box_geom"], links=links)
    wrist = list(ctrl.arm.link_names).index(WRIST[links])
    pair = int(np.flatnonzero(ctrl.pair_link == wrist)[0])
    truth = mujoco.mj_geomDistance(model, data, wrist_ball, box, 1.0, None) + WRIST_RADIUS
    assert 0.02 < truth < 0.2
    for _ in range(300):  # data.time does not advance: the networks converge on one state
        out = ctrl.step(data, tcp, kinematics=False)
        assert out.distance[pair] <= truth + 1e-9
    assert out.distance[pair] == pytest.approx(truth, abs=1e-6)
    np.testing.assert_allclose(out.link_point[pair], tcp, atol=1e-12)  # the ball's centre


@pytest.mark.parametrize("links", list(WRIST))
def test_a_run_with_a_sphere_link_avoids_and_logs_its_distance(links):
    """Through run(): the probe of the wrist is a sphere, the ground truth's clearance of the
    wrist is MuJoCo's distance from the ball.  A box crossing at the wrist's height (the hand
    held still) hits the ball without avoidance and does not touch the arm with it."""
    spec = mujoco.MjSpec.from_string(ARM.replace('pos="0.58 0 0.45"', 'pos="0.58 -0.5 0.3"'))
    crossing = ObstacleSpec(
        "crosser", shape="box", size=(0.03, 0.03, 0.03), origin=(0.6, -0.35, 0.80),
        path="line", velocity=(0.0, 0.2, 0.0),
    )  # fmt: skip
    scenario = neuroavoid.Scenario(
        name="sphere-wrist", model=spec, preset="auto", ee="tcp", obstacles=(crossing,),
        initial_q=(0.0, 0.3, 0.0, -0.6, 0.0, 0.3, 0.0), duration=3.0, task="points",
        points=((0.0, 0.0, 0.0, 0.0), (3.0, 0.0, 0.0, 0.0)),
        controller=neuroavoid.ControllerConfig(d1=0.03, d2=0.08), links=links,
    )  # fmt: skip
    hit = neuroavoid.run(scenario.with_method("none"))
    assert hit.metrics["contact_steps"] > 0
    result = neuroavoid.run(scenario)
    arm = result.simulation.arm
    wrist = list(arm.link_names).index(WRIST[links])
    assert arm.link_point[wrist]
    clearance = result.log["clearance"][:, wrist, 0]
    assert clearance.min() < 0.08  # the box came within d2 of the wrist
    assert result.metrics["contact_steps"] == 0 and clearance.min() > 0.0


def test_a_zero_length_link_given_by_the_user_is_still_refused():
    model, _ = _model()
    joints = [f"j{i}" for i in range(1, 8)]
    links = [LinkSpec("w", "tcp", "tcp", 0.05, body="wrist")]
    with pytest.raises(GeometryError, match=r"has length 0 m .* or give end=None"):
        neuroavoid.Controller(model, "tcp", ["box_geom"], joints=joints, links=links)


def test_clearance_is_the_distance_to_the_pieces_surface():
    """StepResult.clearance is MuJoCo's distance between the box and the wrist ball (and the
    capsule links), whichever pieces: distance less the radius, or a hull's distance."""
    model, data = _model()
    box = model.geom("box_geom").id
    tcp = data.site("tcp").xpos.copy()
    data.mocap_pos[0] = tcp + [0.03, 0.04, 0.1]
    mujoco.mj_forward(model, data)
    for links in WRIST:
        ctrl = neuroavoid.Controller(model, "tcp", ["box_geom"], links=links)
        for _ in range(300):
            out = ctrl.step(data, tcp, kinematics=False)
        wrist = list(ctrl.arm.link_names).index(WRIST[links])
        truth = mujoco.mj_geomDistance(model, data, model.geom("wrist_ball").id, box, 1.0, None)
        assert out.clearance[wrist] == pytest.approx(truth, abs=1e-6)
        np.testing.assert_allclose(out.clearance, np.maximum(out.distance - ctrl.arm.radii, 0))
