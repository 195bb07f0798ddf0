"""The compiled tick computes what the numpy reference computes: the two logs of a run agree.

run() drives ``mj_step`` with the compiled control callback (``neuroavoid/control/_core.c``); the
reference (``tests/reference_loop.py``, ``tests/reference_tick.py``) drives the same loop with
a Python callback composed of the per-concept numpy references.  Each case exercises a part of
the C code: escape rows and their smoothing, the hard threshold, contacts, the orientation task,
the other readings and switches, substeps, several obstacles of other shapes, a plug-in arm with
body endpoints, the IDNN's slow path (convergence re-check and safe fallback), a physics
divergence, an error inside MuJoCo, and bad input.
"""

from __future__ import annotations

import dataclasses
import threading

import mujoco
import numpy as np
import pytest
from reference_loop import TIMINGS, assert_same_log, reference_run

from neuroavoid.errors import GeometryError
from neuroavoid.sim import loop
from neuroavoid.sim.runner import InfeasibleTaskWarning, run
from neuroavoid.sim.scenario import ObstacleSpec, load_scenario

# Rounding differs (a Jacobian from joint axes instead of mj_jac, sums in another order); over a
# few thousand ticks of closed-loop physics the two stay within this.
ATOL = 1e-9


def _both(sc):
    python, fused = reference_run(sc), run(sc)
    assert (python.metrics["loop"], fused.metrics["loop"]) == ("reference", "compiled")
    return python, fused


def _assert_same(python, fused):
    assert_same_log(python, fused, ATOL)
    for key in (
        "contact_steps",
        "infeasible_ticks",
        "lagging_ticks",
        "blocked_ticks",
        "duration_s",
    ):
        assert python.metrics[key] == fused.metrics[key], key


# pa10-crossing's tetrahedron (centred) on a straight line across the forearm: 25 cm from its
# axis at t = 0, 0.25 m/s, so the approach the paper's half circle makes in 3-4 s comes in
# well under 1 s (the numpy reference costs ~6 ms a tick).  Measured with the smooth method:
# rows from 0.38 s, (8) infeasible from 0.78 s; without avoidance or with the hard threshold:
# contacts from 0.65 s.
_QUICK = ObstacleSpec(
    name="tetrahedron",
    vertices=((-0.05, 0.0375, -0.05), (0.05, 0.0375, -0.05), (0.0, -0.0625, -0.05),
              (0.0, -0.0125, 0.15)),
    origin=(-0.15, 0.254, 0.81),
    path="line",
    velocity=(0.0, -0.25, 0.0),
)  # fmt: skip


def _crossing(duration, method="smooth", **controller):
    """pa10-crossing with the quick crossing above, run for ``duration`` [s]."""
    sc = dataclasses.replace(load_scenario("pa10-crossing"), duration=duration, obstacles=(_QUICK,))
    sc = sc.with_method(method)
    if controller:
        sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, **controller))
    return sc


@pytest.mark.slow
def test_smooth_rows_active():
    """Rows appear at 0.38 s; 0.75 s covers the approach (and stays feasible)."""
    python, fused = _both(_crossing(0.75))
    assert python.log["active_rows"].max() > 0
    _assert_same(python, fused)


@pytest.mark.slow
def test_hard_threshold_with_contacts():
    python, fused = _both(_crossing(0.9, "hard-threshold"))
    assert python.metrics["contact_steps"] > 0
    _assert_same(python, fused)


@pytest.mark.slow
def test_acceleration_limit_in_the_reference_loop():
    """max_joint_accel: the compiled box narrowed around the last command is the reference's;
    the hard threshold's escape (a jump of several rad/s per tick without the limit) is spread
    over ticks of at most a T."""
    a = 5.0
    free = run(_crossing(0.9, "hard-threshold", max_joint_accel=float("inf")))
    python, fused = _both(_crossing(0.9, "hard-threshold", max_joint_accel=a))
    step = np.abs(np.diff(fused.log["qdot_cmd"], axis=0)).max()
    assert np.abs(np.diff(free.log["qdot_cmd"], axis=0)).max() > 2 * a * 1e-3
    assert step <= a * 1e-3 + 1e-12
    _assert_same(python, fused)


@pytest.mark.slow
def test_per_joint_acceleration_limits():
    """max_joint_accel as a list: each joint's command moves at most its own a_j T per tick
    (joint 2 held to 2 rad/s^2, joint 4 free), and the compiled box is the reference's."""
    limits = [5.0, 2.0, 5.0, float("inf"), 5.0, 5.0, 5.0]
    python, fused = _both(_crossing(0.9, "hard-threshold", max_joint_accel=limits))
    steps = np.abs(np.diff(fused.log["qdot_cmd"], axis=0)).max(axis=0)
    a_t = np.array(limits) * 1e-3
    finite = np.isfinite(a_t)
    assert np.all(steps[finite] <= a_t[finite] + 1e-12)
    assert steps[1] > 0.5 * a_t[1]  # joint 2 is held by its own limit, not by 5 rad/s^2
    assert steps[3] > 5.0 * 1e-3  # joint 4 jumps as without a limit
    _assert_same(python, fused)


@pytest.mark.slow
def test_hard_threshold_with_an_escape_speed():
    """c > 0 (its units are the row's: m/s for normalised rows; a past C loop scaled it by
    1/|OC| where the reference did not)."""
    python, fused = _both(_crossing(0.75, "hard-threshold", hard_escape_speed=0.02))
    assert python.log["active_rows"].max() > 0
    _assert_same(python, fused)


@pytest.mark.slow
def test_no_avoidance_with_contacts():
    python, fused = _both(_crossing(0.9, "none"))
    assert python.metrics["contact_steps"] > 0 and python.log["contact_geom"].max() >= 0
    _assert_same(python, fused)


@pytest.mark.slow
@pytest.mark.parametrize(
    "options",
    [
        {"orientation": True, "reading": "measured", "distance": "surface", "feedback_gain": 5.0,
         "control_period": 2e-3},
        {"reading": "self", "normalise": False, "obstacle_velocity": False,
         "joint_limits": False, "feedback_gain": 0.0},
    ],
    ids=["orientation-measured-surface-substeps", "self-unnormalised"],
)  # fmt: skip
def test_switches(options):
    sc = _crossing(0.75, **options)
    python, fused = _both(sc)
    assert python.log["active_rows"].max() > 0
    _assert_same(python, fused)


@pytest.mark.slow
def test_three_obstacles_of_other_shapes():
    sc = load_scenario("pa10-three")
    python, fused = _both(dataclasses.replace(sc, duration=0.4))
    assert {ob.shape for ob in sc.obstacles} == {"sphere", "cylinder", "box"}
    _assert_same(python, fused)


@pytest.mark.slow
def test_plug_in_arm():
    """The Panda: extra finger dofs, link ends at bodies, covering capsules, surface distance
    (the numpy reference loop has segment and point pieces; hull pieces are checked against
    MuJoCo in tests/test_hull_pieces.py)."""
    sc = dataclasses.replace(load_scenario("panda-crossing"), duration=0.6, links="capsules")
    python, fused = _both(sc)
    assert python.log["active_rows"].max() > 0
    _assert_same(python, fused)


@pytest.mark.slow
def test_slow_path_fallback():
    """A task far too fast for the joint speed limits: infeasible ticks, each one resolved by
    the safe fallback (C in the fused loop, Python in the reference)."""
    sc = dataclasses.replace(
        load_scenario("pa10-crossing"),
        duration=0.3,
        task="points",
        points=((0.0, 0.0, 0.0, 0.0), (0.3, 0.3, 0.4, 0.0)),
    )
    with pytest.warns(InfeasibleTaskWarning, match=r"up to [\d.]+ m/s .*slow the task down"):
        python, fused = _both(sc)
    assert python.metrics["infeasible_ticks"] > 10
    _assert_same(python, fused)


def _diverging():
    sc = load_scenario("pa10-crossing")
    spec = mujoco.MjSpec.from_file(str(sc.model_path))
    key = spec.key("home")
    qvel = [0.0] * 7
    qvel[1] = 1e20  # "huge value in qvel" after the first step
    key.qvel = qvel
    return dataclasses.replace(sc, model=spec, duration=0.3)


def test_physics_error_stops_both_loops_alike():
    python, fused = _both(_diverging())
    assert fused.physics_error == python.physics_error
    # The keyframe's qvel is bad at t = 0: MuJoCo's check at the start of the first step warns
    # (and resets) before the control callback, so no tick is logged.
    assert "qvel at DOF 1, t = 0.0000 s" in fused.physics_error
    assert len(fused.log["t"]) == 0
    _assert_same(python, fused)


@pytest.mark.slow
def test_mujoco_error_stops_both_loops_alike():
    """An error inside MuJoCo (here its stack overflows when the first contact needs more
    memory than the model allows) stops the run at that tick and keeps the ticks before it."""
    sc = _crossing(0.9, "none")
    dt = sc.controller.control_period
    # Where the first contact comes: the same run with the model's own memory.
    whole = run(sc)
    assert whole.simulation.model.opt.timestep == dt  # one physics step per tick
    assert len(whole.log["t"]) == round(sc.duration / dt) and whole.physics_error is None
    first = int(np.argmax(whole.log["contacts"] > 0))
    assert whole.log["contacts"][first] > 0 and 0 < first < len(whole.log["t"])
    spec = mujoco.MjSpec.from_file(str(sc.model_path))
    spec.memory = 17_500  # [bytes] enough until the obstacle touches the arm
    python, fused = _both(dataclasses.replace(sc, model=spec))
    assert fused.physics_error == python.physics_error
    # The collision of the first contact's step fails before that step's control callback:
    # the run stops at that tick and keeps every tick before it, as the whole run has them.
    assert fused.physics_error.startswith(f"MuJoCo error at t = {first * dt:.4f} s: mj_stackAlloc")
    assert len(fused.log["t"]) == first
    np.testing.assert_array_equal(fused.log["t"], np.arange(first) * dt)
    for key, value in whole.log.items():
        if key not in TIMINGS:
            assert np.array_equal(fused.log[key], value[:first], equal_nan=True), key
    _assert_same(python, fused)


def test_nan_obstacle_path_is_refused_with_the_time():
    def motion(t):
        pos = np.array([0.6, 0.3, 0.5]) if t < 0.05 else np.full(3, np.nan)
        return pos, np.zeros(3)

    sc = load_scenario("pa10-crossing")
    ob = dataclasses.replace(sc.obstacles[0], path="callback", motion=motion)
    bad = dataclasses.replace(sc, obstacles=(ob,), duration=0.1)
    with pytest.raises(GeometryError, match=r"NaN or infinite .* t = 0\.0500 s"):
        run(bad)


@pytest.mark.slow
def test_static_geom_obstacle():
    """A static geom of the model as the obstacle (no mocap body to move)."""
    sc = load_scenario("pa10-crossing")
    spec = mujoco.MjSpec.from_file(str(sc.model_path))
    spec.worldbody.add_geom(
        name="pillar", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.05, 0.3],
        pos=[0.45, 0.35, 0.3],
    )  # fmt: skip
    ob = ObstacleSpec(name="pillar", shape="geom", geom="pillar", path="static")
    python, fused = _both(dataclasses.replace(sc, model=spec, obstacles=(ob,), duration=0.5))
    _assert_same(python, fused)


@pytest.mark.slow
def test_exact_sphere_and_capsule():
    """Exact shapes in both ticks: the mocap sphere of pa10-crossing-sphere and a tilted static
    capsule geom of the model next to the forearm (its escape row active)."""
    sc = load_scenario("pa10-crossing-sphere")
    spec = mujoco.MjSpec.from_file(str(sc.model_path))
    spec.worldbody.add_geom(
        name="rod", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.03, 0.1, 0],
        pos=[-0.15, 0.13, 0.8], euler=[0.6, 0.3, 0],
    )  # fmt: skip
    rod = ObstacleSpec(name="rod", shape="geom", geom="rod", path="static")
    sc = dataclasses.replace(sc, model=spec, obstacles=(sc.obstacles[0], rod), duration=1.0)
    python, fused = _both(sc)
    assert fused.metrics["obstacle_approximation_error_m"] == {"ball": 0.0, "rod": 0.0}
    assert python.log["active_rows"].max() > 0
    _assert_same(python, fused)
    # The certified distance of a stepped pair is the exact one (culled pairs: a ball bound).
    seg, bound = fused.log["segment_distance"], fused.log["gpnn_bound"]
    stepped = np.isfinite(fused.log["gpnn_distance"])
    assert stepped.mean() > 0.5
    np.testing.assert_allclose(bound[stepped], np.maximum(seg, 0.0)[stepped], rtol=0, atol=1e-12)
    # Never above the truth, wherever the truth is exact (stepped pairs, pairs within the
    # truth's range; farther it logs a lower bound itself).
    radii = np.array([r for _, r in fused.simulation.link_probes])[None, :, None]
    exact = stepped | (seg - radii < loop.truth_near(sc.controller))
    assert (~exact).any() and exact.mean() > 0.5
    assert np.all(bound[exact] <= np.maximum(seg, 0.0)[exact] + 1e-12)


def test_runs_in_threads_match_runs_one_after_the_other():
    """Runs in two threads share MuJoCo's control callback, each bound to its own context: they
    give the logs of the same runs made one after the other, bit for bit."""
    scenarios = [
        _crossing(0.75),
        dataclasses.replace(load_scenario("panda-crossing"), duration=1.0),
    ]
    alone = [run(sc) for sc in scenarios]
    together: list = [None, None]

    def work(i):
        together[i] = run(scenarios[i])

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for one, other in zip(alone, together, strict=True):
        assert other is not None and other.metrics["loop"] == "compiled"
        for key, value in one.log.items():
            if key not in TIMINGS:
                assert np.array_equal(value, other.log[key], equal_nan=True), key
