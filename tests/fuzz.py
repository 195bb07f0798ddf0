"""Generated malformed scenarios: seeded mutations of the bundled files (for tests/test_fuzz.py
and ``python tests/fuzz.py N``).

Each case starts from a bundled scenario, parsed, and applies one to three mutations chosen at
random: a key deleted, a value replaced by one of another type or out of range (strings,
NaN, infinities, huge and tiny numbers, empty and wrong-length lists, tables), an unknown key,
a table turned into a value, an obstacle duplicated or renamed after a model body, a mesh
file that is not a mesh; then the file is written back as TOML and, sometimes, damaged as text
(truncated, random bytes inserted).  Written without the package's own code so that a bug in
the schema cannot hide in the generator.
"""

from __future__ import annotations

import json
import math
import random
import sys
import tomllib
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BASES = ["pa10-crossing", "pa10-three", "panda-crossing", "iiwa14-hold"]
BAD_VALUES: list[Any] = [
    "text", "", "0.05", "true", "false", -1, 0, 1, 2**62, -(2**62), 1e308, -1e308, 1e-300,
    math.nan, math.inf, -math.inf, True, False, [], [1.0], [1.0, 2.0], [0.0, 0.0, 0.0, 0.0, 0.0],
    [[1.0, 2.0, 3.0]], ["a", "b"], {}, {"x": 1}, "../../etc/passwd", "ü" * 3, "x" * 500,
    [math.nan, 0.0, 0.0], [1e308, 1e308, 1e308], [-1.0], [[0, 0, 0]] * 4,
    0.5, 1e6, -0.001, 1e-9, 1e20, 1e-300,
]  # fmt: skip
NAMES = ["world", "link1", "upper_arm", "forearm", "tetrahedron", "floor", "base"]


def _leaves(node: Any, path: tuple = ()) -> list[tuple]:
    """Paths (tuples of keys and indices) of every value in the parsed file."""
    out = [path] if path else []
    if isinstance(node, dict):
        for key, value in node.items():
            out += _leaves(value, (*path, key))
    elif isinstance(node, list) and all(isinstance(v, dict) for v in node):
        for i, value in enumerate(node):
            out += _leaves(value, (*path, i))
    return out


def _get(node: Any, path: tuple) -> Any:
    for key in path:
        node = node[key]
    return node


def _tables(node: Any, path: tuple = ()) -> list[tuple]:
    out = [path] if isinstance(node, dict) else []
    if isinstance(node, dict):
        for key, value in node.items():
            if isinstance(value, dict):
                out += _tables(value, (*path, key))
            elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
                for i, v in enumerate(value):
                    out += _tables(v, (*path, key, i))
    return out


def mutate(raw: dict[str, Any], rng: random.Random, folder: Path) -> dict[str, Any]:
    """One random mutation of ``raw`` (in place; returned)."""
    kind = rng.choice(["delete", "value", "value", "value", "unknown", "scalar-table",
                       "duplicate", "rename", "mesh", "shape"])  # fmt: skip
    leaves = _leaves(raw)
    if kind == "delete" and leaves:
        path = rng.choice(leaves)
        del _get(raw, path[:-1])[path[-1]]
    elif kind == "value" and leaves:
        path = rng.choice(leaves)
        _get(raw, path[:-1])[path[-1]] = rng.choice(BAD_VALUES)
    elif kind == "unknown":
        table = _get(raw, rng.choice(_tables(raw)))
        table[rng.choice(["dd2", "Name", "durration", "kind2", "x"])] = rng.choice(BAD_VALUES)
    elif kind == "scalar-table":
        key = rng.choice(["arm", "task", "controller", "physics", "obstacles"])
        raw[key] = rng.choice(BAD_VALUES)
    elif kind in ("duplicate", "rename", "mesh", "shape"):
        obstacles = raw.get("obstacles")
        tables = (
            [ob for ob in obstacles if isinstance(ob, dict)] if isinstance(obstacles, list) else []
        )
        if not tables:
            return raw
        ob = rng.choice(tables)
        if kind == "duplicate":
            obstacles.append(dict(ob))
        elif kind == "rename":
            ob["name"] = rng.choice(NAMES)
        elif kind == "mesh":
            mesh = folder / f"m{rng.randrange(10**6)}.obj"
            mesh.write_bytes(rng.choice([b"", b"not a mesh\n", rng.randbytes(300),
                                         b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"]))  # fmt: skip
            for key in ("vertices", "size", "geom"):
                ob.pop(key, None)
            ob.update(shape="mesh", mesh=mesh.name)
        else:
            ob["shape"] = rng.choice(["box", "sphere", "capsule", "cylinder", "ellipsoid",
                                      "hull", "geom", "mesh", "cone"])  # fmt: skip
    return raw


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def dumps(raw: dict[str, Any]) -> str:
    """A parsed scenario (tables, arrays of tables, values) back as TOML text."""
    lines: list[str] = []

    def table(node: dict[str, Any], prefix: str) -> None:
        subs = []
        for key, v in node.items():
            if isinstance(v, dict) and v:
                subs.append(("table", key, v))
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                subs.append(("array", key, v))
            else:
                lines.append(f"{json.dumps(key)} = {_value(v)}")
        for kind, key, v in subs:
            name = f"{prefix}{json.dumps(key)}"
            if kind == "table":
                lines.append(f"\n[{name}]")
                table(v, name + ".")
            else:
                for entry in v:
                    lines.append(f"\n[[{name}]]")
                    table(entry, name + ".")

    table(raw, "")
    return "\n".join(lines) + "\n"


def case(seed: int, folder: Path) -> Path:
    """Write generated bad scenario number ``seed`` into ``folder``; returns its path."""
    rng = random.Random(seed)
    base = rng.choice(BASES)
    source = ROOT / "scenarios" / f"{base}.toml"
    raw = tomllib.loads(source.read_text())
    arm = raw.get("arm", {})
    model = arm.get("model", "")
    if model and not model.startswith("package:") and not Path(model).is_absolute():
        arm["model"] = str(ROOT / "models" / model)  # the copy lives elsewhere
    for _ in range(rng.randint(1, 3)):
        mutate(raw, rng, folder)
    text = dumps(raw).encode()
    damage = rng.random()
    if damage < 0.08:
        text = text[: rng.randrange(len(text) + 1)]
    elif damage < 0.14:
        at = rng.randrange(len(text) + 1)
        text = text[:at] + rng.randbytes(rng.randint(1, 8)) + text[at:]
    path = folder / f"case{seed}.toml"
    path.write_bytes(text)
    return path


if __name__ == "__main__":  # python tests/fuzz.py N: write N cases into ./fuzz-cases
    out = Path("fuzz-cases")
    out.mkdir(exist_ok=True)
    for seed in range(int(sys.argv[1]) if len(sys.argv) > 1 else 10):
        print(case(seed, out))
