"""The exceptions of neuroavoid: one base class, messages that name the value and the fix."""

from __future__ import annotations

import functools
import os
import platform
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

__all__ = [
    "NeuroavoidError",
    "UnknownNameError",
    "GeometryError",
    "ParameterError",
    "ThresholdInsideLinkWarning",
    "refuse_foreign",
    "name_to_id",
    "check_gl_backend",
]


class NeuroavoidError(ValueError):
    """Base class of every error raised by neuroavoid on bad input."""


class UnknownNameError(NeuroavoidError):
    """A joint, site, body or geom name that the model does not have."""

    def __init__(self, kind: str, name: str, valid: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.valid = sorted(v for v in valid if v)
        super().__init__(
            f"{kind} {name!r} does not exist in the model. Available {kind} names: {self.valid}"
        )


class GeometryError(NeuroavoidError):
    """Geometry that cannot be used: a degenerate obstacle or link, NaN coordinates."""


class ParameterError(NeuroavoidError):
    """A parameter outside its valid range (d2 <= d1, eps <= 0, l > h, ...)."""


class ThresholdInsideLinkWarning(UserWarning):
    """Under ``distance = "segment"``, the inner threshold d1 is smaller than a link's radius:
    an obstacle reaches the link's surface before the escape rows hold it at d1."""


_F = TypeVar("_F", bound=Callable[..., Any])

#: What a bad argument makes numpy, MuJoCo or Python raise deep inside a call.
_FOREIGN = (TypeError, ValueError, AttributeError, IndexError, KeyError, OverflowError,
            ArithmeticError)  # fmt: skip


def refuse_foreign(call: str) -> Callable[[_F], _F]:
    """Decorator for the public entry points: an argument that makes the call fail inside
    numpy, MuJoCo or Python (a wrong type or shape the checks did not foresee) becomes a
    :class:`ParameterError` naming ``call`` and the cause, so that callers catch one kind of
    error (a ``numpy.linalg.LinAlgError`` is a ValueError)."""

    def wrap(fn: _F) -> _F:
        @functools.wraps(fn)
        def checked(*args: Any, **kwargs: Any) -> Any:
            try:
                return fn(*args, **kwargs)
            except NeuroavoidError:
                raise
            except _FOREIGN as exc:
                raise ParameterError(
                    f"{call}: an argument could not be used ({type(exc).__name__}: {exc}); "
                    f"check each argument's type and shape against help({call})"
                ) from exc

        return checked  # type: ignore[return-value]

    return wrap


def name_to_id(model: Any, objtype: Any, name: Any, what: str = "name") -> int:
    """``mujoco.mj_name2id`` for a name a caller gave: anything but a string is refused first
    (MuJoCo 4.2 crashes the process on ``None``).  -1 when the model has no such object."""
    import mujoco

    if not isinstance(name, str):
        raise ParameterError(f"{what} must be a string (a name in the model), got {name!r}")
    return int(mujoco.mj_name2id(model, objtype, name))


def check_gl_backend() -> None:
    """Refuse a ``MUJOCO_GL`` that MuJoCo's Python bindings would refuse at import (they raise
    there, before any command could say why), naming the values this platform accepts."""
    raw = os.environ.get("MUJOCO_GL", "")
    switches = ("", "disable", "disabled", "off", "false", "0", "enable", "enabled", "on",
                "true", "1")  # fmt: skip
    native = {"Linux": ("glx", "egl", "osmesa"), "Windows": ("wgl",), "Darwin": ("cgl",)}
    backends = ("glfw", *native.get(platform.system(), ()))
    if raw.lower().strip() not in (*switches, *backends):
        raise NeuroavoidError(
            f"MUJOCO_GL={raw!r} is not a backend MuJoCo accepts ({', '.join(backends)}, or "
            "disable); unset it (neuroavoid then renders with egl) or set one of those"
        )
