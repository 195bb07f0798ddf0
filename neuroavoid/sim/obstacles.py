"""Obstacles of a scenario: :class:`ObstacleSpec` (where an obstacle starts and how it moves)
and one small class per shape behind one interface (:class:`ObstacleShape`): a hull of
vertices, a mesh file, a MuJoCo primitive, or a geom already in the model."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.errors import NeuroavoidError, ParameterError
from neuroavoid.geometry.shapes import SHAPE_SIZES
from neuroavoid.sim import schema
from neuroavoid.sim.paths import obstacle_path
from neuroavoid.sim.scenes import OBSTACLE_GEOM, add_mocap_polytope

__all__ = [
    "ObstacleSpec",
    "ObstacleShape",
    "HullShape",
    "MeshShape",
    "PrimitiveShape",
    "ModelGeom",
    "SHAPE_CLASSES",
    "OBSTACLE_SHAPES",
]

PATHS = schema.PATHS
#: Obstacle shapes: vertex hull, mesh file, a geom of the model, MuJoCo primitives.
OBSTACLE_SHAPES = schema.SHAPES


class ObstacleShape:
    """The shape of one obstacle (``ob``): its own checks, the names it takes in the model
    (body ``name``, geom ``name_geom``, mesh ``name_mesh``) and how it enters the scene."""

    def __init__(self, ob: ObstacleSpec) -> None:
        self.ob = ob

    def check(self, where: str) -> None:
        """Refuse what this shape needs and ``ob`` lacks (``where`` names the obstacle)."""

    def check_finite(self, where: str) -> None:
        """Refuse NaN or infinite shape data."""

    @property
    def geom_name(self) -> str:
        """The name of the obstacle's geom in the compiled model."""
        return f"{self.ob.name}_geom"

    def names_taken(self) -> tuple[tuple[str, str], ...]:
        """(kind, name) of every element the obstacle adds to the model."""
        ob = self.ob
        return (("body", ob.name), ("geom", f"{ob.name}_geom"), ("mesh", f"{ob.name}_mesh"))

    def base(self, model: mujoco.MjModel, body: int) -> NDArray[np.float64]:
        """The obstacle frame's start position [m] (``body``: its body in the model)."""
        return self.ob.base()

    def add_to(self, spec: mujoco.MjSpec) -> None:
        """Add the obstacle's mocap body and geom to ``spec``."""
        ob = self.ob
        body = spec.worldbody.add_body(
            name=ob.name, mocap=True, pos=list(map(float, ob.base())),
            quat=list(map(float, ob.quat)),
        )  # fmt: skip
        body.add_geom(name=self.geom_name, **OBSTACLE_GEOM, **self.geom_kwargs(spec))

    def geom_kwargs(self, spec: mujoco.MjSpec) -> dict[str, Any]:
        """The geom's type and size (or mesh) for :meth:`add_to`."""
        raise NotImplementedError


class HullShape(ObstacleShape):
    """The convex hull of ``vertices`` (points in the obstacle frame [m]), as a mesh."""

    def check(self, where: str) -> None:
        verts = np.asarray(self.ob.vertices, dtype=float)
        if verts.ndim != 2 or verts.shape[1] != 3 or len(verts) < 4:
            raise ParameterError(
                f"{where}: vertices must be a list of >= 4 [x, y, z] points, "
                f"got shape {verts.shape}"
            )

    def check_finite(self, where: str) -> None:
        if not np.all(np.isfinite(np.asarray(self.ob.vertices, float))):
            raise ParameterError(
                f"{where}: vertices contain NaN or infinite values; give finite [x, y, z] points"
            )

    def add_to(self, spec: mujoco.MjSpec) -> None:
        ob = self.ob
        add_mocap_polytope(spec, ob.name, ob.vertices, ob.base(), ob.quat)


class MeshShape(ObstacleShape):
    """The convex hull of the mesh file ``mesh`` (a non-convex mesh gives a warning)."""

    def check(self, where: str) -> None:
        if not self.ob.mesh:
            raise ParameterError(f'{where}: shape "mesh" needs mesh = "<file.stl or .obj>"')

    def geom_kwargs(self, spec: mujoco.MjSpec) -> dict[str, Any]:
        ob = self.ob
        if not Path(ob.mesh).exists():
            raise NeuroavoidError(f"obstacle {ob.name!r}: mesh file {ob.mesh!r} does not exist")
        spec.add_mesh(name=f"{ob.name}_mesh", file=str(Path(ob.mesh).resolve()))
        return {"type": mujoco.mjtGeom.mjGEOM_MESH, "meshname": f"{ob.name}_mesh"}


class PrimitiveShape(ObstacleShape):
    """A MuJoCo primitive (box, sphere, capsule, cylinder, ellipsoid) with MuJoCo's ``size``."""

    def check(self, where: str) -> None:
        ob = self.ob
        size = np.asarray(ob.size, dtype=float).ravel()
        want = SHAPE_SIZES[ob.shape]
        if size.size != want or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise ParameterError(
                f"{where}: a {ob.shape} needs size = {want} positive numbers [m] "
                f"(MuJoCo's geom size), got {list(ob.size)}"
            )

    def geom_kwargs(self, spec: mujoco.MjSpec) -> dict[str, Any]:
        ob = self.ob
        gtype = getattr(mujoco.mjtGeom, f"mjGEOM_{ob.shape.upper()}")
        return {"type": gtype, "size": [*ob.size, *[0.0] * (3 - len(ob.size))]}


class ModelGeom(ObstacleShape):
    """The geom ``geom`` already in the model: static, or moved when its body is mocap."""

    def check(self, where: str) -> None:
        if not self.ob.geom:
            raise ParameterError(f'{where}: shape "geom" needs geom = "<geom name in the model>"')

    @property
    def geom_name(self) -> str:
        return self.ob.geom

    def names_taken(self) -> tuple[tuple[str, str], ...]:
        return ()  # it adds nothing

    def base(self, model: mujoco.MjModel, body: int) -> NDArray[np.float64]:
        return model.body_pos[body] + self.ob.shift

    def add_to(self, spec: mujoco.MjSpec) -> None:
        return  # already in the model


#: The class of each shape name.
SHAPE_CLASSES: dict[str, type[ObstacleShape]] = {
    "hull": HullShape,
    "mesh": MeshShape,
    "geom": ModelGeom,
    **{kind: PrimitiveShape for kind in SHAPE_SIZES},
}


@dataclass(frozen=True)
class ObstacleSpec:
    """A convex obstacle: its shape, where it starts and how it moves.

    Attributes:
        name: the obstacle's name (its mocap body and geom are ``name`` and ``name_geom``).
        shape: ``hull`` (convex hull of ``vertices``), ``mesh`` (the convex hull of the mesh
            file ``mesh``; a non-convex mesh gives a warning), ``geom`` (the geom ``geom``
            already in the model: static, or moved when its body is a mocap body), or a
            MuJoCo primitive ``box``, ``sphere``, ``capsule``, ``cylinder``, ``ellipsoid``
            with MuJoCo's ``size`` (spheres and capsules, and ``geom`` obstacles of those
            types, are avoided exactly; cylinders and ellipsoids as a circumscribed polytope
            whose error is at most ``max_error`` [m]; the ground truth uses the exact shape).
        vertices: ``hull`` only: points in the obstacle frame [m].
        origin, shift: the obstacle frame's start position is ``origin + shift`` (for a
            ``geom`` obstacle: its body's position in the model + ``shift``).
        quat: orientation of the obstacle frame (w, x, y, z); not for ``geom``.
        path: ``paper-half-circle``, ``static``, ``line`` (constant ``velocity`` [m/s]),
            ``oscillate`` (along each axis ``amplitude`` [m] times ``sin(2 pi t / period +
            phase) - sin(phase)``: a closed loop through the start, ``period`` [s]) or
            ``callback`` (Python API: ``motion(t)`` returns the frame's world position [m] and
            velocity [m/s]; a function of time only: the fused loop tabulates it before the
            run).
    """

    name: str
    vertices: tuple[tuple[float, float, float], ...] = ()
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    shift: tuple[float, float, float] = (0.0, 0.0, 0.0)
    path: str = "paper-half-circle"
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    amplitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    period: float = 1.0
    phase: tuple[float, float, float] = (0.0, 0.0, 0.0)
    shape: str = "hull"
    size: tuple[float, ...] = ()
    mesh: str = ""
    geom: str = ""
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    max_error: float = 0.005
    motion: Callable[[float], tuple[ArrayLike, ArrayLike]] | None = field(
        default=None, compare=False
    )

    def __post_init__(self) -> None:
        where = f"obstacle {self.name!r}"
        if self.shape not in OBSTACLE_SHAPES:
            raise ParameterError(
                f"{where}: unknown shape {self.shape!r}; choose one of {OBSTACLE_SHAPES}"
            )
        self.geometry.check(where)
        if self.path not in PATHS:
            raise ParameterError(f"{where}: unknown path {self.path!r}; choose one of {PATHS}")
        if (self.path == "callback") != (self.motion is not None):
            raise ParameterError(
                f"{where}: path 'callback' and motion=<callable> go together "
                f"(got path {self.path!r}, motion {self.motion!r})"
            )
        if not (np.isfinite(self.period) and self.period > 0):
            raise ParameterError(f"{where}: period must be > 0 s, got {self.period}")
        for key in ("origin", "shift", "velocity", "amplitude", "phase"):
            v = np.asarray(getattr(self, key), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ParameterError(
                    f"{where}: {key} must be 3 finite numbers, got {list(getattr(self, key))}"
                )
        self.geometry.check_finite(where)
        q = np.asarray(self.quat, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
            raise ParameterError(f"{where}: quat must be 4 finite numbers (w, x, y, z), got {q}")
        if not (np.isfinite(self.max_error) and self.max_error > 0):
            raise ParameterError(f"{where}: max_error must be > 0 m, got {self.max_error}")

    @property
    def geometry(self) -> ObstacleShape:
        """The obstacle's shape as its own class (:data:`SHAPE_CLASSES`): what it needs, the
        names it takes in the model, how it is added to the scene."""
        return SHAPE_CLASSES[self.shape](self)

    def base(self) -> NDArray[np.float64]:
        """World position of the scenario frame's origin plus the shift, (3,) [m]."""
        return np.asarray(self.origin, float) + np.asarray(self.shift, float)

    def frame_state(self, t: float, base: ArrayLike | None = None):
        """World position [m] and velocity [m/s] of the obstacle frame at ``t`` [s]."""
        if self.motion is not None:
            pos, vel = self.motion(t)
            return np.asarray(pos, float).reshape(3), np.asarray(vel, float).reshape(3)
        return self._path_state(t, base)

    def _path_state(self, t: float | NDArray[np.float64], base: ArrayLike | None):
        """The built-in path's frame position and velocity at ``t`` (a time or an array)."""
        off, vel = obstacle_path(self.path, t, self.velocity, self.amplitude, self.period,
                                 self.phase)  # fmt: skip
        return (self.base() if base is None else np.asarray(base, float)) + off, vel

    def frame_table(self, times: ArrayLike, base: ArrayLike | None = None):
        """:meth:`frame_state` at many times: positions and velocities, (N, 3) each."""
        times = np.asarray(times, dtype=float).reshape(-1)
        if self.motion is None:
            return self._path_state(times, base)
        states = [self.frame_state(float(t), base) for t in times]
        pos = np.array([p for p, _ in states]).reshape(len(times), 3)
        return pos, np.array([v for _, v in states]).reshape(len(times), 3)
