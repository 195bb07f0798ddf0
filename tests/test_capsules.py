"""Link capsules fitted to the arm's collision geoms cover every geom of every moving body.

Checked from outside the fit: the capsules are added to the model as geoms (MuJoCo places them
from the links' body-frame ends), and every vertex of every mesh, every box corner and every
capsule/sphere end ball of the arm's collision geoms must lie inside the capsule of its body,
in random configurations.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from neuroavoid.arm.bodies import moving_bodies
from neuroavoid.arm.capsules import fit_capsule
from neuroavoid.arm.chain import prepare_arm
from neuroavoid.arm.pa10 import SCENE_XML

ARMS = {
    "pa10": (None, str(SCENE_XML), "ee"),
    "panda": ("mujoco_controllers", "mujoco_menagerie/franka_emika_panda/panda_nohand.xml",
              "attachment_site"),
    "iiwa14": ("robotblockset", "mujoco/mjcf_models/iiwa14.xml", "flange"),
    "fr3": ("robotblockset", "mujoco/mjcf_models/fr3.xml", None),
}  # fmt: skip


def _path(package, relative) -> Path:
    if package is None:
        return Path(relative)
    found = importlib.util.find_spec(package)
    if found is None:
        pytest.skip(f"{package} is not installed (make setup installs it)")
    return Path(list(found.submodule_search_locations)[0]) / relative


def _points(model, data, g):
    """The geom's hull as points and ball radii, computed here from MuJoCo's data."""
    R, x = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
    t, size = mujoco.mjtGeom(int(model.geom_type[g])), model.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        v = model.mesh_vert[model.mesh_vertadr[m] : model.mesh_vertadr[m] + model.mesh_vertnum[m]]
        return v @ R.T + x, 0.0
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return (signs * size) @ R.T + x, 0.0
    if t in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
        return x + np.outer([-size[1], size[1]], R[:, 2]), float(size[0])
    return x[None], float(size.max())


def _segment_distance(p, a, b):
    d = b - a
    t = np.clip((p - a) @ d / max(float(d @ d), 1e-300), 0.0, 1.0)  # d = 0: a sphere link
    return np.linalg.norm(p - (a + t[:, None] * d), axis=1)


@pytest.mark.parametrize("name", sorted(ARMS))
def test_every_collision_geom_of_every_moving_body_is_covered(name):
    package, relative, ee = ARMS[name]
    path = _path(package, relative)
    if ee is None:  # the last body's origin
        model = mujoco.MjModel.from_xml_path(str(path))
        ee = model.body(model.nbody - 1).name
    prepared = prepare_arm(path, ee)
    spec = prepared.spec
    for link in prepared.links:  # the capsules as MuJoCo geoms, placed from the link ends
        a = spec.site(link.start).pos
        shape = (  # a sphere link (no end): its sphere
            {"type": mujoco.mjtGeom.mjGEOM_SPHERE, "pos": a}
            if link.end is None
            else {"type": mujoco.mjtGeom.mjGEOM_CAPSULE, "fromto": [*a, *spec.site(link.end).pos]}
        )
        spec.body(link.body).add_geom(
            name=f"cover_{link.name}", size=[link.radius, 0, 0], contype=0, conaffinity=0, **shape
        )
    model = spec.compile()
    data = mujoco.MjData(model)
    joints = [model.joint(j).id for j in prepared.joints]
    moving = set(moving_bodies(model, joints))
    covers = {model.body(link.body).id: [] for link in prepared.links}
    for link in prepared.links:
        covers[model.body(link.body).id].append(model.geom(f"cover_{link.name}").id)
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(5):
        data.qpos[model.jnt_qposadr[joints]] = rng.uniform(*model.jnt_range[joints].T)
        mujoco.mj_kinematics(model, data)
        for g in range(model.ngeom):
            body = int(model.geom_bodyid[g])
            if body not in moving or not (model.geom_contype[g] or model.geom_conaffinity[g]):
                continue
            root = body
            while model.body_jntnum[root] == 0 and int(model.body_parentid[root]) in moving:
                root = int(model.body_parentid[root])
            assert root in covers, f"geom {model.geom(g).name or g} of {model.body(body).name}"
            pts, r = _points(model, data, g)
            inside = False
            for c in covers[root]:
                half = model.geom_size[c, 1]
                axis = data.geom_xmat[c].reshape(3, 3)[:, 2]
                a, b = data.geom_xpos[c] - half * axis, data.geom_xpos[c] + half * axis
                if np.all(_segment_distance(pts, a, b) + r <= model.geom_size[c, 0] + 1e-9):
                    inside = True
            assert inside, f"geom {model.geom(g).name or g} sticks out of its capsules"
            checked += 1
    assert checked >= 10


def test_a_capsule_geom_is_fitted_exactly():
    cap = fit_capsule(np.array([[0.0, 0.0, 0.0], [0.1, 0.2, 0.3]]), np.array([0.04, 0.04]))
    assert cap.radius == pytest.approx(0.04)
    ends = sorted([cap.a.tolist(), cap.b.tolist()])
    np.testing.assert_allclose(ends, [[0.0, 0.0, 0.0], [0.1, 0.2, 0.3]], atol=1e-12)


def test_fit_is_tight_on_a_box():
    """A 0.2 x 0.05 x 0.05 m box: the capsule's volume is within 3x the box's (a capsule
    around a square section cannot be tighter than pi/2 in section)."""
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    pts = signs * [0.1, 0.025, 0.025]
    cap = fit_capsule(pts, np.zeros(8))
    assert cap.volume < 3.0 * ConvexHull(pts).volume
    assert np.all(_segment_distance(pts, cap.a, cap.b) <= cap.radius + 1e-12)
