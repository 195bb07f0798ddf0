"""Time to build a polytope obstacle from many points (``Polytope.from_vertices``: the convex
hull and the de-duplication of its coplanar facet planes), points on a 0.1 m sphere; then a
``Controller`` on the PA10 with a mesh geom of N points as its obstacle (a hull of more than
512 facets is avoided by an outer polytope of support planes within max_error: its facets and
certified error are printed).

    python scripts/bench_hull.py [N ...]      # default 2000 8000 20000 100000
"""

from __future__ import annotations

import sys
import time

import mujoco
import numpy as np

import neuroavoid
from neuroavoid.arm.pa10 import SCENE_XML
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
    for n in sizes:
        points = rng.normal(size=(n, 3))
        points *= 0.1 / np.linalg.norm(points, axis=1)[:, None]
        spec = mujoco.MjSpec.from_file(str(SCENE_XML))
        spec.add_mesh(name="cloud", uservert=points.ravel().tolist())
        body = spec.worldbody.add_body(name="ob", pos=[0.5, 0.3, 0.6], mocap=True)
        body.add_geom(name="cloud_geom", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="cloud")
        model = spec.compile()
        start = time.perf_counter()
        ctrl = neuroavoid.Controller(model, "ee", ["cloud_geom"])
        wall = time.perf_counter() - start
        frame = ctrl.obstacles[0]
        print(
            f"{n:7d}-vertex mesh obstacle: Controller built in {wall:6.2f} s, "
            f"{frame.polytope.n_facets} facets, error {frame.approximation_error * 1e3:.2f} mm"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
