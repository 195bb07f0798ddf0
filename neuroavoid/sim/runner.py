"""A scenario's run: the scene (:func:`build_simulation`), the loop (:mod:`neuroavoid.sim.loop`),
the metrics (a function of the log).

Physics: the mocap obstacles are moved before every physics step; the controller runs every
``control_period`` and writes the velocity actuators.  Ground truth at each tick: per
(link, obstacle) the surface clearance from ``mj_geomDistance`` against the link's collision
geoms, and the segment distance (against a thin probe capsule along the segment: the quantity
the paper and the GPNN measure); at every physics step, the arm-obstacle contacts: geom pairs
at negative distance, whatever the model's collision filtering.

Contacts are kept in every run (what really happens: a mocap obstacle cannot be pushed, so it
pushes the arm, and a colliding run without avoidance leaves the kinematic path).  In avoidance
runs a contact is a failure.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from neuroavoid.errors import NeuroavoidError, ParameterError
from neuroavoid.sim import loop as _loop
from neuroavoid.sim.build import Simulation, build_simulation, scene_digest
from neuroavoid.sim.metrics import run_metrics, strict_metrics
from neuroavoid.sim.scenario import Scenario

__all__ = ["RunResult", "run", "check_memory", "finish", "build_simulation", "Simulation"]


@dataclass
class RunResult:
    """Per-tick log (arrays with a leading tick axis) and the metrics of a run."""

    scenario: Scenario
    log: dict[str, NDArray[Any]]
    metrics: dict[str, Any]
    link_names: tuple[str, ...]
    obstacle_names: tuple[str, ...]
    interrupted: bool = False
    simulation: Simulation | None = None  # the compiled scene (video and artifacts reuse it)

    @property
    def physics_error(self) -> str | None:
        """MuJoCo's warning that stopped the run (diverging physics), or None."""
        return self.metrics.get("physics_error")

    def __repr__(self) -> str:  # a line, not every log array (pytest prints it on failure)
        ticks = len(self.log.get("t", ()))
        m = self.metrics
        return (
            f"RunResult({self.scenario.name!r}, method {m.get('method')!r}, {ticks} ticks, "
            f"contact steps {m.get('contact_steps')}, infeasible ticks "
            f"{m.get('infeasible_ticks')}{', interrupted' if self.interrupted else ''})"
        )


LOGS = ("default", "full")


#: The most memory a run's log and tabulated inputs may take [bytes] (a run holds every
#: tick's log in memory; NEUROAVOID_MAX_RUN_BYTES overrides).
MAX_RUN_BYTES = 4 * 2**30


def _self_sizes(sim: Simulation) -> tuple[int, int]:
    """The self pairs whose distance is logged, and those that can give a row."""
    return len(sim.controller.self_pairs), int(sim.controller.context.n_self)


#: The run's peak memory over its log and inputs: the metrics' temporaries and the log's
#: saving add to them (measured: 1.28x with log="full" and 1.33x by default for run() and
#: write_log, pa10-crossing 60 s; about 1.5x for a `neuroavoid run --log full` of 2,600 s).
PEAK_FACTOR = 1.6


def check_memory(sim: Simulation, log: str = "default") -> int:
    """The peak bytes a run of ``sim`` will need (its log and tabulated inputs, times
    :data:`PEAK_FACTOR`), refused above :data:`MAX_RUN_BYTES` before anything is allocated.
    Returns the estimate."""
    sc, cfg = sim.scenario, sim.scenario.controller
    n_ticks = int(round(sc.duration / cfg.control_period))
    substeps = int(round(cfg.control_period / sim.model.opt.timestep))
    m_task = cfg.m_task
    one = _loop.new_log(1, sim.arm.n, len(sim.arm.links), len(sim.obstacles), m_task,
                        log == "full", *_self_sizes(sim))  # fmt: skip
    per_tick = sum(a.nbytes for a in one.values()) + 8 * 18  # the log and the task table
    per_tick += 8 * 6 * len(sim.obstacles) * substeps  # obstacle poses and velocities
    per_tick = int(per_tick * PEAK_FACTOR)
    total = per_tick * n_ticks
    limit = int(os.environ.get("NEUROAVOID_MAX_RUN_BYTES", MAX_RUN_BYTES))
    if total > limit:
        raise ParameterError(
            f"scenario {sc.name!r}: duration = {sc.duration:g} s is {n_ticks} ticks, whose log "
            f"and inputs need about {total / 2**30:.1f} GiB at their peak, above the "
            f"{limit / 2**30:.1f} GiB "
            f"limit; shorten duration (at most about {limit / per_tick * cfg.control_period:.0f}"
            " s here), use the default log instead of --log full, or raise "
            "NEUROAVOID_MAX_RUN_BYTES"
        )
    return total


def run(scenario: Scenario, progress: bool = False, log: str = "default") -> RunResult:
    """Run a scenario to its end (or to Ctrl-C, keeping what was done).

    ``log="full"`` adds, per tick, what an outsider needs to rebuild and re-solve problem (8):
    J_e, the commanded task velocity, L, b (NaN-padded), the rows' pair ids (-1 padded), the
    velocity box, O and C per pair, the obstacle points' velocities and, on infeasible ticks,
    the Farkas vector that proves (8) has no solution.  With ``self_collision``, rows whose
    ``row_pair`` is ``P + k`` (``P`` the (link, obstacle) pairs) are self pair ``k``
    (``metrics["self_pairs"]``), its closest points in ``self_points`` (a, b).
    """
    if log not in LOGS:
        raise NeuroavoidError(f"unknown log {log!r}; choose one of {LOGS}")
    sim = build_simulation(scenario)
    arm, cfg = sim.arm, scenario.controller
    check_memory(sim, log)
    inputs = _loop.prepare_inputs(sim)
    n_ticks = inputs.n_ticks
    m_task = cfg.m_task
    logs = _loop.new_log(
        n_ticks, arm.n, len(arm.links), len(sim.obstacles), m_task, log == "full",
        *_self_sizes(sim),
    )  # fmt: skip
    bar = _loop.progress_bar(n_ticks) if progress else None
    start = time.perf_counter()
    done, stage_s, physics_error, interrupted = _loop.run_loop(sim, logs, inputs, on_chunk=bar)
    wall = time.perf_counter() - start
    if progress and physics_error:
        sys.stderr.write(f"\n{physics_error}\n")
    while True:  # Ctrl-C or SIGTERM after the loop keeps the run, as one during the loop does
        try:
            if progress and interrupted:
                sys.stderr.write(f"\ninterrupted: keeping the first {done} ticks\n")
            result = finish(sim, logs, done, stage_s, wall, physics_error, interrupted)
            result.metrics["loop"] = "compiled"
            _warn_infeasible_task(result)
            return result
        except KeyboardInterrupt:
            interrupted = True


class InfeasibleTaskWarning(UserWarning):
    """Problem (8) was infeasible from the start of a run with no escape row: the task and
    its feedback ask for more than the joint velocity box gives."""


#: The start of a run judged by :func:`_warn_infeasible_task` [s].
START_WINDOW_S = 0.1


def _warn_infeasible_task(result: RunResult) -> None:
    """Warn when most ticks of the run's first :data:`START_WINDOW_S` were infeasible with no
    escape row active: no obstacle is to blame, the parameters are (gains, task speed)."""
    log, cfg = result.log, result.scenario.controller
    n = min(len(log["t"]), max(1, int(round(START_WINDOW_S / cfg.control_period))))
    if n == 0 or result.physics_error:  # diverging physics: its own error, not the gains
        return
    task_only = log["infeasible"][:n] & (log["active_rows"][:n] == 0)
    if task_only.sum() < 0.5 * n:
        return
    speed = float(np.linalg.norm(log["rdot_des"][:n], axis=1).max(initial=0.0))
    gain = cfg.feedback_gain
    cause = (
        f"feedback_gain = {gain:g} /s turns each mm of tracking error into {gain * 1e-3:g} "
        "m/s: lower feedback_gain (the bundled scenarios use 20)"
        if gain > 100
        else f"the task moves the end effector at up to {speed:.3g} m/s (feedback_gain = "
        f"{gain:g} /s): slow the task down"
    )
    warnings.warn(
        f"scenario {result.scenario.name!r}: problem (8) was infeasible in {int(task_only.sum())} "
        f"of the first {n} ticks with no obstacle within reach of an escape row, so the end-"
        f"effector task itself asks for more than the joint velocity limits give; {cause}",
        InfeasibleTaskWarning,
        stacklevel=3,
    )


def finish(
    sim: Simulation,
    logs: dict[str, NDArray[Any]],
    done: int,
    stage_s: dict[str, float],
    wall: float,
    physics_error: str | None,
    interrupted: bool,
) -> RunResult:
    """The :class:`RunResult` of a loop's log (any loop: the metrics are a function of it):
    the first ``done`` ticks, the loop's seconds per stage and in all [s], MuJoCo's error
    that stopped it (or None) and whether Ctrl-C did."""
    scenario, arm = sim.scenario, sim.arm
    logs = {key: value[:done] for key, value in logs.items()}
    logs["infeasible"] = logs["status"] >= 2
    logs["blocked"] = logs["blocked"].astype(bool)
    names = tuple(ob.name for ob in scenario.obstacles)
    errors = dict(zip(names, sim.approximation_error, strict=True))
    base = run_metrics(scenario, logs, arm.link_names, errors, wall, stage_s, arm.radii,
                       arm.link_hull)  # fmt: skip
    metrics = dataclasses.replace(
        base,
        self_pairs=[[arm.link_names[i] for i in p] for p in sim.controller.self_pairs],
        self_narrowed=[list(p) for p in sim.controller.self_narrowed(at_start=True)],
        filtered_contact_geoms=list(sim.filtered_geoms),
        excluded_geoms=list(scenario.exclude_geoms),
        interrupted=interrupted,
        physics_error=physics_error,
        scene_digest=scene_digest(sim.model),
    ).as_dict()
    strict_metrics(metrics)
    return RunResult(scenario, logs, metrics, arm.link_names, names, interrupted, sim)
