"""The checks of a scene before it runs, each refusing with a message that names the value and
the fix: the model file, the preset's names, obstacle names and kinds, redundancy, the start
pose (no obstacle inside a link) and the task's reach.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import mujoco
import numpy as np

from neuroavoid.arm.adapter import ArmAdapter
from neuroavoid.arm.bodies import arm_collision_geoms
from neuroavoid.errors import (
    GeometryError,
    NeuroavoidError,
    ParameterError,
    UnknownNameError,
    name_to_id,
)
from neuroavoid.sim.scenario import ObstacleSpec, Scenario


def load_spec(scenario: Scenario) -> mujoco.MjSpec:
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


def check_pa10_names(model: mujoco.MjModel, scenario: Scenario) -> None:
    """Preset ``pa10`` reads the bundled PA10's joint and geom names: another arm needs
    ``auto``."""
    from neuroavoid.arm.pa10 import JOINTS, LINKS

    missing = [j for j in JOINTS if name_to_id(model, mujoco.mjtObj.mjOBJ_JOINT, j) < 0]
    missing += [g for g, _, _ in LINKS if name_to_id(model, mujoco.mjtObj.mjOBJ_GEOM, g) < 0]
    if missing:
        raise NeuroavoidError(
            f"scenario {scenario.name!r}: preset 'pa10' needs the bundled PA10's joints and "
            f"capsules, and this model has no {missing[:4]}; for another arm set "
            'preset = "auto" and ee = "<end-effector site or body>" in [arm]'
        )


def check_name_free(spec: mujoco.MjSpec, ob: ObstacleSpec) -> None:
    """An obstacle's body, geom and mesh names must not already be in the model."""
    find = {"body": spec.body, "geom": spec.geom, "mesh": spec.mesh}
    taken = [
        (kind, name) for kind, name in ob.geometry.names_taken() if find[kind](name) is not None
    ]
    if taken:
        kind, name = taken[0]
        raise NeuroavoidError(
            f"obstacle {ob.name!r}: the model already has a {kind} named {name!r} (the "
            f"obstacle's {kind} would take that name); give the obstacle another name"
        )


def compile_spec(spec: mujoco.MjSpec, scenario: Scenario) -> mujoco.MjModel:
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


class FilteredContactWarning(UserWarning):
    """Arm geoms whose contacts with an obstacle MuJoCo's collision filtering hides."""


def filtered_geoms(model: mujoco.MjModel, arm: ArmAdapter, obstacle_geoms) -> tuple[str, ...]:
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


def obstacle_geom(model: mujoco.MjModel, ob: ObstacleSpec) -> int:
    name = ob.geometry.geom_name
    g = name_to_id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    if g < 0:
        names = [model.geom(i).name for i in range(model.ngeom) if model.geom(i).name]
        raise UnknownNameError(f"obstacle {ob.name!r}: geom", name, names)
    return int(g)


def check_static(model, ob: ObstacleSpec, geom: int, body: int, arm_bodies: set[int]) -> None:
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


def check_start_apart(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    scenario: Scenario,
    arm: ArmAdapter,
    obstacle_geoms: list[int],
    link_collision: list[list[int]],
) -> None:
    """Refuse obstacles that start inside a link (the escape direction is undefined there)."""
    for j, og in enumerate(obstacle_geoms):
        for i, geoms in enumerate(link_collision):
            for g in geoms:
                d = mujoco.mj_geomDistance(model, data, og, g, 0.01, None)
                if d < 0:
                    raise GeometryError(
                        f"obstacle {scenario.obstacles[j].name!r} starts inside link "
                        f"{arm.link_names[i]!r} (geom {model.geom(g).name!r}, penetration "
                        f"{-d * 1e3:.1f} mm at t = 0); move it (origin/shift) so that it starts "
                        "outside the arm"
                    )


class ObstacleStartsNearWarning(UserWarning):
    """An obstacle starts within d1 of a link, as the controller measures it (its capsule)."""


def warn_start_within_d1(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    scenario: Scenario,
    arm: ArmAdapter,
    obstacle_geoms: list[int],
    link_probes: list[tuple[int, float]],
) -> None:
    """Warn when an obstacle starts within d1 of a link in the controller's distance (the
    segment distance, less the link's radius under ``distance = "surface"``): the escape rows
    push from the first tick and (8) can be infeasible from the start."""
    cfg = scenario.controller
    for j, og in enumerate(obstacle_geoms):
        for i, (probe, probe_radius) in enumerate(link_probes):
            seg = max(0.0, mujoco.mj_geomDistance(model, data, og, probe, 1.0, None) + probe_radius)
            d = seg - (arm.radii[i] if cfg.distance == "surface" else 0.0)
            if d < cfg.d1:
                warnings.warn(
                    f"obstacle {scenario.obstacles[j].name!r} starts {d * 1e3:.1f} mm from link "
                    f"{arm.links[i].name!r} as the controller measures it (distance = "
                    f"{cfg.distance!r}: the link's capsule of radius {arm.radii[i]:.3g} m), "
                    f"within d1 = {cfg.d1:g} m: the escape rows push it from the first tick and "
                    "problem (8) can be infeasible from the start; move the obstacle "
                    "(origin/shift) or lower d1",
                    ObstacleStartsNearWarning,
                    stacklevel=3,
                )
                return


def check_reach(scenario: Scenario, model, data, arm: ArmAdapter) -> None:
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
