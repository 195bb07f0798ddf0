"""Self-collision escape rows: the closed-form closest points against MuJoCo, the row against
finite differences, the compiled tick against the numpy reference, the configuration, and a
bundled scenario that folds the arm into itself without the rows and not with them."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from reference_loop import assert_same_log, assert_self_rows_rebuilt, reference_run

from neuroavoid.arm.adapter import ArmAdapter, LinkSpec
from neuroavoid.arm.pa10 import JOINTS, SCENE_XML, THETA0
from neuroavoid.control import kernels
from neuroavoid.control.config import ControllerConfig
from neuroavoid.control.controller import Controller
from neuroavoid.control.self_pairs import adjacent_links, self_pairs
from neuroavoid.errors import ParameterError
from neuroavoid.reference.self_rows import (
    segment_closest_points,
    self_points,
    self_rows,
)
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario
from neuroavoid.sim.schema import check
from neuroavoid.testing import assert_collision_free

# The PA10 with its base pedestal as a (fixed) fourth link, so that pairs across several
# joints exist: pedestal-forearm, pedestal-hand, upper_arm-hand.
PA10_LINKS = [
    LinkSpec("pedestal", ("base", (0.0, 0.0, 0.0)), ("base", (0.0, 0.0, 0.2)), 0.09, "base"),
    LinkSpec("upper_arm", "shoulder", "elbow", 0.04),
    LinkSpec("forearm", "elbow", "wrist", 0.035),
    LinkSpec("hand", "wrist", "ee", 0.03),
]


def _capsule_pair_model():
    spec = mujoco.MjSpec()
    for i in range(2):
        body = spec.worldbody.add_body(name=f"b{i}", mocap=True)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.05, 0.1, 0], contype=0,
                      conaffinity=0)  # fmt: skip
    model = spec.compile()
    return model, mujoco.MjData(model)


def _place(model, data, i, p, q, r):
    """Capsule geom i of radius r around the segment [p, q]."""
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, (q - p) / np.linalg.norm(q - p))
    data.mocap_pos[i], data.mocap_quat[i] = 0.5 * (p + q), quat
    half = 0.5 * np.linalg.norm(q - p)
    model.geom_size[i] = [r, half, 0.0]
    model.geom_rbound[i] = r + half


def _random_pairs(n, seed=0):
    """(p1, q1, p2, q2) of general, nearly parallel, short and axis-aligned segments."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        p1, q1, p2 = rng.uniform(-0.3, 0.3, (3, 3))
        kind = k % 4
        if kind == 1:  # nearly parallel (and overlapping along their length)
            q2 = p2 + (q1 - p1) * rng.uniform(0.3, 1.5) + rng.normal(0.0, 1e-6, 3)
        elif kind == 2:  # a short segment
            q2 = p2 + rng.normal(0.0, 0.01, 3)
        elif kind == 3:  # axis-aligned, perpendicular
            ax = int(rng.integers(3))
            q1 = p1.copy()
            q1[ax] += rng.uniform(0.05, 0.4)
            q2 = p2.copy()
            q2[(ax + 1) % 3] += rng.uniform(0.05, 0.4)
        else:
            q2 = rng.uniform(-0.3, 0.3, 3)
        out.append((p1, q1, p2, q2))
    return out


def test_closest_points_match_mujoco_capsule_distance():
    """On 1200 random pairs of capsules, |a - b| - r1 - r2 of the closed-form closest points
    equals mj_geomDistance between the two capsule geoms within 1e-9 m, and the compiled
    closest points equal the numpy ones."""
    model, data = _capsule_pair_model()
    rng = np.random.default_rng(1)
    worst, worst_c, checked = 0.0, 0.0, 0
    for p1, q1, p2, q2 in _random_pairs(1200):
        r1, r2 = rng.uniform(0.01, 0.08, 2)
        a, b = segment_closest_points(p1, q1, p2, q2)
        ca, cb = kernels.segment_closest(p1, q1, p2, q2)
        worst_c = max(worst_c, float(np.abs(np.r_[a - ca, b - cb]).max()))
        if np.linalg.norm(a - b) < 1e-4:  # crossing axes: no unique direction to compare
            continue
        _place(model, data, 0, p1, q1, r1)
        _place(model, data, 1, p2, q2, r2)
        mujoco.mj_kinematics(model, data)
        truth = mujoco.mj_geomDistance(model, data, 0, 1, 10.0, None)
        worst = max(worst, abs(np.linalg.norm(a - b) - r1 - r2 - truth))
        checked += 1
    assert checked >= 1000
    assert worst < 1e-9, worst
    assert worst_c < 1e-12, worst_c


def test_closest_points_are_minimal_against_sampling():
    """No pair of points sampled on the two segments is closer than the closed form's."""
    s = np.linspace(0.0, 1.0, 401)
    for p1, q1, p2, q2 in _random_pairs(80, seed=2):
        a, b = segment_closest_points(p1, q1, p2, q2)
        A = p1 + s[:, None] * (q1 - p1)
        B = p2 + s[:, None] * (q2 - p2)
        sampled = np.min(np.linalg.norm(A[:, None] - B[None], axis=2))
        assert np.linalg.norm(a - b) <= sampled + 1e-12


def _pa10_arm():
    model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    return model, ArmAdapter(model, JOINTS, "ee", PA10_LINKS)


def _distances(model, arm, q, pairs):
    data = mujoco.MjData(model)
    data.qpos[arm.qpos_adr] = q
    mujoco.mj_kinematics(model, data)
    return self_points(arm.segments(data), arm.radii, pairs).distance


def test_self_row_is_the_distance_gradient():
    """The normalised self row is -d|P_a P_b|/dq (finite differences, central, 1e-6 rad),
    numpy and compiled, at random joint angles."""
    model, arm = _pa10_arm()
    pairs = self_pairs(model, arm.link_names, arm.link_body_ids)
    cfg = ControllerConfig(
        self_collision=True, self_d1=0.0, self_d2=5.0, reading="self", self_narrow=False
    )  # every pair inside self_d2: rows from the start
    ctrl = Controller(model, "ee", (), cfg, joints=list(JOINTS), links=PA10_LINKS)
    rng = np.random.default_rng(3)
    data = mujoco.MjData(model)
    h = 1e-6
    for _ in range(20):
        q = THETA0 + rng.uniform(-0.8, 0.8, 7)
        data.qpos[arm.qpos_adr] = q
        mujoco.mj_kinematics(model, data)
        arm.update(data)
        pts = self_points(arm.segments(data), arm.radii, pairs)
        Ja = arm.point_jacobians(data, pairs[:, 0], pts.a)
        Jb = arm.point_jacobians(data, pairs[:, 1], pts.b)
        radii = arm.radii[pairs[:, 0]] + arm.radii[pairs[:, 1]]
        rows = self_rows(pts, Ja, Jb, radii, 0.0, 5.0, "self")
        grad = np.zeros((len(pairs), 7))
        for j in range(7):
            e = np.zeros(7)
            e[j] = h
            up, down = _distances(model, arm, q + e, pairs), _distances(model, arm, q - e, pairs)
            grad[:, j] = (up - down) / (2 * h)
        np.testing.assert_allclose(rows.L, -grad[rows.pairs], atol=1e-6)
        ctrl.reset()
        out = ctrl.step(data, arm.ee_position(data), kinematics=False)
        np.testing.assert_allclose(out.self_distance, pts.surface, rtol=0, atol=1e-12)
        c = ctrl.context
        L, ids = ctrl.array("L")[: c.rows], ctrl.array("row_pair")[: c.rows]
        assert list(ids) == list(ctrl.n_pairs + rows.pairs)
        np.testing.assert_allclose(L, rows.L, rtol=0, atol=1e-12)


def test_adjacent_links_and_default_pairs():
    """Links on the same body or with no other link's body between them are adjacent; the
    default pairs are the others."""
    model, arm = _pa10_arm()
    adj = adjacent_links(model, arm.link_body_ids)
    assert adj.tolist() == [
        [True, True, False, False],
        [True, True, True, False],
        [False, True, True, True],
        [False, False, True, True],
    ]
    pairs = self_pairs(model, arm.link_names, arm.link_body_ids)
    named = [tuple(arm.link_names[i] for i in p) for p in pairs]
    assert named == [("pedestal", "forearm"), ("pedestal", "hand"), ("upper_arm", "hand")]
    kept = self_pairs(model, arm.link_names, arm.link_body_ids, exclude=[("hand", "pedestal")])
    assert [tuple(arm.link_names[i] for i in p) for p in kept] == named[::2]
    with pytest.raises(ParameterError, match="adjacent"):
        self_pairs(model, arm.link_names, arm.link_body_ids, [("forearm", "hand")])
    with pytest.raises(ParameterError, match="'tool' is not a link of the arm"):
        self_pairs(model, arm.link_names, arm.link_body_ids, [("tool", "hand")])


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("self_collision", "true", "true or false"),
        ("self_collision", 1, "true or false"),
        ("self_pairs", "hand", "list of"),
        ("self_pairs", [["hand"]], "two different link names"),
        ("self_pairs", [["hand", "hand"]], "two different link names"),
        ("self_exclude", [["hand", 3]], "two different link names"),
        ("self_d1", "0.02", "number"),
    ],
)
def test_scenario_keys_are_checked(key, value, words):
    """The [controller] self-collision keys are validated with a message naming them."""
    with pytest.raises(ParameterError, match=words) as err:
        check({"controller": {key: value}}, "s.toml")
    assert key in str(err.value)


def test_config_checks_pairs_and_thresholds():
    """ControllerConfig takes lists of pairs (as tuples) and refuses bad ones and bad
    thresholds with the key's name."""
    cfg = ControllerConfig(self_pairs=[["hand", "base"]])
    assert cfg.self_pairs == (("hand", "base"),)
    with pytest.raises(ParameterError, match="self_exclude"):
        ControllerConfig(self_exclude=[("hand",)])
    with pytest.raises(ParameterError, match="self_collision"):
        ControllerConfig(self_collision="yes")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="self_d1, self_d2"):
        ControllerConfig(self_d1=0.05, self_d2=0.05)


def _self_collision(sc, on: bool):
    return dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, self_collision=on))


@pytest.mark.slow
def test_ur5e_self_folds_without_rows_and_not_with_them():
    """ur5e-self: without the self rows the wrist enters the upper arm (MuJoCo's geoms at
    negative distance); with them no self contact, the task tracked, no infeasible tick."""
    sc = load_scenario("ur5e-self")
    assert sc.controller.self_collision
    without = run(_self_collision(sc, False))
    assert without.metrics["self_contact_steps"] > 500, without.metrics["self_contact_steps"]
    assert without.metrics["min_self_distance_m"] < -1e-3
    with pytest.raises(AssertionError, match="upper_arm_link.*wrist_2_link"):
        assert_collision_free(without, artifacts=None)
    with_rows = run(sc)
    m = with_rows.metrics
    assert m["self_contact_steps"] == 0
    assert m["min_self_distance_m"] > 0.02  # self_d1: the smooth band is respected
    assert m["infeasible_ticks"] == m["unsafe_ticks"] == 0
    assert m["max_position_error_m"] < 1e-3
    assert with_rows.log["active_rows"].max() > 0
    assert_collision_free(with_rows)


@pytest.mark.slow
def test_compiled_self_rows_equal_the_reference():
    """With self rows active (ur5e-self from 2.13 s on), the compiled loop's log equals the
    numpy reference loop's, tick by tick."""
    sc = dataclasses.replace(load_scenario("ur5e-self"), duration=2.4)
    python, fused = reference_run(sc), run(sc)
    assert fused.log["active_rows"].max() > 0
    assert_same_log(python, fused, atol=1e-9)


def test_full_log_rebuilds_the_self_rows():
    """log="full": each self row (row_pair >= P) is rebuilt from the logged joint angles, the
    logged closest points, J and the commanded task velocity (the nominal reading)."""
    sc = dataclasses.replace(load_scenario("ur5e-self"), duration=2.4)
    ticks, _ = assert_self_rows_rebuilt(run(sc, log="full"), 50, "points")
    assert ticks >= 5


@pytest.mark.slow
def test_compiled_narrowed_self_rows_equal_the_reference():
    """The Panda on its fitted capsules (no hull pieces, which the numpy reference lacks),
    self thresholds of 50 and 200 mm: 10 of its 23 self pairs start inside self_d2 and are
    narrowed, and their rows act (1,196 rows over the 0.6 s); the compiled loop's log equals
    the reference loop's, tick by tick."""
    sc = load_scenario("panda-crossing")
    cfg = dataclasses.replace(sc.controller, self_d1=0.05, self_d2=0.2)
    sc = dataclasses.replace(sc, duration=0.6, links="capsules", controller=cfg)
    python, fused = reference_run(sc), run(sc)
    assert len(fused.metrics["self_narrowed"]) == 10
    assert (fused.log["active_rows"] > 0).any()
    assert_same_log(python, fused, atol=1e-9)


_FILTER_CHAIN = """
<mujoco>
  <worldbody>
    <body name="b1">
      <joint name="j1" type="hinge" axis="0 0 1"/>
      <geom name="g1" type="capsule" fromto="0 0 0 0 0 0.2" size="0.03"/>
      <body name="b2" pos="0 0 0.2">
        <joint name="j2" type="hinge" axis="0 1 0"/>
        <geom name="g2" type="capsule" fromto="0 0 0 0.2 0 0" size="0.03"/>
        <body name="b3" pos="0.2 0 0">
          <joint name="j3" type="hinge" axis="0 1 0"/>
          <geom name="g3" type="capsule" fromto="0 0 0 0.2 0 0" size="0.03"
                contype="2" conaffinity="2"/>
          <body name="b4" pos="0.2 0 0">
            <joint name="j4" type="hinge" axis="0 1 0"/>
            <geom name="g4" type="capsule" fromto="0 0 0 0.2 0 0" size="0.03"/>
            <site name="tip" pos="0.2 0 0"/>
            <body name="tool" pos="0.2 0 0">
              <geom name="g5" type="sphere" size="0.02"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact><exclude body1="b2" body2="b4"/>PAIR</contact>
  <actuator>
    <velocity joint="j1" kv="50" ctrlrange="-2 2"/><velocity joint="j2" kv="50" ctrlrange="-2 2"/>
    <velocity joint="j3" kv="50" ctrlrange="-2 2"/><velocity joint="j4" kv="50" ctrlrange="-2 2"/>
  </actuator>
</mujoco>
"""


def test_default_pairs_follow_the_models_excludes():
    """MuJoCo never collides two geoms on bodies an ``<exclude>`` names (unless a ``<pair>``
    joins them): the default self pairs leave out b2-b4, whose pieces are such geoms; not
    when b4's piece also covers the welded tool's geom (MuJoCo tests each geom's own body, and
    the tool still collides with b2), nor when a ``<pair>`` joins g2 and g4.  contype and
    conaffinity are not read: b1-b3 stays although g3's bits meet none of g1's (a model that
    turns its links' collisions off leaves the rows the only guard).  A pair named in
    ``self_pairs`` is kept, excluded or not; the controller passes its pieces' geoms."""
    model = mujoco.MjModel.from_xml_string(_FILTER_CHAIN.replace("PAIR", ""))
    names = ["b1", "b2", "b3", "b4"]
    bodies = [model.body(n).id for n in names]
    geoms = [model.geom(f"g{k}").id for k in range(1, 5)]
    joints = [model.joint(f"j{k}").id for k in range(1, 5)]

    def named(pairs):
        return [tuple(names[i] for i in p) for p in pairs]

    every = [("b1", "b3"), ("b1", "b4"), ("b2", "b4")]
    assert named(self_pairs(model, names, bodies, joint_ids=joints, link_geoms=geoms)) == [
        ("b1", "b3"), ("b1", "b4")]  # fmt: skip
    # pieces of whole bodies: b4's covers g4 and the welded tool's g5
    assert named(self_pairs(model, names, bodies, joint_ids=joints)) == every
    chosen = self_pairs(model, names, bodies, [("b2", "b4")], joint_ids=joints, link_geoms=geoms)
    assert named(chosen) == [("b2", "b4")]
    paired = mujoco.MjModel.from_xml_string(
        _FILTER_CHAIN.replace("PAIR", '<pair geom1="g2" geom2="g4"/>'))  # fmt: skip
    assert named(self_pairs(paired, names, bodies, joint_ids=joints, link_geoms=geoms)) == every
    ends = [(0, 0, 0.2), (0.2, 0, 0), (0.2, 0, 0), (0.2, 0, 0)]
    links = [LinkSpec(n, (n, (0.0, 0.0, 0.0)), (n, e), 0.03, geom=f"g{k}")
             for k, (n, e) in enumerate(zip(names, ends, strict=True), 1)]  # fmt: skip
    ctrl = Controller(model, "tip", (), ControllerConfig(d1=0.02, d2=0.05),
                      joints=[f"j{k}" for k in range(1, 5)], links=links)  # fmt: skip
    assert named(ctrl.self_pairs) == [("b1", "b3"), ("b1", "b4")]


def test_the_pa10_keeps_its_self_pair():
    """The PA10 model turns its links' collisions off (contype 2, conaffinity 1: MuJoCo lets
    them pass through each other), so its one self pair, upper arm and hand, must keep its
    row: the controller is the only guard there."""
    from neuroavoid.sim.build import build_simulation

    sim = build_simulation(load_scenario("pa10-crossing"))
    names = [tuple(sim.arm.link_names[i] for i in p) for p in sim.controller.self_pairs]
    assert names == [("upper_arm", "hand")] and sim.controller.context.n_self == 1
