"""The MuJoCo loop of a scenario: controller at the control rate, ground truth, log, metrics.

Physics: the mocap obstacles are moved before every physics step; the controller runs every
``control_period`` and writes the velocity actuators.  Ground truth after each tick: per
(link, obstacle) the surface clearance from ``mj_geomDistance`` against the link's capsule, and
the segment distance (clearance + capsule radius, the quantity the paper and the GPNN measure);
after every physics step, the arm-obstacle contacts in ``data.contact``.

Contacts are kept in every run (what really happens: a mocap obstacle cannot be pushed, so it
pushes the arm, and a colliding run without avoidance leaves the kinematic path).  In avoidance
runs a contact is a failure.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid import fastloop
from neuroavoid.arm import ArmAdapter
from neuroavoid.controller import AvoidanceController
from neuroavoid.divergence import mujoco_error, new_warning, warning_counts
from neuroavoid.errors import GeometryError, NeuroavoidError, UnknownNameError
from neuroavoid.external import link_collision_geoms, moving_bodies, prepare_arm
from neuroavoid.geometry import Polytope
from neuroavoid.obstacles import geom_polytope
from neuroavoid.pa10 import pa10_arm
from neuroavoid.scenario import ObstacleSpec, Scenario
from neuroavoid.scenes import OBSTACLE_GEOM, add_mocap_polytope

__all__ = ["Simulation", "RunResult", "build_simulation", "run"]

PRESETS = ("pa10", "auto")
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
    controller: AvoidanceController
    link_probes: list[tuple[int, float]]  # per link: geom along the segment, its radius
    link_collision: list[list[int]]  # per link: its collision geoms
    approximation_error: list[float]  # per obstacle [m] (0: exact polytope)
    frame_base: NDArray[np.float64]  # (n_obst, 3) start of each obstacle frame [m]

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

    def move_obstacles(self, t: float):
        """Put the mocap obstacles where they are at ``t``; return the geoms' world poses
        ``[(R, p)]`` (what the controller avoids), the frame positions and the velocities."""
        frames, vels = self.obstacle_state(t)
        poses = []
        for j, g in enumerate(self.obstacle_geoms):
            mocap = self.mocap_ids[j]
            if mocap < 0:
                poses.append((self.data.geom_xmat[g].reshape(3, 3), self.data.geom_xpos[g]))
                continue
            self.data.mocap_pos[mocap] = frames[j]
            R_body, (R_geom, p_geom) = self._frame_rot[j], self._geom_local[j]
            poses.append((R_body @ R_geom, frames[j] + R_body @ p_geom))
        return poses, frames, vels

    def __post_init__(self) -> None:
        model = self.model
        self._frame_rot, self._geom_local = [], []
        for j, g in enumerate(self.obstacle_geoms):
            R = np.zeros(9)
            mocap = self.mocap_ids[j]
            if mocap >= 0:
                mujoco.mju_quat2Mat(R, self.data.mocap_quat[mocap])
            self._frame_rot.append(R.reshape(3, 3))
            Rg = np.zeros(9)
            mujoco.mju_quat2Mat(Rg, model.geom_quat[g])
            self._geom_local.append((Rg.reshape(3, 3), model.geom_pos[g].copy()))


def build_simulation(scenario: Scenario) -> Simulation:
    """Compile the scene with the scenario's obstacles as mocap bodies and build the controller.

    ``preset = "pa10"`` uses the bundled PA10 and its capsules; ``preset = "auto"`` takes any MJCF
    arm and derives its chain from ``ee`` (:func:`neuroavoid.external.prepare_arm`).  Each link
    gets a thin non-colliding probe capsule along its segment for the ground-truth segment
    distance, unless its own capsule already is one (PA10).
    """
    if scenario.preset not in PRESETS:
        raise NeuroavoidError(f"unknown arm preset {scenario.preset!r}; choose one of {PRESETS}")
    if isinstance(scenario.model, mujoco.MjSpec):
        spec = scenario.model.copy()  # the user's spec is not modified
    else:
        path = scenario.model_path
        if not path.exists():
            raise NeuroavoidError(
                f"model file {str(path)!r} of scenario {scenario.name!r} not found"
            )
        spec = mujoco.MjSpec.from_file(str(path))
    prepared = None
    if scenario.preset == "auto":
        if not scenario.ee:
            raise NeuroavoidError(
                f"scenario {scenario.name!r} uses preset 'auto' but names no end effector; "
                'add ee = "<site or body>" to [arm]'
            )
        prepared = prepare_arm(spec, scenario.ee)
        spec = prepared.spec
        for link in prepared.links:
            a = spec.site(link.start).pos
            b = spec.site(link.end).pos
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
        _add_obstacle(spec, ob)
        if not scenario.obstacle_collides:
            geom = spec.geom(ob.geom if ob.shape == "geom" else f"{ob.name}_geom")
            if geom is not None:
                geom.contype, geom.conaffinity = 0, 0
    model = spec.compile()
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
        probes = [(int(g), float(r)) for g, r in zip(arm.link_geom_ids, arm.radii, strict=True)]
        collision = [[int(g)] for g in arm.link_geom_ids]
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
        data.qpos[arm.qpos_adr] = q
    mujoco.mj_kinematics(model, data)
    geoms, mocap, local, errors, bases = [], [], [], [], []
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
        poly = geom_polytope(model, g, ob.max_error)
        geoms.append(g)
        mocap.append(m)
        local.append(poly.polytope)
        errors.append(poly.error)
    _check_reach(scenario, model, data, arm)
    controller = AvoidanceController(arm, local, scenario.controller)
    sim = Simulation(
        scenario, model, data, arm, local, mocap, geoms, controller, probes, collision,
        errors, np.array(bases).reshape(-1, 3),
    )  # fmt: skip
    sim.move_obstacles(0.0)
    mujoco.mj_forward(model, data)
    if scenario.obstacle_collides:  # a non-colliding obstacle is a probe: it may start anywhere
        _check_start_apart(sim)
    return sim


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
    """Refuse a task whose path leaves the arm's reach (distance from the first link's start
    larger than the summed link lengths): (8) would have no solution for most of the run."""
    mujoco.mj_kinematics(model, data)
    seg = arm.segments(data)
    base, reach = seg[0, 0], float(np.sum(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)))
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
                f"{np.linalg.norm(pos - base):.3f} m from {arm.links[0].start!r}, reach "
                f"{reach:.3f} m; use a smaller task radius (now {scenario.radius} m) or points "
                "closer to the arm"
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

    @property
    def physics_error(self) -> str | None:
        """MuJoCo's warning that stopped the run (diverging physics), or None."""
        return self.metrics.get("physics_error")


def _progress(done: int, total: int, start: float) -> None:
    width = 30
    frac = done / total
    bar = "#" * int(frac * width)
    elapsed = time.perf_counter() - start
    sys.stderr.write(f"\r[{bar:<{width}}] {frac * 100:5.1f}%  {elapsed:6.1f} s")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


LOOPS = ("auto", "c", "python")


def run(scenario: Scenario, progress: bool = False, loop: str = "auto") -> RunResult:
    """Run a scenario to its end (or to Ctrl-C, keeping what was done).

    ``loop``: ``"c"`` the fused loop (``neuroavoid.fastloop``), ``"python"`` the Python loop
    (the reference), ``"auto"`` the fused loop where it is available.  Both compute the same.
    """
    if loop not in LOOPS:
        raise NeuroavoidError(f"unknown loop {loop!r}; choose one of {LOOPS}")
    reason = fastloop.unavailable()
    if loop == "c" and reason is not None:
        raise NeuroavoidError(f"the fused loop is unavailable: {reason}")
    sim = build_simulation(scenario)
    model, data, arm = sim.model, sim.data, sim.arm
    cfg = scenario.controller
    n_ticks = int(round(scenario.duration / cfg.control_period))
    p, n_obst, n = len(arm.links), len(sim.obstacles), arm.n
    arm.update(data)
    r0 = arm.ee_position(data)  # the task starts here
    R0 = data.site_xmat[arm.ee_site_id].reshape(3, 3).copy()
    arm_geoms = np.array(sorted(_arm_geoms(model, arm)), dtype=np.intp)
    obstacle_geoms = np.array(sim.obstacle_geoms, dtype=np.intp)
    log = {
        "t": np.zeros(n_ticks),
        "q": np.zeros((n_ticks, n)),
        "qdot_cmd": np.zeros((n_ticks, n)),
        "qdot": np.zeros((n_ticks, n)),
        "r_des": np.zeros((n_ticks, 3)),
        "r": np.zeros((n_ticks, 3)),
        "rdot_des": np.zeros((n_ticks, 3)),
        "rdot": np.zeros((n_ticks, 3)),
        "orientation_error": np.zeros(n_ticks),
        "obstacle_pos": np.zeros((n_ticks, n_obst, 3)),
        "gpnn_distance": np.full((n_ticks, p, n_obst), np.nan),
        "gpnn_residual": np.full((n_ticks, p, n_obst), np.nan),
        "segment_distance": np.zeros((n_ticks, p, n_obst)),
        "clearance": np.zeros((n_ticks, p, n_obst)),
        "contacts": np.zeros(n_ticks, dtype=np.int64),
        "contact_geom": np.full(n_ticks, -1, dtype=np.int64),
        "objective": np.zeros(n_ticks),
        "idnn_residual": np.zeros(n_ticks),
        "infeasible": np.zeros(n_ticks, dtype=bool),
        "blocked": np.zeros(n_ticks, dtype=bool),
        "active_rows": np.zeros(n_ticks, dtype=np.int64),
        "tick_s": np.zeros(n_ticks),
        "physics_s": np.zeros(n_ticks),
        "truth_s": np.zeros(n_ticks),
    }
    use_c = loop != "python" and reason is None
    body = _fused_loop if use_c else _python_loop
    start = time.perf_counter()
    done, contact_steps, stage_s, physics_error, interrupted = body(
        sim, log, r0, R0, arm_geoms, obstacle_geoms, progress
    )
    wall = time.perf_counter() - start
    log = {key: value[:done] for key, value in log.items()}
    metrics = _metrics(scenario, log, arm, sim, contact_steps, wall, stage_s, done)
    metrics["interrupted"] = interrupted
    metrics["physics_error"] = physics_error
    metrics["loop"] = "c" if use_c else "python"
    names = tuple(ob.name for ob in scenario.obstacles)
    return RunResult(scenario, log, metrics, arm.link_names, names, interrupted)


_CHUNK = 200  # ticks per call of the fused loop (progress and Ctrl-C between calls)


def _fused_loop(sim, log, r0, R0, arm_geoms, obstacle_geoms, progress):
    """The ticks in C (``neuroavoid.fastloop``): same results as :func:`_python_loop`."""
    start = time.perf_counter()
    n_ticks = len(log["t"])
    times = np.arange(n_ticks) * sim.scenario.controller.control_period
    table = sim.scenario.reference_table(r0, times)
    fused = fastloop.FusedLoop(
        sim, log, table, R0, arm_geoms, obstacle_geoms, warning_counts(sim.data)
    )
    physics_error, interrupted = None, False
    try:
        for k0 in range(0, n_ticks, _CHUNK):
            physics_error = fused.run(k0, min(n_ticks, k0 + _CHUNK))
            if physics_error:
                if progress:
                    sys.stderr.write(f"\n{physics_error}\n")
                break
            if progress:
                _progress(fused.done, n_ticks, start)
    except KeyboardInterrupt:
        interrupted = True
        if progress:
            sys.stderr.write(f"\ninterrupted: keeping the first {fused.done} ticks\n")
    return fused.done, fused.contact_steps, fused.stage_seconds(), physics_error, interrupted


def _python_loop(sim, log, r0, R0, arm_geoms, obstacle_geoms, progress):
    """The ticks in Python: the reference implementation of the loop."""
    model, data, arm, ctrl = sim.model, sim.data, sim.arm, sim.controller
    scenario = sim.scenario
    reference = scenario.reference(r0)
    dt, h = scenario.controller.control_period, scenario.timestep
    substeps = int(round(dt / h))
    n_ticks = len(log["t"])
    p, n_obst = len(arm.links), len(sim.obstacles)
    stage_s = {"kinematics": 0.0, "gpnn": 0.0, "rows": 0.0, "idnn": 0.0}
    contact_steps = 0
    start = time.perf_counter()
    done = 0
    interrupted = False
    physics_error = None
    warned = warning_counts(data)
    try:
        for k in range(n_ticks):
            t = k * dt
            poses, frames, vels = sim.move_obstacles(t)
            ref = reference(t)
            r_des, rdot_des = ref[0], ref[1]
            R_des, w_des = (ref[2], ref[3]) if len(ref) == 4 else (R0, np.zeros(3))
            c0 = time.perf_counter()
            info = ctrl.tick(data, r_des, rdot_des, poses, vels, R_des, w_des)
            c1 = time.perf_counter()
            for key in stage_s:
                stage_s[key] += info.timings[key]
            # Ground truth at the state the controller saw (kinematics are current).
            qdot = arm.qdot(data)
            J = arm.ee_jacobian(data)
            log["t"][k] = t
            log["q"][k] = arm.q(data)
            log["qdot_cmd"][k] = info.v
            log["qdot"][k] = qdot
            log["r_des"][k], log["rdot_des"][k] = r_des, rdot_des
            log["r"][k] = arm.ee_position(data)
            log["rdot"][k] = J @ qdot
            log["orientation_error"][k] = _angle(
                R_des, data.site_xmat[arm.ee_site_id].reshape(3, 3)
            )
            log["obstacle_pos"][k] = frames
            if ctrl.n_pairs:
                log["gpnn_distance"][k] = info.points.distance.reshape(p, n_obst)
                log["gpnn_residual"][k] = info.points.residual.reshape(p, n_obst)
            for i, (probe, radius) in enumerate(sim.link_probes):
                for j, og in enumerate(sim.obstacle_geoms):
                    d = mujoco.mj_geomDistance(model, data, og, probe, 10.0, None)
                    log["segment_distance"][k, i, j] = max(0.0, d + radius)
                    log["clearance"][k, i, j] = min(
                        (d if g == probe else mujoco.mj_geomDistance(model, data, og, g, 10.0, None)
                         for g in sim.link_collision[i]),
                        default=np.inf,
                    )  # fmt: skip
            log["objective"][k] = 0.5 * float(info.v @ info.v)
            log["idnn_residual"][k] = info.idnn_residual
            log["infeasible"][k] = info.status in ("infeasible", "unsafe")
            log["blocked"][k] = info.blocked.size > 0
            log["active_rows"][k] = len(info.rows.b)
            c2 = time.perf_counter()
            touching, touched = 0, -1
            for s in range(substeps):
                if s:
                    sim.move_obstacles(t + s * h)
                mujoco.mj_step(model, data)
                physics_error = new_warning(data, warned, t + (s + 1) * h)
                if physics_error:
                    break
                hits, geom = _arm_obstacle_contacts(data, arm_geoms, obstacle_geoms)
                if hits > touching:
                    touching, touched = hits, geom
                contact_steps += hits > 0
            c3 = time.perf_counter()
            log["contacts"][k] = touching
            log["contact_geom"][k] = touched
            log["tick_s"][k], log["truth_s"][k], log["physics_s"][k] = c1 - c0, c2 - c1, c3 - c2
            done = k + 1
            if physics_error:
                if progress:
                    sys.stderr.write(f"\n{physics_error}\n")
                break
            if progress and (done % 200 == 0 or done == n_ticks):
                _progress(done, n_ticks, start)
    except KeyboardInterrupt:
        interrupted = True
        if progress:
            sys.stderr.write(f"\ninterrupted: keeping the first {done} ticks\n")
    except mujoco.FatalError as exc:  # mju_error in a MuJoCo call: stop, keep the ticks done
        physics_error = mujoco_error(done * dt, str(exc))
        if progress:
            sys.stderr.write(f"\n{physics_error}\n")
    return done, contact_steps, stage_s, physics_error, interrupted


def _angle(Ra: NDArray[np.float64], Rb: NDArray[np.float64]) -> float:
    """Rotation angle [rad] between two orientations: ``atan2(sin, cos)`` of ``M = Ra^T Rb``
    (well conditioned near 0, unlike ``acos`` of the trace)."""
    M = np.asarray(Ra).T @ np.asarray(Rb)
    sin2 = math.hypot(M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1])
    return math.atan2(sin2, float(np.trace(M)) - 1.0)


def _arm_geoms(model: mujoco.MjModel, arm: ArmAdapter) -> set[int]:
    """Geoms of the bodies the arm's joints move."""
    moving = set(moving_bodies(model, arm.joint_ids))
    return {g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in moving}


def _arm_obstacle_contacts(
    data: mujoco.MjData, arm_geoms: NDArray[np.intp], obstacle_geoms: NDArray[np.intp]
) -> tuple[int, int]:
    """Penetrating contacts between an arm geom and an obstacle geom: (count, first arm geom)."""
    if data.ncon == 0:
        return 0, -1
    geom = data.contact.geom[: data.ncon]
    dist = data.contact.dist[: data.ncon]
    a_in_obst = np.isin(geom[:, 0], obstacle_geoms) & np.isin(geom[:, 1], arm_geoms)
    b_in_obst = np.isin(geom[:, 1], obstacle_geoms) & np.isin(geom[:, 0], arm_geoms)
    hits = (a_in_obst | b_in_obst) & (dist < 0)
    if not hits.any():
        return 0, -1
    first = int(np.argmax(hits))
    return int(hits.sum()), int(geom[first, 1] if a_in_obst[first] else geom[first, 0])


def _per_link_min(values: NDArray[np.float64], links) -> dict[str, float | None]:
    """Minimum over time and obstacles per link; None where there is nothing to measure."""
    if values.size == 0:
        return {name: None for name in links}
    return {name: float(values[:, i].min()) for i, name in enumerate(links)}


def _metrics(scenario, log, arm, sim, contact_steps, wall, stage_s, done) -> dict[str, Any]:
    links = arm.link_names
    seg, clear = log["segment_distance"], log["clearance"]
    pos_err = np.linalg.norm(log["r_des"] - log["r"], axis=1)
    vel_err = np.linalg.norm(log["rdot_des"] - log["rdot"], axis=1)
    steps = np.abs(np.diff(log["qdot_cmd"], axis=0)).max(axis=1) if done > 1 else np.zeros(1)
    gerr = np.abs(log["gpnn_distance"] - seg)
    tick_us = log["tick_s"] * 1e6
    sim_time = done * scenario.controller.control_period
    loop = float(np.sum(log["tick_s"] + log["truth_s"] + log["physics_s"]))
    return {
        "scenario": scenario.name,
        "method": scenario.controller.method,
        "duration_s": sim_time,
        "min_distance_m": _per_link_min(seg, links),
        "min_clearance_m": _per_link_min(clear, links),
        "contact_steps": int(contact_steps),
        "max_position_error_m": float(pos_err.max(initial=0.0)),
        "rms_position_error_m": float(np.sqrt(np.mean(pos_err**2))) if done else 0.0,
        "max_velocity_error_mps": float(vel_err.max(initial=0.0)),
        "max_orientation_error_rad": float(log["orientation_error"].max(initial=0.0)),
        "max_joint_velocity_step_radps": float(steps.max(initial=0.0)),
        "max_gpnn_distance_error_m": float(np.nanmax(gerr)) if np.isfinite(gerr).any() else 0.0,
        "infeasible_ticks": int(log["infeasible"].sum()),
        # The network alone did not reach tol within the tick; the re-check converged and its
        # solution was used (the IDNN's dual dynamics too slow for this problem at this eps).
        "lagging_ticks": int(
            np.sum((log["idnn_residual"] > scenario.controller.idnn_tol) & ~log["infeasible"])
        ),
        "obstacle_approximation_error_m": dict(
            zip((ob.name for ob in scenario.obstacles), sim.approximation_error, strict=True)
        ),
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
        },
    }
