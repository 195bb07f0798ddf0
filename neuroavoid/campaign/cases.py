"""Randomised safety suite: seeded random convex obstacles on random straight paths that cross
the PA10's links while it follows the paper's circle.

Each case is classified:

- ``pass``: no arm-obstacle contact;
- ``infeasible``: contact, and the controller flagged problem (8) infeasible within
  ``FLAG_WINDOW_S`` before it (or while it happened), its fallback keeping every escape row -
  reported, not silent;
- ``unsafe``: the same, but in that window the fallback could not keep every escape row (no
  velocity satisfied them all inside the box) - reported;
- ``unavoidable``: contact with a geom that no avoided link covers (the PA10's base column and
  pedestal, which no joint can move away) - reported with the geom;
- ``blocked``: contact of a link after the controller reported joints that do not follow
  the command (held by something that is not an obstacle it knows of) - reported;
- ``physics``: no contact, but MuJoCo's physics diverged and the run stopped - reported;
- ``fail``: contact that the controller did not flag within the window.  This must not happen.

A flag long before the contact does not excuse it: only ticks in the window count.
"""

from __future__ import annotations

import dataclasses
import json
from functools import lru_cache
from typing import NamedTuple

import mujoco
import numpy as np

from neuroavoid.errors import NeuroavoidError, ParameterError
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import ObstacleSpec, Scenario, load_scenario, scenario_from_text

__all__ = [
    "SafetyCase",
    "case_params",
    "check_base_scenario",
    "check_same_cases",
    "classify",
    "random_case",
    "run_case",
]

BASE_SCENARIO = "pa10-crossing"
#: A random obstacle crosses a link at a time of the nominal motion in this window [s].
CROSSING_WINDOW_S = (2.0, 8.0)
#: The nominal motion is sampled every this many control ticks.
NOMINAL_STRIDE = 100
#: A contact counts as reported only if (8) was flagged in this window before it [s].
FLAG_WINDOW_S = 2.0


class SafetyCase(NamedTuple):
    seed: int
    outcome: str  # pass / infeasible / unsafe / unavoidable / blocked / physics / fail
    reason: str
    min_clearance_m: float
    contact_steps: int
    infeasible_ticks: int


def _load_base(base_name: str, text: str = "") -> Scenario:
    """The base scenario: bundled or a file by name, or from ``text`` (a file's TOML, read
    elsewhere) with ``base_name`` its path."""
    return scenario_from_text(text, base_name) if text else load_scenario(base_name)


@lru_cache(maxsize=4)
def _nominal_motion(base_name: str = BASE_SCENARIO, text: str = ""):
    """Link segments over the circle task without obstacles (the arm the obstacles aim at)."""
    from neuroavoid.sim.runner import build_simulation

    base = _load_base(base_name, text)
    sc = dataclasses.replace(base.with_method("none"), obstacles=())
    res = run(sc)
    sim = build_simulation(sc)
    segs = []
    for q in res.log["q"][::NOMINAL_STRIDE]:
        sim.data.qpos[sim.arm.qpos_adr] = q
        sim.arm.update(sim.data)
        segs.append(sim.arm.segments(sim.data))
    # Start margins per link: 0.15 m from the segment, plus the link's radius (its covering
    # capsule's) when the thresholds apply to the surface distance (thick third-party links).
    radii = np.asarray(sim.arm.envelope_radii, float)
    margin = 0.15 + radii * (base.controller.distance == "surface")
    times = res.log["t"][::NOMINAL_STRIDE]
    return times, np.array(segs), margin, _base_boxes(sim), radii


def _base_boxes(sim) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(centre, rotation, half sizes) in the world of each colliding geom of the arm's fixed
    base (a pedestal, a column): its bounding box, which covers it."""
    from neuroavoid.arm.bodies import base_collision_geoms

    mujoco.mj_forward(sim.model, sim.data)
    boxes = []
    for g in base_collision_geoms(sim.model, sim.arm.joint_ids):
        rot = sim.data.geom_xmat[g].reshape(3, 3)
        centre = sim.data.geom_xpos[g] + rot @ sim.model.geom_aabb[g, :3]
        boxes.append((centre, rot.copy(), sim.model.geom_aabb[g, 3:].copy()))
    return boxes


def _box_distance(p: np.ndarray, box) -> float:
    """Distance from point ``p`` to a box (centre, rotation, half sizes); 0 inside."""
    centre, rot, half = box
    local = rot.T @ (p - centre)
    return float(np.linalg.norm(np.maximum(np.abs(local) - half, 0.0)))


def _reach(verts: np.ndarray, curved: dict) -> float:
    """Radius about the obstacle's origin that holds the whole obstacle [m]."""
    if curved:
        return float(sum(curved["size"]))  # a sphere's radius; a capsule's radius + half length
    return float(np.linalg.norm(verts, axis=1).max())


def _shape(rng: np.random.Generator) -> np.ndarray:
    kind = rng.integers(3)
    size = rng.uniform(0.04, 0.08)
    if kind == 0:  # tetrahedron, not a sliver
        while True:
            pts = rng.normal(size=(4, 3))
            a, b, c, d = pts
            vol = abs(np.dot(b - a, np.cross(c - a, d - a))) / 6
            lmax = max(np.linalg.norm(p - q) for p in pts for q in pts)
            if 6 * vol / lmax**3 > 0.05:
                return pts / lmax * 2 * size
    if kind == 1:  # box
        half = rng.uniform(0.5, 1.0, 3) * size
        return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    pts = rng.normal(size=(int(rng.integers(8, 14)), 3))
    return pts / np.abs(pts).max() * size


def case_params(scenario: Scenario) -> str:
    """A case's obstacle as the JSON text its campaign row stores (``params``): the origin,
    velocity, shape, size and vertices of its one obstacle, every float exactly."""
    ob = scenario.obstacles[0]
    return json.dumps(
        {
            "origin": list(ob.origin),
            "velocity": list(ob.velocity),
            "shape": ob.shape,
            "size": list(ob.size),
            "vertices": [list(v) for v in ob.vertices],
        }
    )


def check_same_cases(con, spec, cid: str, db) -> None:
    """Refuse to continue campaign ``cid`` where this code draws another case for one of its
    stored seeds (its lowest, its highest and the one between) than the row holds: the id names
    the scenario, the settings and the generator's version, not every line of the code that
    aims the obstacles (the arm's motion without obstacles is this package's controller's),
    and rows of two generators must not be counted as one campaign (a row that stores no
    case, not written by this engine, is not compared).  No case is run and no row is
    written."""
    seeds = [s for (s,) in con.execute(
        "SELECT seed FROM cases WHERE campaign = ? AND status != 'error' ORDER BY seed",
        (cid,))]  # fmt: skip
    if not seeds:
        return
    for seed in sorted({seeds[0], seeds[len(seeds) // 2], seeds[-1]}):
        (stored,) = con.execute(
            "SELECT params FROM cases WHERE campaign = ? AND seed = ?", (cid, seed)
        ).fetchone()
        if stored is None:  # a row that holds no case (not this engine's: a stub's) tells nothing
            continue
        now = case_params(random_case(seed, spec.scenario, spec.shapes, spec.speed, spec.text))
        if now != stored:
            raise NeuroavoidError(
                f"campaign {cid} in {db}: seed {seed} now draws another case than its stored "
                f"row (stored {str(stored)[:120]}...; now {now[:120]}...): the code that "
                "generates the cases changed since its rows were written, so new rows would "
                "not be of the same campaign. Keep its rows and start the new code's rows in "
                "another database (--db OTHER.db)"
            )


SHAPES = ("polytopes", "curved")

#: The generator's version, in every campaign's id: raised whenever random_case draws another
#: case for some seed (2: a start from which the obstacle could touch a link is drawn again).
GENERATOR = 2


def random_case(
    seed: int,
    base_name: str = BASE_SCENARIO,
    shapes: str = "polytopes",
    speeds: tuple[float, float] = (0.03, 0.1),
    text: str = "",
) -> Scenario:
    """A seeded scenario: the arm and settings of the crossing scenario ``base_name`` (the
    PA10's by default; ``panda-crossing``, ``iiwa14-crossing`` for the plug-in arms), one
    random obstacle whose straight path passes through a point of a random link at a random
    time (2-8 s), at a speed drawn from ``speeds`` (default 0.03-0.1 m/s), starting at least
    0.15 m from every link, with the whole obstacle clear of every link's covering capsule and
    of the arm's fixed base (a draw that could start in either is drawn again).

    ``shapes``: ``polytopes`` (a tetrahedron, box or hull) or ``curved`` (a sphere of radius
    3-6 cm or a capsule of radius 2-4 cm and half length 3-8 cm, randomly oriented: avoided
    exactly, checked against the exact shapes by MuJoCo).  ``text``: the base scenario's
    TOML when ``base_name`` is the path of a file read elsewhere (a campaign's workers)."""
    if shapes not in SHAPES:
        raise ValueError(f"unknown shapes {shapes!r}; choose one of {SHAPES}")
    base = _load_base(base_name, text)
    _check_duration(base, base_name)
    rng = np.random.default_rng(seed)
    times, segs, margin, base_boxes, radii = _nominal_motion(base_name, text)
    verts = _shape(rng)
    curved: dict = {}
    if shapes == "curved":
        shape_rng = np.random.default_rng([seed, 1])  # the path stays that of the same seed
        if shape_rng.uniform() < 0.5:
            curved = {"shape": "sphere", "size": (float(shape_rng.uniform(0.03, 0.06)),)}
        else:
            radius, half = shape_rng.uniform(0.02, 0.04), shape_rng.uniform(0.03, 0.08)
            q = shape_rng.normal(size=4)
            curved = {"shape": "capsule", "size": (float(radius), float(half)),
                      "quat": tuple(float(x) for x in q / np.linalg.norm(q))}  # fmt: skip
    reach = _reach(verts, curved)
    while True:
        k = int(rng.integers(*np.searchsorted(times, CROSSING_WINDOW_S)))
        link = int(rng.integers(0, segs.shape[1]))
        u = rng.uniform(0.1, 0.9)
        target = segs[k, link, 0] + u * (segs[k, link, 1] - segs[k, link, 0])
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        speed = rng.uniform(*speeds)
        start = target - direction * speed * times[k]
        # Beyond the start margin, and beyond the reach of the obstacle from the link's
        # covering capsule: no case starts inside (nor touching) a link.
        apart = all(
            _point_segment(start, a, b) > max(m, r + reach)
            for (a, b), m, r in zip(segs[0], margin, radii, strict=True)
        )
        # Not inside (nor touching) the fixed base at t = 0 either: no case starts in contact.
        clear = all(_box_distance(start, box) > reach for box in base_boxes)
        if apart and clear and start[2] > 0.05:
            break
    ob = ObstacleSpec(
        name="random",
        vertices=() if curved else tuple(map(tuple, verts)),
        origin=tuple(start),
        path="line",
        velocity=tuple(direction * speed),
        **curved,
    )
    prefix = "random" if base_name == BASE_SCENARIO else f"random-{base.name}"
    return dataclasses.replace(base, name=f"{prefix}-{seed}", obstacles=(ob,))


def check_base_scenario(base_name: str = BASE_SCENARIO, text: str = "") -> None:
    """Refuse a base scenario that random cases cannot be drawn from (:func:`random_case`)."""
    _check_duration(_load_base(base_name, text), base_name)


def _check_duration(base: Scenario, base_name: str) -> None:
    """The crossing time is drawn from the nominal motion's samples (every ``NOMINAL_STRIDE``
    ticks) in ``CROSSING_WINDOW_S``: a run shorter than the window's start and two samples has
    none there."""
    start, end = CROSSING_WINDOW_S
    shortest = start + 2 * NOMINAL_STRIDE * base.controller.control_period
    if base.duration < shortest:
        raise ParameterError(
            f"base scenario {base_name!r} runs {base.duration:g} s: a random case's obstacle "
            f"crosses a link at a time drawn between {start:g} and {end:g} s, so the base "
            f"scenario must run at least {shortest:g} s; raise its duration"
        )


def _point_segment(p, a, b) -> float:
    dd = float(np.dot(b - a, b - a))  # 0 for a sphere link (a point piece)
    t = np.clip(np.dot(p - a, b - a) / dd, 0, 1) if dd > 0.0 else 0.0
    return float(np.linalg.norm(p - (a + t * (b - a))))


def run_case(seed: int, base_name: str = BASE_SCENARIO, shapes: str = "polytopes") -> SafetyCase:
    """Run one seeded case and classify it (module docstring)."""
    return classify(run(random_case(seed, base_name, shapes)), seed)


def classify(res, seed: int = -1) -> SafetyCase:
    """Classify a finished run (module docstring): the first contact decides.

    A contact of an avoided link (its clearance over the link's collision geoms is negative)
    counts as reported only if the controller flagged it within ``FLAG_WINDOW_S`` before or at
    that tick: problem (8) infeasible (or unsafe), or joints *blocked* (the arm not following
    the command, e.g. held by an obstacle touching the base).  A base contact does not excuse a
    later, unflagged link contact.
    """
    case = _classify(res, seed)
    if res.physics_error and case.outcome != "physics":
        case = case._replace(reason=f"{case.reason}; then {res.physics_error.split(';')[0]}")
    return case  # a physics error after a contact is added to the reason


def _classify(res, seed: int = -1) -> SafetyCase:
    from neuroavoid.sim.runner import build_simulation

    m, log = res.metrics, res.log
    clearance = float(log["clearance"].min()) if len(log["t"]) else float("nan")
    contacts, infeasible = m["contact_steps"], m["infeasible_ticks"] + m["unsafe_ticks"]
    t = log["t"]
    base_hits = np.flatnonzero(log["contacts"] > 0)
    # A contact: a negative clearance, or a step where an obstacle moved so fast that one
    # between the samples cannot be excluded (a tunnelling obstacle).
    link_contact = np.flatnonzero(
        (log["clearance"].min(axis=(1, 2)) < 0) | (log["swept_steps"] > 0)
    )
    base_text = ""
    if base_hits.size and (not link_contact.size or base_hits[0] < link_contact[0]):
        k = int(base_hits[0])
        geom = int(log["contact_geom"][k])
        sim = res.simulation or build_simulation(res.scenario)
        name = sim.model.geom(geom).name if geom >= 0 else "?"
        base_text = (
            f"contact of geom {name!r} at t = {t[k]:.3f} s: no avoided link covers it "
            "(the base cannot move out of the way)"
        )
    if link_contact.size:
        first = int(link_contact[0])
        touching = log["clearance"][first].min(axis=1) < 0
        links = [res.link_names[i] for i in np.flatnonzero(touching)] or ["(between samples)"]
        dt = res.scenario.controller.control_period
        start = max(0, first - int(round(FLAG_WINDOW_S / dt)))
        window = slice(start, first + 1)
        status = log["status"][window]
        flagged = start + np.flatnonzero(status >= 2)
        blocked = start + np.flatnonzero(log["blocked"][window])
        contact = f"contact of {links} from t = {t[first]:.3f} s"
        if flagged.size:
            kind = "unsafe" if np.any(status == 3) else "infeasible"
            reason = f"(8) {kind} from t = {t[flagged[0]]:.3f} s; {contact}"
            return SafetyCase(seed, kind, reason, clearance, contacts, infeasible)
        if blocked.size and base_text:
            reason = (
                f"{base_text}; it holds the arm (joints blocked from t = "
                f"{t[blocked[0]]:.3f} s); {contact}"
            )
            return SafetyCase(seed, "unavoidable", reason, clearance, contacts, infeasible)
        if blocked.size:
            reason = f"joints blocked from t = {t[blocked[0]]:.3f} s; {contact}"
            return SafetyCase(seed, "blocked", reason, clearance, contacts, infeasible)
        reason = f"unflagged {contact}"
        return SafetyCase(seed, "fail", reason, clearance, contacts, infeasible)
    if contacts:
        return SafetyCase(seed, "unavoidable", base_text, clearance, contacts, infeasible)
    if res.physics_error:
        return SafetyCase(seed, "physics", res.physics_error, clearance, contacts, infeasible)
    return SafetyCase(seed, "pass", "", clearance, contacts, infeasible)
