"""MuJoCo's fatal warnings: the physics diverged, and a run stops there, keeping its ticks."""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

__all__ = ["FATAL_WARNINGS", "FATAL_INDEX", "warning_counts", "new_warning", "mujoco_error"]

# MuJoCo warnings after which the state is no longer physics (MuJoCo resets it, or it is NaN).
FATAL_WARNINGS = {
    mujoco.mjtWarning.mjWARN_BADQACC: "Nan, Inf or huge value in qacc",
    mujoco.mjtWarning.mjWARN_BADQVEL: "Nan, Inf or huge value in qvel",
    mujoco.mjtWarning.mjWARN_BADQPOS: "Nan, Inf or huge value in qpos",
    mujoco.mjtWarning.mjWARN_BADCTRL: "Nan, Inf or huge value in ctrl",
}


FATAL_INDEX = np.array([int(w) for w in FATAL_WARNINGS], dtype=np.intp)


def warning_counts(data: mujoco.MjData) -> NDArray[np.int64]:
    """How often each fatal warning has been raised so far, (4,)."""
    return np.array(data.warning.number)[FATAL_INDEX]


def new_warning(data: mujoco.MjData, seen: NDArray[np.int64], t: float) -> str | None:
    """A description of a fatal MuJoCo warning raised since ``seen`` (updated), or None."""
    now = np.array(data.warning.number)[FATAL_INDEX]
    if not (now > seen).any():
        return None
    k = int(np.argmax(now > seen))
    seen[:] = now
    w, what = list(FATAL_WARNINGS.items())[k]
    dof = int(data.warning[int(w)].lastinfo)
    return (
        f"MuJoCo: {what} at DOF {dof}, t = {t:.4f} s; the physics diverged (MuJoCo "
        "resets the state after this), so the run stops here and keeps the ticks "
        "before it. Typical cause: an obstacle driven deep into the arm; a smaller "
        "physics timestep or a slower obstacle avoids it"
    )


def mujoco_error(t: float, message: str) -> str:
    """The stop message for an error MuJoCo raised (``mju_error``) during the tick at ``t``."""
    text = " ".join(str(message).split())
    return (
        f"MuJoCo error at t = {t:.4f} s: {text}; the run stops here and keeps the ticks before it"
    )
