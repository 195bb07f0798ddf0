"""The scenario file format: one schema, checked before anything is built.

Every key of every table of a scenario TOML is declared here with its type, length and range.
:func:`check` walks a parsed file against :data:`SCENARIO` and raises a
:class:`~neuroavoid.errors.ParameterError` that names the file, the table, the key, the value
and what was expected, e.g.::

    s.toml [physics] obstacle_collides = 'false': expected true or false (a TOML boolean,
    not a string)

The validators are a few small dataclasses of this module rather than a schema library: the
format is small, its messages are part of the interface (``docs/errors.md``), and every check
must also hold for the Python API, which validates in ``ControllerConfig``, ``ObstacleSpec`` and
``Scenario`` with the same words.  Checks that need the model (names, joint ranges, reach) are
made by :func:`neuroavoid.sim.runner.build_simulation`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from neuroavoid.control.config import _BOOLS, _PAIRS, _TEXT, ControllerConfig
from neuroavoid.errors import ParameterError

__all__ = ["SCENARIO", "check"]

PRESETS = ("pa10", "auto")
TASKS = ("paper-circle", "points", "callback")
PATHS = ("paper-half-circle", "static", "line", "oscillate", "callback")
SHAPES = ("hull", "mesh", "geom", "box", "sphere", "capsule", "cylinder", "ellipsoid")


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _fail(where: str, value: Any, expected: str) -> None:
    raise ParameterError(f"{where} = {_show(value)}: expected {expected}")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@dataclass(frozen=True)
class Number:
    """A finite TOML number (integer or float), optionally ``> gt`` or ``>= ge``."""

    gt: float | None = None
    ge: float | None = None
    unit: str = ""
    inf_ok: bool = False  # +inf accepted (max_joint_accel = inf: no limit)

    def describe(self) -> str:
        text = "a number" + (" (inf: no limit)" if self.inf_ok else "")
        if self.gt is not None:
            text += f" > {self.gt:g}"
        if self.ge is not None:
            text += f" >= {self.ge:g}"
        return text + (f" [{self.unit}]" if self.unit else "")

    def check(self, value: Any, where: str) -> float:
        if isinstance(value, str):
            _fail(where, value, self.describe() + " (a TOML number, not a string)")
        if not _is_number(value) or not (math.isfinite(value) or (self.inf_ok and value > 0)):
            _fail(where, value, "a finite " + self.describe().removeprefix("a "))
        if (self.gt is not None and not value > self.gt) or (
            self.ge is not None and not value >= self.ge
        ):
            _fail(where, value, self.describe())
        return float(value)


@dataclass(frozen=True)
class Accel:
    """``max_joint_accel``: a number (inf: none) or one per joint (counted at the build)."""

    def describe(self) -> str:
        return "a number > 0 (inf: no limit) or a list of them, one per joint [rad/s^2]"

    def check(self, value: Any, where: str) -> float | tuple[float, ...]:
        one = Number(gt=0, unit="rad/s^2", inf_ok=True)
        if value == []:
            _fail(where, value, self.describe())
        if isinstance(value, list):
            return tuple(one.check(v, f"{where}[{k}]") for k, v in enumerate(value))
        return one.check(value, where)


@dataclass(frozen=True)
class Bool:
    def describe(self) -> str:
        return "true or false"

    def check(self, value: Any, where: str) -> bool:
        if not isinstance(value, bool):
            hint = " (a TOML boolean, not a string)" if isinstance(value, str) else ""
            _fail(where, value, self.describe() + hint)
        return bool(value)


@dataclass(frozen=True)
class Text:
    """A string, one of ``choices`` when given, non-empty when ``nonempty``."""

    choices: tuple[str, ...] = ()
    nonempty: bool = False

    def describe(self) -> str:
        if self.choices:
            return "one of " + ", ".join(f'"{c}"' for c in self.choices)
        return "a non-empty string" if self.nonempty else "a string"

    def check(self, value: Any, where: str) -> str:
        if not isinstance(value, str):
            _fail(where, value, self.describe())
        if (self.choices and value not in self.choices) or (self.nonempty and not value.strip()):
            _fail(where, value, self.describe())
        return str(value)


@dataclass(frozen=True)
class Numbers:
    """A list of finite numbers: exactly ``count`` of them, or at least ``min_count``."""

    count: int | None = None
    min_count: int = 0
    gt: float | None = None
    unit: str = ""

    def describe(self) -> str:
        many = f"{self.count}" if self.count is not None else f"at least {self.min_count}"
        sign = f" > {self.gt:g}" if self.gt is not None else ""
        unit = f" [{self.unit}]" if self.unit else ""
        return f"a list of {many} finite numbers{sign}{unit}"

    def check(self, value: Any, where: str) -> tuple[float, ...]:
        if not isinstance(value, list):
            _fail(where, value, self.describe())
        if self.count is not None and len(value) != self.count:
            _fail(where, value, f"{self.describe()} (got {len(value)})")
        if len(value) < self.min_count:
            _fail(where, value, f"{self.describe()} (got {len(value)})")
        for i, x in enumerate(value):
            if not _is_number(x) or not math.isfinite(x):
                _fail(f"{where}[{i}]", x, "a finite number")
            if self.gt is not None and not x > self.gt:
                _fail(f"{where}[{i}]", x, f"a number > {self.gt:g}")
        return tuple(float(x) for x in value)


@dataclass(frozen=True)
class Rows:
    """A list of rows, each a list of ``width`` finite numbers."""

    width: int
    min_rows: int = 0
    meaning: str = ""

    def describe(self) -> str:
        what = f" ({self.meaning})" if self.meaning else ""
        least = f"at least {self.min_rows} " if self.min_rows else ""
        return f"a list of {least}rows of {self.width} numbers{what}"

    def check(self, value: Any, where: str) -> tuple[tuple[float, ...], ...]:
        if not isinstance(value, list) or len(value) < self.min_rows:
            _fail(where, value, self.describe())
        row = Numbers(count=self.width)
        return tuple(row.check(r, f"{where}[{i}]") for i, r in enumerate(value))


@dataclass(frozen=True)
class Names:
    def describe(self) -> str:
        return "a list of names (strings)"

    def check(self, value: Any, where: str) -> tuple[str, ...]:
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            _fail(where, value, self.describe())
        return tuple(value)


@dataclass(frozen=True)
class Pairs:
    """A list of [name, name] pairs of two different non-empty names (link pairs)."""

    def describe(self) -> str:
        return 'a list of [link, link] pairs of two different link names, e.g. [["hand", "base"]]'

    def check(self, value: Any, where: str) -> tuple[tuple[str, str], ...]:
        if not isinstance(value, list):
            _fail(where, value, self.describe())
        for i, pair in enumerate(value):
            if (
                not isinstance(pair, list)
                or len(pair) != 2
                or not all(isinstance(v, str) and v for v in pair)
                or pair[0] == pair[1]
            ):
                _fail(f"{where}[{i}]", pair, "[link, link]: two different link names")
        return tuple((str(a), str(b)) for a, b in value)


@dataclass(frozen=True)
class Either:
    """A name (string) or a point of 3 numbers."""

    def describe(self) -> str:
        return "a site or body name, or [x, y, z] in the body's frame [m]"

    def check(self, value: Any, where: str) -> str | tuple[float, ...]:
        if isinstance(value, str) and value:
            return value
        if isinstance(value, list):
            return Numbers(count=3).check(value, where)
        _fail(where, value, self.describe())
        raise AssertionError  # unreachable: _fail raises


@dataclass(frozen=True)
class Table:
    """A TOML table with the given keys (all optional unless in ``required``)."""

    keys: dict[str, Any]
    required: tuple[str, ...] = ()
    name: str = ""

    def describe(self) -> str:
        return f"a table ([{self.name}]) with keys {sorted(self.keys)}"

    def check(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            _fail(where, value, self.describe())
        unknown = sorted(set(value) - set(self.keys))
        if unknown:
            raise ParameterError(
                f"unknown keys {unknown} in {where}{_did_you_mean(unknown, self.keys)}; valid "
                f"keys: {sorted(self.keys)}"
            )
        missing = [k for k in self.required if k not in value]
        if missing:
            raise ParameterError(f"{where}: missing {missing} (required: {list(self.required)})")
        file = where.rsplit(" [", 1)[0]
        return {
            k: self.keys[k].check(
                v,
                f"{file} [[{self.keys[k].table.name}]]"
                if isinstance(self.keys[k], Tables)
                else f"{where} {k}",
            )
            for k, v in value.items()
        }


@dataclass(frozen=True)
class Tables:
    """An array of tables (``[[name]]``), each checked against ``table``."""

    table: Table
    label: str = field(default="name")
    texts: tuple[str, ...] = ()  # or one of these words

    def describe(self) -> str:
        words = " or ".join(repr(t) for t in self.texts)
        return f"{words + ', or ' if words else ''}an array of tables [[{self.table.name}]]"

    def check(self, value: Any, where: str) -> list[dict[str, Any]] | str:
        if isinstance(value, str) and value in self.texts:
            return value
        if not isinstance(value, list) or not all(isinstance(t, dict) for t in value):
            _fail(where, value, self.describe())
        out = []
        for i, entry in enumerate(value):
            label = entry.get(self.label)
            tag = f"{label!r}" if isinstance(label, str) else f"#{i + 1}"
            out.append(self.table.check(entry, f"{where} {tag}"))
        return out


def _controller_keys() -> dict[str, Any]:
    keys: dict[str, Any] = {}
    for f in fields(ControllerConfig):
        if f.name in _TEXT:
            keys[f.name] = Text(_TEXT[f.name])
        elif f.name in _BOOLS:
            keys[f.name] = Bool()
        elif f.name in _PAIRS:
            keys[f.name] = Pairs()
        elif f.name == "max_joint_accel":
            keys[f.name] = Accel()
        else:  # ranges: ControllerConfig's own checks, with the same words for the Python API
            keys[f.name] = Number()
    return keys


_POINT = Numbers(count=3, unit="m")
#: ``[arm] links`` as a word: the arm's own collision geoms, or one fitted capsule per body.
LINK_PIECES = ("geoms", "capsules")
LINK = Table(
    {
        "name": Text(nonempty=True),
        "body": Text(nonempty=True),
        "start": Either(),
        "end": Either(),
        "radius": Number(ge=0, unit="m"),
    },
    required=("name", "body", "start", "radius"),  # no end: a sphere around start
    name="arm.links",
)
OBSTACLE = Table(
    {
        "name": Text(nonempty=True),
        "vertices": Rows(3, min_rows=4, meaning="[x, y, z] points in the obstacle frame [m]"),
        "origin": _POINT,
        "shift": _POINT,
        "path": Text(PATHS[:-1]),  # "callback" needs a Python function: API only
        "velocity": Numbers(count=3, unit="m/s"),
        "amplitude": Numbers(count=3, unit="m"),  # path "oscillate"
        "period": Number(gt=0, unit="s"),
        "phase": Numbers(count=3, unit="rad"),
        "shape": Text(SHAPES),
        "size": Numbers(min_count=1, gt=0, unit="m"),
        "mesh": Text(nonempty=True),
        "geom": Text(nonempty=True),
        "quat": Numbers(count=4),
        "max_error": Number(gt=0, unit="m"),
    },
    name="obstacles",
)
#: The whole scenario file.
SCENARIO = Table(
    {
        "name": Text(nonempty=True),
        "description": Text(),
        "duration": Number(gt=0, unit="s"),
        "arm": Table(
            {
                "model": Text(nonempty=True),
                "preset": Text(PRESETS),
                "keyframe": Text(),
                "ee": Text(),
                "initial_q": Numbers(min_count=1, unit="rad or m"),
                "links": Tables(LINK, texts=LINK_PIECES),
                "exclude_geoms": Names(),
            },
            name="arm",
        ),
        "task": Table(
            {
                "kind": Text(TASKS[:-1]),  # "callback": API only
                "radius": Number(gt=0, unit="m"),
                "points": Rows(4, min_rows=2, meaning="[t, dx, dy, dz]"),
            },
            name="task",
        ),
        "obstacles": Tables(OBSTACLE),
        "controller": Table(_controller_keys(), name="controller"),
        "physics": Table(
            {"timestep": Number(gt=0, unit="s"), "obstacle_collides": Bool()}, name="physics"
        ),
    }
)


def _did_you_mean(unknown: list[str], keys) -> str:
    """`` (did you mean 'duration'?)`` for the unknown keys close to a valid one, else ''."""
    import difflib

    close = {k: difflib.get_close_matches(k, list(keys), n=1, cutoff=0.75) for k in unknown}
    hints = [f"{m[0]!r} for {k!r}" for k, m in close.items() if m]
    return f" (did you mean {', '.join(hints)}?)" if hints else ""


def _where(file: str, table: str) -> str:
    return f"{file} [{table}]" if table else file


def check(raw: dict[str, Any], file: str) -> dict[str, Any]:
    """``raw`` (a parsed scenario file) checked against :data:`SCENARIO`, values converted
    (floats, tuples); raises :class:`ParameterError` at the first mismatch."""
    out = {}
    unknown = sorted(set(raw) - set(SCENARIO.keys))
    if unknown:
        raise ParameterError(
            f"unknown keys {unknown} in {file}{_did_you_mean(unknown, SCENARIO.keys)}; valid "
            f"keys: {sorted(SCENARIO.keys)}"
        )
    for key, value in raw.items():
        spec = SCENARIO.keys[key]
        if isinstance(spec, Table | Tables):
            label = f"[[{key}]]" if isinstance(spec, Tables) else f"[{key}]"
            if isinstance(spec, Table) and not isinstance(value, dict):
                _fail(f"{file} {key}", value, f"a table [{key}]")
            out[key] = spec.check(value, f"{file} {label}")
        else:
            out[key] = spec.check(value, f"{file} {key}")
    return out
