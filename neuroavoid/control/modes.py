"""The controller's modes and a tick's statuses, defined once.

Each is a text enum (:class:`enum.StrEnum`: a member is its string, ``Status.OK == "ok"``,
``f"{Status.OK}" == "ok"``) for the configuration and the public results, and an integer enum
(:class:`enum.IntEnum`) of the codes the compiled core uses, member for member by name.  The
codes are checked against the core's constants (``NA_METHOD_*``, ``NA_READ_*``,
``NA_STATUS_*`` of ``_base.h``) when :mod:`neuroavoid.control.core` loads it.
"""

from __future__ import annotations

from enum import IntEnum, StrEnum

__all__ = [
    "Method",
    "MethodCode",
    "Reading",
    "ReadingCode",
    "Status",
    "StatusCode",
    "C_CODES",
]


class MethodCode(IntEnum):
    """The core's ``method`` (``NA_METHOD_*``)."""

    SMOOTH = 0
    HARD = 1
    NONE = 2


class Method(StrEnum):
    """``ControllerConfig.method``: ``smooth`` (the paper), ``hard-threshold`` (reference [3])
    or ``none`` (no escape rows)."""

    SMOOTH = "smooth"
    HARD = "hard-threshold"
    NONE = "none"

    @property
    def code(self) -> MethodCode:
        return MethodCode[self.name]


class ReadingCode(IntEnum):
    """The core's ``reading`` (``NA_READ_*``)."""

    SELF = 0
    MEASURED = 1
    NOMINAL = 2


class Reading(StrEnum):
    """``ControllerConfig.reading``: how the escape bound ``b_hat`` is read."""

    SELF = "self"
    MEASURED = "measured"
    NOMINAL = "nominal"

    @property
    def code(self) -> ReadingCode:
        return ReadingCode[self.name]


class StatusCode(IntEnum):
    """A tick's status as the core returns and run() logs it (``log["status"]``)."""

    OK = 0
    LAGGING = 1
    INFEASIBLE = 2
    UNSAFE = 3


class Status(StrEnum):
    """A tick's status (``StepResult.status``): ``ok`` (the network's command, within
    ``idnn_tol`` of the exact solution of (8)), ``lagging`` (farther: the exact one was sent),
    ``infeasible`` ((8) has no solution, certified: the safe fallback) or ``unsafe`` (not even
    the escape rows could be kept).  Without escape rows (``method = "none"``, or no pair
    near) ``infeasible`` says the task alone is out of the velocity box: faster than the joint
    speed limits allow, or against a joint-limit margin; the command is then the task's least
    squares inside the box."""

    OK = "ok"
    LAGGING = "lagging"
    INFEASIBLE = "infeasible"
    UNSAFE = "unsafe"

    @property
    def code(self) -> StatusCode:
        return StatusCode[self.name]

    @classmethod
    def of(cls, code: int) -> Status:
        """The status of a core's code."""
        try:
            return _STATUS_OF[code]
        except (KeyError, TypeError):
            return cls[StatusCode(code).name]  # (raises: not a status code)


_STATUS_OF = {int(code): Status[code.name] for code in StatusCode}

#: Each code enum with the prefix of its constants in the core (``METHOD_SMOOTH``, ...).
C_CODES: dict[str, type[IntEnum]] = {"METHOD": MethodCode, "READ": ReadingCode,
                                     "STATUS": StatusCode}  # fmt: skip

for _text, _codes in ((Method, MethodCode), (Reading, ReadingCode), (Status, StatusCode)):
    if [m.name for m in _text] != [c.name for c in _codes]:  # pragma: no cover
        raise ImportError(f"{_text.__name__} and {_codes.__name__} do not match member by name")
