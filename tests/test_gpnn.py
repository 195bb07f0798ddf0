"""GPNN critical points against MuJoCo's distance query and exact geometry."""

from __future__ import annotations

import numpy as np
import pytest
from oracles import mujoco_segment_distances

from neuroavoid import GeometryError, ParameterError
from neuroavoid.control import kernels
from neuroavoid.geometry.polytope import Polytope, pad_polytopes, pad_vertices
from neuroavoid.reference import gpnn
from neuroavoid.reference.gpnn import GPNN, build_problem, segment_frame


@pytest.fixture
def compiled_steps(monkeypatch):
    """The reference network with its Euler steps done by the compiled kernel (the network the
    controller runs; test_kernels checks that the numpy steps equal it), for the property tests
    whose thousands of steps on a thousand pairs take minutes in numpy.

    Each pair is stepped on its own facets only (the kernel's ``n_facets``, as the controller
    runs it): the padding rows of ``pad_polytopes`` (``0 . x <= 1``, multiplier 0) never change
    a step, so the states are bit for bit those of stepping all q rows (checked on the hard set:
    identical distances, bounds, residuals and points), at a fraction of the cost when a few
    many-faceted hulls pad the batch (the hard set: 28 rows, 1006 of its 1200 polytopes have
    4 to 6 facets)."""

    def euler(w, nu, A, e, u, length, h_over_eps, n_steps):
        # Padding rows are trailing and zero; a real facet row is a unit vector.
        n_facets = np.count_nonzero(np.any(A != 0.0, axis=2), axis=1)
        for nf in np.unique(n_facets):
            i = np.flatnonzero(n_facets == nf)
            wi, nui, c = w[i], nu[i], h_over_eps[i]
            kernels.gpnn_steps(wi, nui, A[i], e[i], u[i], length[i], c, int(nf), n_steps)
            w[i], nu[i] = wi, nui

    monkeypatch.setattr(gpnn, "_euler", euler)


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def _well_shaped(pts, quality=0.05):
    """Tetrahedron quality 6 V / l_max^3 (0.117 for the regular one); slivers excluded."""
    a, b, c, d = pts
    vol = abs(np.dot(b - a, np.cross(c - a, d - a))) / 6
    lmax = max(np.linalg.norm(p - q) for p in pts for q in pts)
    return 6 * vol / lmax**3 > quality


def _random_shape(rng, kind):
    centre = rng.uniform(-0.3, 0.3, 3)
    if kind == "tetra":
        while True:
            pts = rng.normal(size=(4, 3)) * 0.08
            if _well_shaped(pts):
                return pts + centre
    if kind == "box":
        half = rng.uniform(0.02, 0.15, 3)
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
        rot = np.eye(3) if rng.uniform() < 0.3 else _random_rotation(rng)
        return corners @ rot.T + centre
    pts = rng.normal(size=(rng.integers(8, 16), 3)) * 0.08
    return pts + centre


def _random_segment(rng, kind, verts):
    centre = verts.mean(axis=0)
    length = rng.uniform(0.05, 0.5)
    if kind == "vertical":
        p1 = centre + rng.uniform(-0.3, 0.3, 3)
        return np.array([p1, p1 + [0, 0, length]])
    if kind == "axis":
        axis = np.zeros(3)
        axis[rng.integers(3)] = 1.0
        p1 = centre + rng.uniform(-0.3, 0.3, 3)
        return np.array([p1, p1 + length * axis])
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    if kind == "penetrating":
        t = rng.uniform(0.2, 0.8)
        p1 = centre - t * length * u
        return np.array([p1, p1 + length * u])
    if kind == "touching":
        # One end exactly on the surface: a vertex of the hull.
        v = verts[rng.integers(len(verts))]
        out = v - centre
        out /= np.linalg.norm(out)
        return np.array([v, v + length * out])
    if kind == "far":
        p1 = centre + 1.0 * u
        return np.array([p1, p1 + length * _random_rotation(rng)[:, 0]])
    p1 = centre + rng.uniform(-0.35, 0.35, 3)
    return np.array([p1, p1 + length * u])


SEGMENT_KINDS = ["generic", "generic", "vertical", "axis", "penetrating", "touching", "far"]


def _instances(n, seed):
    rng = np.random.default_rng(seed)
    verts, segs, kinds = [], [], []
    for i in range(n):
        shape = ("tetra", "box", "hull")[i % 3]
        v = _random_shape(rng, shape)
        kind = SEGMENT_KINDS[i % len(SEGMENT_KINDS)]
        verts.append(v)
        segs.append(_random_segment(rng, kind, Polytope.from_vertices(v).vertices))
        kinds.append((shape, kind))
    return verts, np.array(segs), kinds


def _unique_closest_pair(poly, seg, o, c, dist, tau=1e-5):
    """False where a small common slide along the segment keeps both points feasible."""
    v = c - o
    if dist < 1e-6:
        return False  # touching or penetrating: the contact set may be a patch
    u = (seg[1] - seg[0]) / np.linalg.norm(seg[1] - seg[0])
    if abs(np.dot(u, v)) > 1e-6 * dist:
        return True
    for s in (tau, -tau):
        t = np.dot(c + s * u - seg[0], seg[1] - seg[0]) / np.dot(seg[1] - seg[0], seg[1] - seg[0])
        if 0 <= t <= 1 and poly.contains(o + s * u, tol=1e-10):
            return False
    return True


@pytest.mark.slow
def test_converged_gpnn_matches_mj_geom_distance():
    """1050 random pairs: |OC| within 1e-5 m of mj_geomDistance, O and C within 1e-4 m if unique."""
    verts, segs, kinds = _instances(1050, seed=7)
    dist_ref, o_ref, c_ref, model, data = mujoco_segment_distances(verts, segs)
    polys = [Polytope.from_geom(model, data, model.geom(f"obst{i}").id) for i in range(len(verts))]
    A, e = pad_polytopes(polys)
    net = GPNN(len(polys), A.shape[1])
    net.set_problem(A, e, segs)
    out, _ = net.converge(tol=1e-9, max_steps=1_000_000)
    err = np.abs(out.distance - dist_ref)
    worst = int(np.argmax(err))
    assert err.max() < 1e-5, (err.max(), kinds[worst], out.residual[worst])
    # The network's pair is feasible: O in the obstacle, C on the segment.
    for i, poly in enumerate(polys):
        assert np.all(poly.A @ out.obstacle_point[i] <= poly.e + 1e-7)
    u = segs[:, 1] - segs[:, 0]
    t = np.einsum("pj,pj->p", out.critical_point - segs[:, 0], u) / np.einsum("pj,pj->p", u, u)
    off = out.critical_point - (segs[:, 0] + t[:, None] * u)
    assert np.all((t > -1e-7) & (t < 1 + 1e-7)) and np.abs(off).max() < 1e-7
    unique = [
        _unique_closest_pair(polys[i], segs[i], o_ref[i], c_ref[i], dist_ref[i])
        for i in range(len(polys))
    ]
    assert sum(unique) > 600  # most generic pairs are unique; the check below is not vacuous
    for i in np.flatnonzero(unique):
        np.testing.assert_allclose(
            out.obstacle_point[i], o_ref[i], atol=1e-4, err_msg=str(kinds[i])
        )
        np.testing.assert_allclose(
            out.critical_point[i], c_ref[i], atol=1e-4, err_msg=str(kinds[i])
        )


def test_segment_frame_for_vertical_and_axis_links():
    """Unit directions and lengths, exactly, for vertical, axis-aligned and oblique links."""
    p1 = np.zeros((4, 3))
    p2 = np.array([[0, 0, 1.0], [2.0, 0, 0], [0, 0.5, 0], [1.0, 1.0, 1.0]])
    u, length = segment_frame(p1, p2)
    np.testing.assert_allclose(length, [1.0, 2.0, 0.5, np.sqrt(3)], rtol=1e-15)
    np.testing.assert_allclose(u * length[:, None], p2, atol=1e-15)


@pytest.mark.parametrize("tilt", [0.0, 1e-8, 1e-5, 0.3])
def test_build_problem_is_problem_one(tilt):
    """Q's spectrum (0, 1, 1, 2) does not depend on the link's direction; K = [A, 0]; W holds
    exactly the segment; and the QP's optimum (quadprog) is the closest pair."""
    import quadprog

    box = Polytope.box([0.1, 0.1, 0.1])
    p1 = np.array([0.3, 0, -0.2])
    p2 = p1 + 0.4 * np.array([np.sin(tilt), 0.0, np.cos(tilt)])
    prob = build_problem(box.A, box.e, p1, p2)
    np.testing.assert_allclose(np.linalg.eigvalsh(prob.Q), [0, 1, 1, 2], atol=1e-14)
    np.testing.assert_array_equal(prob.K[:, :3], box.A)
    assert np.all(prob.K[:, 3] == 0)
    assert prob.w_lo[3] == 0 and prob.w_hi[3] == pytest.approx(0.4)
    G = prob.Q + 1e-12 * np.eye(4)
    C = np.vstack([-prob.K, [[0, 0, 0, 1]], [[0, 0, 0, -1]]]).T
    lower = np.concatenate([-prob.pi_hi, [0.0, -prob.w_hi[3]]])
    w = quadprog.solve_qp(G, np.zeros(4), C, lower)[0]
    Opt, Cpt = prob.a + w[:3], prob.a + w[3] * prob.u
    # Independently: the distance from a + s u to the box is convex in s; minimise it.
    from scipy.optimize import minimize_scalar

    def to_box(t):
        y = p1 + t * (p2 - p1)
        return np.linalg.norm(y - np.clip(y, -0.1, 0.1))

    best = minimize_scalar(to_box, bounds=(0, 1), method="bounded", options={"xatol": 1e-12})
    assert np.linalg.norm(Opt - Cpt) == pytest.approx(best.fun, abs=1e-9)
    assert np.all(box.A @ Opt <= box.e + 1e-9)


@pytest.mark.slow
def test_bound_is_a_lower_bound_in_any_state_and_tight_at_equilibrium(compiled_steps):
    """The certified bound never exceeds the exact distance, for random network states (not
    just converged ones), and equals |OC| once the network has settled.

    The bound is the reference's (numpy) whatever steps the network took; the 245500 steps to
    the equilibrium are the compiled kernel's (one pair alone runs the last 225500 of them,
    3.5 s of numpy overhead; measured against the numpy steps: all 200 pairs settled in both,
    bounds within 1.5e-16 m).  test_converged_gpnn_matches_mj_geom_distance converges the numpy
    steps."""
    import quadprog

    rng = np.random.default_rng(11)
    verts, segs, kinds = _instances(200, seed=3)
    polys = [Polytope.from_vertices(v) for v in verts]
    exact = []
    for poly, (a, b) in zip(polys, segs, strict=True):
        prob = build_problem(poly.A, poly.e, a, b)
        C = np.vstack([-prob.K, [[0, 0, 0, 1]], [[0, 0, 0, -1]]]).T
        lower = np.concatenate([-prob.pi_hi, [0.0, -prob.w_hi[3]]])
        w = quadprog.solve_qp(prob.Q + 1e-12 * np.eye(4), np.zeros(4), C, lower)[0]
        exact.append(np.linalg.norm(prob.a + w[:3] - prob.a - w[3] * prob.u))
    exact = np.array(exact)
    A, e = pad_polytopes(polys)
    V = pad_vertices(polys)
    net = GPNN(len(polys), A.shape[1])
    net.set_problem(A, e, segs, vertices=V)
    worst = -np.inf
    for _ in range(20):  # random states: multipliers and points anywhere
        net.nu[:] = rng.normal(size=net.nu.shape) * rng.uniform(0, 1, (len(polys), 1))
        net.x[:] = rng.normal(size=(len(polys), 3)) * 0.3
        net.s[:] = rng.uniform(-0.1, 0.6, len(polys))
        out = net.output()
        worst = max(worst, float(np.max(out.bound - exact)))
        assert np.all(out.distance <= out.bound + 1e-15)
    assert worst <= 1e-9, worst  # quadprog's own accuracy here (its ridge on s): ~1e-10
    net.reset()
    net.set_problem(A, e, segs, vertices=V)
    out, _ = net.converge(tol=1e-11, max_steps=400_000)
    settled = out.residual <= 1e-11
    assert settled.sum() > 150
    np.testing.assert_allclose(out.bound[settled], exact[settled], atol=1e-8)
    assert np.all(out.bound <= exact + 1e-9)


def test_warm_state_is_carried_between_ticks():
    """A converged state stays converged when the problem does not change (equilibrium)."""
    box = Polytope.box([0.1, 0.1, 0.1])
    A, e = pad_polytopes([box])
    net = GPNN(1, A.shape[1])
    seg = np.array([[[0.3, 0.05, -0.2], [0.3, 0.05, 0.2]]])
    net.set_problem(A, e, seg)
    out, _ = net.converge(tol=1e-12)
    assert out.distance[0] == pytest.approx(0.2, abs=1e-9)
    net.set_problem(A, e, seg)
    again = net.advance(1e-3)
    assert again.residual[0] < 1e-11
    np.testing.assert_allclose(again.critical_point, out.critical_point, atol=1e-11)


def test_bad_input_is_rejected():
    """Zero-length links, NaNs, bad eps and wrong shapes raise errors that name the problem."""
    with pytest.raises(GeometryError, match="zero length"):
        segment_frame([0, 0, 0], [0, 0, 0])
    with pytest.raises(GeometryError, match="NaN"):
        segment_frame([0, 0, np.nan], [0, 0, 1])
    with pytest.raises(ParameterError, match="eps"):
        GPNN(1, 6, eps=0.0)
    net = GPNN(2, 6)
    with pytest.raises(ParameterError, match="expected"):
        net.set_problem(np.zeros((1, 6, 3)), np.ones((1, 6)), np.zeros((1, 2, 3)))
    with pytest.raises(ParameterError, match="set_problem"):
        net.advance(1e-3)


def _well_conditioned(pair) -> bool:
    """A pair whose problem (1) is well-conditioned, judged from its exact solution only: a
    polytope of shape quality >= 0.01 (a tetrahedron of quality 0.01 settles in 4241 eps,
    docs/reproduction.md; this test gives at least 1e4), the link at least 1 mm clear of it
    (1000 times the 1e-6 m asked), and multipliers no larger than at a box's corner: the facets
    active at the exact obstacle point O take C - O as A_act^T lambda with lambda >= 0 and
    sum(lambda) <= 2 |C - O| (a face: 1, a box's edge: sqrt 2, its corner: sqrt 3)."""
    from scipy.optimize import nnls

    gap = pair.link_point - pair.obstacle_point
    if pair.quality < 0.01 or pair.distance < 1e-3:
        return False
    active = np.abs(pair.A @ pair.obstacle_point - pair.e) <= 1e-9
    lam, residual = nnls(pair.A[active].T, gap)
    return bool(residual <= 1e-9 * pair.distance and lam.sum() <= 2.0 * pair.distance)


@pytest.mark.slow
def test_hard_pairs_never_report_more_than_the_true_distance(compiled_steps):
    """The compiled network on 1200 hard pairs (tests/hard_pairs.py: flat slivers to quality
    1e-4, needles, wedges, links within 1e-6 rad of an axis, ends on vertices and edges) with
    exact distances, after at least 1e4 eps of network time from a cold start (every pair runs
    the stiffest pair's count, 296,848 Euler steps rounded up to 298,000 by the 2000-step
    chunks: 1e4 to 2.6e4 eps; measured, at exactly 1e4 eps each, 4 well-conditioned pairs, two
    slivers of quality 0.011-0.013, a near-axis box and a 6-facet plain one, are not yet within
    1e-6 m).

    Every pair's reported distance (and its certified bound) is at most the exact distance
    (measured: 1.4e-13 m over at worst).  Every well-conditioned pair (``_well_conditioned``:
    from the pair's geometry and its exact solution, not from the network) is also exact, within
    1e-6 m.  Measured: 1086 of 1200 within 1e-6 m, 277 of them well-conditioned; the rest are
    flat slivers (48), wedges (31), needles (16) and vertex/edge contacts whose multipliers grow
    large, reported below the truth (conservative).
    """
    from hard_pairs import hard_pairs

    pairs = hard_pairs(1200)
    polys = [Polytope(A=p.A, e=p.e, vertices=p.vertices) for p in pairs]
    A, e = pad_polytopes(polys)
    segs = np.array([[p.a, p.b] for p in pairs])
    truth = np.array([p.distance for p in pairs])
    net = GPNN(len(pairs), A.shape[1])
    net.set_problem(A, e, segs, vertices=pad_vertices(polys))
    steps = int(np.ceil(1e4 / net._h_over_eps.min()))  # >= 1e4 eps for every pair
    out, _ = net.converge(tol=1e-10, max_steps=steps, chunk=2000)
    over = out.distance - truth
    assert over.max() <= 1e-9, (over.max(), pairs[int(np.argmax(over))].kind)
    assert np.all(out.bound <= truth + 1e-9)
    exact = np.abs(over) <= 1e-6
    must = np.array([_well_conditioned(p) for p in pairs])
    assert must.sum() >= 100, must.sum()  # the criterion selects a real share of the set
    missed = [(i, pairs[i].kind, over[i]) for i in np.flatnonzero(must & ~exact)]
    assert not missed, missed
    kinds = np.array([p.kind for p in pairs])
    assert np.all(exact[kinds == "plain"] | (np.abs(over[kinds == "plain"]) <= 1e-5))
