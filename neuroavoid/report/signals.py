"""Signals during a command: SIGTERM handled like Ctrl-C, SIGINT and SIGTERM deferred while
outputs are written, and the exit code that reports them (130, 143)."""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator

__all__ = ["Terminated", "SIGNALS", "on_terminate", "signals_deferred", "signals_raising",
           "exit_code", "show_warning"]  # fmt: skip


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: the run stops between chunks and keeps its ticks."""


SIGNALS: list[int] = []  # signals received during this command


def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings as one line each, like the errors (no source file and line)."""
    print(f"neuroavoid: warning: {message} [{category.__name__}]", file=file or sys.stderr)


def on_terminate(signum, frame) -> None:
    SIGNALS.append(signum)
    raise Terminated()


@contextlib.contextmanager
def _handled(on_int, on_term) -> Iterator[None]:
    """SIGINT and SIGTERM handled by ``on_int`` and ``on_term`` inside the block, the previous
    handlers back after it (handlers can be set in the main thread only: elsewhere, as is)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, on_int)
    signal.signal(signal.SIGTERM, on_term)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _record(signum, frame) -> None:
    SIGNALS.append(signum)


def _on_interrupt(signum, frame) -> None:
    SIGNALS.append(signum)
    raise KeyboardInterrupt()


def signals_deferred() -> contextlib.AbstractContextManager[None]:
    """While outputs are written, SIGINT and SIGTERM are recorded, not raised: the save
    finishes (each file is written to a temporary name and renamed), then the command exits
    with the signal's code."""
    return _handled(_record, _record)


def signals_raising() -> contextlib.AbstractContextManager[None]:
    """Inside :func:`signals_deferred`: SIGINT and SIGTERM raise again (KeyboardInterrupt,
    :class:`Terminated`; both recorded), for work that stops on them and keeps the rest (the
    video)."""
    return _handled(_on_interrupt, on_terminate)


def exit_code(interrupted: bool) -> int:
    """130 after Ctrl-C, 143 after SIGTERM (128 + the signal), 0 otherwise."""
    if signal.SIGTERM in SIGNALS:
        return 128 + int(signal.SIGTERM)
    return 128 + int(signal.SIGINT) if interrupted or SIGNALS else 0
