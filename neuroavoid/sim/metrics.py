"""The metrics of a run: a function of its log (any loop's), made strict JSON."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from neuroavoid.control.core import CONSTANTS

__all__ = ["Metrics", "run_metrics", "strict_metrics"]


def strict_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """Make ``metrics`` strict JSON in place: every non-finite number becomes ``null`` and
    ``metrics["null_reasons"]`` says why, by key path."""
    reasons: dict[str, str] = {}

    def clean(value, path: str):
        if isinstance(value, dict):
            return {k: clean(v, f"{path}.{k}" if path else str(k)) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v, f"{path}[{i}]") for i, v in enumerate(value)]
        if isinstance(value, float | np.floating) and not math.isfinite(float(value)):
            reasons[path] = (
                "not a number: nothing was measured"
                if math.isnan(float(value))
                else "infinite: no geometry within range to measure it against (the ground "
                f"truth measures up to {TRUTH_RANGE_M:g} m)"
            )
            return None
        return value

    cleaned = clean({k: v for k, v in metrics.items() if k != "null_reasons"}, "")
    metrics.clear()
    metrics.update(cleaned)
    metrics["null_reasons"] = reasons
    return metrics


def _angle(Ra: NDArray[np.float64], Rb: NDArray[np.float64]) -> float:
    """Rotation angle [rad] between two orientations: ``atan2(sin, cos)`` of ``M = Ra^T Rb``
    (well conditioned near 0, unlike ``acos`` of the trace)."""
    M = np.asarray(Ra).T @ np.asarray(Rb)
    sin2 = math.hypot(M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1])
    return math.atan2(sin2, float(np.trace(M)) - 1.0)


#: [m] The ground truth's range: run() asks ``mj_geomDistance`` for distances up to this
#: (``NA_TRUTH_RANGE_M``, ``distmax`` in ``control/_run.c``); a farther geom reads it.
TRUTH_RANGE_M = float(CONSTANTS["TRUTH_RANGE_M"])


def _per_link_min(values: NDArray[np.float64], links) -> dict[str, float | None]:
    """Minimum over time and obstacles per link; None where there is nothing to measure, inf
    (null in metrics.json, with its reason) where every obstacle stayed beyond the ground
    truth's range (the log holds the capped value, 10 m plus a link's radius)."""
    if values.size == 0:
        return {name: None for name in links}
    low = values.reshape(len(values), len(links), -1).min(axis=(0, 2))
    return {
        name: float(v) if v < TRUTH_RANGE_M else math.inf
        for name, v in zip(links, low, strict=True)
    }


def _nanmax(x) -> float:
    return float(np.nanmax(x)) if np.isfinite(x).any() else 0.0


@dataclass(frozen=True)
class Metrics:
    """The metrics of a run, declared once: ``metrics.json`` and ``RunResult.metrics`` hold
    these keys in this order (:meth:`as_dict`, then ``null_reasons`` and ``loop``).  Lengths in
    [m], times in [s] unless a name says otherwise; per-link entries are None where nothing
    was measured."""

    scenario: str
    method: str
    duration_s: float  # simulated
    min_distance_m: dict[str, float | None]  # per link: the segment distance (the paper's)
    min_clearance_m: dict[str, float | None]  # per link: surface distance of its geoms
    contact_steps: int  # physics steps with an arm-obstacle contact
    swept_contact_steps: int  # steps where a contact between two samples cannot be excluded
    max_position_error_m: float
    rms_position_error_m: float
    max_velocity_error_mps: float
    #: the hand's largest angle from its desired orientation; with a position-only task
    #: (``orientation_tracked`` false) the orientation is free, and this is its drift from the
    #: start orientation, not an error
    max_orientation_error_rad: float
    orientation_tracked: bool
    max_joint_velocity_step_radps: float  # largest change of the command in one tick
    max_gpnn_distance_error_m: float  # where a pair's distance can act
    max_certified_distance_excess_m: float  # > 0 would be a distance over-stated
    max_certified_distance_deficit_m: float  # how much closer it was put at worst
    infeasible_ticks: int  # (8) had no solution: escape rows and box kept
    unsafe_ticks: int  # not even the rows and the box had a common point
    infeasible_position_error_m: float  # the largest hand error on infeasible or unsafe ticks
    #: the longest time from the end of an infeasible or unsafe stretch until the hand is back
    #: within 1 mm of its target (inf: it never was; 0: no such stretch)
    recovery_time_s: float
    lagging_ticks: int  # the network farther than idnn_tol: the exact command sent
    max_idnn_error_radps: float
    obstacle_approximation_error_m: dict[str, float]  # per obstacle (0: exact)
    blocked_ticks: int
    wall_time_s: float
    real_time_factor: float
    controller_tick_us: dict[str, float]  # mean, p50, p99, max [us]
    stage_us_per_tick: dict[str, float]  # [us]
    controller: dict[str, Any]  # the settings that change the method's reading
    min_self_distance_m: float | None  # None: no self pairs
    self_contact_steps: int
    #: The pairs of links whose self distance is logged (log["self_distance"], one column
    #: each), MuJoCo-filtered arm geoms, geoms left out of the link capsules.
    self_pairs: list[list[str]] = field(default_factory=list)
    #: With self rows and ``self_narrow``: the self pairs inside ``self_d2`` at the first tick
    #: (their band narrowed until they had been outside it; ControllerConfig.self_narrow).
    self_narrowed: list[list[str]] = field(default_factory=list)
    filtered_contact_geoms: list[str] = field(default_factory=list)
    excluded_geoms: list[str] = field(default_factory=list)
    interrupted: bool = False
    physics_error: str | None = None  # MuJoCo's warning that stopped the run
    #: A digest of the compiled scene (its names, sizes, masses and frames: scene_digest in
    #: neuroavoid.sim.build): `view --log` refuses to replay a run on another model.
    scene_digest: str = ""

    def as_dict(self) -> dict[str, Any]:
        """The metrics as the JSON-ready dict of ``RunResult.metrics`` (before
        :func:`strict_metrics`)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _recovery_time(bad: NDArray[np.bool_], pos_err: NDArray[np.float64], dt: float) -> float:
    """The longest time from the end of a stretch of ``bad`` ticks until ``pos_err`` is below
    1 mm (inf: never; 0: no stretch ends)."""
    ends = np.flatnonzero(bad[:-1] & ~bad[1:]) + 1
    back = np.flatnonzero(pos_err < RECOVERED)
    worst = 0.0
    for k in ends:
        later = back[back >= k]
        worst = max(worst, (later[0] - k) * dt if len(later) else math.inf)
    return worst


#: [m] the hand error below which the task counts as recovered after an infeasible stretch
RECOVERED = 1e-3


def run_metrics(scenario, log, links, approximation_error, wall, stage_s, radii=None,
                hull=None) -> Metrics:  # fmt: skip
    """The metrics of a run: a function of its log (and the scenario, the link names, the
    obstacles' approximation errors, the wall time, the per-stage seconds, the links' capsule
    radii and which links are hull pieces)."""
    done = len(log["t"])
    contact_steps = int(log["contact_steps"].sum())
    seg, clear = log["segment_distance"], log["clearance"]
    pos_err = np.linalg.norm(log["r_des"] - log["r"], axis=1)
    vel_err = np.linalg.norm(log["rdot_des"] - log["rdot"], axis=1)
    steps = np.abs(np.diff(log["qdot_cmd"], axis=0)).max(axis=1) if done > 1 else np.zeros(1)
    # The GPNN's error where its distance can act: pairs within their threshold plus the
    # broad phase's margin (farther, a pair's network may be paused and just resuming).
    cfg = scenario.controller
    reach = cfg.broad_phase_reach
    if cfg.distance == "surface" and radii is not None and len(radii):
        reach = reach + np.asarray(radii, dtype=float)[None, :, None]
    near = seg < reach
    gerr = np.where(near, np.abs(log["gpnn_distance"] - seg), np.nan)
    # The distance the controller acted on: the network's, capped by its certified bound;
    # judged where it can act, as the error above (the ground truth is capped far away).
    acted = np.minimum(log["gpnn_distance"], log["gpnn_bound"])
    if hull is not None and len(hull):  # a hull piece acts on its bound alone
        acted = np.where(np.asarray(hull, dtype=bool)[None, :, None], log["gpnn_bound"], acted)
    certified = np.where(near, acted - seg, np.nan)
    bad = log["status"] >= 2  # infeasible or unsafe
    tick_us = log["tick_s"] * 1e6
    self_d = log.get("self_distance", np.zeros((done, 0)))
    sim_time = done * scenario.controller.control_period
    loop = float(np.sum(log["tick_s"] + log["truth_s"] + log["physics_s"]))
    return Metrics(
        scenario=scenario.name,
        method=scenario.controller.method,
        duration_s=sim_time,
        min_distance_m=_per_link_min(seg, links),
        min_clearance_m=_per_link_min(clear, links),
        contact_steps=int(contact_steps),
        # Physics steps where an obstacle moved so far that a contact between two samples
        # cannot be excluded (no contact seen at either): a tunnelling obstacle.
        swept_contact_steps=int(log["swept_steps"].sum()),
        max_position_error_m=float(pos_err.max(initial=0.0)),
        rms_position_error_m=float(np.sqrt(np.mean(pos_err**2))) if done else 0.0,
        max_velocity_error_mps=float(vel_err.max(initial=0.0)),
        max_orientation_error_rad=float(log["orientation_error"].max(initial=0.0)),
        orientation_tracked=bool(scenario.controller.orientation),
        max_joint_velocity_step_radps=float(steps.max(initial=0.0)),
        max_gpnn_distance_error_m=_nanmax(gerr),
        # > 0 would be an obstacle seen farther than it is (never, up to rounding); < 0: how
        # much closer the certified distance put it at worst (conservative).
        max_certified_distance_excess_m=_nanmax(certified),
        max_certified_distance_deficit_m=_nanmax(-certified),
        # (8) had no solution: the safe fallback kept every escape row (infeasible) or could
        # not (unsafe: even the rows and the box had no common point).
        infeasible_ticks=int(np.sum(log["status"] == 2)),
        unsafe_ticks=int(np.sum(log["status"] == 3)),
        infeasible_position_error_m=float(pos_err[bad].max(initial=0.0)),
        recovery_time_s=_recovery_time(bad, pos_err, cfg.control_period) if done else 0.0,
        # The network's command was more than idnn_tol [rad/s] from the exact solution of (8):
        # the exact one was sent (the IDNN's dual dynamics too slow for this problem at eps).
        lagging_ticks=int(np.sum(log["status"] == 1)),
        max_idnn_error_radps=_nanmax(log["idnn_error"]),
        obstacle_approximation_error_m=dict(approximation_error),
        blocked_ticks=int(log["blocked"].sum()),
        wall_time_s=wall,
        real_time_factor=sim_time / loop if loop > 0 else 0.0,
        controller_tick_us={
            "mean": float(tick_us.mean()) if done else 0.0,
            "p50": float(np.percentile(tick_us, 50)) if done else 0.0,
            "p99": float(np.percentile(tick_us, 99)) if done else 0.0,
            "max": float(tick_us.max()) if done else 0.0,
        },
        stage_us_per_tick={k: v / max(done, 1) * 1e6 for k, v in stage_s.items()}
        | {
            "ground_truth": float(log["truth_s"].mean() * 1e6) if done else 0.0,
            "physics": float(log["physics_s"].mean() * 1e6) if done else 0.0,
        },
        controller={
            k: getattr(scenario.controller, k)
            for k in ("reading", "normalise", "obstacle_velocity", "joint_limits", "feedback_gain")
        }
        | {"self_collision": scenario.controller.self_collision},
        # The arm against itself: the smallest distance between the collision geoms of two
        # links of a self pair (None: no pairs; logged up to loop.SELF_TRUTH_CAP, 0.1 m: that
        # value means "at least"), and the ticks where two overlapped.
        min_self_distance_m=float(self_d.min()) if self_d.size else None,
        self_contact_steps=int(np.sum((self_d < 0).any(axis=1))) if self_d.size else 0,
    )
