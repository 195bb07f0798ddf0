"""The GPNN on exact spheres and capsules (``neuroavoid.reference.exact.ExactGPNN``, ``exact_pair``
in
``neuroavoid/control/_core.c``) against MuJoCo's ``mj_geomDistance`` and against a closed form
written
here (the KKT cases of the two-variable box QP, not the implementation's clamped stationary
pair): after convergence the distance is within 1e-6 m and the certified bound is never above
the truth, on 1000 random (segment, sphere) and 1000 random (segment, capsule) pairs with
touching, crossing, parallel and nearly parallel cases among them.
"""

from __future__ import annotations

import inspect

import mujoco
import numpy as np
import pytest

from neuroavoid.arm.pa10 import EE_SITE, SCENE_XML, pa10_arm
from neuroavoid.control import kernels
from neuroavoid.control.config import ControllerConfig
from neuroavoid.control.controller import Controller, resolve_obstacles
from neuroavoid.reference import exact
from neuroavoid.reference.critical_points import segment_frame
from neuroavoid.reference.exact import ExactGPNN
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario

N_PAIRS = 1000
LINK_RADIUS = 1e-3  # the link's capsule in MuJoCo: truth = its distance + this radius

_MODEL = f"""
<mujoco>
  <worldbody>
    <body name="link" mocap="true">
      <geom name="link" type="capsule" size="{LINK_RADIUS} 0.1" contype="0" conaffinity="0"/>
    </body>
    <body name="obstacle" mocap="true">
      <geom name="sphere" type="sphere" size="0.05" contype="0" conaffinity="0"/>
      <geom name="capsule" type="capsule" size="0.05 0.1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
"""


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def _quat_z_to(v):
    """A quaternion (w, x, y, z) that turns the z axis onto the unit vector v."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, v)
    s, c = np.linalg.norm(axis), float(z @ v)
    if s < 1e-15:
        return np.array([1.0, 0, 0, 0]) if c > 0 else np.array([0.0, 1, 0, 0])
    half = 0.5 * np.arctan2(s, c)
    return np.array([np.cos(half), *(np.sin(half) * axis / s)])


def _random_pairs(seed: int, capsule: bool, n: int = N_PAIRS):
    """Segments (P, 2, 3), centres (P, 3), unit axes (P, 3), half lengths (P,), radii (P,):
    random, with axis-aligned links, surfaces a few µm to a few mm from the segment and
    crossing ones among them."""
    rng = np.random.default_rng(seed)
    P = n
    a = rng.uniform(-0.3, 0.3, (P, 3))
    u = _unit(rng.normal(size=(P, 3)))
    length = rng.uniform(0.05, 0.6, P)
    centre = rng.uniform(-0.3, 0.3, (P, 3))
    axis = _unit(rng.normal(size=(P, 3)))
    h = rng.uniform(0.01, 0.3, P) if capsule else np.zeros(P)
    r = rng.uniform(0.01, 0.12, P)
    k = P // 10
    # Axis-aligned links (the start pose's vertical hand).
    u[:k] = np.eye(3)[rng.integers(0, 3, k)]
    # Surfaces a few µm to a few mm from the segment (near contact), and crossing ones.
    near = slice(k, 3 * k)
    mid = a[near] + 0.5 * length[near, None] * u[near]
    side = _unit(np.cross(u[near], rng.normal(size=(2 * k, 3))))
    gap = np.r_[10.0 ** rng.uniform(-6, -3, k), -rng.uniform(0, 0.01, k)]
    # An axis perpendicular to side: the axis point nearest to mid is the centre, which sits
    # on the line mid + side * (r + gap).
    axis[near] = _unit(np.cross(side, rng.normal(size=(2 * k, 3))))
    centre[near] = mid + side * (r[near] + gap)[:, None]
    seg = np.stack([a, a + length[:, None] * u], axis=1)
    return seg, centre, _unit(axis), h, r


def _parallel_pairs(seed: int, n: int = 200):
    """Capsules parallel (half of them) and nearly parallel (tilt 1e-8..1e-2 rad) to the
    segment, and the tilts."""
    seg, centre, axis, h, r = _random_pairs(seed, True, n)
    rng = np.random.default_rng(seed + 100)
    u = _unit(seg[:, 1] - seg[:, 0])
    tilt = np.where(np.arange(n) < n // 2, 0.0, 10.0 ** rng.uniform(-8, -2, n))
    side = _unit(np.cross(u, rng.normal(size=(n, 3))))
    axis = _unit(u + np.tan(tilt)[:, None] * side)
    return seg, centre, axis, h, r, np.arccos(np.clip(np.einsum("pj,pj->p", u, axis), -1, 1))


def _closed_form(seg, centre, axis, h, r):
    """Segment-capsule distance by enumerating the KKT cases of min |p1 + s d1 - p2 - t d2|^2
    over [0, 1]^2: the interior stationary point (when the 2x2 system is regular and its
    solution lies inside) and the four edges (one parameter at a bound, the other clamped)."""
    out = np.empty(len(seg))
    for i, ((p1, q1), c, v, hh, rr) in enumerate(zip(seg, centre, axis, h, r, strict=True)):
        d1, p2, d2 = q1 - p1, c - hh * v, 2 * hh * v
        best = np.inf

        def dist(s, t, p1=p1, d1=d1, p2=p2, d2=d2):
            return float(np.linalg.norm(p1 + s * d1 - p2 - t * d2))

        H = np.array([[d1 @ d1, -d1 @ d2], [-d1 @ d2, d2 @ d2]])
        g = np.array([d1 @ (p1 - p2), -d2 @ (p1 - p2)])
        if abs(np.linalg.det(H)) > 1e-14 * max(1.0, np.abs(H).max()) ** 2:
            s, t = np.linalg.solve(H, -g)
            if 0 <= s <= 1 and 0 <= t <= 1:
                best = dist(s, t)
        for s in (0.0, 1.0):  # s at a bound: t clamped
            t = np.clip((d2 @ (p1 + s * d1 - p2)) / (d2 @ d2), 0, 1) if hh > 0 else 0.0
            best = min(best, dist(s, t))
        if hh > 0:
            for t in (0.0, 1.0):
                s = np.clip((d1 @ (p2 + t * d2 - p1)) / (d1 @ d1), 0, 1)
                best = min(best, dist(s, t))
        else:
            s = np.clip((d1 @ (p2 - p1)) / (d1 @ d1), 0, 1)
            best = min(best, dist(s, 0.0))
        out[i] = max(best - rr, 0.0)
    return out


def _mujoco_truth(seg, centre, axis, h, r, capsule: bool):
    """The segment distance from mj_geomDistance (link capsule of LINK_RADIUS + that radius;
    0 when the segment itself meets the obstacle)."""
    m = mujoco.MjModel.from_xml_string(_MODEL)
    d = mujoco.MjData(m)
    link, ob = m.geom("link").id, m.geom("capsule" if capsule else "sphere").id
    fromto = np.zeros(6)
    out = np.empty(len(seg))
    for i in range(len(seg)):
        p1, p2 = seg[i]
        half = 0.5 * np.linalg.norm(p2 - p1)
        m.geom_size[link] = [LINK_RADIUS, half, 0]
        m.geom_rbound[link] = half + LINK_RADIUS
        m.geom_size[ob] = [r[i], h[i], 0]
        m.geom_rbound[ob] = r[i] + h[i]
        d.mocap_pos[0], d.mocap_quat[0] = 0.5 * (p1 + p2), _quat_z_to(_unit(p2 - p1))
        d.mocap_pos[1], d.mocap_quat[1] = centre[i], _quat_z_to(axis[i])
        mujoco.mj_kinematics(m, d)
        dist = mujoco.mj_geomDistance(m, d, link, ob, 10.0, fromto)
        out[i] = max(dist + LINK_RADIUS, 0.0)
    return out


def _compiled_euler(w, p, v, h, r, u, length, c, n_steps):
    """The reference's Euler steps done by the compiled kernel (its bound, which needs the
    segment start, is not used)."""
    kernels.exact_steps(w, np.zeros_like(p), p, v, h, r, u, length, c, n_steps)


@pytest.fixture(params=["c", "numpy"])
def backend(request, monkeypatch):
    """The network's Euler steps from the compiled kernel (swapped into the reference here:
    the reference itself runs on numpy alone) or the numpy reference."""
    if request.param == "c":
        monkeypatch.setattr(exact, "_exact_euler", _compiled_euler)
    return request.param


@pytest.mark.slow
@pytest.mark.parametrize("capsule", [False, True], ids=["sphere", "capsule"])
def test_converged_distance_and_bound_against_mujoco_and_closed_form(capsule, backend):
    seg, centre, axis, h, r = _random_pairs(7 + capsule, capsule)
    truth = _mujoco_truth(seg, centre, axis, h, r, capsule)
    closed = _closed_form(seg, centre, axis, h, r)
    # The two truths agree (MuJoCo's own rounding on nearly parallel capsules: ~1e-9 m).
    np.testing.assert_allclose(truth, closed, rtol=0, atol=1e-8)
    net = ExactGPNN(N_PAIRS)
    net.set_problem(centre, axis, h, r, seg)
    out, steps = net.converge(tol=1e-12, max_steps=200_000)
    assert out.residual.max() <= 1e-12, steps
    oc = np.linalg.norm(out.critical_point - out.obstacle_point, axis=1)
    for ref in (truth, closed):
        assert np.abs(oc - ref).max() < 1e-6
        assert np.abs(out.distance - ref).max() < 1e-6
    # The certified bound (the reference's and the compiled one): never above the truth
    # (rounding aside), whatever the state.
    a = seg[:, 0]
    u, length = segment_frame(a, seg[:, 1])
    w = np.c_[out.obstacle_point - a, net.s]
    _, compiled = kernels.exact_steps(w, a, centre - a, axis, h, r, u, length, w[:, 3], 0)
    for bound in (out.bound, compiled):
        assert np.all(bound <= closed + 1e-12)
        assert np.all(bound <= truth + 1e-8)
        assert np.abs(bound - closed).max() < 1e-12
    assert np.all(out.distance <= out.bound)
    # The network's points lie in their sets: O in the capsule, C on the segment.
    proj = exact.capsule_project(out.obstacle_point, centre, axis, h, r)
    assert np.abs(proj - out.obstacle_point).max() < 1e-12
    s = net.s
    assert np.all((s >= 0) & (s <= np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)))


PARALLEL_STEPS = 200_000
PARALLEL_NUMPY_STEPS = 10_000


@pytest.mark.slow
def test_parallel_capsules(monkeypatch):
    """Parallel and nearly parallel capsules: the bound is exact whatever the tilt; the network
    flows along the valley of nearly equal distances at a speed proportional to the tilt (as
    the polytope GPNN does near a face), so after 200000 steps its distance error is within
    the valley's depth, tilt x segment length (at most 4.8e-7 m measured, tilts 1e-5..1e-4).

    The 200000 steps are the compiled kernel's (the 26 pairs that never settle make the numpy
    reference take 24 s, its per-step overhead); the numpy reference runs the first 10000 of
    them on the same pairs and must give the same state (measured: 2.4e-14 m apart; after all
    200000 steps the two are 2.4e-13 m apart and meet every assertion below alike)."""
    seg, centre, axis, h, r, tilt = _parallel_pairs(21)
    truth = _mujoco_truth(seg, centre, axis, h, r, True)
    closed = _closed_form(seg, centre, axis, h, r)
    np.testing.assert_allclose(truth, closed, rtol=0, atol=1e-8)
    ref = ExactGPNN(len(seg))  # numpy steps
    ref.set_problem(centre, axis, h, r, seg)
    ref_out, _ = ref.converge(tol=1e-12, max_steps=PARALLEL_NUMPY_STEPS)
    monkeypatch.setattr(exact, "_exact_euler", _compiled_euler)
    net = ExactGPNN(len(seg))
    net.set_problem(centre, axis, h, r, seg)
    early, _ = net.converge(tol=1e-12, max_steps=PARALLEL_NUMPY_STEPS)
    np.testing.assert_allclose(early.obstacle_point, ref_out.obstacle_point, rtol=0, atol=1e-12)
    np.testing.assert_allclose(net.s, ref.s, rtol=0, atol=1e-12)
    # The same schedule as one converge(max_steps=200000) call: the state carries over.
    out, _ = net.converge(tol=1e-12, max_steps=PARALLEL_STEPS - PARALLEL_NUMPY_STEPS)
    assert np.all(out.bound <= closed + 1e-12)
    np.testing.assert_allclose(out.bound, closed, rtol=0, atol=1e-12)
    oc = np.linalg.norm(out.critical_point - out.obstacle_point, axis=1)
    length = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
    assert np.all(np.abs(oc - closed) <= tilt * length + 1e-8)
    assert np.abs(oc - closed)[tilt == 0].max() < 1e-6


def test_bound_holds_for_any_state():
    """The bound does not depend on the network's state: the same from random states and
    after a single Euler step from them."""
    seg, centre, axis, h, r = _random_pairs(3, True)
    closed = _closed_form(seg, centre, axis, h, r)
    net = ExactGPNN(N_PAIRS)
    rng = np.random.default_rng(0)
    net.set_problem(centre, axis, h, r, seg)
    net.x[:] = rng.uniform(-1, 1, (N_PAIRS, 3))
    net.s[:] = rng.uniform(-1, 1, N_PAIRS)
    out = net.advance(1e-4 / 3)  # one partial step
    assert np.all(out.bound <= closed + 1e-12)
    assert np.all(out.distance <= closed + 1e-12)


@pytest.mark.parametrize("c", [0.3, 1.0, 1.45])
def test_euler_steps_never_move_away_from_the_solution(c):
    """Stability of the stated step bound: the relaxed projected-gradient step with
    c = h / eps < 3/2 is Fejer-monotone (|w - w*| never grows) on pairs with a unique
    minimiser (a sphere a positive distance from a segment)."""
    seg, centre, axis, h, r = _random_pairs(11, False)
    keep = _closed_form(seg, centre, axis, h, r) > 1e-3
    seg, centre, axis, r = seg[keep], centre[keep], axis[keep], r[keep]
    P = len(seg)
    a = seg[:, 0]
    u, length = segment_frame(seg[:, 0], seg[:, 1])
    star = np.zeros((P, 4))
    kernels.exact_steps(star, a, centre - a, axis, np.zeros(P), r, u, length, np.ones(P), 20_000)
    rng = np.random.default_rng(1)
    w = np.c_[rng.uniform(-0.5, 0.5, (P, 3)), rng.uniform(-0.5, 0.5, P)]
    gap = np.linalg.norm(w - star, axis=1)
    for _ in range(3000):
        kernels.exact_steps(w, a, centre - a, axis, np.zeros(P), r, u, length, np.full(P, c), 1)
        now = np.linalg.norm(w - star, axis=1)
        assert np.all(now <= gap + 1e-12)
        gap = now
    assert gap.max() < 1e-6


def test_kernel_matches_numpy():
    """The compiled steps, residual and closed-form bound against the numpy reference."""
    seg, centre, axis, h, r = _random_pairs(5, True)
    h[::2] = 0.0  # spheres and capsules mixed
    a = seg[:, 0]
    u, length = segment_frame(seg[:, 0], seg[:, 1])
    rng = np.random.default_rng(2)
    w1 = np.c_[rng.normal(size=(N_PAIRS, 3)) * 0.2, rng.uniform(-0.1, 0.7, N_PAIRS)]
    w2 = w1.copy()
    c = rng.uniform(0.1, 1.0, N_PAIRS)
    res, bound = kernels.exact_steps(w1, a, centre - a, axis, h, r, u, length, c, 25)
    exact._exact_euler(w2, centre - a, axis, h, r, u, length, c, 25)
    np.testing.assert_allclose(w1, w2, rtol=0, atol=1e-14)
    parts = exact._exact_parts(w2, centre - a, axis, h, r, u, length)
    np.testing.assert_allclose(res, np.abs(parts).max(axis=1), rtol=0, atol=1e-14)
    np.testing.assert_allclose(bound, exact.exact_distance(a, u, length, centre, axis, h, r),
                               rtol=0, atol=1e-14)  # fmt: skip


def test_sphere_and_capsule_geoms_become_exact_obstacles():
    m = mujoco.MjModel.from_xml_string(_MODEL)
    frames = resolve_obstacles(m, ["sphere", "capsule", "obstacle"], 0.003)
    assert [f.shape for f in frames] == ["sphere", "capsule", "sphere", "capsule"]
    assert frames[1].size == (0.05, 0.1)
    assert all(f.approximation_error == 0 for f in frames)
    assert frames[1].bounding_ball()[1] == pytest.approx(0.15)
    old = resolve_obstacles(m, ["sphere"], 0.003, exact=False)[0]
    assert old.shape == "polytope" and 0 < old.approximation_error <= 0.003
    assert inspect.signature(Controller).parameters["exact_shapes"].default is True


def test_controller_tick_against_mujoco():
    """The compiled controller tick (``exact_pair`` in ``na_tick``) on the PA10 with a mocap
    sphere and a mocap capsule at 100 random poses near the arm: after its first (converged)
    step every pair's distance is MuJoCo's to the link capsule plus its radius, and the bound
    is that distance; then, following the obstacles 1 mm per tick, the bound stays exact and
    the acted-on distance never exceeds it."""
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    for name, kind, size in (
        ("ball", mujoco.mjtGeom.mjGEOM_SPHERE, [0.05, 0, 0]),
        ("rod", mujoco.mjtGeom.mjGEOM_CAPSULE, [0.03, 0.12, 0]),
    ):
        body = spec.worldbody.add_body(name=name, mocap=True, pos=[1, 1, 1])
        body.add_geom(name=f"{name}_geom", type=kind, size=size, contype=0, conaffinity=0)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    arm = pa10_arm(model)
    cfg = ControllerConfig(broad_phase=False)
    ctrl = Controller(model, EE_SITE, ["ball_geom", "rod_geom"], cfg, links=arm.links)
    assert [f.shape for f in ctrl.obstacles] == ["sphere", "capsule"]
    geoms = [model.geom("ball_geom").id, model.geom("rod_geom").id]
    rng = np.random.default_rng(4)
    mujoco.mj_kinematics(model, data)
    target = data.site(EE_SITE).xpos.copy()

    def truth():
        out = np.empty(ctrl.n_pairs)
        for pair, (link, ob) in enumerate(zip(ctrl.pair_link, ctrl.pair_obstacle, strict=True)):
            capsule = model.geom(arm.links[link].geom).id
            d = mujoco.mj_geomDistance(model, data, geoms[ob], capsule, 10.0, None)
            out[pair] = max(d + arm.radii[link], 0.0)
        return out

    for _ in range(100):
        for m in range(2):
            data.mocap_pos[m] = rng.uniform([-0.6, -0.4, 0.3], [0.3, 0.4, 1.1])
            data.mocap_quat[m] = _unit(rng.normal(size=4))
        ctrl.reset()
        out = ctrl.step(data, target, np.zeros(3))
        d = truth()
        np.testing.assert_allclose(out.distance, d, rtol=0, atol=1e-6)
        np.testing.assert_allclose(out.distance_bound, d, rtol=0, atol=1e-9)
    step = _unit(rng.normal(size=(2, 3))) * 1e-3
    for _ in range(300):
        data.mocap_pos[:2] += step
        data.time += 1e-3
        out = ctrl.step(data, target, np.zeros(3))
        d = truth()
        np.testing.assert_allclose(out.distance_bound, d, rtol=0, atol=1e-9)
        assert np.all(out.distance <= out.distance_bound)
        assert np.abs(out.distance - d).max() < 1e-4  # tracking a 1 m/s obstacle


def test_bundled_sphere_scenario():
    """pa10-crossing-sphere: the sphere crosses the forearm (without avoidance the arm is hit);
    with it, no contact, and the certified distance is the true one on every tick."""
    sc = load_scenario("pa10-crossing-sphere")
    assert run(sc.with_method("none")).metrics["contact_steps"] > 0
    res = run(sc)
    m, log = res.metrics, res.log
    assert m["contact_steps"] == 0 and m["swept_contact_steps"] == 0
    assert m["obstacle_approximation_error_m"] == {"ball": 0.0}
    assert m["max_certified_distance_excess_m"] < 1e-12
    assert m["max_certified_distance_deficit_m"] < 1e-12
    # The network's own |OC| where the avoidance acts (within d2): its tracking error only.
    seg, gd = log["segment_distance"], log["gpnn_distance"]
    near = seg < sc.controller.d2
    assert near.any()
    assert np.abs(gd - seg)[near].max() < 1e-8
