"""Placing an obstacle so that its path crosses a chosen link mid-task (for test scenarios).

The arm's motion without avoidance does not depend on a non-colliding obstacle, so it is
replayed once; then, for a grid of shifts of the obstacle's path (any path kind: the paper's
half circle, a line, a callback, a static pose), the ground-truth clearance between the
obstacle and every link's collision geoms is measured at sampled times with
``mj_geomDistance``.  A shift is kept when the chosen link is penetrated inside the time window,
the obstacle starts and ends clear of every link, and the last link (the hand) stays clear.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import NamedTuple

import mujoco
import numpy as np

from neuroavoid.errors import NeuroavoidError
from neuroavoid.sim.scenario import Scenario

__all__ = ["Crossing", "Placement", "find_crossings"]


class Crossing(NamedTuple):
    shift: tuple[float, float, float]  # [m] added to the obstacle's base
    depth: float  # [m] deepest penetration of the link
    time: float  # [s] when


class Placement(NamedTuple):
    crossings: list[Crossing]  # deepest first
    reason: str  # why nothing was found ("" when something was)


#: The most shifts of the obstacle's path one search tries, and the most sampled times.
MAX_SHIFTS = 200_000
MAX_SAMPLES = 10_000


def find_crossings(
    scenario: Scenario,
    link: str | int,
    window: tuple[float, float] | None = None,
    grid: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = (
        (-0.5, 1.0),
        (-0.5, 0.5),
        (-0.3, 0.6),
    ),
    step: float = 0.05,
    sample: float = 0.2,
    start_clear: float = 0.12,
    hand_clear: float = 0.15,
) -> Placement:
    """Shifts of ``scenario``'s first obstacle whose path crosses ``link`` (name or index).

    Args:
        window: the crossing must happen in [t0, t1] [s] (default: 30-80 % of the duration).
        grid: shift ranges [m] per axis, searched with ``step``.
        sample: time between checks [s].
        start_clear, hand_clear: clearance the obstacle keeps from every link at the start and
            the end, and from the last link all the time [m].
    """
    from neuroavoid.sim.runner import build_simulation, run

    if not scenario.obstacles:
        raise NeuroavoidError(f"scenario {scenario.name!r} has no obstacle to place")
    if not (step > 0 and sample > 0):
        raise NeuroavoidError(f"step and sample must be > 0, got {step}, {sample}")
    for axis, (lo, hi) in zip("xyz", grid, strict=True):
        if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
            raise NeuroavoidError(
                f"--grid: the {axis} range [{lo:g}, {hi:g}] m needs low <= high (finite)"
            )
    if window is not None:
        t0, t1 = (float(w) for w in window)
        if not (np.isfinite(t0) and np.isfinite(t1) and 0.0 <= t0 < t1 <= scenario.duration):
            raise NeuroavoidError(
                f"--window {t0:g} {t1:g}: give 0 <= start < end <= the scenario's duration "
                f"({scenario.duration:g} s), e.g. --window {0.3 * scenario.duration:g} "
                f"{0.8 * scenario.duration:g}"
            )
    points = int(np.prod([np.floor((hi - lo) / step) + 1 for lo, hi in grid]))
    if points > MAX_SHIFTS:
        raise NeuroavoidError(
            f"--step {step:g} m makes {points:,} shifts on the grid, above the limit of "
            f"{MAX_SHIFTS:,}; use a larger --step or a smaller --grid"
        )
    if scenario.duration / sample > MAX_SAMPLES:
        raise NeuroavoidError(
            f"--sample {sample:g} s makes {scenario.duration / sample:,.0f} checks over the "
            f"{scenario.duration:g} s scenario, above the limit of {MAX_SAMPLES:,}; use a "
            f"larger --sample (at least {scenario.duration / MAX_SAMPLES:g} s)"
        )
    ob = dataclasses.replace(scenario.obstacles[0], shift=(0.0, 0.0, 0.0))
    sc = dataclasses.replace(scenario.with_method("none"), obstacle_collides=False, obstacles=(ob,))
    log = run(sc).log
    sim = build_simulation(sc)
    model, data, arm = sim.model, sim.data, sim.arm
    names = arm.link_names
    if isinstance(link, str):
        if link not in names:
            raise NeuroavoidError(f"unknown link {link!r}; the arm's links are {list(names)}")
        index = names.index(link)
    else:
        if not 0 <= link < len(names):
            raise NeuroavoidError(f"link index {link} out of range; links {list(names)}")
        index = int(link)
    duration = float(log["t"][-1])
    t0, t1 = window if window is not None else (0.3 * duration, 0.8 * duration)
    ticks = np.unique(np.round(np.arange(0.0, duration + 1e-9, sample) / (log["t"][1])).astype(int))
    ticks = ticks[ticks < len(log["t"])]
    og = sim.obstacle_geoms[0]
    mocap = sim.mocap_ids[0]
    times = log["t"][ticks]
    frames, _ = sim.obstacle_table(times)
    axes = [np.arange(lo, hi + 1e-9, step) for lo, hi in grid]
    shifts = np.array(list(itertools.product(*axes)))
    # clearance[s, k, i]: shift s, sample k, link i
    clearance = np.full((len(shifts), len(ticks), len(names)), np.inf)
    for k, tick in enumerate(ticks):
        data.qpos[arm.qpos_adr] = log["q"][tick]
        if mocap >= 0:
            data.mocap_pos[mocap] = frames[k, 0]
        mujoco.mj_kinematics(model, data)
        base = data.geom_xpos[og].copy()
        for s, shift in enumerate(shifts):
            data.geom_xpos[og] = base + shift  # the obstacle is rigid: only its position moves
            for i, geoms in enumerate(sim.link_collision):
                for g in geoms:
                    d = mujoco.mj_geomDistance(model, data, og, g, 1.0, None)
                    clearance[s, k, i] = min(clearance[s, k, i], d)
        data.geom_xpos[og] = base
    inside = (times >= t0) & (times <= t1)
    crossings = []
    best_depth, best_shift = np.inf, shifts[0]
    for s, shift in enumerate(shifts):
        c = clearance[s]
        target = c[:, index]
        k = int(np.argmin(np.where(inside, target, np.inf)))
        if target[k] < best_depth:
            best_depth, best_shift = float(target[k]), shift
        if not (target[k] < 0 and inside[k]):
            continue
        if c[0].min() < start_clear or c[-1].min() < start_clear:
            continue
        if index != len(names) - 1 and c[:, -1].min() < hand_clear:
            continue
        x, y, z = (float(v) for v in shift)
        crossings.append(Crossing((x, y, z), float(-target[k]), float(times[k])))
    crossings.sort(key=lambda c: -c.depth)
    reason = ""
    if not crossings:
        if best_depth >= 0:
            reason = (
                f"no shift in the grid brings the obstacle onto {names[index]!r} between "
                f"t = {t0:.2f} and {t1:.2f} s (closest {best_depth * 1e3:.1f} mm at shift "
                f"{np.round(best_shift, 2).tolist()}); widen the grid or the window"
            )
        else:
            reason = (
                f"shifts reach {names[index]!r} (e.g. {np.round(best_shift, 2).tolist()}, "
                f"{-best_depth * 1e3:.1f} mm deep) but none also starts and ends "
                f"{start_clear * 100:.0f} cm clear of every link and keeps {hand_clear * 100:.0f} "
                f"cm from {names[-1]!r}; relax start_clear / hand_clear or change the path"
            )
    return Placement(crossings, reason)
