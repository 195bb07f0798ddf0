"""Replay a scenario's logged problems (8) outside the package: the IDNN's Euler steps in numpy
and daqp as the exact solver, with the network started from its last state (the paper's) and
from its linear prediction (``idnn_predict``).

    python scripts/idnn_replay.py SCENARIO [--ticks N] [--slow-modes]

The scenario runs once with the paper's network and ``log="full"`` (each tick's L, b, J, task
velocity, box and the rows' pair ids).  The replay then steps a network of its own on those
problems, tick by tick, as the controller does: the rows' multipliers carried by pair id, as
many Euler steps as the period holds at the stable step ``1/max(1, ||[L; J]||_F^2)`` (at most
2000), the command checked against daqp's solution, the state moved to daqp's multipliers when
it is farther than ``idnn_tol`` (lagging) and ``sigma`` set to 0 where (8) has no solution.
The paper's replay should count the logged run's lagging ticks exactly (the logged run
takes the period's steps alone, ``idnn_max_steps = 0``, as the replay's network does).
``--slow-modes``: on
every 50th lagging tick of the predicted replay, the active constraint matrix's conditioning,
the decay per tick of its slowest mode and the error after twenty times the tick's steps.
Needs daqp through qpsolvers (the bench extra).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
from qpsolvers import Problem, solve_problem

from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario

MAX_STEPS = 2000  # the controller's cap on Euler steps per tick


def exact(L, b, J, rd, lo, hi):
    """v*, rho (>= 0) and sigma of (8): min |v|^2/2, J v = rd, L v <= b, lo <= v <= hi."""
    n, rows = J.shape[1], len(b)
    problem = Problem(np.eye(n), np.zeros(n), L if rows else None, b if rows else None, J, rd,
                      lo, hi)  # fmt: skip
    sol = solve_problem(problem, solver="daqp")
    if not sol.found:
        return None
    return sol.x, (sol.z if rows else np.zeros(0)), -sol.y


def euler(r, s, L, b, J, rd, lo, hi, c, steps):
    for _ in range(steps):
        v = np.clip(-L.T @ r + J.T @ s, lo, hi)
        r = r - c * (r - np.maximum(r + L @ v - b, 0.0))
        s = s - c * (J @ v - rd)
    return r, s, np.clip(-L.T @ r + J.T @ s, lo, hi)


def replay(log, eps, dt, tol, predict, n_ticks, slow_modes=False):
    rho, rho_prev, sigma, sigma_prev, solved = {}, {}, None, None, 0
    lagging, errors = 0, []
    for k in range(n_ticks):
        rows = np.isfinite(log["b"][k])
        L, b = log["L"][k][rows], log["b"][k][rows]
        pairs = log["row_pair"][k][rows].astype(int)
        J, rd, lo, hi = log["J"][k], log["rdot_cmd"][k], log["lo"][k], log["hi"][k]
        sigma = np.zeros(len(rd)) if sigma is None else sigma
        ahead = predict and solved >= 2
        r = np.array([
            max(0.0, 2 * rho[p] - rho_prev[p]) if ahead and p in rho and p in rho_prev
            else rho.get(p, 0.0)
            for p in pairs
        ])  # fmt: skip
        s = 2 * sigma - sigma_prev if ahead else sigma.copy()
        rho_prev, sigma_prev = rho, sigma
        h = 1.0 / max(1.0, float((L**2).sum() + (J**2).sum()))
        steps = int(np.ceil(dt / (h * eps) - 1e-9))
        c = dt / steps / eps if steps else 0.0
        if steps > MAX_STEPS:
            steps, c = MAX_STEPS, h
        r0, s0 = r.copy(), s.copy()
        r, s, v = euler(r, s, L, b, J, rd, lo, hi, c, steps)
        ex = exact(L, b, J, rd, lo, hi)
        if ex is None:
            s, solved = np.zeros(len(rd)), 0
        else:
            solved = min(solved + 1, 2)
            err = float(np.abs(v - ex[0]).max())
            errors.append(err)
            if err > tol:
                lagging += 1
                if slow_modes and lagging % 50 == 0:
                    _slow_mode(k, err, ex, L, b, J, rd, lo, hi, c, steps, r0, s0)
                r, s = ex[1], ex[2]
        rho = {int(p): float(x) for p, x in zip(pairs, r, strict=True)}
        sigma = s
    return lagging, np.array(errors)


def _slow_mode(k, err, ex, L, b, J, rd, lo, hi, c, steps, r0, s0):
    active = L @ ex[0] - b > -1e-6
    sv = np.linalg.svd(np.vstack([L[active], J]), compute_uv=False)
    _, _, v = euler(r0, s0, L, b, J, rd, lo, hi, c, 20 * steps)
    print(f"  tick {k}: error {err:.2e} rad/s; {int(active.sum())} active rows; cond^2 "
          f"{(sv.max() / sv.min()) ** 2:.3g}; slowest mode decays to "
          f"{np.exp(-c * steps * sv.min() ** 2):.4f} per tick; after 20x the steps "
          f"{np.abs(v - ex[0]).max():.2e}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--ticks", type=int, default=0, help="default: the whole run")
    parser.add_argument("--slow-modes", action="store_true")
    args = parser.parse_args()
    sc = load_scenario(args.scenario)
    # the period alone (idnn_max_steps = 0), which this replay's network runs
    cfg = dataclasses.replace(sc.controller, idnn_predict=False, idnn_max_steps=0)
    log = run(dataclasses.replace(sc, controller=cfg), log="full").log
    n = args.ticks or len(log["t"])
    logged = int(np.sum(log["status"][:n] == 1))
    print(f"{sc.name}: {n} ticks, the compiled loop's lagging ticks (paper's network) {logged}")
    for predict in (False, True):
        lagging, err = replay(log, cfg.eps_idnn, cfg.control_period, cfg.idnn_tol, predict, n,
                              args.slow_modes and predict)  # fmt: skip
        shares = " / ".join(f"{np.mean(err > t) * 100:.1f}" for t in (1e-3, 2e-3, 5e-3))
        print(f"  replay, {'predicted' if predict else 'paper'}: lagging {lagging} of "
              f"{len(err)} solved ticks; error > 1e-3 / 2e-3 / 5e-3 rad/s: {shares} %; p99 "
              f"{np.percentile(err, 99):.2e}")  # fmt: skip


if __name__ == "__main__":
    main()
