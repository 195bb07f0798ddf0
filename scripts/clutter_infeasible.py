"""Why (8) has no solution on the clutter scenes' infeasible ticks: an exact LP on each tick.

    python scripts/clutter_infeasible.py [SCENARIO ...]   (default: panda-clutter iiwa14-clutter)

Each scenario is run once with ``log = "full"`` (each tick's J, commanded task velocity, escape
rows L v <= b and velocity box lo <= v <= hi, as the controller had them).  SciPy's HiGHS LP,
which shares no code with the controller, then decides on every tick the controller flagged
infeasible (and, as a control, on as many feasible ticks with rows) whether some v meets
J v = rdot and L v <= b within

    (a) the logged box (speed limits, joint-limit braking, the acceleration window),
    (b) the joint speed limits alone (|v_i| <= the servo's limit),
    (c) no bound at all,

and, for (b), whether removing any single row would make it feasible, and how many times the
speed limits the slowest solution needs (min over v of max_i |v_i| / limit_i; above 1: no
solution within the limits).  On the ticks flagged unsafe (not even the rows met) the same
three questions for the rows alone, L v <= b.  Prints the counts, the pairs whose rows the
flagged ticks hold and those percentiles.  A flagged tick whose certificate margin is below
HiGHS's feasibility tolerance (1e-9 here) may read feasible to HiGHS; such ticks are counted
apart.
"""

from __future__ import annotations

import sys
from collections import Counter

import numpy as np
from scipy.optimize import linprog

from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario

TOL = 1e-9  # HiGHS's primal feasibility tolerance here
OPTIONS = {"primal_feasibility_tolerance": TOL, "dual_feasibility_tolerance": TOL}


def feasible(J, rdot, L, b, lo=None, hi=None) -> bool:
    """Whether some v meets J v = rdot, L v <= b (and lo <= v <= hi), by HiGHS; J None: the
    rows alone."""
    n = L.shape[1] if J is None else J.shape[1]
    bounds = [(None, None)] * n if lo is None else list(zip(lo, hi, strict=True))
    res = linprog(np.zeros(n), A_ub=L if len(L) else None, b_ub=b if len(L) else None,
                  A_eq=J, b_eq=rdot, bounds=bounds, method="highs", options=OPTIONS)  # fmt: skip
    if res.status not in (0, 2):
        raise RuntimeError(f"HiGHS: {res.message}")
    return res.status == 0


def speed_factor(J, rdot, L, b, vmax) -> float:
    """min over v with J v = rdot, L v <= b of max_i |v_i| / vmax_i (inf: none at all)."""
    n = J.shape[1]
    scale = -np.asarray(vmax, dtype=float)[:, None]
    a_ub = np.block([[np.eye(n), scale], [-np.eye(n), scale], [L, np.zeros((len(L), 1))]])
    bounds = [(None, None)] * n + [(0, None)]
    res = linprog(np.r_[np.zeros(n), 1.0], A_ub=a_ub, b_ub=np.r_[np.zeros(2 * n), b],
                  A_eq=np.c_[J, np.zeros(len(J))], b_eq=rdot, bounds=bounds, method="highs",
                  options=OPTIONS)  # fmt: skip
    return float(res.x[-1]) if res.status == 0 else np.inf


def analyse(name: str) -> None:
    scenario = load_scenario(name)
    sim = build_simulation(scenario)
    names = [link.name for link in sim.arm.links]
    obstacles = [ob.name for ob in scenario.obstacles]
    vmax = np.asarray(sim.controller.velocity_limits, dtype=float)
    res = run(scenario, log="full")
    log = res.log
    flagged = np.flatnonzero(log["status"] == 2)
    others = np.flatnonzero((log["status"] <= 1) & (log["active_rows"] > 0))
    control = others[np.linspace(0, len(others) - 1, min(len(flagged), len(others))).astype(int)]
    n = Counter()
    pairs: Counter[str] = Counter()
    factors = []
    for k in control:
        r = int(log["active_rows"][k])
        n["control"] += feasible(log["J"][k], log["rdot_cmd"][k], log["L"][k][:r],
                                 log["b"][k][:r], log["lo"][k], log["hi"][k])  # fmt: skip
    for k in flagged:
        r = int(log["active_rows"][k])
        J, rdot, L, b = log["J"][k], log["rdot_cmd"][k], log["L"][k][:r], log["b"][k][:r]
        if log["infeasibility_margin"][k] < TOL:
            n["tiny margin"] += 1
        n["a"] += not feasible(J, rdot, L, b, log["lo"][k], log["hi"][k])
        if feasible(J, rdot, L, b, -vmax, vmax):
            continue
        n["b"] += 1
        n["c"] += not feasible(J, rdot, L, b)
        n["one row"] += any(feasible(J, rdot, L[np.arange(r) != i], b[np.arange(r) != i],
                                     -vmax, vmax) for i in range(r))  # fmt: skip
        factors.append(speed_factor(J, rdot, L, b, vmax))
        for p in log["row_pair"][k][:r]:
            link, ob = divmod(int(p), len(obstacles))
            pairs[f"{names[link]}/{obstacles[ob]}" if link < len(names) else "self"] += 1
    ticks = len(log["t"])
    print(f"{name}: {ticks} ticks, {len(flagged)} flagged infeasible "
          f"({100 * len(flagged) / ticks:.2f} %, {n['tiny margin']} with a certificate margin "
          f"below {TOL:g}); no v for (a) the logged box on {n['a']}, (b) the speed limits alone "
          f"on {n['b']}, (c) no bound on {n['c']}; control: {n['control']} of {len(control)} "
          f"unflagged ticks with rows feasible")  # fmt: skip
    if factors:
        finite = [x for x in factors if np.isfinite(x)]
        need = f"; {len(factors) - len(finite)} have no solution at any speed"
        if finite:
            f = np.percentile(finite, [0, 50, 90, 100])
            need += (f"; the slowest solution of the others needs {f[0]:.2f} / {f[1]:.1f} / "
                     f"{f[2]:.1f} / {f[3]:.1f} x the speed limits (min/p50/p90/max)")  # fmt: skip
        print(f"  (b) ticks: any one row removed makes {n['one row']} of {n['b']} feasible "
              f"within the limits{need}")  # fmt: skip
        print("  rows on those ticks: " + ", ".join(f"{k} {v}" for k, v in pairs.most_common(6)))
    unsafe = np.flatnonzero(log["status"] == 3)  # not even the rows met: the rows alone
    u = Counter()
    for k in unsafe:
        r = int(log["active_rows"][k])
        L, b = log["L"][k][:r], log["b"][k][:r]
        u["a"] += not feasible(None, None, L, b, log["lo"][k], log["hi"][k])
        u["b"] += not feasible(None, None, L, b, -vmax, vmax)
        u["c"] += not feasible(None, None, L, b)
    if len(unsafe):
        print(f"  {len(unsafe)} unsafe ticks: the rows alone have no v within (a) the logged "
              f"box on {u['a']}, (b) the speed limits alone on {u['b']}, (c) no bound on "
              f"{u['c']}")  # fmt: skip
    print(
        f"  hand error over the run {res.metrics['max_position_error_m'] * 1e3:.2f} mm, "
        f"contact steps {res.metrics['contact_steps']}"
    )


if __name__ == "__main__":
    for arg in sys.argv[1:] or ["panda-clutter", "iiwa14-clutter"]:
        analyse(arg)
