"""Batched Euler steps of the two networks in C (``neuroavoid/control/_core.c``) for the
numpy-facing
networks of ``neuroavoid.reference.gpnn`` and ``neuroavoid.reference.idnn`` (verification, scripts).

Set ``NEUROAVOID_KERNELS=numpy`` to run their numpy reference loops instead.
"""

from __future__ import annotations

import ctypes
import os
from types import SimpleNamespace

import numpy as np

from neuroavoid.control import core

__all__ = ["kernels"]

_P, _L = ctypes.c_void_p, ctypes.c_longlong
_idnn = core.LIB.na_k_idnn_euler
_idnn.restype, _idnn.argtypes = _L, [*[_P] * 9, _L, _L, _L, _L, _L]


def _gpnn_euler(w, nu, A, e, u, length, c, n_steps) -> None:
    core.gpnn_steps(w, nu, A, e, u, length, c, nu.shape[1], n_steps)


def _exact_euler(w, a, p, v, h, r, u, length, c, n_steps) -> None:
    core.exact_steps(w, a, p, v, h, r, u, length, c, n_steps)


def _idnn_euler(rho, sigma, L, b, J, rdot, lo, hi, c, B, p, m, n, n_steps) -> None:
    arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (L, b, J, rdot, lo, hi, c)]
    if _idnn(core.address(rho), core.address(sigma), *map(core.address, arrays), B, p, m, n,
             n_steps) < 0:  # fmt: skip
        raise MemoryError("IDNN Euler steps: out of memory")


_KERNELS = SimpleNamespace(gpnn_euler=_gpnn_euler, exact_euler=_exact_euler, idnn_euler=_idnn_euler)


def kernels() -> SimpleNamespace | None:
    """The C steps, or None when disabled by ``NEUROAVOID_KERNELS=numpy``."""
    if os.environ.get("NEUROAVOID_KERNELS", "c") == "numpy":
        return None
    return _KERNELS
