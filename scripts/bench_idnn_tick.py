"""Cost of one IDNN control period (Euler steps + the exact check + the fallback) on PA10-sized
problems (7 joints, 3 task rows, 0-12 escape rows), feasible and infeasible.

    python scripts/bench_idnn_tick.py [--cases 2000]

Each case is timed around one call of the compiled tick
(``neuroavoid.control.kernels.qp_tick``,
which includes the ctypes call and its argument conversion: an upper bound on the tick's own
cost).  Prints p50 / p99 / max per status.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_idnn_lockin import _infeasible, _instance  # noqa: E402

from neuroavoid.control.core import kernels  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=2000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    times: dict[str, list[float]] = {}
    kinds = ("plain", "degenerate", "ill-conditioned")
    bad = ("beyond the box", "rows against the task", "contradicting rows")
    for case in range(args.cases):
        if case % 2:
            L, b, J, rdot, lo, hi = _infeasible(rng, bad[case % 3])
        else:
            L, b, J, rdot, lo, hi = _instance(rng, kinds[case % 3])
        rho, sigma = np.zeros(len(b)), np.zeros(3)
        t0 = time.perf_counter()
        tick = kernels.qp_tick(L, b, J, rdot, lo, hi, rho, sigma, 1e-3, 1e-4, 1e-3)
        times.setdefault(tick.status, []).append(time.perf_counter() - t0)
    print(f"{'status':>11} {'ticks':>6} {'p50 [us]':>9} {'p99 [us]':>9} {'max [us]':>9}")
    for status, t in sorted(times.items()):
        us = np.array(t) * 1e6
        p50, p99 = np.percentile(us, 50), np.percentile(us, 99)
        print(f"{status:>11} {len(us):>6} {p50:>9.1f} {p99:>9.1f} {us.max():>9.1f}")


if __name__ == "__main__":
    main()
