"""What ``neuroavoid arm`` shows of a derived arm: which collision geoms each link capsule
covers and how much larger it is than their hull, and a picture of the pieces over the arm."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np

from neuroavoid.arm.bodies import link_collision_geoms
from neuroavoid.arm.capsules import geom_balls
from neuroavoid.arm.chain import PreparedArm

__all__ = ["LinkCoverage", "link_coverage", "arm_picture"]


class LinkCoverage(NamedTuple):
    """One link piece: its name, body, kind (``capsule``, ``sphere``, or ``hull N facets`` for
    a hull piece), its (covering) capsule's radius and length [m], that capsule's volume ratio
    to the hull of the geoms it covers (text), and the names of those geoms."""

    name: str
    body: str | None
    radius: float
    length: float
    ratio: str
    covers: str
    kind: str = "capsule"


def link_coverage(prepared: PreparedArm) -> list[LinkCoverage]:
    """Per link of ``prepared``: the collision geoms of its piece inside its capsule, at the
    model's first keyframe (or qpos0)."""
    from scipy.spatial import ConvexHull, QhullError

    model = prepared.spec.compile()
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_kinematics(model, data)
    arm = prepared.adapter(model)
    rows = []
    segments = arm.segments(data)
    for link, seg, body, hull in zip(arm.links, segments, arm.link_body_ids, arm.hulls,
                                     strict=True):  # fmt: skip
        geoms, inside = [], []  # the piece's collision geoms inside this capsule, their points
        for g in link_collision_geoms(model, int(body)):
            centres, radii = geom_balls(model, data, g)
            d = seg[1] - seg[0]
            dd = float(d @ d)  # 0 for a sphere link
            t = np.clip((centres - seg[0]) @ d / max(dd, 1e-300), 0.0, 1.0)
            dist = np.linalg.norm(centres - (seg[0] + t[:, None] * d), axis=1) + radii
            if np.all(dist <= link.radius + 1e-9):
                geoms.append(g)
                inside.append(centres)
        pts = np.vstack(inside) if inside else None
        length = float(np.linalg.norm(seg[1] - seg[0]))
        volume = np.pi * link.radius**2 * length + 4 / 3 * np.pi * link.radius**3
        try:
            ratio = f"{volume / ConvexHull(pts).volume:.2f}x hull" if pts is not None else "-"
        except (QhullError, ValueError):
            ratio = "- (flat geoms)"
        names = ", ".join(model.geom(g).name or f"#{g}" for g in geoms)
        kind = f"hull {hull.n_facets} facets" if hull is not None else (
            "sphere" if link.end is None else "capsule")  # fmt: skip
        rows.append(LinkCoverage(link.name, link.body, link.radius, length, ratio, names, kind))
    return rows


def _piece_geom(model: mujoco.MjModel, ref: str) -> dict:
    """The geom of a hull piece (``ref``: its name, or ``#id``) as ``add_geom`` arguments in
    its body's frame, and that body's name."""
    g = (
        int(ref[1:])
        if ref.startswith("#")
        else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, ref)
    )
    kw = {"type": mujoco.mjtGeom(int(model.geom_type[g])), "size": model.geom_size[g].copy(),
          "pos": model.geom_pos[g].copy(), "quat": model.geom_quat[g].copy()}  # fmt: skip
    if kw["type"] == mujoco.mjtGeom.mjGEOM_MESH:
        kw["meshname"] = model.mesh(int(model.geom_dataid[g])).name
    return {"body": model.body(int(model.geom_bodyid[g])).name, **kw}


def arm_picture(prepared: PreparedArm, path: Path) -> None:
    """The link pieces drawn over the arm (EGL, offscreen), translucent blue on a light
    background, the camera framing the arm: a capsule or sphere piece as itself, a hull piece
    as its geom (MuJoCo draws a mesh's convex hull, the shape that is avoided)."""
    import imageio.v2 as imageio

    spec = prepared.spec
    shown = spec.compile()  # the hull pieces' geoms, as the user's model has them
    rgba = [0.2, 0.6, 1.0, 0.35]
    for link in prepared.links:
        if link.hull and link.geom:
            kw = _piece_geom(shown, link.geom)
            spec.body(kw.pop("body")).add_geom(
                name=f"neuroavoid_{link.name}_piece", contype=0, conaffinity=0, rgba=rgba,
                group=2, **kw,
            )  # fmt: skip
            continue
        a = spec.site(link.start).pos
        shape = (  # a sphere link (no end) is drawn as its sphere
            {"type": mujoco.mjtGeom.mjGEOM_SPHERE, "pos": a}
            if link.end is None
            else {"type": mujoco.mjtGeom.mjGEOM_CAPSULE, "fromto": [*a, *spec.site(link.end).pos]}
        )
        spec.body(link.body).add_geom(
            name=f"neuroavoid_{link.name}_capsule", size=[link.radius, 0, 0], contype=0,
            conaffinity=0, rgba=rgba, group=2, **shape,
        )  # fmt: skip
    spec.add_texture(
        name="neuroavoid_sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[1.0, 1.0, 1.0],
        rgb2=[0.72, 0.78, 0.86], width=128, height=128,
    )  # fmt: skip
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    model = spec.compile()
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    bodies = sorted({mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link.body)
                     for link in prepared.links if link.body})  # fmt: skip
    bodies = [b for b in bodies if b >= 0]
    bodies += [int(model.body_parentid[b]) for b in bodies]  # with the base the arm stands on
    points = data.xpos[[b for b in bodies if b > 0] or [0]]
    lo, hi = points.min(axis=0), points.max(axis=0)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = 0.5 * (lo + hi)
    camera.distance = 1.6 * float(np.max(hi - lo)) + 0.3  # the arm fills the picture
    camera.azimuth, camera.elevation = 135.0, -20.0
    option = mujoco.MjvOption()
    option.flags[mujoco.mjtVisFlag.mjVIS_CONVEXHULL] = True
    with mujoco.Renderer(model, 480, 640) as renderer:
        renderer.update_scene(data, camera, option)
        path.parent.mkdir(parents=True, exist_ok=True)
        imageio.imwrite(path, renderer.render())
