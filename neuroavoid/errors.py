"""The exceptions of neuroavoid: one base class, messages that name the value and the fix."""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "NeuroavoidError",
    "UnknownNameError",
    "GeometryError",
    "ParameterError",
    "ThresholdInsideLinkWarning",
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
