"""Bad input to the public API is refused with a package error naming the value and the fix,
never dropped, broadcast or passed on as a foreign exception: a ball or free joint in the arm's
chain, actuator ids out of range, duplicated or given as bools, an obstacle_vel of the wrong
shape, an unknown ControllerConfig key, obstacles=None; a (body, vertices) obstacle of 100,000
points is reduced as a mesh is; the IDNN kernel refuses non-finite problems."""

from __future__ import annotations

import dataclasses
import pickle

import mujoco
import numpy as np
import pytest

import neuroavoid
from neuroavoid import Controller, ControllerConfig, ParameterError
from neuroavoid.control import kernels
from neuroavoid.geometry.shapes import MAX_MESH_FACETS

# -- 1. a ball or free joint in the chain --------------------------------------------------

_LINK = '<geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.03"/>'
_HINGED_ARM = """
<mujoco>
  <worldbody>
    <body name="base" pos="0 0 0.1">{root}
      <geom type="cylinder" size="0.05 0.05"/>
      <body name="l1" pos="0 0 0.05"><joint name="h1" axis="0 0 1"/>{link}
        <body name="l2" pos="0 0 0.2"><joint name="h2" axis="0 1 0"/>{link}
          <body name="mid" pos="0 0 0.2">{middle}{link}
            <body name="l3" pos="0 0 0.2"><joint name="h3" axis="0 1 0"/>{link}
              <body name="l4" pos="0 0 0.2"><joint name="h4" axis="1 0 0"/>{link}
                <site name="ee" pos="0 0 0.2"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _arm_xml(root: str = "", middle: str = "") -> str:
    return _HINGED_ARM.format(root=root, middle=middle, link=_LINK)


def _arm(root: str = "", middle: str = "") -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(_arm_xml(root, middle))


def test_a_hinged_arm_without_ball_joints_still_builds():
    ctrl = Controller(_arm(), "ee", [], velocity_limits=[1.0] * 4)
    assert ctrl.arm.joint_names == ("h1", "h2", "h3", "h4")


@pytest.mark.parametrize(
    ("root", "middle", "match"),
    [
        ("", '<joint name="wrist_ball" type="ball"/>', r"ball joint 'wrist_ball'"),
        ('<freejoint name="float"/>', "", r"free joint 'float'"),
    ],
)
def test_a_ball_or_free_joint_in_the_chain_is_refused(root, middle, match):
    """The controller moves the hand with 1-dof joints only: a ball joint between the base and
    the end effector was left out of the chain without a word, and the hand drifted."""
    model = _arm(root, middle)
    fix = r"replace it by hinges .* or lock it"
    with pytest.raises(ParameterError, match=match + ".*" + fix):
        Controller(model, "ee", [], velocity_limits=[1.0] * 4)
    with pytest.raises(ParameterError, match=match):
        Controller(model, "ee", [], joints=["h1", "h2", "h3", "h4"], velocity_limits=[1.0] * 4)
    with pytest.raises(ParameterError, match=match):
        neuroavoid.prepare_arm(mujoco.MjSpec.from_string(_arm_xml(root, middle)), "ee")


# -- 2. actuator ids --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("actuators", "match"),
    [
        ([-1, 0, 1, 2, 3, 4, 5], r"actuators\[0\] = -1 is not an actuator id .* ids 0\.\.6"),
        ([1, 2, 3, 4, 5, 6, 7], r"actuators\[6\] = 7 is not an actuator id .* ids 0\.\.6"),
        ([0] * 7, r"actuators \[0\] are given more than once"),
        (["a1", "a1", "a3", "a4", "a5", "a6", "a7"], r"actuators \['a1'\] are given more than"),
        ([True, 1, 2, 3, 4, 5, 6], r"actuators\[0\] = True is a bool"),
        ([0.0, 1, 2, 3, 4, 5, 6], r"actuators\[0\] = 0\.0 .* an actuator id \(int\) or name"),
        ("a1", r"actuators must be a list .* one per joint, got 'a1'"),
    ],
)
def test_bad_actuator_ids_are_refused(pa10_model, actuators, match):
    with pytest.raises(ParameterError, match=match):
        Controller(pa10_model, "ee", [], actuators=actuators)


def test_actuator_ids_and_names_still_work(pa10_model):
    default = Controller(pa10_model, "ee", []).actuators
    by_id = Controller(pa10_model, "ee", [], actuators=list(range(7))).actuators
    by_numpy = Controller(pa10_model, "ee", [], actuators=np.arange(7)).actuators
    by_name = Controller(pa10_model, "ee", [], actuators=[f"a{i}" for i in range(1, 8)]).actuators
    for ids in (by_id, by_numpy, by_name):
        np.testing.assert_array_equal(ids, default)


# -- 3. obstacle_vel's shape ----------------------------------------------------------------

_TETRA = [[1.0, 1.0, 1.0], [1.1, 1.0, 1.0], [1.0, 1.1, 1.0], [1.0, 1.0, 1.1]]


@pytest.mark.parametrize(
    "given", [0.0, [0.0, 0.0, 0.0], np.zeros((2, 3)), np.zeros((1, 3), dtype=complex)]
)
def test_obstacle_vel_of_another_shape_is_refused_not_broadcast(pa10_model, given):
    """A scalar was broadcast to every coordinate of every obstacle (and a 3-vector to every
    obstacle); the docstring says (n_obstacles, 3)."""
    data = mujoco.MjData(pa10_model)
    ctrl = Controller(pa10_model, "ee", [("world", _TETRA)])
    with pytest.raises(ParameterError, match=r"obstacle_vel .* must be \(1, 3\)"):
        ctrl.step(data, np.zeros(3), obstacle_vel=given)


def test_obstacle_vel_of_the_documented_shape_is_taken(pa10_model):
    data = mujoco.MjData(pa10_model)
    ctrl = Controller(pa10_model, "ee", [("world", _TETRA)])
    ctrl.step(data, np.zeros(3), obstacle_vel=[[0.1, 0.2, 0.3]])
    np.testing.assert_array_equal(ctrl.array("frame_vel")[0, :3], [0.1, 0.2, 0.3])
    free = Controller(pa10_model, "ee", [])
    free.step(data, np.zeros(3), obstacle_vel=np.zeros((0, 3)))


def test_a_scalar_target_angvel_is_refused(pa10_model):
    data = mujoco.MjData(pa10_model)
    turning = Controller(pa10_model, "ee", [], config=ControllerConfig(orientation=True))
    with pytest.raises(ParameterError, match=r"target_angvel .* must be 3 finite numbers"):
        turning.step(data, np.zeros(3), target_rot=np.eye(3), target_angvel=0.5)


# -- 4. unknown ControllerConfig keys -------------------------------------------------------


def test_an_unknown_config_key_is_a_parameter_error():
    with pytest.raises(ParameterError, match=r"unknown keys \['bogus'\].*valid keys.*'d1'"):
        ControllerConfig(bogus=1)
    with pytest.raises(ParameterError, match=r"did you mean 'd2'"):
        ControllerConfig(dd2=0.2)
    with pytest.raises(ParameterError, match=r"unknown keys \['bogus'\]"):
        dataclasses.replace(ControllerConfig(), bogus=1)
    with pytest.raises(ParameterError, match=r"d1 is given twice"):
        ControllerConfig("smooth", 0.04, d1=0.03)
    with pytest.raises(ParameterError, match=r"at most \d+ positional"):
        ControllerConfig(*range(100))


def test_the_config_is_still_a_frozen_dataclass():
    cfg = ControllerConfig(d1=0.04)
    assert cfg == ControllerConfig(d1=0.04) != ControllerConfig()
    assert ControllerConfig("smooth", 0.04) == cfg
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.d1 = 0.03  # type: ignore[misc]
    assert dataclasses.replace(cfg, d2=0.2).d2 == 0.2
    assert dataclasses.asdict(cfg)["d1"] == 0.04
    assert pickle.loads(pickle.dumps(cfg)) == cfg
    assert "d1" in str(__import__("inspect").signature(ControllerConfig))


# -- 5. obstacles=None ----------------------------------------------------------------------


def test_obstacles_none_gets_a_message_that_is_right(pa10_model):
    with pytest.raises(ParameterError) as info:
        Controller(pa10_model, "ee", None)
    message = str(info.value)
    assert "[None]" not in message
    assert "give [] for no obstacles" in message and "['box_geom']" in message
    with pytest.raises(ParameterError, match=r"got 'floor'; .*\['floor'\] for one"):
        Controller(pa10_model, "ee", "floor")


# -- 6. a (body, vertices) obstacle of 100,000 points ---------------------------------------

R = 0.1  # [m] the points lie on a sphere of this radius


def _sphere_points(n: int) -> np.ndarray:
    p = np.random.default_rng(0).normal(size=(n, 3))
    return p * (R / np.linalg.norm(p, axis=1)[:, None])


@pytest.mark.parametrize("max_error", [0.003, 0.005])
def test_a_100000_vertex_obstacle_is_reduced_as_a_mesh_is(pa10_model, max_error):
    """The exact hull had 199,977 facets (seconds to build, 6 ms per tick): like a mesh of as
    many vertices, it is replaced by an outer polytope within max_error, its error stated."""
    points = _sphere_points(100_000) + [0.5, 0.3, 0.6]
    ctrl = Controller(pa10_model, "ee", [("world", points)], max_error=max_error)
    frame = ctrl.obstacles[0]
    poly = frame.polytope
    assert poly.n_facets <= MAX_MESH_FACETS
    assert np.all(points @ poly.A.T <= poly.e + 1e-12)  # every input vertex inside
    # The hull lies in the ball of radius R, so a corner is at least |corner - centre| - R
    # from it: the stated error may not be below that, nor above max_error.
    corners = np.linalg.norm(poly.vertices - [0.5, 0.3, 0.6], axis=1)
    assert corners.max() - R - 1e-12 <= frame.approximation_error <= max_error
    data = mujoco.MjData(pa10_model)
    mujoco.mj_resetDataKeyframe(pa10_model, data, pa10_model.key("home").id)
    mujoco.mj_forward(pa10_model, data)
    out = ctrl.step(data, data.site("ee").xpos.copy(), np.zeros(3))
    assert out.status == "ok" and np.all(np.isfinite(out.distance))


def test_a_small_vertex_obstacle_keeps_its_exact_hull(pa10_model):
    frame = Controller(pa10_model, "ee", [("world", _TETRA)]).obstacles[0]
    assert frame.polytope.n_facets == 4 and frame.approximation_error == 0.0


# -- 7. the IDNN kernel on non-finite problems ----------------------------------------------


def _problem():
    rng = np.random.default_rng(3)
    L, b = rng.normal(size=(2, 7)), np.ones(2)
    J, rdot = rng.normal(size=(3, 7)), rng.normal(size=3) * 0.1
    return [L, b, J, rdot, -np.ones(7), np.ones(7), np.zeros(2), np.zeros(3), 1e-3, 1e-4, 1e-4]


@pytest.mark.parametrize(
    ("index", "value", "name"),
    [(0, np.inf, "L"), (1, np.nan, "b"), (2, -np.inf, "J"), (3, np.nan, "rdot"),
     (4, -np.inf, "lo"), (5, np.inf, "hi"), (6, np.nan, "rho"), (7, np.inf, "sigma"),
     (8, np.inf, "dt"), (9, np.nan, "eps"), (10, -1.0, "tol")],
)  # fmt: skip
def test_qp_tick_refuses_non_finite_problems(index, value, name):
    """An infinite entry made the step count ceil(inf) cast to an integer: -2**63 steps."""
    args = _problem()
    if isinstance(args[index], np.ndarray):
        args[index] = args[index].copy()
        args[index].flat[0] = value
    else:
        args[index] = value
    with pytest.raises(ParameterError, match=rf"qp_tick: {name} "):
        kernels.qp_tick(*args)


def test_qp_tick_refuses_arrays_of_the_wrong_length():
    args = _problem()
    args[6] = np.zeros(5)  # rho for 5 rows, the problem has 2
    with pytest.raises(ParameterError, match=r"qp_tick: rho must be .*\(2,\)"):
        kernels.qp_tick(*args)


def test_qp_tick_on_a_finite_problem_reports_its_steps():
    tick = kernels.qp_tick(*_problem())
    assert 1 <= tick.steps <= kernels.CONSTANTS["MAX_IDNN_STEPS"]
