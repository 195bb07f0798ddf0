"""Command line: ``neuroavoid run | compare | view | check | campaign | ...``: argument parsing
(:mod:`neuroavoid.cli.parser`) and the commands, which call the package and print
(:mod:`neuroavoid.cli.commands`).  :func:`main` is the ``neuroavoid`` entry point."""

from __future__ import annotations

import signal
import sys
import threading
import warnings
from collections.abc import Sequence

from neuroavoid.cli.parser import build_parser
from neuroavoid.errors import NeuroavoidError
from neuroavoid.report.signals import SIGNALS, exit_code, on_terminate, show_warning

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command (``argv``: the arguments after ``neuroavoid``; default ``sys.argv``);
    returns its exit code (2 for a refused input, 130/143 after Ctrl-C/SIGTERM)."""
    parser = build_parser()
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
    finally:
        warnings.showwarning = shown
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
