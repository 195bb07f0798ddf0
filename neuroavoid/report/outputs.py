"""Output folders: checked before a run, never emptied of anything neuroavoid did not write.

A run writes its files and then a manifest (:data:`MANIFEST`) listing them.  ``--force`` lets
a run write into a folder only if everything in it is listed in such a manifest, and then
removes exactly those files, after the new run has finished (a run that fails, or a scenario
that is refused, leaves the previous results as they were).
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from neuroavoid.errors import NeuroavoidError

try:
    import fcntl
except ImportError:  # not POSIX: no lock (the other checks still apply)
    fcntl = None  # type: ignore[assignment]

__all__ = ["MANIFEST", "LOCK", "check_out", "clear_previous", "holds_complete_run", "locked",
           "write_manifest", "atomic_path", "refuse_special"]  # fmt: skip

MANIFEST = ".neuroavoid-run.json"
#: Held (flock) by the command writing into a folder; released when it ends, however it ends.
LOCK = ".neuroavoid-lock"


@contextlib.contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold the output folder for one command: a second command writing there at the same time
    is refused (instead of mixing its files with the first's).  The folder is created if
    needed (and removed again if the command leaves it empty)."""
    out = Path(out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    if fcntl is None:
        yield
        return
    path = out / LOCK
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
        os.close(fd)
        raise NeuroavoidError(
            f"output folder {str(out)!r} is in use by another neuroavoid command (pid "
            f"{holder}); wait for it to finish or choose another --out"
        ) from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, str(os.getpid()).encode(), 0)
    try:
        yield
    finally:
        path.unlink(missing_ok=True)
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
        if created and out.is_dir() and not any(out.iterdir()):
            out.rmdir()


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
    return sorted(
        str(p.relative_to(out))
        for p in out.rglob("*")
        if (p.is_file() or p.is_symlink()) and p.name != LOCK
    )


def check_out(out: Path, force: bool) -> None:
    """Refuse an output folder that a run could not or must not write, before the run."""
    try:
        out.lstat()
    except FileNotFoundError:
        pass
    except OSError as exc:  # e.g. a name too long for the file system
        raise NeuroavoidError(
            f"--out {_short(out)} cannot be used: {exc.strerror or exc}; choose another folder"
        ) from exc
    if out.is_symlink():
        raise NeuroavoidError(f"--out {str(out)!r} is a symbolic link; give a real folder")
    if out.exists() and not out.is_dir():
        raise NeuroavoidError(f"--out {str(out)!r} is a file, not a folder; choose a folder")
    _probe_writable(out)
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


def _short(out: Path) -> str:
    text = str(out)
    return repr(text) if len(text) <= 100 else repr(text[:100]) + "..."


def _probe_writable(out: Path) -> None:
    """Create ``out`` (and missing parents) and a file in it, then remove what was made: a
    folder that cannot be written (read-only, a name too long, not a folder) is refused now,
    not after the simulation."""
    created: list[Path] = []
    try:
        for folder in [*reversed(out.parents), out]:
            if not folder.exists():
                folder.mkdir()
                created.append(folder)
        fd, name = tempfile.mkstemp(dir=out, prefix=".neuroavoid-probe-")
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise NeuroavoidError(
            f"--out {_short(out)} cannot be written: {exc.strerror or exc}; choose another folder"
        ) from exc
    finally:
        for folder in reversed(created):
            with contextlib.suppress(OSError):
                folder.rmdir()


def holds_complete_run(out: Path) -> bool:
    """Whether ``out`` holds a previous run that ran to its end (its manifest lists
    ``metrics.json``, written last, and that says it was not interrupted)."""
    listed = _listed(out)
    if not listed or "metrics.json" not in listed:
        return False
    try:
        return json.loads((out / "metrics.json").read_text()).get("interrupted") is False
    except (OSError, ValueError, AttributeError):
        return False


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
    names = sorted(
        {str(Path(f).relative_to(out)) for f in files if Path(f).is_file() and Path(f).name != LOCK}
    )
    with atomic_path(out / MANIFEST) as tmp:
        tmp.write_text(json.dumps({"files": names}, indent=1) + "\n")


def refuse_special(path: Path) -> None:
    """Refuse to write over anything but a plain file: a device (``/dev/full``), a folder, a
    link or a pipe would be replaced by the renamed file, not written into."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError:
        return  # the write itself reports what is wrong with the path
    if not stat.S_ISREG(mode):
        kind = (
            "a symbolic link"
            if stat.S_ISLNK(mode)
            else ("a folder" if stat.S_ISDIR(mode) else "a device or special file")
        )
        raise NeuroavoidError(
            f"{str(path)!r} is {kind}, not a plain file: neuroavoid writes plain files only "
            "(and would replace it); give the name of a file"
        )


class atomic_path:
    """``with atomic_path(path) as tmp:`` write ``tmp`` (a unique name beside ``path``), which
    replaces ``path`` when the block ends without an error (and is removed otherwise)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def __enter__(self) -> Path:
        refuse_special(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(
            dir=self.path.parent, prefix=f".{self.path.stem}.", suffix=self.path.suffix
        )
        os.close(fd)
        # mkstemp makes 0600: give the file the mode a plain open() would (0666 less the
        # umask), as the figures and the video get.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(name, 0o666 & ~umask)
        self.tmp = Path(name)
        return self.tmp

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None:
            os.replace(self.tmp, self.path)
        else:
            self.tmp.unlink(missing_ok=True)
