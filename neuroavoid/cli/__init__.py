"""Command line: ``neuroavoid run | compare | view | check | campaign | ...``: argument parsing
(:mod:`neuroavoid.cli.parser`) and the commands, which call the package and print
(:mod:`neuroavoid.cli.commands`).  :func:`main` is the ``neuroavoid`` entry point."""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import sys
import threading
import warnings
from collections.abc import Sequence

from neuroavoid.errors import NeuroavoidError, check_gl_backend
from neuroavoid.report.signals import SIGNALS, exit_code, on_terminate, show_warning

__all__ = ["main"]


def _from_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` was raised because of a KeyboardInterrupt (its cause or context)."""
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return True
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return False


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command (``argv``: the arguments after ``neuroavoid``; default ``sys.argv``);
    returns its exit code (2 for a refused input, 130/143 after Ctrl-C/SIGTERM).  MuJoCo and
    the commands load here, after ``MUJOCO_GL`` was checked and with Ctrl-C handled."""
    try:
        check_gl_backend()
        from neuroavoid.cli.parser import build_parser

        parser = build_parser()
    except NeuroavoidError as exc:
        print(f"neuroavoid: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ImportError) as exc:
        # MuJoCo's bindings turn a Ctrl-C during their own import into an ImportError
        if not isinstance(exc, KeyboardInterrupt) and not _from_interrupt(exc):
            raise
        print("neuroavoid: interrupted while loading; nothing was run", file=sys.stderr)
        return exit_code(True)
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for the report's command line
    SIGNALS.clear()
    shown, warnings.showwarning = warnings.showwarning, show_warning
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, on_terminate) if main_thread else None
    try:
        return int(args.func(args))
    except NeuroavoidError as exc:
        print(f"neuroavoid: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # during setup, before the run's own loop could keep ticks
        print("neuroavoid: interrupted before the run started; nothing was written",
              file=sys.stderr)  # fmt: skip
        return exit_code(True)
    except BrokenPipeError:  # the reader of stdout went away (`neuroavoid list | head`)
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a shell reports a command whose pipe closed
    except OSError as exc:  # the file system refused: a full disk, a path below a file, ...
        where = f" {exc.filename!r}" if exc.filename else ""
        fix = "choose another path"
        if exc.errno == errno.ENOSPC:
            fix = "free space on its disk or " + fix
        print(f"neuroavoid: error: cannot use{where}: {exc.strerror or exc}; {fix}",
              file=sys.stderr)  # fmt: skip
        return 2
    finally:
        warnings.showwarning = shown
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
