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

import math
import os
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.arm.adapter import ArmAdapter
from neuroavoid.arm.chain import (
    arm_collision_geoms,
    link_collision_geoms,
    moving_bodies,
    prepare_arm,
)
from neuroavoid.arm.pa10 import pa10_arm
from neuroavoid.control.controller import Controller, ObstacleFrame, geom_frame
from neuroavoid.errors import GeometryError, NeuroavoidError, ParameterError, UnknownNameError
from neuroavoid.geometry.polytope import Polytope
from neuroavoid.sim import loop as _loop
from neuroavoid.sim import schema
from neuroavoid.sim.scenario import ObstacleSpec, Scenario
from neuroavoid.sim.scenes import OBSTACLE_GEOM, add_mocap_polytope

__all__ = ["Simulation", "RunResult", "build_simulation", "run"]

PRESETS = schema.PRESETS
_PROBE_RADIUS = 1e-4  # [m] thin capsule along a derived link's segment


@dataclass
class Simulation:
    """A compiled scenario: model, data, arm, obstacles and controller."""

    scenario: Scenario
    model: mujoco.MjModel
    data: mujoco.MjData
    arm: ArmAdapter
    obstacles: list[Polytope]  # geom frames
    mocap_ids: list[int]  # -1: a static geom of the model
    obstacle_geoms: list[int]
    controller: Controller
    link_probes: list[tuple[int, float]]  # per link: geom along the segment, its radius
    link_collision: list[list[int]]  # per link: its collision geoms
    approximation_error: list[float]  # per obstacle [m] (0: exact polytope)
    frame_base: NDArray[np.float64]  # (n_obst, 3) start of each obstacle frame [m]
    #: Arm geoms whose contacts with an obstacle MuJoCo's contype/conaffinity filtering would
    #: hide (MuJoCo creates no contact, so the obstacle passes through; penetration is still
    #: counted from distances).
    filtered_geoms: tuple[str, ...] = ()

    def obstacle_state(self, t: float):
        """World positions and velocities of the obstacle frames (bodies) at ``t`` [s]."""
        pos, vel = self.obstacle_table([t])
        return pos[0], vel[0]

    def obstacle_table(self, times: ArrayLike):
        """:meth:`obstacle_state` at many times: positions and velocities, (N, n_obst, 3)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        pos = np.zeros((len(times), len(self.obstacle_geoms), 3))
        vel = np.zeros_like(pos)
        for j, (spec, base) in enumerate(
            zip(self.scenario.obstacles, self.frame_base, strict=True)
        ):
            pos[:, j], vel[:, j] = spec.frame_table(times, base)
        return pos, vel


def build_simulation(scenario: Scenario) -> Simulation:
    """Compile the scene with the scenario's obstacles as mocap bodies and build the controller.

    ``preset = "pa10"`` uses the bundled PA10 and its capsules; ``preset = "auto"`` takes any MJCF
    arm and derives its chain from ``ee`` (:func:`neuroavoid.arm.chain.prepare_arm`).  Each link
    gets a thin non-colliding probe capsule along its segment for the ground-truth segment
    distance, unless its own capsule already is one (PA10).
    """
    if scenario.preset not in PRESETS:
        raise NeuroavoidError(f"unknown arm preset {scenario.preset!r}; choose one of {PRESETS}")
    if scenario.preset == "pa10" and (scenario.links or scenario.exclude_geoms):
        raise NeuroavoidError(
            f"scenario {scenario.name!r}: links and exclude_geoms apply to preset 'auto' (the "
            'PA10 preset has its own capsules); set preset = "auto" and ee = "ee"'
        )
    if isinstance(scenario.model, mujoco.MjSpec):
        spec = scenario.model.copy()  # the user's spec is not modified
    else:
        spec = _load_spec(scenario)
    prepared = None
    if scenario.preset == "auto":
        if not scenario.ee:
            raise NeuroavoidError(
                f"scenario {scenario.name!r} uses preset 'auto' but names no end effector; "
                'add ee = "<site or body>" to [arm]'
            )
        prepared = prepare_arm(
            spec,
            scenario.ee,
            links=list(scenario.links) or None,
            exclude_geoms=scenario.exclude_geoms,
        )
        spec = prepared.spec
        for link, (a, b) in zip(prepared.links, _ends_in_body(prepared), strict=True):
            spec.body(link.body).add_geom(
                name=f"neuroavoid_{link.name}_probe",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[*a, *b],
                size=[_PROBE_RADIUS, 0, 0],
                contype=0,
                conaffinity=0,
                group=5,
                mass=0,
            )
    spec.option.timestep = scenario.timestep
    for ob in scenario.obstacles:
        _check_name_free(spec, ob)
        _add_obstacle(spec, ob)
        if not scenario.obstacle_collides:
            geom = spec.geom(ob.geom if ob.shape == "geom" else f"{ob.name}_geom")
            if geom is not None:
                geom.contype, geom.conaffinity = 0, 0
    model = _compile(spec, scenario)
    if model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
        raise NeuroavoidError(
            f"scenario {scenario.name!r}: the model uses the RK4 integrator, whose four stages "
            "each call MuJoCo's control callback; run() needs one call per step: use "
            "implicitfast (prepare_arm's choice), implicit or Euler"
        )
    if scenario.preset == "pa10":
        _check_pa10_names(model, scenario)
    data = mujoco.MjData(model)
    keyframe = scenario.keyframe
    if keyframe is None:
        keyframe = "home" if scenario.preset == "pa10" else ""
    if keyframe:
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
        if key < 0:
            names = [model.key(i).name for i in range(model.nkey)]
            raise NeuroavoidError(f"keyframe {keyframe!r} not in the model; have {names}")
        mujoco.mj_resetDataKeyframe(model, data, key)
    if prepared is None:
        arm = pa10_arm(model)
        geom_ids = [g for g in arm.link_geom_ids if g is not None]
        if len(geom_ids) != len(arm.links):  # pa10_arm names a geom for every link
            raise NeuroavoidError("the PA10 preset needs a capsule geom for every link")
        probes = [(g, float(r)) for g, r in zip(geom_ids, arm.radii, strict=True)]
        collision = [[g] for g in geom_ids]
    else:
        arm = prepared.adapter(model)
        probes = [(model.geom(f"neuroavoid_{k.name}_probe").id, _PROBE_RADIUS) for k in arm.links]
        collision = [link_collision_geoms(model, int(b)) for b in arm.link_body_ids]
    if scenario.initial_q:
        q = np.asarray(scenario.initial_q, dtype=float)
        if q.shape != (arm.n,):
            raise NeuroavoidError(
                f"initial_q has {q.size} values but the arm has {arm.n} joints {arm.joint_names}"
            )
        for i, j in enumerate(arm.joint_ids):
            lo, hi = model.jnt_range[j]
            if model.jnt_limited[j] and not lo <= q[i] <= hi:
                raise ParameterError(
                    f"initial_q[{i}] = {q[i]:g} for joint {arm.joint_names[i]!r} is outside "
                    f"its range [{lo:g}, {hi:g}]; give a value inside it"
                )
        data.qpos[arm.qpos_adr] = q
    _check_redundant(scenario, arm)
    mujoco.mj_kinematics(model, data)
    geoms, mocap, local, errors, bases = [], [], [], [], []
    frames: list[ObstacleFrame] = []
    arm_bodies = set(moving_bodies(model, arm.joint_ids))
    for ob in scenario.obstacles:
        g = _obstacle_geom(model, ob)
        body = int(model.geom_bodyid[g])
        m = int(model.body_mocapid[body])
        if m < 0:
            _check_static(model, ob, g, body, arm_bodies)
            bases.append(data.geom_xpos[g].copy())  # a static geom: its own position
        else:
            base = ob.base() if ob.shape != "geom" else model.body_pos[body] + ob.shift
            bases.append(np.asarray(base, float))
        frame = geom_frame(model, g, ob.name, ob.max_error)  # spheres, capsules: exact
        geoms.append(g)
        mocap.append(m)
        local.append(frame.polytope)
        errors.append(frame.approximation_error)
        frames.append(frame)
    _check_reach(scenario, model, data, arm)
    controller = Controller.for_arm(arm, frames, scenario.controller, write_ctrl=True)
    sim = Simulation(
        scenario, model, data, arm, local, mocap, geoms, controller, probes, collision,
        errors, np.array(bases).reshape(-1, 3), _filtered_geoms(model, arm, geoms),
    )  # fmt: skip
    if sim.filtered_geoms:
        warnings.warn(
            f"scenario {scenario.name!r}: MuJoCo's collision filtering (contype/conaffinity) "
            f"creates no contact between the obstacles and arm geoms {list(sim.filtered_geoms)}; "
            "the obstacle would pass through them. Penetration is still counted (from "
            "distances); give those geoms a conaffinity that meets the obstacle's contype to "
            "make them collide",
            FilteredContactWarning,
            stacklevel=2,
        )
    frames0, _ = sim.obstacle_state(0.0)
    for j, mocap_id in enumerate(mocap):
        if mocap_id >= 0:
            data.mocap_pos[mocap_id] = frames0[j]
    mujoco.mj_forward(model, data)
    if scenario.obstacle_collides:  # a non-colliding obstacle is a probe: it may start anywhere
        _check_start_apart(sim)
    return sim


def _load_spec(scenario: Scenario) -> mujoco.MjSpec:
    """The scenario's MJCF file as a spec, with a message naming the places looked at or the
    parser's complaint."""
    path = scenario.model_path
    if not path.exists():
        tried = [str(path)]
        if scenario.source and not Path(scenario.model).is_absolute():
            tried.insert(0, str(Path(scenario.source).parent / scenario.model))
        raise NeuroavoidError(
            f"model file {scenario.model!r} of scenario {scenario.name!r} not found (looked at "
            f"{' and '.join(repr(t) for t in dict.fromkeys(tried))}); give a path relative to "
            "the scenario file, an absolute path, or one under the bundled models/"
        )
    if path.is_dir():
        inside = sorted(p.name for p in path.glob("*.xml"))
        raise NeuroavoidError(
            f"model {str(path)!r} of scenario {scenario.name!r} is a folder; give the MJCF file "
            f"in it (.xml files there: {inside})"
        )
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        first = " ".join(str(exc).split())[:300] or type(exc).__name__
        raise NeuroavoidError(
            f"MuJoCo cannot read model file {str(path)!r} of scenario {scenario.name!r}: "
            f"{first}; check that it is an MJCF (.xml) file"
        ) from exc


def _check_pa10_names(model: mujoco.MjModel, scenario: Scenario) -> None:
    """Preset ``pa10`` reads the bundled PA10's joint and geom names: another arm needs
    ``auto``."""
    from neuroavoid.arm.pa10 import JOINTS, LINKS

    missing = [j for j in JOINTS if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) < 0]
    missing += [g for g, _, _ in LINKS if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) < 0]
    if missing:
        raise NeuroavoidError(
            f"scenario {scenario.name!r}: preset 'pa10' needs the bundled PA10's joints and "
            f"capsules, and this model has no {missing[:4]}; for another arm set "
            'preset = "auto" and ee = "<end-effector site or body>" in [arm]'
        )


def _check_name_free(spec: mujoco.MjSpec, ob: ObstacleSpec) -> None:
    """An obstacle's body, geom and mesh names must not already be in the model."""
    if ob.shape == "geom":
        return
    taken = [
        (kind, name)
        for kind, name, find in (
            ("body", ob.name, spec.body),
            ("geom", f"{ob.name}_geom", spec.geom),
            ("mesh", f"{ob.name}_mesh", spec.mesh),
        )
        if find(name) is not None
    ]
    if taken:
        kind, name = taken[0]
        raise NeuroavoidError(
            f"obstacle {ob.name!r}: the model already has a {kind} named {name!r} (the "
            f"obstacle's {kind} would take that name); give the obstacle another name"
        )


def _compile(spec: mujoco.MjSpec, scenario: Scenario) -> mujoco.MjModel:
    """``spec.compile()`` with MuJoCo's complaint turned into a message naming the file."""
    try:
        return spec.compile()
    except ValueError as exc:
        text = " ".join(str(exc).split())
        for ob in scenario.obstacles:
            if ob.shape == "mesh" and (f"'{ob.name}_mesh'" in text or ob.mesh in text):
                raise NeuroavoidError(
                    f"obstacle {ob.name!r}: MuJoCo cannot use mesh file {ob.mesh!r} ({text}); "
                    "give an STL or OBJ file of a closed convex solid"
                ) from exc
        raise NeuroavoidError(
            f"MuJoCo cannot compile the model of scenario {scenario.name!r} with its obstacles: "
            f"{text}"
        ) from exc


def _check_redundant(scenario: Scenario, arm: ArmAdapter) -> None:
    """Avoidance needs joints beyond the task's dimension (the null space it moves in)."""
    m = 6 if scenario.controller.orientation else 3
    if arm.n <= m:
        task = "position and orientation task (m = 6)" if m == 6 else "position task (m = 3)"
        fix = "turn orientation off, or use" if m == 6 else "use"
        raise NeuroavoidError(
            f"scenario {scenario.name!r}: the arm has {arm.n} joints {list(arm.joint_names)} for "
            f"a {task}: no redundancy is left to avoid obstacles with (problem (8) needs more "
            f"joints than m); {fix} an arm with more than {m} joints"
        )


class FilteredContactWarning(UserWarning):
    """Arm geoms whose contacts with an obstacle MuJoCo's collision filtering hides."""


def _filtered_geoms(model: mujoco.MjModel, arm: ArmAdapter, obstacle_geoms) -> tuple[str, ...]:
    """Colliding arm geoms that MuJoCo would never put in contact with a colliding obstacle
    geom: ``(contype_a & conaffinity_b) | (contype_b & conaffinity_a) == 0``."""
    ct, ca = model.geom_contype, model.geom_conaffinity
    hidden = []
    for g in arm_collision_geoms(model, arm.joint_ids):
        for og in obstacle_geoms:
            if (ct[og] or ca[og]) and not ((ct[g] & ca[og]) or (ct[og] & ca[g])):
                hidden.append(model.geom(g).name or f"#{g}")
                break
    return tuple(hidden)


def _ends_in_body(prepared) -> list[tuple[list[float], list[float]]]:
    """Each link's two ends in the frame of its body (for its probe geom), whatever they are
    given as (sites or bodies anywhere, or points in a body's frame)."""
    model = prepared.spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    arm = prepared.adapter(model)
    out = []
    for seg, body in zip(arm.segments(data), arm.link_body_ids, strict=True):
        R, x = data.xmat[body].reshape(3, 3), data.xpos[body]
        out.append(((R.T @ (seg[0] - x)).tolist(), (R.T @ (seg[1] - x)).tolist()))
    return out


def _add_obstacle(spec: mujoco.MjSpec, ob: ObstacleSpec) -> None:
    """Add the obstacle's mocap body and geom (``geom`` obstacles: already in the model)."""
    if ob.shape == "geom":
        return
    if ob.shape == "hull":
        add_mocap_polytope(spec, ob.name, ob.vertices, ob.base(), ob.quat)
        return
    body = spec.worldbody.add_body(
        name=ob.name, mocap=True, pos=list(map(float, ob.base())), quat=list(map(float, ob.quat))
    )
    kw: dict[str, Any]
    if ob.shape == "mesh":
        if not Path(ob.mesh).exists():
            raise NeuroavoidError(f"obstacle {ob.name!r}: mesh file {ob.mesh!r} does not exist")
        spec.add_mesh(name=f"{ob.name}_mesh", file=str(Path(ob.mesh).resolve()))
        kw = {"type": mujoco.mjtGeom.mjGEOM_MESH, "meshname": f"{ob.name}_mesh"}
    else:
        gtype = getattr(mujoco.mjtGeom, f"mjGEOM_{ob.shape.upper()}")
        kw = {"type": gtype, "size": [*ob.size, *[0.0] * (3 - len(ob.size))]}
    body.add_geom(name=f"{ob.name}_geom", **OBSTACLE_GEOM, **kw)


def _obstacle_geom(model: mujoco.MjModel, ob: ObstacleSpec) -> int:
    name = ob.geom if ob.shape == "geom" else f"{ob.name}_geom"
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    if g < 0:
        names = [model.geom(i).name for i in range(model.ngeom) if model.geom(i).name]
        raise UnknownNameError(f"obstacle {ob.name!r}: geom", name, names)
    return int(g)


def _check_static(model, ob: ObstacleSpec, geom: int, body: int, arm_bodies: set[int]) -> None:
    """A geom obstacle that is not on a mocap body must be static (no joint up to the world)."""
    what = f"obstacle {ob.name!r}: geom {ob.geom!r} on body {model.body(body).name!r}"
    if body in arm_bodies:
        raise GeometryError(f"{what} is part of the arm; an obstacle must be outside the arm")
    b = body
    while b > 0:
        if model.body_jntnum[b] > 0:
            raise GeometryError(
                f"{what} is moved by joints; obstacles are static geoms or mocap bodies "
                "(make the body mocap, or weld it)"
            )
        b = int(model.body_parentid[b])
    if ob.path != "static":
        raise GeometryError(
            f"{what} is static in the model, so it cannot follow path {ob.path!r}; make the body "
            'mocap="true" or use path = "static"'
        )


def _check_start_apart(sim: Simulation) -> None:
    """Refuse obstacles that start inside a link (the escape direction is undefined there)."""
    model, data = sim.model, sim.data
    for j, og in enumerate(sim.obstacle_geoms):
        for i, geoms in enumerate(sim.link_collision):
            for g in geoms:
                d = mujoco.mj_geomDistance(model, data, og, g, 0.01, None)
                if d < 0:
                    raise GeometryError(
                        f"obstacle {sim.scenario.obstacles[j].name!r} starts inside link "
                        f"{sim.arm.link_names[i]!r} (geom {model.geom(g).name!r}, penetration "
                        f"{-d * 1e3:.1f} mm at t = 0); move it (origin/shift) so that it starts "
                        "outside the arm"
                    )


def _check_reach(scenario: Scenario, model, data, arm: ArmAdapter) -> None:
    """Refuse a task whose path leaves the arm's reach (distance from the first joint's anchor
    larger than the summed distances along the chain of joint anchors to the end effector):
    (8) would have no solution for most of the run; or goes below a ground plane."""
    mujoco.mj_kinematics(model, data)
    planes = [
        (model.geom(g).name or f"#{g}", data.geom_xpos[g].copy(), data.geom_xmat[g][[2, 5, 8]])
        for g in range(model.ngeom)
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE
    ]
    chain = np.vstack([data.xanchor[arm.joint_ids], arm.ee_position(data)[None]])
    base, reach = chain[0], float(np.sum(np.linalg.norm(np.diff(chain, axis=0), axis=1)))
    first_joint = arm.joint_names[0]
    reference = scenario.reference(data.site_xpos[arm.ee_site_id])
    for t in np.linspace(0.0, scenario.duration, 201):
        pos = np.asarray(reference(t)[0], dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise NeuroavoidError(
                f"the end-effector task of scenario {scenario.name!r} gives position {pos!r} at "
                f"t = {t:.2f} s; it must be 3 finite numbers [m]"
            )
        if np.linalg.norm(pos - base) > reach:
            raise NeuroavoidError(
                f"the end-effector path of scenario {scenario.name!r} leaves the arm's reach at "
                f"t = {t:.2f} s: point {np.round(pos, 3).tolist()} is "
                f"{np.linalg.norm(pos - base):.3f} m from joint {first_joint!r}, reach "
                f"{reach:.3f} m; use a smaller task radius (now {scenario.radius} m) or points "
                "closer to the arm"
            )
        for name, origin, normal in planes:
            below = float((origin - pos) @ normal)
            if below > 0:
                raise ParameterError(
                    f"the end-effector path of scenario {scenario.name!r} goes {below * 1e3:.1f}"
                    f" mm below the ground plane {name!r} at t = {t:.2f} s: point "
                    f"{np.round(pos, 3).tolist()}; raise or shrink the task"
                )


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


LOGS = ("default", "full")


#: The most memory a run's log and tabulated inputs may take [bytes] (a run holds every
#: tick's log in memory; NEUROAVOID_MAX_RUN_BYTES overrides).
MAX_RUN_BYTES = 4 * 2**30


def _self_sizes(sim: Simulation) -> tuple[int, int]:
    """The self pairs whose distance is logged, and those that can give a row."""
    return len(sim.controller.self_pairs), int(sim.controller.context.n_self)


def check_memory(sim: Simulation, log: str = "default") -> int:
    """The bytes a run of ``sim`` will hold (its log and its tabulated inputs), refused above
    :data:`MAX_RUN_BYTES` before anything is allocated.  Returns the estimate."""
    sc, cfg = sim.scenario, sim.scenario.controller
    n_ticks = int(round(sc.duration / cfg.control_period))
    substeps = int(round(cfg.control_period / sim.model.opt.timestep))
    m_task = 6 if cfg.orientation else 3
    one = _loop.new_log(1, sim.arm.n, len(sim.arm.links), len(sim.obstacles), m_task,
                        log == "full", *_self_sizes(sim))  # fmt: skip
    per_tick = sum(a.nbytes for a in one.values()) + 8 * 18  # the log and the task table
    per_tick += 8 * 6 * len(sim.obstacles) * substeps  # obstacle poses and velocities
    total = per_tick * n_ticks
    limit = int(os.environ.get("NEUROAVOID_MAX_RUN_BYTES", MAX_RUN_BYTES))
    if total > limit:
        raise ParameterError(
            f"scenario {sc.name!r}: duration = {sc.duration:g} s is {n_ticks} ticks, whose log "
            f"and inputs need about {total / 2**30:.1f} GiB, above the {limit / 2**30:.1f} GiB "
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
    m_task = 6 if cfg.orientation else 3
    logs = _loop.new_log(
        n_ticks, arm.n, len(arm.links), len(sim.obstacles), m_task, log == "full",
        *_self_sizes(sim),
    )  # fmt: skip
    bar = _loop.progress_bar(n_ticks) if progress else None
    start = time.perf_counter()
    done, stage_s, physics_error, interrupted = _loop.run_loop(sim, logs, inputs, bar)
    wall = time.perf_counter() - start
    if progress and physics_error:
        sys.stderr.write(f"\n{physics_error}\n")
    if progress and interrupted:
        sys.stderr.write(f"\ninterrupted: keeping the first {done} ticks\n")
    result = finish(sim, logs, done, stage_s, wall, physics_error, interrupted)
    result.metrics["loop"] = "compiled"
    _warn_infeasible_task(result)
    return result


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
                else "infinite: no geometry within range to measure it against"
            )
            return None
        return value

    cleaned = clean({k: v for k, v in metrics.items() if k != "null_reasons"}, "")
    metrics.clear()
    metrics.update(cleaned)
    metrics["null_reasons"] = reasons
    return metrics


def finish(sim, logs, done, stage_s, wall, physics_error, interrupted):
    """The :class:`RunResult` of a loop's log (any loop: the metrics are a function of it)."""
    scenario, arm = sim.scenario, sim.arm
    logs = {key: value[:done] for key, value in logs.items()}
    logs["infeasible"] = logs["status"] >= 2
    logs["blocked"] = logs["blocked"].astype(bool)
    names = tuple(ob.name for ob in scenario.obstacles)
    errors = dict(zip(names, sim.approximation_error, strict=True))
    metrics = run_metrics(scenario, logs, arm.link_names, errors, wall, stage_s, arm.radii)
    # The pairs of links whose self distance is logged (log["self_distance"], one column each).
    metrics["self_pairs"] = [[arm.link_names[i] for i in p] for p in sim.controller.self_pairs]
    metrics["filtered_contact_geoms"] = list(sim.filtered_geoms)
    metrics["excluded_geoms"] = list(scenario.exclude_geoms)  # left out of the link capsules
    metrics["interrupted"] = interrupted
    metrics["physics_error"] = physics_error
    strict_metrics(metrics)
    return RunResult(scenario, logs, metrics, arm.link_names, names, interrupted, sim)


def _angle(Ra: NDArray[np.float64], Rb: NDArray[np.float64]) -> float:
    """Rotation angle [rad] between two orientations: ``atan2(sin, cos)`` of ``M = Ra^T Rb``
    (well conditioned near 0, unlike ``acos`` of the trace)."""
    M = np.asarray(Ra).T @ np.asarray(Rb)
    sin2 = math.hypot(M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1])
    return math.atan2(sin2, float(np.trace(M)) - 1.0)


def _per_link_min(values: NDArray[np.float64], links) -> dict[str, float | None]:
    """Minimum over time and obstacles per link; None where there is nothing to measure."""
    if values.size == 0:
        return {name: None for name in links}
    return {name: float(values[:, i].min()) for i, name in enumerate(links)}


def _nanmax(x) -> float:
    return float(np.nanmax(x)) if np.isfinite(x).any() else 0.0


def run_metrics(
    scenario, log, links, approximation_error, wall, stage_s, radii=None
) -> dict[str, Any]:
    """The metrics of a run: a function of its log (and the scenario, the link names, the
    obstacles' approximation errors, the wall time, the per-stage seconds and the links'
    capsule radii)."""
    done = len(log["t"])
    contact_steps = int(log["contact_steps"].sum())
    seg, clear = log["segment_distance"], log["clearance"]
    pos_err = np.linalg.norm(log["r_des"] - log["r"], axis=1)
    vel_err = np.linalg.norm(log["rdot_des"] - log["rdot"], axis=1)
    steps = np.abs(np.diff(log["qdot_cmd"], axis=0)).max(axis=1) if done > 1 else np.zeros(1)
    # The GPNN's error where its distance can act: pairs within their threshold plus the
    # broad phase's margin (farther, a pair's network may be paused and just resuming).
    cfg = scenario.controller
    reach = (cfg.hard_threshold if cfg.method == "hard-threshold" else cfg.d2) + (
        cfg.broad_phase_margin
    )
    if cfg.distance == "surface" and radii is not None and len(radii):
        reach = reach + np.asarray(radii, dtype=float)[None, :, None]
    near = seg < reach
    gerr = np.where(near, np.abs(log["gpnn_distance"] - seg), np.nan)
    # The distance the controller acted on: the network's, capped by its certified bound;
    # judged where it can act, as the error above (the ground truth is capped far away).
    certified = np.where(near, np.minimum(log["gpnn_distance"], log["gpnn_bound"]) - seg, np.nan)
    tick_us = log["tick_s"] * 1e6
    self_d = log.get("self_distance", np.zeros((done, 0)))
    sim_time = done * scenario.controller.control_period
    loop = float(np.sum(log["tick_s"] + log["truth_s"] + log["physics_s"]))
    return {
        "scenario": scenario.name,
        "method": scenario.controller.method,
        "duration_s": sim_time,
        "min_distance_m": _per_link_min(seg, links),
        "min_clearance_m": _per_link_min(clear, links),
        "contact_steps": int(contact_steps),
        # Physics steps where an obstacle moved so far that a contact between two samples
        # cannot be excluded (no contact seen at either): a tunnelling obstacle.
        "swept_contact_steps": int(log["swept_steps"].sum()),
        "max_position_error_m": float(pos_err.max(initial=0.0)),
        "rms_position_error_m": float(np.sqrt(np.mean(pos_err**2))) if done else 0.0,
        "max_velocity_error_mps": float(vel_err.max(initial=0.0)),
        "max_orientation_error_rad": float(log["orientation_error"].max(initial=0.0)),
        "max_joint_velocity_step_radps": float(steps.max(initial=0.0)),
        "max_gpnn_distance_error_m": _nanmax(gerr),
        # > 0 would be an obstacle seen farther than it is (never, up to rounding); < 0: how
        # much closer the certified distance put it at worst (conservative).
        "max_certified_distance_excess_m": _nanmax(certified),
        "max_certified_distance_deficit_m": _nanmax(-certified),
        # (8) had no solution: the safe fallback kept every escape row (infeasible) or could
        # not (unsafe: even the rows and the box had no common point).
        "infeasible_ticks": int(np.sum(log["status"] == 2)),
        "unsafe_ticks": int(np.sum(log["status"] == 3)),
        # The network's command was more than idnn_tol [rad/s] from the exact solution of (8):
        # the exact one was sent (the IDNN's dual dynamics too slow for this problem at eps).
        "lagging_ticks": int(np.sum(log["status"] == 1)),
        "max_idnn_error_radps": _nanmax(log["idnn_error"]),
        "obstacle_approximation_error_m": dict(approximation_error),
        "blocked_ticks": int(log["blocked"].sum()),
        "wall_time_s": wall,
        "real_time_factor": sim_time / loop if loop > 0 else 0.0,
        "controller_tick_us": {
            "mean": float(tick_us.mean()) if done else 0.0,
            "p50": float(np.percentile(tick_us, 50)) if done else 0.0,
            "p99": float(np.percentile(tick_us, 99)) if done else 0.0,
        },
        "stage_us_per_tick": {k: v / max(done, 1) * 1e6 for k, v in stage_s.items()}
        | {
            "ground_truth": float(log["truth_s"].mean() * 1e6) if done else 0.0,
            "physics": float(log["physics_s"].mean() * 1e6) if done else 0.0,
        },
        "controller": {
            k: getattr(scenario.controller, k)
            for k in ("reading", "normalise", "obstacle_velocity", "joint_limits", "feedback_gain")
        }
        | {"self_collision": scenario.controller.self_collision},
        # The arm against itself: the smallest distance between the collision geoms of two
        # links of a self pair (None: no pairs; logged up to loop.SELF_TRUTH_CAP, 0.1 m: that
        # value means "at least"), and the ticks where two overlapped.
        "min_self_distance_m": float(self_d.min()) if self_d.size else None,
        "self_contact_steps": int(np.sum((self_d < 0).any(axis=1))) if self_d.size else 0,
    }
