"""Output folders: checked before a run, never emptied of anything neuroavoid did not write.

A run writes its files and then a manifest (:data:`MANIFEST`) listing them.  ``--force`` lets
a run write into a folder only if everything in it is listed in such a manifest, and then
removes exactly those files, after the new run has finished (a run that fails, or a scenario
that is refused, leaves the previous results as they were).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from neuroavoid.errors import NeuroavoidError

__all__ = ["MANIFEST", "check_out", "clear_previous", "write_manifest", "atomic_path"]

MANIFEST = ".neuroavoid-run.json"


def _listed(out: Path) -> set[str] | None:
    path = out / MANIFEST
    if not path.is_file():
        return None
    try:
        files = json.loads(path.read_text())["files"]
    except (ValueError, KeyError, TypeError, OSError):
        return None
    return {str(f) for f in files}


def _contents(out: Path) -> list[str]:
    return sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file() or p.is_symlink())


def check_out(out: Path, force: bool) -> None:
    """Refuse an output folder that a run could not or must not write, before the run."""
    if out.is_symlink():
        raise NeuroavoidError(f"--out {str(out)!r} is a symbolic link; give a real folder")
    if out.exists() and not out.is_dir():
        raise NeuroavoidError(f"--out {str(out)!r} is a file, not a folder; choose a folder")
    existing = out if out.exists() else next((p for p in out.parents if p.exists()), Path("."))
    if not os.access(existing, os.W_OK | os.X_OK):
        raise NeuroavoidError(f"--out {str(out)!r}: {str(existing)!r} is not writable")
    if not out.exists():
        return
    contents = _contents(out)
    if not contents:
        return
    if not force:
        raise NeuroavoidError(
            f"output folder {str(out)!r} is not empty; pass --force to replace a previous "
            "run's outputs there, or choose another --out"
        )
    listed = _listed(out)
    if listed is None:
        raise NeuroavoidError(
            f"output folder {str(out)!r} was not written by neuroavoid (no {MANIFEST}): "
            "--force only replaces a previous run's outputs; choose an empty or new --out"
        )
    foreign = [f for f in contents if f != MANIFEST and f not in listed]
    if foreign:
        raise NeuroavoidError(
            f"output folder {str(out)!r} holds files no neuroavoid run wrote ({foreign[:3]}"
            f"{' ...' if len(foreign) > 3 else ''}); --force would not remove them, and the "
            "new outputs would mix with them: move them or choose another --out"
        )


def clear_previous(out: Path) -> None:
    """Remove the files a previous run listed in its manifest (and folders left empty)."""
    listed = _listed(out)
    if not listed:
        return
    root = out.resolve()
    for name in sorted(listed, reverse=True):
        path = out / name
        # Only plain files inside the folder itself (a listed "../x", an absolute name or a
        # path through a symlink to elsewhere is left alone; a symlink is removed, not its target).
        if path.is_symlink():
            if root in path.parent.resolve().parents or path.parent.resolve() == root:
                path.unlink()
        elif path.is_file() and root in path.resolve().parents:
            path.unlink()
    for folder in sorted((p for p in out.rglob("*") if p.is_dir()), reverse=True):
        if not any(folder.iterdir()):
            folder.rmdir()
    (out / MANIFEST).unlink(missing_ok=True)


def write_manifest(out: Path, files: Iterable[Path]) -> None:
    """List the run's files (relative to ``out``) in the manifest."""
    names = sorted({str(Path(f).relative_to(out)) for f in files if Path(f).is_file()})
    with atomic_path(out / MANIFEST) as tmp:
        tmp.write_text(json.dumps({"files": names}, indent=1) + "\n")


class atomic_path:
    """``with atomic_path(path) as tmp:`` write ``tmp`` (a unique name beside ``path``), which
    replaces ``path`` when the block ends without an error (and is removed otherwise)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def __enter__(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(
            dir=self.path.parent, prefix=f".{self.path.stem}.", suffix=self.path.suffix
        )
        os.close(fd)
        self.tmp = Path(name)
        return self.tmp

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None:
            os.replace(self.tmp, self.path)
        else:
            self.tmp.unlink(missing_ok=True)
