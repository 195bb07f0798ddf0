"""Time to build a polytope obstacle from many points (``Polytope.from_vertices``: the convex
hull and the de-duplication of its coplanar facet planes), points on a 0.1 m sphere.

    python scripts/bench_hull.py [N ...]      # default 2000 8000 20000 100000
"""

from __future__ import annotations

import sys
import time

import numpy as np

from neuroavoid.geometry.polytope import Polytope


def main() -> int:
    sizes = [int(a) for a in sys.argv[1:]] or [2000, 8000, 20000, 100000]
    rng = np.random.default_rng(0)
    for n in sizes:
        points = rng.normal(size=(n, 3))
        points *= 0.1 / np.linalg.norm(points, axis=1)[:, None]
        start = time.perf_counter()
        poly = Polytope.from_vertices(points)
        wall = time.perf_counter() - start
        print(f"{n:7d} vertices: {poly.n_facets:7d} facets in {wall:6.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
