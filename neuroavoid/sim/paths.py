"""The paper's paths as functions of time: the end effector's circle and the obstacle's half
circle (and the other obstacle paths a scenario may name)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["paper_circle", "obstacle_path", "paper_obstacle_offset"]


def paper_circle(t, r0: NDArray[np.float64], radius: float = 0.2):
    """The paper's end-effector circle: position and velocity at ``t`` [s] from start ``r0``.

    ``x = x0 - R + R cos(phi)``, ``y = y0 + R sin(phi) cos(pi/6)``,
    ``z = z0 + R sin(phi) sin(pi/6)`` with ``phi = 2 pi sin^2(pi t / 20)``: one full circle in
    10 s, at rest at both ends.  ``t`` may be an array of times: results (..., 3).
    """
    s, c = np.sin(np.pi * t / 20), np.cos(np.pi * t / 20)
    phi = 2 * np.pi * s**2
    dphi = np.asarray(2 * np.pi * 2 * s * c * np.pi / 20)
    a, b = np.cos(np.pi / 6), np.sin(np.pi / 6)
    pos = r0 + radius * np.stack([np.cos(phi) - 1.0, np.sin(phi) * a, np.sin(phi) * b], axis=-1)
    vel = (radius * dphi)[..., None] * np.stack(
        [-np.sin(phi), np.cos(phi) * a, np.cos(phi) * b], axis=-1
    )
    return pos, vel


def obstacle_path(kind: str, t, velocity=(0.0, 0.0, 0.0), amplitude=(0.0, 0.0, 0.0),
                  period: float = 1.0, phase=(0.0, 0.0, 0.0)):  # fmt: skip
    """Offset [m] and velocity [m/s] of an obstacle path at ``t`` [s] (a time or an array of
    times: results (..., 3)).

    ``paper-half-circle``: the paper's 0.3 m half circle in 10 s; ``static``; ``line``: constant
    ``velocity`` [m/s]; ``oscillate``: along each axis ``amplitude * (sin(2 pi t / period +
    phase) - sin(phase))`` [m] (a closed loop through the start, a Lissajous figure).
    """
    t = np.asarray(t, dtype=float)
    if kind == "oscillate":
        a, ph = np.asarray(amplitude, dtype=float), np.asarray(phase, dtype=float)
        w = 2.0 * np.pi / float(period)
        arg = w * t[..., None] + ph
        return a * (np.sin(arg) - np.sin(ph)), a * w * np.cos(arg)
    if kind == "static":
        return np.zeros(t.shape + (3,)), np.zeros(t.shape + (3,))
    if kind == "line":
        v = np.asarray(velocity, dtype=float)
        return v * t[..., None], np.broadcast_to(v, t.shape + (3,)).copy()
    w = np.pi * t / 10.0
    pos = np.stack([-0.3 * np.sin(w), -0.3 + 0.3 * np.cos(w), np.zeros_like(w)], axis=-1)
    vel = 0.3 * np.pi / 10.0 * np.stack([-np.cos(w), -np.sin(w), np.zeros_like(w)], axis=-1)
    return pos, vel


def paper_obstacle_offset(t: float) -> NDArray[np.float64]:
    """Translation of the paper's obstacle at time ``t`` [s]: a 0.3 m half circle in 10 s
    (:func:`obstacle_path` ``paper-half-circle``)."""
    return obstacle_path("paper-half-circle", t)[0]
