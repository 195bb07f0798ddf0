"""Facet pruning of many-faceted polytopes: the compiled GPNN runs on the skeleton facets plus
the facets nearest the link point; its distance is never above MuJoCo's, and near the arm it
stays within a few millimetres of it on a 6000-facet convex mesh."""

from __future__ import annotations

import ctypes
import dataclasses

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from neuroavoid.control import core
from neuroavoid.geometry.shapes import skeleton_order
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import ObstacleSpec, load_scenario

C = core.CONSTANTS
SKELETON, LOCAL, ABOVE = C["PRUNE_SKELETON"], C["PRUNE_LOCAL"], C["PRUNE_ABOVE"]


def _blob(path, n_points: int, seed: int = 0) -> int:
    """A convex OBJ mesh: the hull of random points on an ellipsoid (5 x 4 x 6 cm)."""
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n_points, 3))
    p = p / np.linalg.norm(p, axis=1)[:, None] * [0.05, 0.04, 0.06]
    hull = ConvexHull(p)
    lines = [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in p]
    for s in hull.simplices:
        a, b, c = p[s]
        if np.cross(b - a, c - a) @ a < 0:  # outward
            s = s[[0, 2, 1]]
        lines.append(f"f {s[0] + 1} {s[1] + 1} {s[2] + 1}")
    path.write_text("\n".join(lines) + "\n")
    return len(hull.simplices)


def test_skeleton_order():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(500, 3))
    A /= np.linalg.norm(A, axis=1)[:, None]
    order = skeleton_order(A, SKELETON, ABOVE)
    assert sorted(order) == list(range(500))  # a permutation
    assert np.array_equal(skeleton_order(A[:ABOVE], SKELETON, ABOVE), np.arange(ABOVE))
    first = A[order[:SKELETON]]
    dirs = np.array([(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)])[
        np.r_[0:13, 14:27]
    ]
    dirs = dirs / np.linalg.norm(dirs, axis=1)[:, None]
    best = (dirs @ A.T).max(axis=1)  # each direction's best facet is among the first ones
    assert np.allclose((dirs @ first.T).max(axis=1), best)


def test_prune_select_matches_an_independent_ranking():
    """The C selection: the skeleton, then the LOCAL highest a.C - e among the rest, facets
    with a multiplier (nu < 0) first; compared with numpy's sort on random problems (the C
    side scores chunks of 512 and passes on a chunk's facets below the least of its LOCAL
    lanes' maxima: some problems put the best facets one per lane)."""
    fn = core.LIB.na_prune_select
    dbl = ctypes.POINTER(ctypes.c_double)
    fn.argtypes = [dbl, dbl, dbl, dbl, ctypes.c_double, ctypes.c_longlong,
                   ctypes.POINTER(ctypes.c_longlong)]  # fmt: skip
    fn.restype = ctypes.c_longlong
    rng = np.random.default_rng(2)
    for trial in range(600):
        kind = trial % 3  # many facets, some active; few facets, none active; one per lane
        nf = int(rng.integers(ABOVE + 1, 3000 if kind == 0 else 200))
        A = rng.normal(size=(nf, 3))
        A /= np.linalg.norm(A, axis=1)[:, None]
        e = rng.uniform(0.01, 0.1, nf)
        nu = np.where(rng.uniform(size=nf) < 0.01, -rng.uniform(size=nf), rng.uniform(size=nf))
        if kind > 0:
            nu = rng.uniform(size=nf)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        s = float(rng.uniform(0, 0.5))
        if kind == 2:  # the LOCAL best facets spread over distinct residues mod LOCAL
            best = SKELETON + rng.permutation(LOCAL) + LOCAL * rng.integers(0, 2, LOCAL)
            e[SKELETON:] = A[SKELETON:] @ (s * u) + rng.uniform(0.5, 1.0, nf - SKELETON)  # far
            e[best] = A[best] @ (s * u) + rng.uniform(0.001, 0.01, len(best))  # ... but these
        idx = np.zeros(SKELETON + LOCAL, dtype=np.int64)
        k = fn(*(np.ascontiguousarray(x).ctypes.data_as(dbl) for x in (A, e, nu, u)), s, nf,
               idx.ctypes.data_as(ctypes.POINTER(ctypes.c_longlong)))  # fmt: skip
        score = A[SKELETON:] @ (s * u) - e[SKELETON:] + 1e6 * (nu[SKELETON:] < 0)
        want = SKELETON + np.argsort(-score, kind="stable")[:LOCAL]
        assert k == SKELETON + LOCAL
        assert list(idx[:SKELETON]) == list(range(SKELETON))
        assert set(idx[SKELETON:]) == set(want)


@pytest.fixture(scope="module")
def mesh_run(tmp_path_factory):
    """A 6000-facet mesh moving at 5 cm/s toward the PA10's forearm for 2.5 s (from 12 cm)."""
    folder = tmp_path_factory.mktemp("mesh")
    n = _blob(folder / "blob.obj", 3002)
    assert n == 6000
    sc = load_scenario("pa10-crossing")
    mid = np.array([-0.1485, 0.0, 0.805])  # the forearm's middle at home
    normal = np.array([0.0, 1.0, 0.0])
    ob = ObstacleSpec("blob", shape="mesh", mesh=str(folder / "blob.obj"),
                      origin=tuple(mid + 0.16 * normal), path="line",
                      velocity=tuple(-0.05 * normal))  # fmt: skip
    return run(dataclasses.replace(sc, obstacles=(ob,), duration=2.5))


@pytest.mark.slow
def test_pruned_distance_is_never_above_the_truth(mesh_run):
    log = mesh_run.log
    truth = log["segment_distance"]
    used = np.minimum(log["gpnn_distance"], log["gpnn_bound"])
    ok = np.isfinite(used)
    assert np.all(used[ok] <= truth[ok] + 1e-9)


def test_pruned_distance_is_close_near_the_arm(mesh_run):
    """Within d2 + 5 cm of a link, the distance acted on is within 10 mm of MuJoCo's on the
    6000-facet mesh (measured: see docs/reproduction.md; a first selection, by the link's
    ends and without the skeleton facets, was 89 mm low on the full crossing)."""
    log, cfg = mesh_run.log, mesh_run.scenario.controller
    truth = log["segment_distance"]
    near = truth < cfg.d2 + cfg.broad_phase_margin
    assert near[:, 1].sum() > 500  # the forearm was near for a good part of the run
    used = np.minimum(log["gpnn_distance"], log["gpnn_bound"])
    assert np.nanmax(np.abs(used - truth)[near]) < 0.010
    assert mesh_run.metrics["contact_steps"] == 0
