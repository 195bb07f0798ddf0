"""The fused C loop computes what the Python loop computes: the two logs of the same run agree.

The Python loop (``runner._python_loop`` with ``AvoidanceController.tick``) is the reference;
each case below exercises a part of the C code: escape rows and their smoothing, the hard
threshold, contacts, the orientation task, the other readings and switches, substeps, several
obstacles of other shapes, a plug-in arm with body endpoints, the IDNN's slow path (convergence
re-check and safe fallback, both in C), a physics divergence, and bad input.
"""

from __future__ import annotations

import dataclasses
import shutil
import threading

import mujoco
import numpy as np
import pytest

from neuroavoid import fastloop
from neuroavoid.errors import GeometryError, NeuroavoidError
from neuroavoid.runner import run
from neuroavoid.scenario import ObstacleSpec, load_scenario

needs_loop = pytest.mark.skipif(
    fastloop.unavailable() is not None, reason=f"fused loop: {fastloop.unavailable()}"
)

# Rounding differs (a Jacobian from joint axes instead of mj_jac, sums in another order); over a
# few thousand ticks of closed-loop physics the two stay within this.
ATOL = 1e-9
TIMINGS = ("tick_s", "physics_s", "truth_s")


def _both(sc):
    python, fused = run(sc, loop="python"), run(sc, loop="c")
    assert (python.metrics["loop"], fused.metrics["loop"]) == ("python", "c")
    return python, fused


def _assert_same(python, fused):
    assert python.log.keys() == fused.log.keys()
    for key, a in python.log.items():
        if key in TIMINGS:
            continue
        b = fused.log[key]
        assert a.shape == b.shape, key
        if a.dtype.kind in "biu":
            assert np.array_equal(a, b), (key, np.flatnonzero(a != b)[:5])
        else:
            np.testing.assert_allclose(b, a, rtol=1e-12, atol=ATOL, err_msg=key)
    for key in (
        "contact_steps",
        "infeasible_ticks",
        "lagging_ticks",
        "blocked_ticks",
        "duration_s",
    ):
        assert python.metrics[key] == fused.metrics[key], key


def _crossing(duration, method="smooth", **controller):
    sc = dataclasses.replace(load_scenario("pa10-crossing"), duration=duration)
    sc = sc.with_method(method)
    if controller:
        sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, **controller))
    return sc


@needs_loop
def test_smooth_rows_active():
    """Rows appear at 2.88 s; 3.3 s covers the approach."""
    python, fused = _both(_crossing(3.3))
    assert python.log["active_rows"].max() > 0
    _assert_same(python, fused)


@needs_loop
def test_hard_threshold_with_contacts():
    python, fused = _both(_crossing(4.3, "hard-threshold"))
    assert python.metrics["contact_steps"] > 0
    _assert_same(python, fused)


@needs_loop
def test_no_avoidance_with_contacts():
    python, fused = _both(_crossing(3.9, "none"))
    assert python.metrics["contact_steps"] > 0 and python.log["contact_geom"].max() >= 0
    _assert_same(python, fused)


@needs_loop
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
    sc = _crossing(3.3, **options)
    python, fused = _both(sc)
    assert python.log["active_rows"].max() > 0
    _assert_same(python, fused)


@needs_loop
def test_three_obstacles_of_other_shapes():
    sc = load_scenario("pa10-three")
    python, fused = _both(dataclasses.replace(sc, duration=0.4))
    assert {ob.shape for ob in sc.obstacles} == {"sphere", "cylinder", "box"}
    _assert_same(python, fused)


@needs_loop
def test_plug_in_arm():
    """The Panda: extra finger dofs, link ends at bodies, covering capsules, surface distance."""
    sc = dataclasses.replace(load_scenario("panda-crossing"), duration=0.6)
    python, fused = _both(sc)
    assert python.log["active_rows"].max() > 0
    _assert_same(python, fused)


@needs_loop
def test_slow_path_fallback():
    """A task far too fast for the joint speed limits: infeasible ticks, each one resolved by
    the safe fallback (C in the fused loop, Python in the reference)."""
    sc = dataclasses.replace(
        load_scenario("pa10-crossing"),
        duration=0.3,
        task="points",
        points=((0.0, 0.0, 0.0, 0.0), (0.3, 0.3, 0.4, 0.0)),
    )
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


@needs_loop
def test_physics_error_stops_both_loops_alike():
    python, fused = _both(_diverging())
    assert fused.physics_error == python.physics_error
    assert "qvel at DOF 1, t = 0.0010 s" in fused.physics_error
    _assert_same(python, fused)


@needs_loop
def test_mujoco_error_stops_both_loops_alike():
    """An error inside MuJoCo (here its stack overflows when the first contact needs more
    memory than the model allows) stops the run at that tick and keeps the ticks before it."""
    sc = load_scenario("pa10-crossing").with_method("none")
    spec = mujoco.MjSpec.from_file(str(sc.model_path))
    spec.memory = 17_500  # [bytes] enough until the obstacle touches the arm at 3.681 s
    python, fused = _both(dataclasses.replace(sc, model=spec, duration=4.0))
    assert fused.physics_error == python.physics_error
    assert fused.physics_error.startswith("MuJoCo error at t = 3.6810 s: mj_stackAlloc")
    assert len(fused.log["t"]) == 3681
    _assert_same(python, fused)


@needs_loop
def test_nan_obstacle_path_is_refused_with_the_time():
    def motion(t):
        pos = np.array([0.6, 0.3, 0.5]) if t < 0.05 else np.full(3, np.nan)
        return pos, np.zeros(3)

    sc = load_scenario("pa10-crossing")
    ob = dataclasses.replace(sc.obstacles[0], path="callback", motion=motion)
    bad = dataclasses.replace(sc, obstacles=(ob,), duration=0.1)
    with pytest.raises(GeometryError, match=r"NaN or infinite .* t = 0\.0500 s"):
        run(bad, loop="c")


@needs_loop
def test_loop_choice_is_checked(monkeypatch):
    sc = _crossing(0.01)
    with pytest.raises(NeuroavoidError, match="unknown loop 'fortran'"):
        run(sc, loop="fortran")
    monkeypatch.setenv("NEUROAVOID_LOOP", "python")
    assert fastloop.unavailable() == "disabled by NEUROAVOID_LOOP=python"
    assert run(sc).metrics["loop"] == "python"
    with pytest.raises(NeuroavoidError, match="fused loop is unavailable: disabled"):
        run(sc, loop="c")


@needs_loop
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


def test_fused_loop_is_built_where_a_compiler_is():
    """Where the package could build its C code, the fused loop must be usable: a silent
    fallback to the Python loop would hide a broken build (and a 10x slower run)."""
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler: the Python loop is the expected one")
    reason = fastloop.unavailable()
    assert reason is None or reason.startswith("disabled by"), reason


@needs_loop
def test_runs_in_threads_match_runs_one_after_the_other():
    """The fused loop releases the GIL and keeps no shared state: two runs in two threads give
    the logs of the same runs made one after the other, bit for bit."""
    scenarios = [_crossing(3.3), dataclasses.replace(load_scenario("panda-crossing"), duration=1.0)]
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
        assert other is not None and other.metrics["loop"] == "c"
        for key, value in one.log.items():
            if key not in TIMINGS:
                assert np.array_equal(value, other.log[key], equal_nan=True), key
