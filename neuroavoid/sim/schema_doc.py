"""The scenario format as text (``neuroavoid check --schema``): one line per key, its type,
and what a key left out defaults to or that it is required."""

from __future__ import annotations

from neuroavoid.sim.schema import SCENARIO, Table, Tables

__all__ = ["describe"]


def describe(defaults: dict[str, str] | None = None) -> str:
    """The schema as text: one line per key (``neuroavoid check --schema``), with what a key
    left out defaults to (``defaults``, by key path) or that it is required."""
    defaults = defaults or {}
    lines = [
        "A relative arm.model is looked up next to the scenario file, then in the bundled "
        "models/; package:NAME/PATH is inside an installed Python package."
    ]

    def walk(table: Table, prefix: str) -> None:
        for key, spec in table.keys.items():
            path = f"{prefix}{key}"
            if isinstance(spec, Table):
                lines.append(f"[{path}]")
                walk(spec, f"{path}.")
            elif isinstance(spec, Tables):
                if spec.texts:
                    lines.append(f"  {path}: {spec.describe()}{_note(table, key, defaults, path)}")
                lines.append(f"[[{path}]]")
                walk(spec.table, f"{path}.")
            else:
                lines.append(f"  {path}: {spec.describe()}{_note(table, key, defaults, path)}")

    walk(SCENARIO, "")
    return "\n".join(lines)


def _note(table: Table, key: str, defaults: dict[str, str], path: str) -> str:
    if key in table.required:
        return " (required)"
    found = defaults.get(path)
    return f" (default: {found})" if found else ""
