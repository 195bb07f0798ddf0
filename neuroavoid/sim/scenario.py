"""Scenarios as TOML data: scene, initial pose, end-effector task, obstacles, parameters."""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.arm.adapter import LinkSpec
from neuroavoid.arm.models import PACKAGE_PREFIX, package_model_path
from neuroavoid.arm.pa10 import MODEL_DIR, _bundled_dir
from neuroavoid.control.config import ControllerConfig
from neuroavoid.errors import NeuroavoidError, ParameterError
from neuroavoid.sim import schema
from neuroavoid.sim.obstacles import OBSTACLE_SHAPES, ObstacleSpec
from neuroavoid.sim.paths import obstacle_path, paper_circle

__all__ = [
    "SCENARIO_DIR",
    "ObstacleSpec",
    "Scenario",
    "list_scenarios",
    "load_scenario",
    "scenario_from_text",
    "paper_circle",
    "obstacle_path",
    "OBSTACLE_SHAPES",
]

#: Folder of the bundled scenarios (inside the installed package, or the repository's top-level
#: ``scenarios/`` in a checkout or editable install).
SCENARIO_DIR = _bundled_dir("scenarios")
PATHS = schema.PATHS
TASKS = schema.TASKS
#: The longest duration a scenario may have [s]; memory usually limits a run before this
#: (neuroavoid.sim.runner.check_memory).
MAX_DURATION_S = 1e6
#: The most physics steps per control period.
MAX_SUBSTEPS = 10_000


@dataclass(frozen=True)
class Scenario:
    """Everything a run needs.  Built by :func:`load_scenario` or directly."""

    name: str
    description: str = ""
    model: Any = "pa10/scene.xml"  # MJCF path (see model_path) or a mujoco.MjSpec
    preset: str = "pa10"
    keyframe: str | None = None  # None: "home" for the PA10 preset, none for "auto"
    ee: str = ""
    initial_q: tuple[float, ...] = ()
    # preset "auto": "geoms" (a piece per collision geom), "capsules" (a fitted capsule per
    # body) or given link specs; None: prepare_arm's default
    links: tuple[LinkSpec, ...] | str | None = None
    exclude_geoms: tuple[str, ...] = ()  # preset "auto": collision geoms left out of the fit
    duration: float = 10.0
    task: str = "paper-circle"
    radius: float = 0.2
    obstacles: tuple[ObstacleSpec, ...] = ()
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    timestep: float = 1e-3
    obstacle_collides: bool = True
    source: str = ""
    points: tuple[tuple[float, float, float, float], ...] = ()
    # task = "callback": t -> (r, rdot[, R, omega]), a function of time only (tabulated before
    # the run by the fused loop).
    trajectory: Callable[[float], tuple] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ParameterError(f"duration must be > 0 s, got {self.duration}")
        if self.duration > MAX_DURATION_S:
            raise ParameterError(
                f"duration = {self.duration:g} s is above the limit of {MAX_DURATION_S:g} s "
                "(about 11.6 days of simulated time); split the run into shorter ones"
            )
        if self.duration < self.controller.control_period:
            raise ParameterError(
                f"duration = {self.duration:g} s is shorter than one control period "
                f"({self.controller.control_period:g} s): the run would have no tick; give a "
                "longer duration"
            )
        names = [ob.name for ob in self.obstacles]
        for i, name in enumerate(names):
            if not isinstance(name, str) or not name.strip():
                raise ParameterError(f"obstacle #{i + 1} needs a name (a non-empty string)")
            if name in names[:i]:
                raise ParameterError(
                    f"two obstacles are named {name!r}; give each obstacle its own name"
                )
            if name == "world":
                raise ParameterError(
                    "an obstacle cannot be named 'world' (MuJoCo's world body); rename it"
                )
        if self.task not in TASKS:
            raise ParameterError(f"unknown task {self.task!r}; choose one of {TASKS}")
        if (self.task == "callback") != (self.trajectory is not None):
            raise ParameterError(
                f"task 'callback' and trajectory=<callable> go together (got task {self.task!r})"
            )
        if self.task == "points":
            _check_points(self.points, self.duration)
        if not (np.isfinite(self.timestep) and self.timestep > 0):
            raise ParameterError(f"physics timestep must be > 0 s, got {self.timestep}")
        period = self.controller.control_period
        ratio = period / self.timestep
        if ratio > MAX_SUBSTEPS:
            raise ParameterError(
                f"control period {period:g} s is {ratio:.3g} physics steps of {self.timestep:g} s;"
                f" at most {MAX_SUBSTEPS} are allowed per control period: raise the physics "
                "timestep or shorten control_period"
            )
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            fix = max(1, round(ratio)) * self.timestep
            raise ParameterError(
                f"control period {period:g} s must be a whole multiple of the physics timestep "
                f"{self.timestep:g} s (e.g. control_period = {fix:g})"
            )
        ticks = self.duration / self.controller.control_period
        if abs(ticks - round(ticks)) > 1e-6 + 1e-9 * ticks:
            raise ParameterError(
                f"duration = {self.duration:g} s is not a whole number of control periods "
                f"({self.controller.control_period:g} s: {ticks:.4g} ticks); give "
                f"{math.floor(ticks) * self.controller.control_period:g} s or "
                f"{math.ceil(ticks) * self.controller.control_period:g} s"
            )

    @property
    def model_path(self) -> Path:
        """The MJCF file: absolute, next to the scenario file, ``package:NAME/relative`` inside an
        installed Python package, or relative to the bundled ``models/``."""
        if self.model.startswith(PACKAGE_PREFIX):
            return package_model_path(self.model, f"scenario {self.name!r}")
        path = Path(self.model)
        if path.is_absolute():
            return path
        if self.source:
            local = Path(self.source).parent / path
            if local.exists():
                return local
        return MODEL_DIR / path

    @property
    def start_keyframe(self) -> str:
        """The keyframe the run starts from: ``keyframe``, or by default ``home`` for the PA10
        preset and none (``""``: the model's qpos0) for ``auto``."""
        if self.keyframe is not None:
            return self.keyframe
        return "home" if self.preset == "pa10" else ""

    def reference(self, r0: ArrayLike) -> Callable[[float], tuple]:
        """The end-effector task as ``t -> (position, velocity)`` [m, m/s], or
        ``(position, velocity, R, omega)`` when the task gives an orientation.

        ``paper-circle``: the paper's circle from the start ``r0``; ``points``: a clamped cubic
        spline (at rest at both ends) through ``[t, dx, dy, dz]`` offsets from ``r0``;
        ``callback``: the user's ``trajectory(t)`` in world coordinates.
        """
        if self.task == "callback":
            if self.trajectory is None:  # __post_init__ pairs task "callback" with a trajectory
                raise ParameterError("task 'callback' and trajectory=<callable> go together")
            return self.trajectory
        return self._builtin_reference(r0)

    def _builtin_reference(
        self, r0: ArrayLike
    ) -> Callable[[float | NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """The ``paper-circle`` or ``points`` task as ``t -> (position, velocity)``; ``t`` may be
        an array of times (results (..., 3))."""
        r0 = np.asarray(r0, dtype=float).copy()
        if self.task == "points":
            from scipy.interpolate import CubicSpline

            pts = np.asarray(self.points, dtype=float)
            spline = CubicSpline(pts[:, 0], pts[:, 1:], bc_type="clamped")
            deriv = spline.derivative()
            return lambda t: (r0 + spline(t), deriv(t))
        return lambda t: paper_circle(t, r0, self.radius)

    def reference_table(self, r0: ArrayLike, times: ArrayLike):
        """:meth:`reference` at many times: ``(positions, velocities, R or None, omega or
        None)`` with a leading axis N (the built-in tasks in one call, a callback per time)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        if self.task != "callback":
            pos, vel = self._builtin_reference(r0)(times)
            return np.asarray(pos, float), np.asarray(vel, float), None, None
        reference = self.reference(r0)
        values = [reference(float(t)) for t in times]
        pos = np.array([v[0] for v in values], dtype=float).reshape(len(times), 3)
        vel = np.array([v[1] for v in values], dtype=float).reshape(len(times), 3)
        if values and len(values[0]) == 4:
            R = np.array([np.asarray(v[2], float).ravel() for v in values]).reshape(-1, 3, 3)
            omega = np.array([v[3] for v in values], dtype=float).reshape(len(times), 3)
            return pos, vel, R, omega
        return pos, vel, None, None

    def with_method(self, method: str) -> Scenario:
        return dataclasses.replace(
            self, controller=dataclasses.replace(self.controller, method=method)
        )


def _check_points(points, duration: float) -> None:
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 4 or len(pts) < 2 or not np.all(np.isfinite(pts)):
        raise ParameterError(
            "task points must be >= 2 rows [t, dx, dy, dz] of finite numbers (offsets [m] from "
            f"the end effector's start), got shape {pts.shape}"
        )
    if pts[0, 0] != 0 or np.any(np.diff(pts[:, 0]) <= 0):
        raise ParameterError(
            f"task point times must start at 0 and increase, got {pts[:, 0].tolist()}"
        )
    if np.linalg.norm(pts[0, 1:]) > 1e-9:
        raise ParameterError(
            f"the first task point is the start: its offset must be [0, 0, 0], got "
            f"{pts[0, 1:].tolist()}"
        )
    if pts[-1, 0] < duration - 1e-9:
        raise ParameterError(
            f"task points end at t = {pts[-1, 0]:g} s but the scenario lasts {duration:g} s; add "
            "a last point or shorten duration"
        )


def list_scenarios() -> list[Path]:
    return sorted(SCENARIO_DIR.glob("*.toml"))


def _link(entry: dict[str, Any]) -> LinkSpec:
    """One checked ``[[arm.links]]`` table: name, body, start, end (site or body names, or
    [x, y, z] points in ``body``'s frame [m]; no end: a sphere around start), radius [m]."""
    body = entry["body"]

    def end(value):
        return value if isinstance(value, str) else (body, value)

    second = end(entry["end"]) if "end" in entry else None
    return LinkSpec(entry["name"], end(entry["start"]), second, entry["radius"], body)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a bundled scenario by name (``neuroavoid list``) or a TOML file by path."""
    if not isinstance(name_or_path, str | os.PathLike):
        raise ParameterError(
            f"load_scenario needs a bundled scenario's name or a .toml path, got {name_or_path!r}"
        )
    path = Path(name_or_path)
    if not path.suffix:
        path = SCENARIO_DIR / f"{name_or_path}.toml"
        if not path.exists():
            names = [p.stem for p in list_scenarios()]
            bundled = names or f"none found in {str(SCENARIO_DIR)!r}"
            raise NeuroavoidError(
                f"unknown scenario {str(name_or_path)!r}; bundled scenarios: {bundled} "
                "(or give the path of a .toml file)"
            )
    if not path.exists():
        raise NeuroavoidError(f"scenario file {str(path)!r} does not exist")
    if path.is_dir():
        raise NeuroavoidError(f"scenario {str(path)!r} is a folder; give a .toml file")
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise NeuroavoidError(
            f"{path}: not UTF-8 text (byte {data[exc.start]:#04x} at offset {exc.start}); "
            "save the scenario as UTF-8"
        ) from exc
    return scenario_from_text(text, path)


def scenario_from_text(text: str, path: str | Path) -> Scenario:
    """A scenario from its TOML text; ``path``: where it was read (for the messages, and the
    folder a relative model path is looked up in first).  What a campaign's workers load: the
    text travels with the task, so they need not see the submitting machine's files."""
    path = Path(path)
    try:
        parsed = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise NeuroavoidError(f"{path}: not valid TOML: {exc}") from exc
    if not parsed:
        raise NeuroavoidError(
            f"{path} is empty (no keys); a scenario needs at least its obstacles or task (see "
            f"{SCENARIO_DIR / 'pa10-crossing.toml'} for the format)"
        )
    raw = schema.check(parsed, str(path))  # types, lengths, ranges, unknown keys
    try:
        return _from_checked(raw, path)
    except ParameterError as exc:  # the dataclasses' own checks: add the file
        raise ParameterError(f"{path}: {exc}") from exc


def _from_checked(raw: dict[str, Any], path: Path) -> Scenario:
    obstacles = []
    for i, ob in enumerate(raw.get("obstacles", [])):
        ob = dict(ob)
        if ob.get("mesh") and not Path(ob["mesh"]).is_absolute():
            ob["mesh"] = str(path.parent / ob["mesh"])
        ob.setdefault("name", f"obstacle{i}")
        obstacles.append(ObstacleSpec(**ob))
    try:
        controller = ControllerConfig(**raw.get("controller", {}))
    except ParameterError as exc:
        raise ParameterError(f"[controller] {exc}") from exc
    # Only the keys the file gives: every default is the dataclass's own (one place).
    given: dict[str, Any] = {"name": raw.get("name", path.stem)}
    for table, key, attr in _FILE_KEYS:
        value = (raw if table is None else raw.get(table, {})).get(key, _ABSENT)
        if value is not _ABSENT:
            given[attr] = value
    if isinstance(given.get("links"), list):
        given["links"] = tuple(_link(entry) for entry in given["links"])
    return Scenario(**given, obstacles=tuple(obstacles), controller=controller, source=str(path))


_ABSENT = object()
#: Where each Scenario field is read from in a scenario file: (table or None, key, field).
_FILE_KEYS = (
    (None, "description", "description"),
    ("arm", "model", "model"),
    ("arm", "preset", "preset"),
    ("arm", "keyframe", "keyframe"),
    ("arm", "ee", "ee"),
    ("arm", "initial_q", "initial_q"),
    ("arm", "links", "links"),
    ("arm", "exclude_geoms", "exclude_geoms"),
    (None, "duration", "duration"),
    ("task", "kind", "task"),
    ("task", "radius", "radius"),
    ("task", "points", "points"),
    ("physics", "timestep", "timestep"),
    ("physics", "obstacle_collides", "obstacle_collides"),
)


def scenario_defaults() -> dict[str, str]:
    """What each scenario-file key defaults to when the file leaves it out (by key path, as
    ``neuroavoid check --schema`` prints them): the dataclasses' own defaults."""

    def default(cls, name: str) -> Any:
        f = next(f for f in dataclasses.fields(cls) if f.name == name)
        if f.default is not dataclasses.MISSING:
            return f.default
        return f.default_factory() if f.default_factory is not dataclasses.MISSING else _ABSENT

    def toml(value: Any) -> str:
        if isinstance(value, bool):
            return str(value).lower()
        if isinstance(value, str):
            return f'"{value}"'
        if isinstance(value, tuple | list):
            return f"[{', '.join(toml(v) for v in value)}]"
        return repr(value)

    out = {"name": "the file's name without .toml"}
    for table, key, attr in _FILE_KEYS:
        out[f"{table}.{key}" if table else key] = toml(default(Scenario, attr))
    out["arm.keyframe"] = '"home" with preset "pa10", none (the model\'s qpos0) with "auto"'
    out["arm.links"] = '"geoms" (a piece per collision geom of each moving body)'
    for f in dataclasses.fields(ControllerConfig):
        out[f"controller.{f.name}"] = toml(default(ControllerConfig, f.name))
    for f in dataclasses.fields(ObstacleSpec):
        value = default(ObstacleSpec, f.name)
        if value is not _ABSENT:
            out[f"obstacles.{f.name}"] = toml(value)
    out["obstacles.name"] = '"obstacle<i>" (its index in the file)'
    return out
