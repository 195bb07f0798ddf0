"""The scene of a scenario (:func:`build_simulation`): the model with the scenario's obstacles
as mocap bodies, the arm, the obstacle frames and the controller, after the checks of
:mod:`neuroavoid.sim.checks`.

Each derived link gets a thin non-colliding probe capsule along its segment for run()'s
ground-truth segment distance (the quantity the paper and the GPNN measure).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.arm.adapter import ArmAdapter
from neuroavoid.arm.bodies import link_collision_geoms, moving_bodies
from neuroavoid.arm.chain import prepare_arm
from neuroavoid.arm.pa10 import pa10_arm
from neuroavoid.control.config import check_redundancy
from neuroavoid.control.controller import Controller
from neuroavoid.errors import NeuroavoidError, ParameterError, name_to_id
from neuroavoid.geometry.frames import ObstacleFrame, geom_frame
from neuroavoid.geometry.polytope import Polytope
from neuroavoid.sim import checks, schema
from neuroavoid.sim.checks import FilteredContactWarning
from neuroavoid.sim.scenario import Scenario
from neuroavoid.sim.scenes import ends_in_body

__all__ = ["Simulation", "build_simulation", "PRESETS"]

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
    if scenario.preset == "pa10" and (scenario.links is not None or scenario.exclude_geoms):
        raise NeuroavoidError(
            f"scenario {scenario.name!r}: links and exclude_geoms apply to preset 'auto' (the "
            'PA10 preset has its own capsules); set preset = "auto" and ee = "ee"'
        )
    if isinstance(scenario.model, mujoco.MjSpec):
        spec = scenario.model.copy()  # the user's spec is not modified
    else:
        spec = checks.load_spec(scenario)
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
            links=scenario.links if not isinstance(scenario.links, tuple) else list(scenario.links),
            exclude_geoms=scenario.exclude_geoms,
        )
        spec = prepared.spec
        for link, (a, b) in zip(prepared.links, ends_in_body(prepared), strict=True):
            if link.hull:  # a hull piece's ground truth is its geom itself
                continue
            # The probe along the segment (a sphere at the point of a point piece).
            shape = (
                {"type": mujoco.mjtGeom.mjGEOM_SPHERE, "pos": a}
                if link.end is None
                else {"type": mujoco.mjtGeom.mjGEOM_CAPSULE, "fromto": [*a, *b]}
            )
            spec.body(link.body).add_geom(
                name=f"neuroavoid_{link.name}_probe",
                size=[_PROBE_RADIUS, 0, 0],
                contype=0,
                conaffinity=0,
                group=5,
                mass=0,
                **shape,
            )
    spec.option.timestep = scenario.timestep
    for ob in scenario.obstacles:
        checks.check_name_free(spec, ob)
        ob.geometry.add_to(spec)
        if not scenario.obstacle_collides:
            geom = spec.geom(ob.geometry.geom_name)
            if geom is not None:
                geom.contype, geom.conaffinity = 0, 0
    model = checks.compile_spec(spec, scenario)
    if model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
        raise NeuroavoidError(
            f"scenario {scenario.name!r}: the model uses the RK4 integrator, whose four stages "
            "each call MuJoCo's control callback; run() needs one call per step: use "
            "implicitfast (prepare_arm's choice), implicit or Euler"
        )
    if scenario.preset == "pa10":
        checks.check_pa10_names(model, scenario)
    data = mujoco.MjData(model)
    keyframe = scenario.start_keyframe
    if keyframe:
        key = name_to_id(model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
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
        probes = [  # a hull piece's probe is its geom (no radius)
            (g, 0.0) if k.hull and g is not None else (model.geom(f"neuroavoid_{k.name}_probe").id,
                                                       _PROBE_RADIUS)
            for k, g in zip(arm.links, arm.link_geom_ids, strict=True)
        ]  # fmt: skip
        collision = [  # a piece of one geom (links = "geoms"): that geom
            [int(g)] if g is not None else link_collision_geoms(model, int(b))
            for g, b in zip(arm.link_geom_ids, arm.link_body_ids, strict=True)
        ]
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
    check_redundancy(arm.n, scenario.controller, arm.joint_names, scenario.name)
    mujoco.mj_kinematics(model, data)
    geoms, mocap, local, errors, bases = [], [], [], [], []
    frames: list[ObstacleFrame] = []
    arm_bodies = set(moving_bodies(model, arm.joint_ids))
    for ob in scenario.obstacles:
        g = checks.obstacle_geom(model, ob)
        body = int(model.geom_bodyid[g])
        m = int(model.body_mocapid[body])
        if m < 0:
            checks.check_static(model, ob, g, body, arm_bodies)
            bases.append(data.geom_xpos[g].copy())  # a static geom: its own position
        else:
            base = ob.geometry.base(model, body)
            bases.append(np.asarray(base, float))
        frame = geom_frame(model, g, ob.name, ob.max_error)  # spheres, capsules: exact
        geoms.append(g)
        mocap.append(m)
        local.append(frame.polytope)
        errors.append(frame.approximation_error)
        frames.append(frame)
    checks.check_reach(scenario, model, data, arm)
    controller = Controller.for_arm(arm, frames, scenario.controller, write_ctrl=True)
    sim = Simulation(
        scenario, model, data, arm, local, mocap, geoms, controller, probes, collision,
        errors, np.array(bases).reshape(-1, 3), checks.filtered_geoms(model, arm, geoms),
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
        checks.check_start_apart(model, data, scenario, arm, geoms, collision)
        checks.warn_start_within_d1(model, data, scenario, arm, geoms, probes)
    return sim


def scene_digest(model: mujoco.MjModel) -> str:
    """A digest of a compiled scene: its names, the sizes of its arrays and its bodies' and
    geoms' frames, sizes and masses (what a replay needs to be the same model), 16 hex."""
    import hashlib

    h = hashlib.sha256(bytes(model.names))
    for name in ("nq", "nv", "nbody", "njnt", "ngeom", "nmocap"):
        h.update(str(int(getattr(model, name))).encode())
    for array in (model.body_pos, model.body_quat, model.body_mass, model.geom_size,
                  model.geom_pos, model.jnt_axis):  # fmt: skip
        h.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]
