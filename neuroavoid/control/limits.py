"""Limits of the controller's settings that are more than a number: the joints' acceleration
limits and the IDNN's step budget (pure Python: ``neuroavoid.control.config`` imports it)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any

from neuroavoid.errors import ParameterError

__all__ = ["MAX_IDNN_EXTRA", "accel_limits", "check_accel", "check_max_steps"]

#: The most Euler steps one tick's IDNN may take (the core's MAX_IDNN_EXTRA): a bound on a
#: tick's cost whatever ``idnn_max_steps`` a caller passes.
MAX_IDNN_EXTRA = 100_000


def check_max_steps(value: object, name: str = "idnn_max_steps") -> int:
    """``value`` as a whole number of Euler steps in ``[0, MAX_IDNN_EXTRA]``."""
    fix = (
        f"give a whole number from 0 to {MAX_IDNN_EXTRA} (0: the network's one control "
        "period, as the paper's)"
    )
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a whole number of Euler steps, got {value!r}; {fix}")
    if isinstance(value, numbers.Integral):
        ok, whole = 0 <= int(value) <= MAX_IDNN_EXTRA, int(value)
    else:
        x = float(value)
        ok = math.isfinite(x) and x.is_integer() and 0 <= x <= MAX_IDNN_EXTRA
        whole = int(x) if ok else 0
    if not ok:
        raise ParameterError(f"{name} must be a whole number of Euler steps, got {value!r}; {fix}")
    return whole


def check_accel(value: object) -> float | tuple[float, ...]:
    """``max_joint_accel``: a number > 0 (inf: no limit), or a non-empty list of them (one per
    joint); a list becomes a tuple of floats."""
    if hasattr(value, "tolist") and not isinstance(value, numbers.Real):  # a numpy array
        value = value.tolist()
    many = isinstance(value, list | tuple)
    entries = list(value) if isinstance(value, list | tuple) else [value]
    if many and not entries:
        raise ParameterError("max_joint_accel is an empty list; give one number per joint")
    checked = []
    for k, a in enumerate(entries):
        where = f"max_joint_accel[{k}]" if many else "max_joint_accel"
        if isinstance(a, bool) or not isinstance(a, numbers.Real):
            raise ParameterError(f"{where} must be a number, got {a!r} ({type(a).__name__})")
        try:
            x = float(a)
        except OverflowError:  # an int too large for a float
            raise ParameterError(f"{where} must be finite, got {a}") from None
        if math.isnan(x) or x == -math.inf:
            raise ParameterError(f"{where} must be finite, got {a}")
        if not x > 0:
            raise ParameterError(f"{where} must be > 0 rad/s^2 (inf: no limit), got {a}")
        checked.append(x)
    return tuple(checked) if many else checked[0]


def accel_limits(config: Any, joints: Sequence[str]) -> Any:
    """Each joint's acceleration limit [rad/s^2] (inf: none) from ``max_joint_accel``, a
    float64 array of one per joint.

    Raises:
        ParameterError: a list whose length is not the number of the arm's joints.
    """
    import numpy as np

    a = config.max_joint_accel
    if isinstance(a, tuple):
        if len(a) != len(joints):
            raise ParameterError(
                f"max_joint_accel has {len(a)} entries but the arm has {len(joints)} joints "
                f"{list(joints)}; give one limit per joint, in that order, or a single number"
            )
        return np.array(a, dtype=np.float64)
    return np.full(len(joints), float(a))
