"""Joint velocities by the improved dual neural network (IDNN), problem (8), network (11).

Problem (8): ``min 1/2 |v|^2  s.t.  J v = rdot,  L v <= b,  l <= v <= h``.  Network (11):

    eps d(rho)/dt   = -(rho - (rho + L v - b)^+)
    eps d(sigma)/dt = -(J v - rdot)
    v = P_[l, h](-L^T rho + J^T sigma)

Its equilibria are the KKT points of (8) (``rho`` the multipliers of ``L v <= b``, ``sigma``
those of the equality; the box multipliers are implicit in the projection).

**Integrator:** explicit Euler with ``h = eps / max(1, ||[L; J]||_F^2)``.  The flow is piecewise
linear with Lipschitz constant ``max(1, ||[L; J]||_2^2) / eps`` (the Frobenius norm bounds it
without an SVD per tick), so this step is at most half the stability limit, and an inactive
row's ``rho`` decays to 0 in one step.  States are batched: arrays carry a leading batch axis B
(B = 1 for a controller).  :meth:`IDNN.advance` takes at most :data:`MAX_STEPS` steps (the core's
``MAX_IDNN_STEPS``): on a problem whose stable step is shorter, it covers less network time than
asked, so that no control period costs more than that many steps.

**Infeasibility.**  When (8) has no solution the network does not settle: ``sigma`` drifts without
bound while the primal residual stays up.  :meth:`IDNN.converge` reports such instances.  The
controller does not rely on that: every tick is checked against the exact solution of (8), which
also proves infeasibility, and its safe fallback is an exact projection
(``neuroavoid.reference.velocity``, ``neuroavoid/control/_core.c``'s ``idnn_check``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.errors import ParameterError

__all__ = ["KKTResiduals", "IDNN", "MAX_STEPS"]

#: The most Euler steps of one advance (the core's MAX_IDNN_STEPS; tests/test_kernels.py checks).
MAX_STEPS = 2000


class KKTResiduals(NamedTuple):
    """KKT residuals of (8) at the network's output, per batch entry (B,).

    Attributes:
        equality: ``|J v - rdot|_inf`` [m/s].  inequality: ``max(0, L v - b)`` [row units].
        dual: ``max(0, -rho)`` (rho must be >= 0).  complementarity: ``max |rho_i (L v - b)_i|``.
        box: distance of v outside ``[l, h]`` (0 by construction).
    """

    equality: NDArray[np.float64]
    inequality: NDArray[np.float64]
    dual: NDArray[np.float64]
    complementarity: NDArray[np.float64]
    box: NDArray[np.float64]

    def max(self) -> NDArray[np.float64]:
        return np.max(np.stack(self), axis=0)


def _batch(x: ArrayLike, ndim: int, name: str) -> NDArray[np.float64]:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == ndim - 1:
        arr = arr[None]
    if arr.ndim != ndim:
        raise ParameterError(f"{name} has shape {arr.shape}; expected {ndim - 1} or {ndim} axes")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} contains NaN or infinite entries")
    return arr


class IDNN:
    """A batch of IDNNs with state (rho, sigma) carried between ticks.

    Args:
        eps: the network's time scale epsilon, in [s] (paper: 1e-4).
    """

    def __init__(self, eps: float = 1e-4) -> None:
        if not eps > 0:
            raise ParameterError(f"IDNN eps must be > 0 (paper: 1e-4), got {eps}")
        self.eps = float(eps)
        self.rho: NDArray[np.float64] | None = None
        self.sigma: NDArray[np.float64] | None = None
        self.last_steps = 0  # the Euler steps of the last advance, and their step h / eps
        self._last_c = np.zeros(0)

    def set_problem(
        self,
        J: ArrayLike,
        rdot: ArrayLike,
        L: ArrayLike,
        b: ArrayLike,
        lower: ArrayLike,
        upper: ArrayLike,
    ) -> None:
        """Set this tick's problem (8).  Shapes (batch axis optional): J (B, m, n), rdot (B, m),
        L (B, p, n), b (B, p), lower/upper (B, n).  ``p`` may change between ticks: the carried
        ``rho`` is then reset to 0 for rows that are new (callers keep row order by pair)."""
        J = _batch(J, 3, "J")
        B, m, n = J.shape
        rdot = _batch(rdot, 2, "rdot")
        L = np.asarray(L, dtype=float)
        if L.size == 0:
            L = np.zeros((B, 0, n))
        L = _batch(L, 3, "L")
        b = _batch(np.asarray(b, dtype=float).reshape(L.shape[:2]), 2, "b")
        lower, upper = _batch(lower, 2, "lower"), _batch(upper, 2, "upper")
        if rdot.shape != (B, m) or L.shape[0] != B or L.shape[2] != n or b.shape != L.shape[:2]:
            raise ParameterError(
                f"{J.shape=}, {rdot.shape=}, {L.shape=}, {b.shape=}: expected (B, m, n), (B, m), "
                "(B, p, n), (B, p)"
            )
        if lower.shape != (B, n) or upper.shape != (B, n):
            raise ParameterError(
                f"{lower.shape=}, {upper.shape=} but the box needs (B, n)=({B}, {n})"
            )
        if np.any(lower > upper):
            i = np.argwhere(lower > upper)[0]
            raise ParameterError(
                f"velocity box is empty at joint {i[1]}: l={lower[tuple(i)]:.4g} > "
                f"h={upper[tuple(i)]:.4g} rad/s; check joint limits and velocity limits"
            )
        self.J, self.rdot, self.L, self.b, self.lower, self.upper = J, rdot, L, b, lower, upper
        p = L.shape[1]
        if self.sigma is None or self.sigma.shape != (B, m):
            self.sigma = np.zeros((B, m))
        if self.rho is None or self.rho.shape[0] != B or self.rho.shape[1] != p:
            rho = np.zeros((B, p))
            if self.rho is not None and self.rho.shape[0] == B:
                k = min(p, self.rho.shape[1])
                rho[:, :k] = self.rho[:, :k]
            self.rho = rho
        # Frobenius norm: an upper bound of the spectral norm without an SVD per tick.
        norm2 = np.einsum("bpn,bpn->b", L, L) + np.einsum("bmn,bmn->b", J, J)
        self._h_over_eps = 1.0 / np.maximum(1.0, norm2)

    def state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The carried ``(rho, sigma)``, (B, p) and (B, m) (the arrays, not copies).

        Raises:
            ParameterError: before the first :meth:`set_problem` (no state yet).
        """
        if self.rho is None or self.sigma is None:
            raise ParameterError("call IDNN.set_problem(...) before using the network's state")
        return self.rho, self.sigma

    def output(self) -> NDArray[np.float64]:
        """v = P_[l,h](-L^T rho + J^T sigma), shape (B, n)."""
        return _output(self.rho, self.sigma, self.L, self.J, self.lower, self.upper)

    def residuals(self) -> KKTResiduals:
        v = self.output()
        eq = np.abs(np.einsum("bmn,bn->bm", self.J, v) - self.rdot).max(axis=1, initial=0.0)
        slack = np.einsum("bpn,bn->bp", self.L, v) - self.b
        ineq = np.maximum(0.0, slack).max(axis=1, initial=0.0)
        rho, _ = self.state()
        dual = np.maximum(0.0, -rho).max(axis=1, initial=0.0)
        comp = np.abs(rho * slack).max(axis=1, initial=0.0)
        box = np.maximum(np.maximum(self.lower - v, v - self.upper), 0.0).max(axis=1)
        return KKTResiduals(eq, ineq, dual, comp, box)

    def advance(self, duration: float) -> NDArray[np.float64]:
        """Tracking mode: integrate over ``duration`` seconds of network time; returns v (B, n)."""
        if not duration >= 0:
            raise ParameterError(f"duration must be >= 0, got {duration}")
        n_steps = int(np.ceil(duration / (self._h_over_eps.min() * self.eps) - 1e-9))
        c = np.full(len(self.J), duration / n_steps / self.eps if n_steps else 0.0)
        if n_steps > MAX_STEPS:  # capped: the stable step, less network time than duration
            n_steps, c = MAX_STEPS, np.full(len(self.J), self._h_over_eps.min())
        if n_steps:
            _euler(self.rho, self.sigma, self.L, self.b, self.J, self.rdot, self.lower,
                   self.upper, c, n_steps)  # fmt: skip
        self.last_steps, self._last_c = n_steps, c
        return self.output()

    def more(self, n_steps: int) -> NDArray[np.float64]:
        """``n_steps`` more Euler steps at the last :meth:`advance`'s step (the tick's network
        going on past its period, ``ControllerConfig.idnn_max_steps``); returns v (B, n)."""
        if n_steps > 0:
            _euler(self.rho, self.sigma, self.L, self.b, self.J, self.rdot, self.lower,
                   self.upper, self._last_c, int(n_steps))  # fmt: skip
        return self.output()

    def converge(
        self,
        tol: float = 1e-10,
        method: str = "implicit",
        max_steps: int = 500_000,
        chunk: int = 200,
        max_iterations: int | None = None,
    ):
        """Converged mode: integrate (11) until each instance's network residual is below ``tol``.

        ``max_steps`` bounds the explicit steps, ``max_iterations`` (default
        ``max_steps // chunk + 200``) the implicit ones.

        The network residual is the right-hand side of (11) per unit ``1/eps``: zero exactly at a
        KKT point of (8).  Two integrators:

        - ``"implicit"`` (default): linearly implicit Euler (Rosenbrock-Euler),
          ``z <- z + h (I - h F'(z))^{-1} F(z)`` with the Jacobian ``F'`` of the current linear
          piece of the flow.  It is A-stable, so ``h`` grows far past the explicit limit (a step is
          kept only if it lowers the residual; otherwise ``h`` is halved, and where it falls
          below 1e-3 ``eps`` a chunk of explicit steps carries the state across the kink).
          Where the active constraints are nearly dependent the flow's slowest rate is
          ``sigma_min^2 / eps`` of the active constraint matrix; explicit Euler then needs
          ~1e5-1e6 steps.
        - ``"explicit"``: the tracking integrator run until ``tol`` (or ``max_steps`` steps).

        Returns:
            (v (B, n), converged (B,) bool).  Infeasible instances never converge: their ``sigma``
            drifts while the equality residual stays up.
        """
        if method == "explicit":
            return self._converge_explicit(tol, max_steps, chunk)
        if method != "implicit":
            raise ParameterError(f"unknown method {method!r}; choose 'implicit' or 'explicit'")
        B = len(self.J)
        rho, sigma = self.state()  # updated in place below
        h_spec = self._spectral_step()
        h = np.full(B, 1e2)  # step in units of eps
        res = self._network_residual(np.arange(B), norm=2)
        iterations = max_steps // chunk + 200 if max_iterations is None else max_iterations
        for _ in range(iterations):
            todo = np.flatnonzero(res > tol)
            if todo.size == 0:
                break
            stuck = todo[h[todo] < 1e-3]
            if stuck.size:
                # A kink the linear piece cannot see past: explicit steps move across it.
                self._explicit_chunk(stuck, chunk, h_spec)
                res[stuck] = self._network_residual(stuck, norm=2)
                h[stuck] = 1.0
            z, f, jac = self._piece(todo)
            eye = np.eye(z.shape[1])
            rhs = (h[todo, None] * f)[..., None]
            step = np.linalg.solve(eye - h[todo, None, None] * jac, rhs)[..., 0]
            old = (rho[todo].copy(), sigma[todo].copy())
            p = rho.shape[1]
            rho[todo] = z[:, :p] + step[:, :p]
            sigma[todo] = z[:, p:] + step[:, p:]
            new = self._network_residual(todo, norm=2)
            better = new < res[todo]
            keep = todo[better]
            back = todo[~better]
            rho[back], sigma[back] = old[0][~better], old[1][~better]
            res[keep] = new[better]
            h[keep] *= 4.0
            h[back] *= 0.5
        return self.output(), self._network_residual(np.arange(B)) <= tol

    def _piece(self, idx: NDArray[np.intp]):
        """State z = (rho, sigma), flow F(z) and its Jacobian on the current linear piece."""
        rho_all, sigma_all = self.state()
        rho, sigma = rho_all[idx], sigma_all[idx]
        L, J, b = self.L[idx], self.J[idx], self.b[idx]
        lo, hi = self.lower[idx], self.upper[idx]
        u = -np.einsum("bpn,bp->bn", L, rho) + np.einsum("bmn,bm->bn", J, sigma)
        v = np.clip(u, lo, hi)
        free = ((u > lo) & (u < hi)).astype(float)  # D: joints not clipped by the box
        arg = rho + np.einsum("bpn,bn->bp", L, v) - b
        act = (arg > 0).astype(float)  # A: rows whose (.)^+ passes
        f_rho = -rho + act * arg
        f_sigma = -(np.einsum("bmn,bn->bm", J, v) - self.rdot[idx])
        LD = L * free[:, None, :]
        JD = J * free[:, None, :]
        p = rho.shape[1]
        eye = np.eye(p)
        d_rr = -eye + act[:, :, None] * (eye - np.einsum("bpn,bqn->bpq", LD, L))
        d_rs = act[:, :, None] * np.einsum("bpn,bmn->bpm", LD, J)
        d_sr = np.einsum("bmn,bpn->bmp", JD, L)
        d_ss = -np.einsum("bmn,bkn->bmk", JD, J)
        jac = np.concatenate(
            [np.concatenate([d_rr, d_rs], axis=2), np.concatenate([d_sr, d_ss], axis=2)], axis=1
        )
        return np.concatenate([rho, sigma], axis=1), np.concatenate([f_rho, f_sigma], axis=1), jac

    def _spectral_step(self) -> NDArray[np.float64]:
        """``h / eps = 1 / max(1, ||[L; J]||_2^2)``: half the stability limit (one SVD each)."""
        stacked = np.concatenate([self.L, self.J], axis=1)
        return 1.0 / np.maximum(1.0, np.linalg.norm(stacked, ord=2, axis=(1, 2)) ** 2)

    def _explicit_chunk(self, idx: NDArray[np.intp], n_steps: int, h_over_eps) -> None:
        rho_all, sigma_all = self.state()
        rho, sigma = rho_all[idx], sigma_all[idx]
        L, b, J, rdot = self.L[idx], self.b[idx], self.J[idx], self.rdot[idx]
        _euler(
            rho, sigma, L, b, J, rdot, self.lower[idx], self.upper[idx], h_over_eps[idx], n_steps
        )
        rho_all[idx], sigma_all[idx] = rho, sigma

    def _converge_explicit(self, tol: float, max_steps: int, chunk: int):
        h_spec = self._spectral_step()
        steps = 0
        todo = np.arange(len(self.J))
        while steps < max_steps:
            todo = todo[self._network_residual(todo) > tol]
            if todo.size == 0:
                break
            self._explicit_chunk(todo, chunk, h_spec)
            steps += chunk
        converged = np.ones(len(self.J), dtype=bool)
        converged[todo[self._network_residual(todo) > tol]] = False
        return self.output(), converged

    def _network_residual(self, idx: NDArray[np.intp], norm: float = np.inf) -> NDArray[np.float64]:
        rho_all, sigma_all = self.state()
        rho, sigma = rho_all[idx], sigma_all[idx]
        L, J = self.L[idx], self.J[idx]
        v = _output(rho, sigma, L, J, self.lower[idx], self.upper[idx])
        r_rho = rho - np.maximum(0.0, rho + np.einsum("bpn,bn->bp", L, v) - self.b[idx])
        r_sigma = np.einsum("bmn,bn->bm", J, v) - self.rdot[idx]
        return np.linalg.norm(np.concatenate([r_rho, r_sigma], axis=1), ord=norm, axis=1)


def _output(rho, sigma, L, J, lower, upper):
    u = -np.einsum("bpn,bp->bn", L, rho) + np.einsum("bmn,bm->bn", J, sigma)
    return np.clip(u, lower, upper)


def _euler(rho, sigma, L, b, J, rdot, lower, upper, h_over_eps, n_steps):
    """``n_steps`` explicit Euler steps of (11), in place on ``rho`` and ``sigma``."""
    c = h_over_eps[:, None]
    for _ in range(n_steps):
        v = _output(rho, sigma, L, J, lower, upper)
        d_rho = rho - np.maximum(0.0, rho + np.einsum("bpn,bn->bp", L, v) - b)
        d_sigma = np.einsum("bmn,bn->bm", J, v) - rdot
        rho -= c * d_rho
        sigma -= c * d_sigma
