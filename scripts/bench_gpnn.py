"""Cost of the GPNN per pair per tick (tracking mode, paper's eps and 1 ms period) vs. pair count.

    python scripts/bench_gpnn.py [--ticks 50]

Prints microseconds per tick and per pair-tick for 1, 10 and 100 pairs, all advanced together.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from neuroavoid.geometry.polytope import Polytope, pad_polytopes
from neuroavoid.reference.gpnn import GPNN
from neuroavoid.sim.scenes import PAPER_TETRAHEDRON


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=50)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    tetra = Polytope.from_vertices(PAPER_TETRAHEDRON)
    print(f"{'pairs':>6} {'us/tick':>10} {'us/pair-tick':>13} {'Euler steps/tick':>17}")
    for pairs in (1, 10, 100):
        A, e = pad_polytopes([tetra] * pairs)
        seg = np.stack([[[0, 0, 0.317], [-0.318, 0, 0.635]]] * pairs) + rng.normal(
            0, 0.05, (pairs, 1, 3)
        )
        net = GPNN(pairs, A.shape[1])
        net.set_problem(A, e, seg)
        net.converge(tol=1e-10)
        drift = np.array([1e-4, 0, 0])
        start = time.perf_counter()
        for _ in range(args.ticks):
            seg = seg + drift  # the links move 0.1 mm per tick: a new problem every tick
            net.set_problem(A, e, seg)
            net.advance(1e-3)
        per_tick = (time.perf_counter() - start) / args.ticks * 1e6
        steps = int(np.ceil(1e-3 / (net._h_over_eps.min() * net.eps)))
        print(f"{pairs:>6} {per_tick:>10.0f} {per_tick / pairs:>13.1f} {steps:>17}")
    print("(one process, numpy; cost grows sub-linearly: the per-step overhead is shared)")


if __name__ == "__main__":
    main()
