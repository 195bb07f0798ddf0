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
def signals_deferred() -> Iterator[None]:
    """While outputs are written, SIGINT and SIGTERM are recorded, not raised: the save
    finishes (each file is written to a temporary name and renamed), then the command exits
    with the signal's code."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig in previous:
        signal.signal(sig, lambda signum, frame: SIGNALS.append(signum))
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _on_interrupt(signum, frame) -> None:
    SIGNALS.append(signum)
    raise KeyboardInterrupt()


@contextlib.contextmanager
def signals_raising() -> Iterator[None]:
    """Inside :func:`signals_deferred`: SIGINT and SIGTERM raise again (KeyboardInterrupt,
    :class:`Terminated`; both recorded), for work that stops on them and keeps the rest (the
    video)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, _on_interrupt)
    signal.signal(signal.SIGTERM, on_terminate)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def exit_code(interrupted: bool) -> int:
    """130 after Ctrl-C, 143 after SIGTERM (128 + the signal), 0 otherwise."""
    if signal.SIGTERM in SIGNALS:
        return 128 + int(signal.SIGTERM)
    return 128 + int(signal.SIGINT) if interrupted or SIGNALS else 0
