"""The C kernels and the numpy reference loops compute the same Euler steps."""

from __future__ import annotations

import numpy as np
import pytest

from neuroavoid import gpnn, idnn
from neuroavoid._backend import kernels

pytestmark = pytest.mark.skipif(kernels() is None, reason="C kernels not built")


def test_gpnn_kernel_matches_numpy():
    """30 GPNN Euler steps on random data: C and numpy agree to 1e-12."""
    rng = np.random.default_rng(0)
    P, k = 5, 6
    w, nu = rng.normal(size=(P, 6)), rng.normal(size=(P, k))
    K = rng.normal(size=(P, k, 6))
    wl = -np.abs(rng.normal(size=(P, 6)))
    pl = -np.abs(rng.normal(size=(P, k)))
    c = np.full(P, 0.01)
    w1, n1, w2, n2 = w.copy(), nu.copy(), w.copy(), nu.copy()
    gpnn._euler(w1, n1, K, wl, -wl, pl, -pl, c, 30)
    gpnn._euler_numpy(w2, n2, K, wl, -wl, pl, -pl, c, 30)
    np.testing.assert_allclose(w1, w2, atol=1e-12)
    np.testing.assert_allclose(n1, n2, atol=1e-12)


def test_idnn_kernel_matches_numpy():
    """50 IDNN Euler steps on random data: C and numpy agree to 1e-12."""
    rng = np.random.default_rng(1)
    B, p, m, n = 4, 3, 3, 7
    rho, sigma = rng.normal(size=(B, p)), rng.normal(size=(B, m))
    L, b = rng.normal(size=(B, p, n)), rng.normal(size=(B, p))
    J, rdot = rng.normal(size=(B, m, n)), rng.normal(size=(B, m))
    lo = -np.abs(rng.normal(size=(B, n)))
    c = np.full(B, 0.05)
    r1, s1, r2, s2 = rho.copy(), sigma.copy(), rho.copy(), sigma.copy()
    idnn._euler(r1, s1, L, b, J, rdot, lo, -lo, c, 50)
    idnn._euler_numpy(r2, s2, L, b, J, rdot, lo, -lo, c, 50)
    np.testing.assert_allclose(r1, r2, atol=1e-12)
    np.testing.assert_allclose(s1, s2, atol=1e-12)
