"""run()'s loop: physics steps in Python, the controller tick, ground truth and log in C.

``mj_step`` is called from Python; inside it, after the kinematics of the current state,
MuJoCo calls its control callback, which is ``neuroavoid/control/_run.c``'s ``na_control``: every
``substeps``-th physics step the controller tick (the same ``na_tick`` that
:meth:`neuroavoid.Controller.step` runs), the ground truth at the state the controller saw
(``mj_geomDistance`` per link and obstacle), the log; at every physics step the arm-obstacle
contacts (penetrating geom pairs, from distances, whatever the model's collision filtering)
and the obstacles' poses for the next step.  MuJoCo's fatal warnings stop the run and keep the
ticks before them; so does an error inside MuJoCo.

The control callback is global in MuJoCo; it is installed for the duration of a run (runs in
several threads share it: each thread's run is bound to its own context) and the previous one
is restored afterwards.  While a run is active, a callback the user had installed does not
run, in any thread (a warning says so); the RK4 integrator (four callbacks per step) is
refused.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from typing import Any, NamedTuple

import mujoco
import numpy as np
from numpy.typing import NDArray

from neuroavoid.control import core
from neuroavoid.errors import NeuroavoidError
from neuroavoid.sim.divergence import FATAL_INDEX, mujoco_error, new_warning, warning_counts
from neuroavoid.sim.log import LOG_FULL_KEYS, LOG_KEYS, new_log  # the run log, declared once

__all__ = [
    "LOG_KEYS",
    "LOG_FULL_KEYS",
    "Inputs",
    "new_log",
    "control_callback",
    "drive",
    "prepare_inputs",
    "run_loop",
    "task_table",
]

#: [m] Self distances are logged up to this value (a farther pair of links logs it): MuJoCo
#: then answers most geom pairs from their bounding spheres (mesh-mesh distances are costly).
SELF_TRUTH_CAP = 0.1

#: [m] The ground truth measures every (link, obstacle) pair nearer than this exactly, every
#: pair whose network ran at the tick, and each link's nearest obstacle at any distance; any
#: other pair logs a lower bound (see :func:`truth_near`).
TRUTH_NEAR_M = 0.2

#: Ticks per ``mj_step`` call of run() (progress and Ctrl-C between calls).
CHUNK_TICKS = 200

_lock = threading.Lock()
_users = 0
_previous: Any = None


@contextmanager
def control_callback(callback: Any) -> Iterator[None]:
    """Install MuJoCo's control callback for a run; restore the previous one after the last
    concurrent run ends."""
    global _users, _previous
    with _lock:
        current = mujoco.get_mjcb_control()
        if _users and current is not callback:
            raise RuntimeError("another run with a different control callback is in progress")
        if _users == 0:
            if current is not None:
                warnings.warn(
                    "run() replaces MuJoCo's control callback (mjcb_control is global) for its "
                    "duration; the one installed now does not run in any thread until it "
                    "ends, then it is restored",
                    RuntimeWarning,
                    stacklevel=3,
                )
            _previous = current
            mujoco.set_mjcb_control(callback)
        _users += 1
    try:
        yield
    finally:
        with _lock:
            _users -= 1
            if _users == 0:
                mujoco.set_mjcb_control(_previous)
                _previous = None


class Inputs(NamedTuple):
    """What a run's loop needs that depends on time only, tabulated before it starts."""

    n_ticks: int
    substeps: int  # physics steps per control tick
    table: NDArray[np.float64]  # (n_ticks, 18) the task: task_table
    frames: NDArray[np.float64]  # (n_ticks * substeps + 1, n_obst, 3) per physics step
    vels: NDArray[np.float64]  # (n_ticks, n_obst, 3) per tick


def prepare_inputs(sim) -> Inputs:
    """Tabulate the task (from the end effector's start) and the obstacle paths, and put the
    mocap obstacles where they are at t = 0."""
    scenario, model, data, arm = sim.scenario, sim.model, sim.data, sim.arm
    dt, h = scenario.controller.control_period, scenario.timestep
    n_ticks, substeps = int(round(scenario.duration / dt)), int(round(dt / h))
    mujoco.mj_kinematics(model, data)
    r0 = arm.ee_position(data)  # the task starts here
    R0 = data.site_xmat[arm.ee_site_id].reshape(3, 3).copy()
    table = task_table(scenario.reference_table(r0, np.arange(n_ticks) * dt), R0, n_ticks)
    frames, vels = sim.obstacle_table(np.arange(n_ticks * substeps + 1) * h)
    ids = np.asarray(sim.mocap_ids, dtype=int)
    if ids.size:
        data.mocap_pos[ids[ids >= 0]] = frames[0][ids >= 0]
    return Inputs(n_ticks, substeps, table, frames, vels[: n_ticks * substeps : substeps])


def task_table(reference, R0: NDArray[np.float64], n_ticks: int) -> NDArray[np.float64]:
    """Per tick: r (3), rdot (3), R (9), omega (3) of the task (``Scenario.reference_table``)."""
    r_des, rdot_des, R_table, w_table = reference
    table = np.zeros((n_ticks, 18))
    table[:, 0:3], table[:, 3:6] = r_des, rdot_des
    table[:, 6:15] = R0.ravel() if R_table is None else np.asarray(R_table).reshape(-1, 9)
    if w_table is not None:
        table[:, 15:18] = w_table
    return table


def truth_near(config) -> float:
    """[m] The range within which the ground truth logs every (link, obstacle) pair's segment
    distance and clearance exactly: :data:`TRUTH_NEAR_M`, or more where the controller acts
    farther (twice its threshold, the broad phase's reach plus 5 cm), so that every pair the
    metrics judge the networks on is exact.  Beyond it, a pair is exact where its network ran
    at the tick or it is its link's nearest; any other logs ``max(range, the link's nearest
    distance)``, a lower bound (MuJoCo's distance queries between every link and every
    obstacle are most of a cluttered scene's cost).  With the broad phase off (every pair's
    network runs at any distance) every pair is exact: inf."""
    if not config.broad_phase:
        return math.inf
    threshold = config.hard_threshold if config.method == "hard-threshold" else config.d2
    return max(TRUTH_NEAR_M, 2.0 * threshold, config.broad_phase_reach + 0.05)


def _truth_geoms(sim) -> dict[str, Any]:
    """Probe and collision geoms per link, and every colliding geom of the arm: those the
    joints move and those of its fixed base (a pedestal: MuJoCo collides no two world-fixed
    bodies, so only these distances see an obstacle pass through it)."""
    from neuroavoid.arm.bodies import arm_collision_geoms, base_collision_geoms

    joints = sim.arm.joint_ids
    found = arm_collision_geoms(sim.model, joints) + base_collision_geoms(sim.model, joints)
    arm_geoms = [g for g in found if g not in sim.obstacle_geoms]
    coll = [g for geoms in sim.link_collision for g in geoms]
    return {
        "probe_geom": np.array([g for g, _ in sim.link_probes], dtype=np.int64),
        "probe_radius": np.array([r for _, r in sim.link_probes]),
        "coll_start": np.cumsum([0] + [len(g) for g in sim.link_collision]).astype(np.int64),
        "coll_geom": np.array(coll or [0], dtype=np.int64),
        "arm_geom": np.array(arm_geoms or [0], dtype=np.int64),
        "n_arm_geoms": len(arm_geoms),
        # The self pairs whose distance is logged (link indices, 2 each).
        "self_truth": np.asarray(sim.controller.self_pairs, dtype=np.int64).reshape(-1)
        if len(sim.controller.self_pairs)
        else np.zeros(2, dtype=np.int64),
        "n_self_truth": len(sim.controller.self_pairs),
        "self_truth_cap": SELF_TRUTH_CAP,
        "truth_near": truth_near(sim.controller.config),
        "truth_scratch": np.zeros(5 * max(len(sim.obstacle_geoms), 1)),
    }


def _box_gain(model) -> NDArray[np.float64]:
    """Per geom, how much farther than its bounding sphere its bounding box can reach into
    a separating-axis bound: ``rbound + |box centre| - smallest half size`` (the box's extent
    along any axis is at least its smallest half size, its centre at most ``|box centre|``
    from the geom's).  The truth computes a pair's box gap only where the two gains could lift
    the sphere gap past the query's cap (a sphere gains nothing)."""
    aabb = model.geom_aabb.reshape(-1, 6)
    gain = model.geom_rbound + np.linalg.norm(aabb[:, :3], axis=1) - aabb[:, 3:].min(axis=1)
    return np.maximum(gain, 0.0)


def run_loop(
    sim,
    log,
    inputs: Inputs,
    on_chunk: Callable[[int], None] | None = None,
    *,
    chunk_ticks: int = CHUNK_TICKS,
    lock: Callable[[], AbstractContextManager[Any]] | None = None,
    truth: str = "broad",
):
    """Run the scenario's ticks with the compiled callback, driven by :func:`drive`.

    Args:
        sim: the built simulation (its controller writes the velocity actuators).
        log: :func:`new_log`'s arrays (filled in place).
        inputs: :func:`prepare_inputs`.
        on_chunk, chunk_ticks, lock: :func:`drive`'s (``on_chunk``: called with the ticks
            done every ``chunk_ticks`` ticks, e.g. a progress bar).
        truth: ``"broad"``: the ground truth skips the distance queries of geom pairs whose
            bounding spheres or bounding boxes (``geom_aabb``) are farther apart than the
            query's cap (MuJoCo would return the cap; the log is the same, the per-pair
            distances beyond ``truth_near`` are lower bounds, see the log's fields);
            ``"spheres"``: the same with the bounding spheres alone (the broad phase before
            the boxes, for measuring what they save); ``"full"``: every query is made (for the
            tests that prove them equal, and for timing).

    Returns:
        (ticks done, seconds per stage, physics error or None, interrupted)
    """
    n_self = len(sim.controller.self_pairs)
    if log["self_distance"].shape[1:] != (n_self,) or len(log["t"]) < inputs.n_ticks:
        raise NeuroavoidError(  # the compiled loop writes into these arrays: sizes must match
            f"log arrays do not fit the simulation (self_distance {log['self_distance'].shape} "
            f"for {n_self} self pairs, {len(log['t'])} ticks for {inputs.n_ticks}); make them "
            "with new_log(..., *runner._self_sizes(sim))"
        )
    model, data, ctrl = sim.model, sim.data, sim.controller
    n_ticks, substeps, table, frames, vels = inputs
    keep: list[NDArray[Any]] = []
    r = core.Run()

    def put(name: str, values, dtype=np.float64) -> None:
        core.put(r, name, values, keep, dtype)

    ctrl.bind(data)
    r.ctrl = ctypes.addressof(ctrl.context)
    r.fn_geom_distance = core.mujoco_function("mj_geomDistance")
    r.substeps, r.n_ticks, r.timestep = substeps, n_ticks, model.opt.timestep
    r.mocap_pos = core.address(data.mocap_pos) if data.mocap_pos.size else None
    put("mocap_id", sim.mocap_ids, np.int64)
    put("frames", frames)
    put("vels", vels)
    put("task", table)
    warn = data.warning.number
    r.warn_number, r.warn_stride = warn.ctypes.data, warn.strides[0] // warn.itemsize
    seen = warning_counts(data)
    put("fatal_warning", FATAL_INDEX, np.int64)
    put("warning_seen", seen, np.int64)
    for name, value in _truth_geoms(sim).items():
        if isinstance(value, int | float):
            setattr(r, name, value)
        else:
            put(name, value, value.dtype)
    put("obst_geom", sim.obstacle_geoms, np.int64)
    if truth not in ("broad", "spheres", "full"):
        raise NeuroavoidError(f"truth must be 'broad', 'spheres' or 'full', got {truth!r}")
    put("geom_rbound", model.geom_rbound if model.ngeom else np.zeros(1))
    put("geom_aabb", model.geom_aabb if model.ngeom else np.zeros(6))
    put("geom_box_gain", _box_gain(model) if model.ngeom else np.zeros(1))
    put("geom_type", model.geom_type if model.ngeom else np.zeros(1), np.int64)
    r.truth_full = int(truth == "full")
    r.truth_boxes = int(truth == "broad")
    # The swept check between samples (na_control): each (arm geom, obstacle) pair's previous
    # distance, for obstacles moving more than 1 mm per physics step.
    n_arm = max(int(r.n_arm_geoms), 1)
    put("swept_prev", np.full((n_arm, max(len(sim.obstacle_geoms), 1)), np.inf))
    r.swept_min_step = 1e-3
    r.full = int(LOG_FULL_KEYS[0] in log)
    for key in LOG_KEYS + (LOG_FULL_KEYS if r.full else ()):
        setattr(r, f"log_{key}", core.address(log[key]))
    physics_error, interrupted = None, False
    c = ctrl.context
    c.vel_given = 1  # the scripted paths' exact velocities (per tick, from the table)
    core.LIB.na_bind(ctypes.addressof(r))
    try:
        with control_callback(core.na_control):
            physics_error, interrupted = drive(
                model, data, n_ticks * substeps, substeps, r,
                chunk_ticks=chunk_ticks, lock=lock, on_chunk=on_chunk,
            )  # fmt: skip
    finally:
        core.LIB.na_bind(None)
        c.vel_given, c.vel_in = 0, core.address(ctrl.array("vel_in"))
    if r.done == 0 and r.stop == 0 and physics_error is None and not interrupted and n_ticks:
        raise NeuroavoidError(
            "MuJoCo never called the control callback during the run (is actuation disabled, "
            '<flag actuation="disable"/>?); nothing was controlled or logged'
        )
    if r.stop == 1:  # a fatal warning
        physics_error = new_warning(data, seen.copy(), r.error_time)
    elif r.stop == 2:
        raise ctrl.error(int(r.error), r.done * ctrl.config.control_period)
    elif physics_error is None and r.done == n_ticks:
        physics_error = new_warning(data, seen.copy(), n_ticks * ctrl.config.control_period)
    stage_s = {
        "kinematics": c.stage_kinematics,
        "gpnn": c.stage_gpnn,
        "rows": c.stage_rows,
        "idnn": c.stage_idnn,
    }
    return int(r.done), stage_s, physics_error, interrupted


def drive(
    model,
    data,
    n_steps: int,
    substeps: int,
    state,
    *,
    chunk_ticks: int = CHUNK_TICKS,
    lock: Callable[[], AbstractContextManager[Any]] | None = None,
    on_chunk: Callable[[int], None] | None = None,
) -> tuple[str | None, bool]:
    """The loop driver: ``mj_step`` until ``n_steps`` physics steps are done or the control
    callback's state says stop, ``chunk_ticks`` ticks per call (``mj_step(..., nstep)``: the
    steps run in MuJoCo, the callback inside each; once it says stop, it leaves the remaining
    steps of the call alone).

    Args:
        model, data: the simulation.
        n_steps: physics steps in all; ``substeps``: physics steps per tick.
        state: the callback's state: ``stop`` (nonzero: stop) and ``done`` (ticks done), as
            the compiled loop's :class:`~neuroavoid.control.core.Run` has them.
        chunk_ticks: ticks per ``mj_step`` call (at least 1).
        lock: held around each call (``with lock():``), e.g. a viewer's lock when it reads
            ``data`` from its own thread: the steps must not run while it draws.
        on_chunk: called with the ticks done after each call; KeyboardInterrupt raised there
            (or by Ctrl-C) stops the run, keeping the ticks done.

    Returns:
        (MuJoCo error message or None, interrupted)
    """
    chunk = max(1, int(chunk_ticks)) * substeps
    try:
        for j in range(0, n_steps, chunk):
            with lock() if lock is not None else contextlib.nullcontext():
                mujoco.mj_step(model, data, nstep=min(chunk, n_steps - j))
            if state.stop:
                break
            if on_chunk is not None:
                on_chunk(int(state.done))
    except KeyboardInterrupt:
        return None, True
    except mujoco.FatalError as exc:  # mju_error inside MuJoCo: stop, keep the ticks done
        period = model.opt.timestep * substeps
        return mujoco_error(int(state.done) * period, str(exc)), False
    return None, False


def progress_bar(total: int) -> Callable[[int], None]:
    """A progress bar on stderr for ``total`` ticks."""
    start = time.perf_counter()

    def show(done: int) -> None:
        width = 30
        frac = done / max(total, 1)
        elapsed = time.perf_counter() - start
        bar = "#" * int(frac * width)
        sys.stderr.write(f"\r[{bar:<{width}}] {frac * 100:5.1f}%  {elapsed:6.1f} s")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show
