"""Every logged tick of a run re-solved by quadprog: how far each command was from the exact
solution of problem (8), by status.

    neuroavoid run pa10-crossing --no-video --log full --out out/full
    python scripts/idnn_exactness.py out/full

The run must have been made with ``--log full`` (it records J, the commanded task velocity, the
escape rows and the box of every tick).  quadprog is independent of the controller's own exact
check; ticks it cannot solve (infeasible ones) are counted apart.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import quadprog

STATUSES = ("ok", "lagging", "infeasible", "unsafe")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="output folder of a run made with --log full")
    args = parser.parse_args()
    log = np.load(Path(args.run) / "log.npz")
    metrics = json.loads((Path(args.run) / "metrics.json").read_text())
    if "J" not in log:
        raise SystemExit(f"{args.run}: no full log; rerun with --log full")
    T, m, n = log["J"].shape
    errors: dict[str, list[float]] = {s: [] for s in STATUSES}
    refused = 0
    for k in range(T):
        rows = int(log["active_rows"][k])
        L, b = log["L"][k, :rows], log["b"][k, :rows]
        lo, hi = log["lo"][k], log["hi"][k]
        C = np.vstack([log["J"][k], -L, np.eye(n), -np.eye(n)]).T
        rhs = np.concatenate([log["rdot_cmd"][k], -b, lo, -hi])
        try:
            v = quadprog.solve_qp(np.eye(n), np.zeros(n), C, rhs, meq=m)[0]
        except ValueError:
            refused += 1
            continue
        status = STATUSES[int(log["status"][k])]
        errors[status].append(float(np.abs(v - log["qdot_cmd"][k]).max()))
    print(f"{args.run}: scenario {metrics.get('scenario')}, {T} ticks")
    print(f"{'status':>10} {'ticks':>7} {'max [rad/s]':>12} {'p99 [rad/s]':>12}")
    for status, errs in errors.items():
        if errs:
            e = np.array(errs)
            print(f"{status:>10} {len(e):>7} {e.max():>12.2e} {np.percentile(e, 99):>12.2e}")
    every = np.concatenate([np.array(e) for e in errors.values() if e] or [np.zeros(1)])
    print(f"{'all':>10} {every.size:>7} {every.max():>12.2e}   (quadprog refused {refused})")


if __name__ == "__main__":
    main()
