"""The exact dense QP's result, one record for the compiled solver (``_qp.h``, called through
:func:`neuroavoid.control.kernels.qp_solve`) and its numpy reference
(:func:`neuroavoid.reference.qp.qp_solve`)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["ExactQP", "QP_STATUSES"]

#: The solver's statuses, indexed by its return code.
QP_STATUSES = ("solved", "infeasible", "maxiter")


class ExactQP(NamedTuple):
    """The exact solution of the QP (``status`` "solved", "infeasible" or "maxiter"): ``v`` and
    the multipliers with ``v = v_ref - L^T y_in + J^T y_eq - y_box``; when infeasible, the
    Farkas vector over [J rows, L rows, v <= hi, -v <= -lo] and its margin."""

    status: str
    v: NDArray[np.float64]
    y_eq: NDArray[np.float64]
    y_in: NDArray[np.float64]
    y_box: NDArray[np.float64]
    farkas: NDArray[np.float64]
    margin: float
    iterations: int
