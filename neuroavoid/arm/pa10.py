"""Data of the Mitsubishi PA10-7C and an independent standard-DH forward kinematics.

The numbers, with their sources, are in ``models/pa10/README.md``.  The DH kinematics here does not
use MuJoCo: the tests use it as the oracle for the MJCF model.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.arm.adapter import ArmAdapter, LinkSpec
from neuroavoid.errors import UnknownNameError, name_to_id

__all__ = [
    "DH_ALPHA",
    "DH_D",
    "JOINT_LIMITS",
    "VELOCITY_LIMITS",
    "THETA0",
    "MODEL_DIR",
    "dh_frames",
    "SCENE_XML",
    "JOINTS",
    "EE_SITE",
    "LINKS",
    "pa10_arm",
]

#: Twist angles alpha_i of the standard DH table, in [rad].
DH_ALPHA = np.deg2rad([-90.0, 90.0, -90.0, 90.0, -90.0, 90.0, 0.0])
#: Link offsets d_i of the standard DH table, in [m] (all a_i are zero).
DH_D = np.array([0.317, 0.0, 0.45, 0.0, 0.48, 0.0, 0.07])
#: Joint position limits (manufacturer), in [rad].
JOINT_LIMITS = np.deg2rad([177.0, 94.0, 174.0, 137.0, 255.0, 165.0, 255.0])
#: Joint velocity limits used in this line of work, in [rad/s].
VELOCITY_LIMITS = np.array([1.0, 1.0, 2.0, 2.0, 2 * np.pi, 2 * np.pi, 2 * np.pi])
#: Initial joint angles of the paper's scenario, in [rad].
THETA0 = np.array([0.0, -np.pi / 4, 0.0, np.pi / 2, 0.0, -np.pi / 4, 0.0])


def _bundled_dir(name: str) -> Path:
    """Folder of the bundled data ``name`` (``"models"`` or ``"scenarios"``).

    The repository keeps them in its top-level ``models/`` and ``scenarios/``; the build maps them
    into the package as the data-only packages (no ``__init__.py``) ``neuroavoid.models`` and
    ``neuroavoid.scenarios`` (see pyproject.toml).  A wheel or ``pip install .`` puts them inside
    the installed package, where the import system finds them.  A checkout used without an
    install, and an editable install (setuptools' editable finder does not resolve a data-only
    package inside a regular one), import ``neuroavoid`` from the repository: then the folder
    next to the package, at the repository's top level.
    """
    try:
        spec = importlib.util.find_spec(f"neuroavoid.{name}")
    except ImportError:
        spec = None
    locations = spec.submodule_search_locations if spec is not None else None
    for location in locations or ():
        if Path(location).is_dir():
            return Path(location).resolve()
    return Path(__file__).resolve().parents[2] / name


#: Folder of the bundled MJCF models.
MODEL_DIR = _bundled_dir("models")


def dh_frames(theta: ArrayLike) -> NDArray[np.float64]:
    """Standard-DH frames of the PA10-7C.

    Args:
        theta: joint angles, shape (7,), in [rad].

    Returns:
        Homogeneous transforms of frames 0..7 in the base frame, shape (8, 4, 4).  Frame 1 origin is
        the shoulder, frame 3 the elbow, frame 5 the wrist, frame 7 the end effector.
    """
    theta = np.asarray(theta, dtype=float)
    if theta.shape != (7,):
        raise ValueError(f"{theta.shape=} but the PA10-7C has 7 joints")
    frames = np.empty((8, 4, 4))
    frames[0] = np.eye(4)
    for i in range(7):
        ct, st = np.cos(theta[i]), np.sin(theta[i])
        ca, sa = np.cos(DH_ALPHA[i]), np.sin(DH_ALPHA[i])
        step = np.array(
            [
                [ct, -st * ca, st * sa, 0.0],
                [st, ct * ca, -ct * sa, 0.0],
                [0.0, sa, ca, DH_D[i]],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        frames[i + 1] = frames[i] @ step
    return frames


#: Path of the PA10-7C scene (robot, floor, light, cameras).
SCENE_XML = MODEL_DIR / "pa10" / "scene.xml"
#: Joint names of the MJCF model.
JOINTS = tuple(f"j{i}" for i in range(1, 8))
#: End-effector site.
EE_SITE = "ee"


#: The paper's three links: (name, start site, end site); the capsule geom has the link's name.
LINKS = (("upper_arm", "shoulder", "elbow"), ("forearm", "elbow", "wrist"), ("hand", "wrist", "ee"))


def pa10_arm(model: mujoco.MjModel) -> ArmAdapter:
    """The :class:`~neuroavoid.arm.adapter.ArmAdapter` of the bundled PA10-7C model.

    The capsule radii are read from the model's collision geoms of the same names.
    """
    specs = []
    for name, start, end in LINKS:
        gid = name_to_id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        if gid < 0:
            raise UnknownNameError("geom", name, [model.geom(i).name for i in range(model.ngeom)])
        specs.append(LinkSpec(name, start, end, radius=float(model.geom_size[gid, 0]), geom=name))
    return ArmAdapter(model, JOINTS, EE_SITE, specs)
