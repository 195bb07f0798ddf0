"""Other MJCF arms: derive the joint chain and link segments, and build a simulation model.

:func:`prepare_arm` reads a user's arm (a file path or an ``MjSpec``; the files are never
edited), walks from the end effector back to the root to find the arm's 1-dof joints, puts one
link segment between consecutive distinct joint anchors (and on to the end effector), gives
each link the radius of a capsule that contains its collision geoms, and rewrites a *copy* of
the spec for velocity control: every arm joint gets a velocity servo (existing actuators on
those joints are converted in place, so position- and torque-driven arms work, and arms without
actuators get new ones), gravity compensation on the moving bodies, the ``implicitfast``
integrator.  It returns the rewritten spec (add obstacles to it, then compile), the link specs,
and a list of what it changed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from neuroavoid.arm.adapter import ArmAdapter, LinkSpec, find_end_effector
from neuroavoid.arm.bodies import (
    chain_joints,
    moving_bodies,
    refuse_ball_joints,
)
from neuroavoid.arm.models import PACKAGE_PREFIX, package_model_path
from neuroavoid.errors import NeuroavoidError, UnknownNameError, name_to_id, refuse_foreign

__all__ = [
    "PreparedArm",
    "prepare_arm",
    "derive_links",
    "DEFAULT_LINKS",
]

_DEFAULT_SPEED = 2.0  # [rad/s] or [m/s] when the model gives no velocity limit
#: Link pieces derived when none are given: the arm's own collision geoms (``"capsules"``: one
#: fitted capsule per body, which protects an envelope 10-40 mm outside a mesh arm's surface).
DEFAULT_LINKS = "geoms"


@dataclass
class PreparedArm:
    """A user's arm rewritten for neuroavoid.

    Attributes:
        spec: the rewritten copy of the user's spec (add obstacles, then ``spec.compile()``).
        joints: arm joint names, root to end effector.
        ee_site: end-effector site name (added at the body origin if a body was named).
        links: derived (or given) link segments; derived radii give capsules that contain the
            links' collision geoms.
        velocity_limits: (n,) [rad/s], the servos' ``ctrlrange``.
        changes: what was changed relative to the user's model, one line each.
    """

    spec: mujoco.MjSpec
    joints: tuple[str, ...]
    ee_site: str
    links: tuple[LinkSpec, ...]
    velocity_limits: NDArray[np.float64]
    changes: tuple[str, ...]

    def adapter(self, model: mujoco.MjModel) -> ArmAdapter:
        """The arm adapter on a model compiled from :attr:`spec`."""
        return ArmAdapter(model, self.joints, self.ee_site, self.links)


def _names(model: mujoco.MjModel, objtype: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, objtype, i) or "" for i in range(count)]


@refuse_foreign("neuroavoid.prepare_arm")
def prepare_arm(
    source: str | Path | mujoco.MjSpec,
    ee: str,
    joints: Sequence[str] | None = None,
    links: Sequence[LinkSpec] | str | None = None,
    velocity_limits: Sequence[float] | None = None,
    kv: float = 400.0,
    exclude_geoms: Sequence[str] = (),
) -> PreparedArm:
    """Derive the chain of ``ee`` (a site or body name) and rewrite the arm for velocity control.

    ``links``: ``"geoms"`` (one piece per collision geom, the geom itself), ``"capsules"`` (one
    fitted capsule per rigid piece) or the link specs; None: :data:`DEFAULT_LINKS`.

    Raises:
        UnknownNameError: ``ee`` or a given joint is not in the model.
        NeuroavoidError: no 1-dof joints between the root and the end effector.
        ParameterError: a ball or free joint between the root and the end effector.
    """
    if isinstance(source, mujoco.MjSpec):
        spec = source.copy()
    else:
        text = str(source)
        path = (
            package_model_path(text, "the arm") if text.startswith(PACKAGE_PREFIX) else Path(text)
        )
        if not path.is_file():
            what = "is a folder" if path.is_dir() else "does not exist"
            raise NeuroavoidError(f"arm model file {str(path)!r} {what}; give the MJCF (.xml) file")
        try:
            spec = mujoco.MjSpec.from_file(str(path))
        except ValueError as exc:
            first = " ".join(str(exc).split())[:300] or type(exc).__name__
            raise NeuroavoidError(
                f"MuJoCo cannot read arm model file {str(path)!r}: {first}; check that it is an "
                "MJCF (.xml) file and that the files it names exist"
            ) from exc
    try:
        model = spec.compile()
    except ValueError as exc:
        first = " ".join(str(exc).split())[:300] or type(exc).__name__
        raise NeuroavoidError(
            f"MuJoCo cannot compile the arm model: {first}; check the files it names (meshes, "
            "includes)"
        ) from exc
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    changes: list[str] = []

    site, ee_body = find_end_effector(model, ee)
    ee_site = ee
    if site < 0:
        ee_site = f"neuroavoid_{ee}_origin"
        spec.body(ee).add_site(name=ee_site, pos=[0, 0, 0], size=[0.01, 0, 0])
        changes.append(f"added site {ee_site!r} at the origin of body {ee!r}")

    refuse_ball_joints(model, ee_body, ee)
    chain = chain_joints(model, ee_body)
    if joints is None:
        if not chain:
            raise NeuroavoidError(
                f"no hinge or slide joints between the root and the end effector {ee!r}; "
                "name the arm's end-effector site or body, or pass joints=[...]"
            )
        joints = [model.joint(j).name for j in chain]
    else:
        for name in joints:
            if name_to_id(model, mujoco.mjtObj.mjOBJ_JOINT, name, "joints entry") < 0:
                raise UnknownNameError(
                    "joint", name, _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
                )
    joint_ids = [model.joint(name).id for name in joints]

    if links is None or isinstance(links, str):
        pieces = links or DEFAULT_LINKS
        specs = _derive_links(spec, model, data, joint_ids, changes, exclude_geoms, pieces)
        for name in exclude_geoms:
            changes.append(f"geom {name!r} left out of the link pieces (exclude_geoms)")
    else:
        specs = list(links)
        changes.append(f"{len(specs)} link capsules given, none derived")

    limits = _velocity_servos(spec, model, joints, velocity_limits, kv, changes)
    moving = moving_bodies(model, joint_ids)
    for b in moving:
        body = spec.body(model.body(b).name) if model.body(b).name else None
        if body is not None and body.gravcomp != 1:
            body.gravcomp = 1
    changes.append(f"gravity compensation on {len(moving)} moving bodies")
    if spec.option.integrator != mujoco.mjtIntegrator.mjINT_IMPLICITFAST:
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        changes.append("integrator set to implicitfast (stable stiff velocity servos)")
    return PreparedArm(spec, tuple(joints), ee_site, tuple(specs), limits, tuple(changes))


def derive_links(model, data, joint_ids, exclude_geoms=(), pieces=DEFAULT_LINKS) -> list[LinkSpec]:
    """The arm's link pieces, with ends as points fixed in their bodies (``(body, offset)``;
    ``data``: kinematics current; ``exclude_geoms``: geom names left out).

    ``pieces = "capsules"``: capsules fitted to the collision geoms
    (:mod:`neuroavoid.arm.capsules`), one per rigid piece the joints move (or one per geom
    where a single one would be much larger).  ``pieces = "geoms"``: one piece per collision
    geom, the geom itself (:mod:`neuroavoid.arm.pieces`)."""
    from neuroavoid.arm.capsules import fit_arm_capsules
    from neuroavoid.arm.pieces import geom_links

    if pieces not in ("capsules", "geoms"):
        raise NeuroavoidError(
            f'links must be "geoms", "capsules" or a list of LinkSpec, got {pieces!r}'
        )

    exclude = []
    for name in exclude_geoms:  # a name, or "#N" for an unnamed geom (as `neuroavoid arm` lists)
        g = name_to_id(model, mujoco.mjtObj.mjOBJ_GEOM, name, "exclude_geoms entry")
        if name.startswith("#") and name[1:].isdigit() and int(name[1:]) < model.ngeom:
            g = int(name[1:])
        if g < 0:
            raise UnknownNameError("geom to exclude", name, _names(model, mujoco.mjtObj.mjOBJ_GEOM,
                                                                   model.ngeom))  # fmt: skip
        exclude.append(int(g))
    if pieces == "geoms":
        return geom_links(model, data, joint_ids, exclude)
    fitted = fit_arm_capsules(model, data, joint_ids, exclude)
    per_body: dict[int, int] = {}
    for body, _ in fitted:
        per_body[body] = per_body.get(body, 0) + 1
    links: list[LinkSpec] = []
    seen: dict[int, int] = {}
    for body, cap in fitted:
        body_name = model.body(body).name
        if not body_name:
            raise NeuroavoidError(f"body #{body} on the arm has no name; name it in the MJCF")
        R, x = data.xmat[body].reshape(3, 3), data.xpos[body]
        ends = [(body_name, tuple((R.T @ (p - x)).tolist())) for p in (cap.a, cap.b)]
        k = seen[body] = seen.get(body, 0) + 1
        name = body_name if per_body[body] == 1 else f"{body_name}_{k}"
        point = bool(np.array_equal(cap.a, cap.b))  # a sphere
        links.append(LinkSpec(name, ends[0], None if point else ends[1], cap.radius, body_name))
    if not links:
        raise NeuroavoidError(
            "the arm's moving bodies have no collision geoms (contype/conaffinity 0): there is "
            "nothing to protect; give links=[LinkSpec(...)] with the capsules to avoid with"
        )
    return links


def _derive_links(spec, model, data, joint_ids, changes, exclude_geoms=(), pieces=DEFAULT_LINKS):
    """:func:`derive_links`, with a site added to the spec at each segment end (and a name given
    to each unnamed geom a piece stands for: ids change when the spec is rewritten)."""
    links = []
    for link in derive_links(model, data, joint_ids, exclude_geoms, pieces):
        if link.geom is not None and link.geom.startswith("#"):
            g = int(link.geom[1:])
            body = int(model.geom_bodyid[g])
            geom = spec.body(model.body(body).name).geoms[g - int(model.body_geomadr[body])]
            geom.name = f"neuroavoid_{link.name}_geom"
            link = replace(link, geom=geom.name)
        names: list[str | None] = []
        for end, point in (("start", link.start), ("end", link.end)):
            if point is None:  # a sphere: no second end
                names.append(None)
                continue
            if isinstance(point, str):
                raise NeuroavoidError(
                    f"internal: derived link {link.name!r} has its {end} at the named point "
                    f"{point!r}, not a (body, offset) pair"
                )
            body, offset = point
            name = f"neuroavoid_{link.name}_{end}"
            spec.body(body).add_site(name=name, pos=list(offset), size=[0.005, 0, 0])
            names.append(name)
        start = names[0]
        assert start is not None
        links.append(replace(link, start=start, end=names[1]))
    sites = sum(1 + (link.end is not None) for link in links)
    what = ("pieces, one per collision geom" if pieces == "geoms"
            else "capsules fitted to the collision geoms")  # fmt: skip
    changes.append(f"added {sites} sites at the ends of {len(links)} link {what}")
    return links


def _velocity_servos(spec, model, joints, limits, kv, changes) -> NDArray[np.float64]:
    out = []
    for k, name in enumerate(joints):
        jid = model.joint(name).id
        speed = float(limits[k]) if limits is not None else _DEFAULT_SPEED
        acts = [
            a
            for a in range(model.nu)
            if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
            and int(model.actuator_trnid[a, 0]) == jid
        ]
        if acts:
            act = (
                spec.actuator(model.actuator(acts[0]).name)
                if model.actuator(acts[0]).name
                else spec.actuators[acts[0]]
            )
            act.set_to_velocity(kv=kv)
            changes.append(f"actuator on joint {name!r} converted to a velocity servo (kv={kv:g})")
        else:
            act = spec.add_actuator(name=f"neuroavoid_{name}_velocity", target=name)
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.set_to_velocity(kv=kv)
            changes.append(f"velocity servo added on joint {name!r} (kv={kv:g})")
        act.ctrllimited = True
        act.ctrlrange = [-speed, speed]
        act.forcelimited = False
        out.append(speed)
    return np.array(out)
