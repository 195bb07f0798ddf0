"""Joint velocities at the control rate: the IDNN in tracking mode, checked every tick.

Each tick, :meth:`JointVelocitySolver.step` advances the IDNN over one control period from its
carried state.  The escape rows may come and go (rows are built only inside d2); their multipliers
``rho`` are carried by pair id.  Then the tick is checked against the exact solution ``v*`` of (8)
(a dense active-set solve, :func:`neuroavoid.reference.qp.qp_solve`, the numpy
reference of ``neuroavoid/control/_qp.h``):

- ``|v - v*|_inf <= tol`` [rad/s]: **ok**, the network's output is the command;
- farther: **lagging**, ``v*`` is the command and the network's state moves to the exact
  multipliers (its equilibrium), so nothing it had is lost and the next tick starts settled;
- (8) has no solution (a Farkas certificate with positive margin): **infeasible**, the command
  keeps every escape row and the box and, within them, follows the task as closely as it can
  (:func:`task_fallback`: the least-squares task velocity, then the smallest joint speed), and
  ``sigma`` restarts from zero; if not even the rows and the box meet (**unsafe**), each row
  that no velocity of the box meets even alone (a point the joints cannot move along its
  normal while an obstacle closes in) is relaxed to the least violation the box allows it
  (``b_i -> min over the box of L_i v``), the other rows kept, and the task follows as closely
  as those allow (the same stages); where the rows still do not meet, every row is relaxed on
  top of that by the least uniform amount that leaves a velocity (bisection; then the velocity
  closest to the clipped ``J^+ rdot``).

This is the numpy reference of ``idnn_check`` and ``qp_tick`` in ``neuroavoid/control/_core.c``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.control.limits import check_max_steps
from neuroavoid.errors import ParameterError
from neuroavoid.reference.idnn import IDNN
from neuroavoid.reference.qp import qp_solve

__all__ = ["TickResult", "JointVelocitySolver", "task_fallback", "FALLBACK_MU"]

#: The minimum-norm term's weight in the fallback's task stage (the core's NA_FALLBACK_MU).
FALLBACK_MU = 1e-6
#: [rad/s] On an unsafe tick, a row no velocity of the box meets alone is moved to its least
#: violation plus this (the core's NA_RELAX_MARGIN).
RELAX_MARGIN = 1e-9
#: A tick's rounds past its period stop once, after RATE_MIN rounds, the error's rate per round
#: over the last RATE_ROUNDS would take more than RATE_MARGIN times the rounds left to reach
#: ``tol``, or it does not shrink (the core's NA_IDNN_RATE_MIN, _ROUNDS, _MARGIN).
RATE_MIN, RATE_ROUNDS, RATE_MARGIN = 16, 4, 3


def _rounds_hopeless(seen: list[float], tol: float, left: float) -> bool:
    """Whether the rounds should stop (RATE_MIN): ``seen`` the errors after each round so
    far, ``left`` the rounds the budget still has (a last part-round as its fraction)."""
    if len(seen) < RATE_MIN or len(seen) <= RATE_ROUNDS:
        return False
    rate = (seen[-1] / seen[-1 - RATE_ROUNDS]) ** (1.0 / RATE_ROUNDS)
    if not rate < 1.0:
        return True
    return math.log(tol / seen[-1]) / math.log(rate) > RATE_MARGIN * left


class TickResult(NamedTuple):
    """One control tick of the joint-velocity network.

    Attributes:
        v: the joint velocity command, (n,) [rad/s].
        residual: the network's largest KKT residual after its Euler steps.
        status: ``"ok"``, ``"lagging"``, ``"infeasible"`` or ``"unsafe"`` (module docstring).
        error: ``|v_network - v*|_inf`` [rad/s] (NaN when (8) has no solution).
        margin: the Farkas margin when (8) is infeasible (NaN otherwise).
        steps: the network's Euler steps in the tick (the period's, or more up to
            ``max_steps`` where it was farther than ``tol``).
    """

    v: NDArray[np.float64]
    residual: float
    status: str
    error: float = float("nan")
    margin: float = float("nan")
    steps: int = 0


class JointVelocitySolver:
    """IDNN (11) stepped at the control rate, checked against the exact solution.

    Args:
        eps: network time scale [s] (paper: 1e-4).
        tol: accepted command error [rad/s].
        predict: start from the linear prediction of the state (``idnn_predict``).
        max_steps: where the network's command is farther than ``tol`` after the period's
            steps, it goes on at the same step in rounds of the period's count up to this
            many steps in all (``idnn_max_steps``; 0: the period alone).
    """

    def __init__(
        self, eps: float = 1e-4, tol: float = 1e-4, predict: bool = True, max_steps: int = 0
    ) -> None:
        if not tol > 0:
            raise ParameterError(f"tol must be > 0, got {tol}")
        self.net = IDNN(eps=eps)
        self.tol = float(tol)
        self.predict = bool(predict)
        self.max_steps = check_max_steps(max_steps, "max_steps")
        self._rho: dict[int, float] = {}  # by pair id, the end of the last tick
        self._rho_prev: dict[int, float] = {}  # the end of the tick before
        self._sigma_prev: NDArray[np.float64] | None = None
        self._solved = 0  # ticks in a row whose (8) was solved, up to 2

    def reset(self) -> None:
        self.net = IDNN(eps=self.net.eps)
        self._rho, self._rho_prev, self._sigma_prev, self._solved = {}, {}, None, 0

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
        """Advance one control period ``dt`` [s]; ``pairs`` (k,) identifies the rows of ``L``.

        With ``predict`` (ControllerConfig.idnn_predict) the network starts from ``2 x_k -
        x_{k-1}`` where the two previous ticks were solved: ``rho`` of the rows whose pair had
        rows in both (clipped at 0), and ``sigma``."""
        J = np.asarray(J, dtype=float)
        n = J.shape[1]
        L = np.asarray(L, dtype=float).reshape(-1, n)
        b = np.asarray(b, dtype=float).reshape(-1)
        ids = np.arange(len(b)) if pairs is None else np.asarray(pairs, dtype=int)
        net = self.net
        sigma = None if net.sigma is None else net.sigma.copy()
        net.set_problem(J, rdot, L, b, lower, upper)
        predict = self.predict and self._solved >= 2
        rho = []
        for i in map(int, ids):
            r = self._rho.get(i, 0.0)
            if predict and i in self._rho and i in self._rho_prev:
                r = max(0.0, 2.0 * r - self._rho_prev[i])
            rho.append(r)
        net.rho = np.array([rho]).reshape(1, len(ids))
        if sigma is not None:
            last = self._sigma_prev
            net.sigma = 2.0 * sigma - last if predict and last is not None else sigma.copy()
        self._sigma_prev = sigma
        self._rho_prev = self._rho
        v = net.advance(dt)[0]
        residual = float(net.residuals().max()[0])
        out = self._check(J, np.asarray(rdot, float), L, b, np.asarray(lower, float),
                          np.asarray(upper, float), v, residual)  # fmt: skip
        self._rho = {int(i): float(r) for i, r in zip(ids, net.rho[0], strict=True)}
        solved = out.status in ("ok", "lagging")
        self._solved = min(self._solved + 1, 2) if solved else 0
        return out

    def _check(self, J, rdot, L, b, lower, upper, v, residual) -> TickResult:
        """The exact check (module docstring); leaves the network state as the next tick
        needs it."""
        net = self.net
        exact = qp_solve(J, rdot, L, b, lower, upper)
        steps = net.last_steps
        if exact.status == "solved":
            error = float(np.max(np.abs(v - exact.v)))
            if error > self.tol and 0 < steps < self.max_steps:  # the network goes on
                chunk, seen = net.last_steps, []
                while error > self.tol and steps < self.max_steps:
                    k = min(chunk, self.max_steps - steps)
                    v, steps = net.more(k)[0], steps + k
                    error = float(np.max(np.abs(v - exact.v)))
                    seen.append(error)
                    left = (self.max_steps - steps) / chunk  # a part-round: its fraction
                    if error > self.tol and _rounds_hopeless(seen, self.tol, left):
                        break
                residual = float(net.residuals().max()[0])
            if error <= self.tol:
                return TickResult(v, residual, "ok", error, steps=steps)
            net.rho = exact.y_in[None].copy()
            net.sigma = exact.y_eq[None].copy()
            return TickResult(np.clip(exact.v, lower, upper), residual, "lagging", error,
                              steps=steps)  # fmt: skip
        margin = exact.margin if exact.status == "infeasible" else float("nan")
        assert net.sigma is not None
        net.sigma[:] = 0.0
        v_ref = np.clip(np.linalg.pinv(J) @ rdot, lower, upper)
        fallback = task_fallback(J, rdot, L, b, lower, upper)
        base = b
        if fallback is None and len(b):  # the rows no velocity of the box meets alone
            best = np.array([sum(w * (lower[j] if w > 0.0 else upper[j])
                                 for j, w in enumerate(row)) for row in L])  # fmt: skip
            if np.any(best > b):  # (a hair above: a face of the box, not one corner)
                base = np.where(best > b, best + RELAX_MARGIN, b)
                fallback = task_fallback(J, rdot, L, base, lower, upper)
        if fallback is not None:
            v = fallback
        else:  # the least uniform relaxation of the rows that leaves a velocity (bisection)
            v = np.clip(0.0, lower, upper)
            t_lo, t_hi = 0.0, max(0.0, float(np.max(-base)))
            for _ in range(30):
                if not t_hi - t_lo > 1e-9 * (1.0 + t_hi):
                    break
                t = 0.5 * (t_lo + t_hi)
                if qp_solve(None, None, L, base + t, lower, upper, v_ref).status == "solved":
                    t_hi = t
                else:
                    t_lo = t
            relaxed = qp_solve(None, None, L, base + t_hi, lower, upper, v_ref)
            if relaxed.status == "solved":
                v = relaxed.v
        v = np.clip(v, lower, upper)  # rounding: the box is the servos' limit
        unsafe = len(b) and float(np.max(L @ v - b)) > 1e-6
        status = "unsafe" if unsafe else "infeasible"
        return TickResult(v, residual, status, float("nan"), margin, steps)


def task_fallback(J, rdot, L, b, lower, upper) -> NDArray[np.float64] | None:
    """The task stage of the infeasible fallback: ``min |J v - rdot|^2 + mu |v|^2`` under the
    escape rows and the box (None when they have no common point), solved exactly as the
    identity-metric QP of :func:`qp_solve` in ``x = (sqrt(mu) v, s)``, ``s = J v - rdot``
    (``fallback_task`` in ``neuroavoid/control/_idnn.c``)."""
    J = np.asarray(J, dtype=float)
    m, n = J.shape
    L = np.asarray(L, dtype=float).reshape(-1, n)
    root = np.sqrt(FALLBACK_MU)
    Ja = np.hstack([J / root, -np.eye(m)])
    La = np.hstack([L / root, np.zeros((len(L), m))])
    lo = np.concatenate([root * np.asarray(lower, dtype=float), np.full(m, -np.inf)])
    hi = np.concatenate([root * np.asarray(upper, dtype=float), np.full(m, np.inf)])
    sol = qp_solve(Ja, np.asarray(rdot, dtype=float), La, np.asarray(b, dtype=float), lo, hi)
    return None if sol.status != "solved" else sol.v[:n] / root
