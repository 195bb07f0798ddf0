"""Obstacles in the frames of a model's geoms and bodies (:class:`ObstacleFrame`), and the
resolution of the names a caller gives (:func:`resolve_obstacles`)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from neuroavoid.errors import (
    GeometryError,
    ParameterError,
    UnknownNameError,
    name_to_id,
    refuse_foreign,
)
from neuroavoid.geometry.polytope import Polytope
from neuroavoid.geometry.shapes import geom_exact, geom_polytope, vertices_polytope

__all__ = ["ObstacleFrame", "OBSTACLE_KINDS", "geom_frame", "resolve_obstacles"]


@dataclass(frozen=True)
class ObstacleFrame:
    """A convex obstacle in the frame of a geom or body of the model: a polytope, or (geom
    frames only) an exact sphere or capsule centred at the frame's origin, a capsule's axis
    along the frame's z axis (MuJoCo's convention).

    ``shape`` is ``polytope`` (the GPNN works on ``polytope``), ``sphere`` or ``capsule`` (the
    GPNN projects onto the exact shape of ``size`` = (radius, half length) [m]; ``polytope``
    then is the circumscribed polytope, kept for inspection only).
    """

    name: str
    kind: str  # "geom" or "body"
    id: int
    polytope: Polytope
    approximation_error: float = 0.0  # [m] circumscribed polytope of a curved geom
    shape: str = "polytope"
    size: tuple[float, float] = (0.0, 0.0)  # sphere or capsule: radius, half length [m]

    @refuse_foreign("ObstacleFrame")
    def __post_init__(self) -> None:
        if self.shape not in OBSTACLE_KINDS:
            raise ParameterError(
                f"obstacle shape must be one of {OBSTACLE_KINDS}, got {self.shape!r}"
            )
        if self.shape != "polytope" and self.kind != "geom":
            raise ParameterError(f"an exact {self.shape} obstacle lives in a geom frame")
        where = f"obstacle frame {self.name!r}"
        if self.kind not in FRAME_KINDS:
            raise ParameterError(f"{where}: kind must be one of {FRAME_KINDS}, got {self.kind!r}")
        if isinstance(self.id, bool) or not isinstance(self.id, int | np.integer) or self.id < 0:
            raise ParameterError(
                f"{where}: id must be a {self.kind} id of the model (an int >= 0), got "
                f"{self.id!r}; build frames with geom_frame() or pass names to Controller"
            )
        if not isinstance(self.polytope, Polytope):
            raise ParameterError(
                f"{where}: polytope must be a neuroavoid Polytope, got {type(self.polytope)}"
            )
        size = np.asarray(self.size, dtype=float)
        if size.shape != (2,) or not np.all(np.isfinite(size)) or np.any(size < 0):
            raise ParameterError(
                f"{where}: size must be (radius, half length), two finite numbers >= 0 [m], "
                f"got {self.size!r}"
            )
        if self.exact and not size[0] > 0:
            raise ParameterError(f"{where}: an exact {self.shape} needs a radius > 0 m")
        if not (np.isfinite(self.approximation_error) and self.approximation_error >= 0):
            raise ParameterError(
                f"{where}: approximation_error must be a finite length >= 0 [m], got "
                f"{self.approximation_error!r}"
            )

    def check_model(self, model: mujoco.MjModel) -> None:
        """Refuse a frame whose geom or body id is not in ``model`` (the compiled tick reads
        that geom's or body's pose from ``MjData``)."""
        count = model.ngeom if self.kind == "geom" else model.nbody
        if self.id >= count:
            raise ParameterError(
                f"obstacle frame {self.name!r}: {self.kind} id {self.id} is not in the model "
                f"(it has {count} {self.kind}s, ids 0..{count - 1}); build frames with "
                "geom_frame(model, ...) of this model or pass names to Controller"
            )

    @property
    def exact(self) -> bool:
        """True for a sphere or capsule handled exactly."""
        return self.shape != "polytope"

    def bounding_ball(self) -> tuple[NDArray[np.float64], float]:
        """A ball containing the obstacle (the broad phase's): centre in the frame, radius [m]."""
        if self.exact:
            return np.zeros(3), float(self.size[0] + self.size[1])
        v = self.polytope.vertex_array()
        centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
        return centre, float(np.linalg.norm(v - centre, axis=1).max())


OBSTACLE_KINDS = ("polytope", "sphere", "capsule")
#: The frames an obstacle can live in.
FRAME_KINDS = ("geom", "body")


def geom_frame(
    model: mujoco.MjModel, geom: int, name: str, max_error: float, exact: bool = True
) -> ObstacleFrame:
    """The obstacle of a geom: a sphere or capsule exactly (with ``exact``), any other convex
    geom as its polytope (circumscribed within ``max_error`` [m] when curved)."""
    shape = geom_exact(model, geom) if exact else None
    if shape is not None:
        # The circumscribed polytope only for inspection: a coarse one is enough.
        poly = geom_polytope(model, geom, max(max_error, 0.2 * shape.radius)).polytope
        return ObstacleFrame(
            name, "geom", int(geom), poly, 0.0, shape.kind, (shape.radius, shape.half_length)
        )
    poly_shape = geom_polytope(model, geom, max_error)
    return ObstacleFrame(name, "geom", int(geom), poly_shape.polytope, poly_shape.error)


def resolve_obstacles(
    model: mujoco.MjModel, obstacles, max_error: float, exact: bool = True
) -> list[ObstacleFrame]:
    """Obstacles given as geom names, body names (each of its geoms) or ``(body, vertices)``
    (the hull of the vertices; a hull of many facets reduced within ``max_error`` as a mesh's
    is: :func:`neuroavoid.geometry.shapes.vertices_polytope`); sphere and capsule geoms
    exactly unless ``exact`` is False."""
    out: list[ObstacleFrame] = []
    for item in obstacles:
        if isinstance(item, ObstacleFrame):
            item.check_model(model)
            out.append(item)
            continue
        if isinstance(item, tuple) and len(item) == 2:
            body, vertices = item
            bid = name_to_id(model, mujoco.mjtObj.mjOBJ_BODY, str(body))
            if bid < 0:
                names = [model.body(i).name for i in range(model.nbody)]
                raise UnknownNameError("obstacle body", str(body), names)
            shape = vertices_polytope(vertices, max_error)
            out.append(ObstacleFrame(str(body), "body", int(bid), shape.polytope, shape.error))
            continue
        if not isinstance(item, str):
            raise ParameterError(
                f"an obstacle is a geom or body name or (body, vertices); got {item!r}"
            )
        g = name_to_id(model, mujoco.mjtObj.mjOBJ_GEOM, item)
        if g >= 0:
            out.append(geom_frame(model, int(g), item, max_error, exact))
            continue
        b = name_to_id(model, mujoco.mjtObj.mjOBJ_BODY, item)
        if b < 0:
            names = [model.geom(i).name for i in range(model.ngeom) if model.geom(i).name]
            names += [model.body(i).name for i in range(model.nbody) if model.body(i).name]
            raise UnknownNameError("obstacle geom or body", item, names)
        geoms = [i for i in range(model.ngeom) if int(model.geom_bodyid[i]) == b]
        if not geoms:
            raise GeometryError(f"obstacle body {item!r} has no geoms; give a geom or vertices")
        for i in geoms:
            out.append(geom_frame(model, i, f"{item}/{model.geom(i).name or i}", max_error, exact))
    return out
