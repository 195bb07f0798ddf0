"""Scenarios as TOML data: scene, initial pose, end-effector task, obstacles, parameters."""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from neuroavoid.controller import ControllerConfig
from neuroavoid.errors import NeuroavoidError, ParameterError
from neuroavoid.pa10 import MODEL_DIR

__all__ = [
    "SCENARIO_DIR",
    "ObstacleSpec",
    "Scenario",
    "list_scenarios",
    "load_scenario",
    "paper_circle",
    "obstacle_path",
]

#: Folder of the bundled scenarios.
SCENARIO_DIR = MODEL_DIR.parent / "scenarios"
PATHS = ("paper-half-circle", "static", "line")
TASKS = ("paper-circle",)


def paper_circle(t: float, r0: NDArray[np.float64], radius: float = 0.2):
    """The paper's end-effector circle: position and velocity at ``t`` [s] from start ``r0``.

    ``x = x0 - R + R cos(phi)``, ``y = y0 + R sin(phi) cos(pi/6)``,
    ``z = z0 + R sin(phi) sin(pi/6)`` with ``phi = 2 pi sin^2(pi t / 20)``: one full circle in
    10 s, at rest at both ends.
    """
    s, c = np.sin(np.pi * t / 20), np.cos(np.pi * t / 20)
    phi = 2 * np.pi * s**2
    dphi = 2 * np.pi * 2 * s * c * np.pi / 20
    a, b = np.cos(np.pi / 6), np.sin(np.pi / 6)
    pos = r0 + radius * np.array([np.cos(phi) - 1.0, np.sin(phi) * a, np.sin(phi) * b])
    vel = radius * dphi * np.array([-np.sin(phi), np.cos(phi) * a, np.cos(phi) * b])
    return pos, vel


def obstacle_path(kind: str, t: float, velocity=(0.0, 0.0, 0.0)):
    """Offset [m] and velocity [m/s] of an obstacle path at ``t`` [s].

    ``paper-half-circle``: the paper's 0.3 m half circle in 10 s; ``static``; ``line``: constant
    ``velocity`` [m/s].
    """
    if kind == "static":
        return np.zeros(3), np.zeros(3)
    if kind == "line":
        v = np.asarray(velocity, dtype=float)
        return v * t, v.copy()
    w = np.pi * t / 10.0
    pos = np.array([-0.3 * np.sin(w), -0.3 + 0.3 * np.cos(w), 0.0])
    vel = 0.3 * np.pi / 10.0 * np.array([-np.cos(w), -np.sin(w), 0.0])
    return pos, vel


@dataclass(frozen=True)
class ObstacleSpec:
    """A convex obstacle: vertices in the scenario frame, the frame's origin and a path."""

    name: str
    vertices: tuple[tuple[float, float, float], ...]
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    shift: tuple[float, float, float] = (0.0, 0.0, 0.0)
    path: str = "paper-half-circle"
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        verts = np.asarray(self.vertices, dtype=float)
        if verts.ndim != 2 or verts.shape[1] != 3 or len(verts) < 4:
            raise ParameterError(
                f"obstacle {self.name!r}: vertices must be a list of >= 4 [x, y, z] points, "
                f"got shape {verts.shape}"
            )
        if self.path not in PATHS:
            raise ParameterError(
                f"obstacle {self.name!r}: unknown path {self.path!r}; choose one of {PATHS}"
            )

    def base(self) -> NDArray[np.float64]:
        """World position of the scenario frame's origin plus the shift, (3,) [m]."""
        return np.asarray(self.origin, float) + np.asarray(self.shift, float)


@dataclass(frozen=True)
class Scenario:
    """Everything a run needs.  Built by :func:`load_scenario` or directly."""

    name: str
    description: str = ""
    model: str = "pa10/scene.xml"
    preset: str = "pa10"
    keyframe: str = "home"
    ee: str = ""
    initial_q: tuple[float, ...] = ()
    duration: float = 10.0
    task: str = "paper-circle"
    radius: float = 0.2
    obstacles: tuple[ObstacleSpec, ...] = ()
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    timestep: float = 1e-3
    obstacle_collides: bool = True
    source: str = ""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ParameterError(f"duration must be > 0 s, got {self.duration}")
        if self.task not in TASKS:
            raise ParameterError(f"unknown task {self.task!r}; choose one of {TASKS}")
        if not (np.isfinite(self.timestep) and self.timestep > 0):
            raise ParameterError(f"physics timestep must be > 0 s, got {self.timestep}")
        period = self.controller.control_period
        ratio = period / self.timestep
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            fix = max(1, round(ratio)) * self.timestep
            raise ParameterError(
                f"control period {period:g} s must be a whole multiple of the physics timestep "
                f"{self.timestep:g} s (e.g. control_period = {fix:g})"
            )

    @property
    def model_path(self) -> Path:
        """The MJCF file: absolute, next to the scenario file, ``package:NAME/relative`` inside an
        installed Python package, or relative to the bundled ``models/``."""
        if self.model.startswith("package:"):
            import importlib.util

            package, _, relative = self.model[len("package:") :].partition("/")
            found = importlib.util.find_spec(package)
            if found is None or not found.submodule_search_locations:
                raise NeuroavoidError(
                    f"scenario {self.name!r} needs the Python package {package!r} for its model "
                    f"({self.model}); install it (make setup installs the bundled examples' ones)"
                )
            return Path(list(found.submodule_search_locations)[0]) / relative
        path = Path(self.model)
        if path.is_absolute():
            return path
        if self.source:
            local = Path(self.source).parent / path
            if local.exists():
                return local
        return MODEL_DIR / path

    def with_method(self, method: str) -> Scenario:
        return dataclasses.replace(
            self, controller=dataclasses.replace(self.controller, method=method)
        )


def list_scenarios() -> list[Path]:
    return sorted(SCENARIO_DIR.glob("*.toml"))


def _check_keys(table: dict[str, Any], valid: set[str], where: str) -> None:
    unknown = sorted(set(table) - valid)
    if unknown:
        raise NeuroavoidError(f"unknown keys {unknown} in {where}; valid keys: {sorted(valid)}")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a bundled scenario by name (``neuroavoid list``) or a TOML file by path."""
    path = Path(name_or_path)
    if not path.suffix:
        path = SCENARIO_DIR / f"{name_or_path}.toml"
        if not path.exists():
            names = [p.stem for p in list_scenarios()]
            raise NeuroavoidError(
                f"unknown scenario {str(name_or_path)!r}; bundled scenarios: {names} "
                "(or give the path of a .toml file)"
            )
    if not path.exists():
        raise NeuroavoidError(f"scenario file {str(path)!r} does not exist")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise NeuroavoidError(f"{path}: not valid TOML: {exc}") from exc
    top = {"name", "description", "duration", "arm", "task", "obstacles", "controller", "physics"}
    _check_keys(raw, top, str(path))
    arm = raw.get("arm", {})
    _check_keys(arm, {"model", "preset", "keyframe", "ee", "initial_q"}, f"{path} [arm]")
    task = raw.get("task", {})
    _check_keys(task, {"kind", "radius"}, f"{path} [task]")
    physics = raw.get("physics", {})
    _check_keys(physics, {"timestep", "obstacle_collides"}, f"{path} [physics]")
    ctrl_fields = {f.name for f in dataclasses.fields(ControllerConfig)}
    ctrl = raw.get("controller", {})
    _check_keys(ctrl, ctrl_fields, f"{path} [controller]")
    obstacles = []
    for i, ob in enumerate(raw.get("obstacles", [])):
        keys = {"name", "vertices", "origin", "shift", "path", "velocity"}
        _check_keys(ob, keys, f"{path} [[obstacles]]")
        obstacles.append(
            ObstacleSpec(
                name=ob.get("name", f"obstacle{i}"),
                vertices=tuple(tuple(map(float, v)) for v in ob["vertices"]),
                origin=tuple(map(float, ob.get("origin", (0, 0, 0)))),
                shift=tuple(map(float, ob.get("shift", (0, 0, 0)))),
                path=ob.get("path", "paper-half-circle"),
                velocity=tuple(map(float, ob.get("velocity", (0, 0, 0)))),
            )
        )
    return Scenario(
        name=raw.get("name", path.stem),
        description=raw.get("description", ""),
        model=arm.get("model", "pa10/scene.xml"),
        preset=arm.get("preset", "pa10"),
        keyframe=arm.get("keyframe", "home" if arm.get("preset", "pa10") == "pa10" else ""),
        ee=arm.get("ee", ""),
        initial_q=tuple(map(float, arm.get("initial_q", ()))),
        duration=float(raw.get("duration", 10.0)),
        task=task.get("kind", "paper-circle"),
        radius=float(task.get("radius", 0.2)),
        obstacles=tuple(obstacles),
        controller=ControllerConfig(**ctrl),
        timestep=float(physics.get("timestep", 1e-3)),
        obstacle_collides=bool(physics.get("obstacle_collides", True)),
        source=str(path),
    )
