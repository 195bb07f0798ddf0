"""The distance-based smoothing function s(d) of (5)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.errors import ParameterError

__all__ = ["check_thresholds", "smoothing", "smoothing_derivative"]


def check_thresholds(d1: float, d2: float) -> None:
    """Raise ``ParameterError`` unless ``0 <= d1 < d2`` (finite), naming the values and the fix."""
    if not (np.isfinite(d1) and np.isfinite(d2)):
        raise ParameterError(f"safety thresholds must be finite, got d1={d1}, d2={d2}")
    if d1 < 0:
        raise ParameterError(f"inner safety threshold d1={d1} m is negative; use d1 >= 0")
    if not d2 > d1:
        raise ParameterError(
            f"outer threshold d2={d2} m must exceed inner threshold d1={d1} m "
            "(paper: d1 = 0.05, d2 = 0.10)"
        )


def smoothing(d: ArrayLike, d1: float = 0.05, d2: float = 0.10) -> NDArray[np.float64]:
    """s(d): 1 for d >= d2, sin^2(pi/2 (d - d1)/(d2 - d1)) between, 0 for d <= d1.

    Raises:
        ParameterError: bad thresholds, a negative or NaN distance.
    """
    check_thresholds(d1, d2)
    d = np.asarray(d, dtype=float)
    if np.any(~np.isfinite(d)) or np.any(d < 0):
        raise ParameterError(f"distances must be finite and >= 0, got {d}")
    x = np.clip((d - d1) / (d2 - d1), 0.0, 1.0)
    return np.sin(0.5 * np.pi * x) ** 2


def smoothing_derivative(d: ArrayLike, d1: float = 0.05, d2: float = 0.10) -> NDArray[np.float64]:
    """ds/dd: (pi / (2 (d2 - d1))) sin(pi (d - d1)/(d2 - d1)) between d1 and d2, 0 outside."""
    check_thresholds(d1, d2)
    d = np.asarray(d, dtype=float)
    x = (d - d1) / (d2 - d1)
    inside = (x > 0) & (x < 1)
    return np.where(inside, 0.5 * np.pi / (d2 - d1) * np.sin(np.pi * np.clip(x, 0, 1)), 0.0)
