"""Joint velocities at the control rate: the IDNN in tracking mode, with infeasibility handling.

Each tick, :meth:`JointVelocitySolver.step` advances the IDNN over one control period from its
carried state.  The escape rows may come and go (rows are built only inside d2); their multipliers
``rho`` are carried by pair id.  After the tick:

- if the network's KKT residuals are small (``<= tol``), its output is the command;
- otherwise the solver checks whether (8) is solvable at all by running the network to
  convergence from its current state (linearly implicit integrator, bounded budget).  If it
  converges, the converged output is used (the network was lagging: reported as ``lagging``);
- if it does not, the tick is **infeasible**: the command is :func:`~neuroavoid.idnn.safe_fallback`,
  the velocity closest to the minimum-norm tracking velocity ``J^+ rdot`` that keeps every escape
  row and the box (tracking is given up, safety is not), and the equality multipliers ``sigma``
  are reset so that they do not wind up while (8) has no solution.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.errors import ParameterError
from neuroavoid.idnn import IDNN, KKTResiduals, safe_fallback

__all__ = ["TickResult", "JointVelocitySolver"]


class TickResult(NamedTuple):
    """One control tick of the joint-velocity network.

    Attributes:
        v: the joint velocity command, (n,) [rad/s].
        residual: the network's largest KKT residual after the tick (before any fallback).
        status: ``"ok"``, ``"lagging"`` (converged on re-check), ``"infeasible"`` (fallback
            applied, escape rows and box kept) or ``"unsafe"`` (no velocity keeps every escape
            row inside the box: the fallback's best point, violating a row).
    """

    v: NDArray[np.float64]
    residual: float
    status: str


class JointVelocitySolver:
    """IDNN (11) stepped at the control rate.

    Args:
        eps: network time scale [s] (paper: 1e-4).
        tol: KKT residual below which the tracked output is accepted.
        check_steps: budget of the convergence re-check.
    """

    def __init__(self, eps: float = 1e-4, tol: float = 1e-4, check_steps: int = 1000) -> None:
        if not tol > 0:
            raise ParameterError(f"tol must be > 0, got {tol}")
        self.net = IDNN(eps=eps)
        self.tol = float(tol)
        self.check_steps = int(check_steps)
        self._rho: dict[int, float] = {}

    def reset(self) -> None:
        self.net = IDNN(eps=self.net.eps)
        self._rho.clear()

    def step(
        self,
        J: ArrayLike,
        rdot: ArrayLike,
        L: ArrayLike,
        b: ArrayLike,
        lower: ArrayLike,
        upper: ArrayLike,
        dt: float,
        pairs: ArrayLike | None = None,
    ) -> TickResult:
        """Advance one control period ``dt`` [s]; ``pairs`` (k,) identifies the rows of ``L``."""
        J = np.asarray(J, dtype=float)
        n = J.shape[1]
        L = np.asarray(L, dtype=float).reshape(-1, n)
        b = np.asarray(b, dtype=float).reshape(-1)
        ids = np.arange(len(b)) if pairs is None else np.asarray(pairs, dtype=int)
        net = self.net
        sigma = None if net.sigma is None else net.sigma.copy()
        net.set_problem(J, rdot, L, b, lower, upper)
        net.rho = np.array([[self._rho.get(int(i), 0.0) for i in ids]]).reshape(1, len(ids))
        if sigma is not None:
            net.sigma = sigma
        v = net.advance(dt)[0]
        residual = float(_worst(net.residuals()))
        status = "ok"
        if residual > self.tol:
            v, status = self._recover(J, rdot, L, b, lower, upper)
        self._rho = {int(i): float(r) for i, r in zip(ids, net.rho[0], strict=True)}
        return TickResult(v, residual, status)

    def _recover(self, J, rdot, L, b, lower, upper) -> tuple[NDArray[np.float64], str]:
        """The tick's slow path (the network's residual is above ``tol``): the convergence
        re-check, else the safe fallback; leaves the network state as the next tick needs it.
        (``neuroavoid/_core.c``'s ``na_recover`` is the compiled one.)"""
        net = self.net
        rho, sigma = net.state()
        saved = (rho.copy(), sigma.copy())
        v_conv, converged = net.converge(
            tol=1e-10, max_steps=self.check_steps, chunk=100, max_iterations=40
        )
        if converged[0]:
            return v_conv[0], "lagging"
        net.rho, net.sigma = saved
        net.sigma[:] = 0.0
        v_ref = np.clip(np.linalg.pinv(J) @ np.asarray(rdot, float), lower, upper)
        v = safe_fallback(v_ref, L, b, lower, upper)
        unsafe = len(b) and float(np.max(L @ v - b)) > 1e-6
        return v, "unsafe" if unsafe else "infeasible"


def _worst(res: KKTResiduals) -> float:
    return float(res.max()[0])
