"""Obstacle shapes (primitives through circumscribed polytopes, meshes, geoms of the user's
model, callbacks) and their errors, against MuJoCo's exact geometry."""

from __future__ import annotations

import dataclasses
import warnings

import mujoco
import numpy as np
import pytest

from neuroavoid import GeometryError, ParameterError, UnknownNameError
from neuroavoid.arm.pa10 import SCENE_XML
from neuroavoid.geometry.shapes import NonConvexMeshWarning, shape_polytope
from neuroavoid.sim.checks import ObstacleStartsNearWarning
from neuroavoid.sim.runner import build_simulation, run
from neuroavoid.sim.scenario import ObstacleSpec, Scenario, load_scenario

PRIMITIVES = [
    ("sphere", (0.05,)),
    ("ellipsoid", (0.06, 0.04, 0.03)),
    ("capsule", (0.03, 0.06)),
    ("cylinder", (0.04, 0.05)),
    ("box", (0.03, 0.04, 0.05)),
]


@pytest.mark.parametrize(("kind", "size"), PRIMITIVES)
def test_primitive_polytope_contains_the_shape_within_the_stated_error(kind, size):
    """From 300 random probe points (5-30 cm away), the distance to the circumscribed polytope
    is never larger than MuJoCo's exact distance to the shape and at most the stated error
    smaller; the error respects the requested bound."""
    approx = shape_polytope(kind, size, max_error=0.004)
    assert approx.error <= 0.004
    assert (approx.error == 0) == (kind == "box")
    spec = mujoco.MjSpec()
    gtype = getattr(mujoco.mjtGeom, f"mjGEOM_{kind.upper()}")
    spec.worldbody.add_geom(name="exact", type=gtype, size=[*size, *[0] * (3 - len(size))])
    spec.add_mesh(name="poly", uservert=approx.polytope.vertices.ravel().tolist())
    spec.worldbody.add_geom(name="poly", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="poly")
    probe = spec.worldbody.add_body(name="probe", mocap=True)
    probe.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1e-4, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    gaps = []
    for _ in range(300):
        u = rng.normal(size=3)
        data.mocap_pos[0] = u / np.linalg.norm(u) * rng.uniform(0.1, 0.3)
        mujoco.mj_kinematics(model, data)
        exact = mujoco.mj_geomDistance(model, data, 0, 2, 1.0, None)
        poly = mujoco.mj_geomDistance(model, data, 1, 2, 1.0, None)
        gaps.append(exact - poly)
    gaps = np.array(gaps)
    assert gaps.min() >= -2e-6  # the polytope contains the shape
    assert gaps.max() <= approx.error + 2e-6
    if kind != "box":
        assert gaps.max() > 0.2 * approx.error  # the stated error is not a loose guess


def test_bad_primitive_sizes_are_refused():
    with pytest.raises(ParameterError, match="a sphere needs size = 1 positive"):
        ObstacleSpec("ball", shape="sphere", size=(0.1, 0.2))
    with pytest.raises(ParameterError, match="a box needs size = 3 positive"):
        ObstacleSpec("b", shape="box", size=(0.1, -0.2, 0.1))
    with pytest.raises(ParameterError, match="unknown shape 'torus'"):
        ObstacleSpec("t", shape="torus", size=(0.1, 0.02))
    with pytest.raises(ParameterError, match="path 'callback' and motion=<callable> go together"):
        ObstacleSpec("c", shape="sphere", size=(0.1,), path="callback")
    with pytest.raises(GeometryError, match="max_error must be a positive length"):
        shape_polytope("sphere", (0.05,), max_error=0.0)


def _pa10(obstacles, duration=0.3, model=None) -> Scenario:
    sc = dataclasses.replace(load_scenario("pa10-crossing"), duration=duration)
    sc = dataclasses.replace(sc, obstacles=tuple(obstacles))
    return sc if model is None else dataclasses.replace(sc, model=model)


def _dented_cube_obj(path) -> None:
    """A 10 cm cube whose top face is pushed 7.5 cm in at its centre (non-convex), as OBJ."""
    h = 0.05
    corners = [[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)]
    verts = np.array([*corners, [0, 0, 2 * h]])
    from scipy.spatial import ConvexHull

    faces = []
    centre = verts.mean(axis=0)
    for f in ConvexHull(verts).simplices:
        a, b, c = verts[f]
        if np.dot(np.cross(b - a, c - a), a - centre) < 0:
            f = f[[0, 2, 1]]
        faces.append(f)
    verts[8] = [0, 0, -0.5 * h]  # the apex pushed into the cube: a dent
    lines = [f"v {x} {y} {z}" for x, y, z in verts] + [
        f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces
    ]
    path.write_text("\n".join(lines) + "\n")


def test_non_convex_mesh_obstacle_warns_and_uses_its_hull(tmp_path):
    mesh = tmp_path / "dented.obj"
    _dented_cube_obj(mesh)
    ob = ObstacleSpec(
        "dented", shape="mesh", mesh=str(mesh), origin=(-0.6, -0.4, 0.5), path="static"
    )
    with pytest.warns(NonConvexMeshWarning, match="mesh 'dented_mesh' is not convex.*convex hull"):
        sim = build_simulation(_pa10([ob]))
    # The controller's polytope is the hull: the dent's apex is not a vertex of it.
    assert sim.obstacles[0].n_facets == 6  # the cube
    assert np.ptp(sim.obstacles[0].vertices[:, 2]) == pytest.approx(0.1, abs=1e-6)


def test_obstacle_starting_inside_a_link_is_refused():
    """A ball placed on the forearm at t = 0: a clear error naming the obstacle and the link."""
    sim = build_simulation(_pa10([]))
    seg = sim.arm.segments(sim.data)[1]
    centre = tuple(0.5 * (seg[0] + seg[1]))
    ob = ObstacleSpec("ball", shape="sphere", size=(0.05,), origin=centre, path="static")
    with pytest.raises(GeometryError, match="obstacle 'ball' starts inside link 'forearm'"):
        build_simulation(_pa10([ob]))


def test_obstacle_starting_within_d1_of_a_link_warns():
    """A ball whose surface starts 45 mm from the forearm's axis, 10 mm outside the forearm
    (radius 35 mm) but inside the paper's d1 = 50 mm on the segment, warns with the distance the
    controller sees; 80 mm away it does not."""
    sim = build_simulation(_pa10([]))
    a, b = sim.arm.segments(sim.data)[1]
    axis = (b - a) / np.linalg.norm(b - a)
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    radius = sim.arm.radii[1]

    def ball(gap):  # the ball's surface `gap` from the forearm's segment
        centre = 0.5 * (a + b) + (gap + 0.03) * side
        return ObstacleSpec("ball", shape="sphere", size=(0.03,), origin=tuple(centre),
                            path="static")  # fmt: skip

    assert radius < 0.045  # the ball is outside the real geom: no refusal
    near = r"'ball' starts 45\.0 mm from link 'forearm'"
    with pytest.warns(ObstacleStartsNearWarning, match=near):
        build_simulation(_pa10([ball(0.045)]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ObstacleStartsNearWarning)
        build_simulation(_pa10([ball(0.08)]))


def test_geom_of_the_users_model_as_obstacle():
    """A static box and a mocap sphere that are already in the user's spec, selected by name:
    the controller's distance equals MuJoCo's; the mocap one follows its path; the user's spec
    is not modified."""
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    spec.worldbody.add_geom(
        name="shelf", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.05, 0.02], pos=[-0.15, -0.2, 0.8]
    )
    body = spec.worldbody.add_body(name="drone", mocap=True, pos=[-0.15, 0.35, 0.8])
    body.add_geom(name="drone_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.04, 0, 0])
    n_before = len(spec.geoms)
    obstacles = [
        ObstacleSpec("shelf", shape="geom", geom="shelf", path="static"),
        ObstacleSpec("drone", shape="geom", geom="drone_geom", path="line", velocity=(0, -0.1, 0)),
    ]
    sc = _pa10(obstacles, duration=0.5, model=spec)
    # Every pair runs its network (the broad phase would pause these pairs beyond 0.15 m).
    sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, broad_phase=False))
    res = run(sc)
    assert len(spec.geoms) == n_before
    log = res.log
    np.testing.assert_allclose(log["obstacle_pos"][:, 0], [[-0.15, -0.2, 0.8]] * len(log["t"]))
    np.testing.assert_allclose(log["obstacle_pos"][:, 1, 1], 0.35 - 0.1 * log["t"], atol=1e-12)
    err = res.metrics["obstacle_approximation_error_m"]
    assert err["shelf"] == 0.0 and err["drone"] == 0.0  # a box and a sphere: both exact
    gap = log["segment_distance"] - log["gpnn_distance"]
    near = log["segment_distance"] < 0.3  # where the GPNN's tracking matters
    assert near[:, :, 0].any() and near[:, :, 1].any()
    # The box is exact: the GPNN's tracking error only (the 1 mm of the scenario issue).
    assert np.abs(gap[:, :, 0][near[:, :, 0]]).max() < 1e-3
    # The sphere is exact too: its network's tracking error only; its certified bound is the
    # true distance.
    assert np.abs(gap[:, :, 1][near[:, :, 1]]).max() < 1e-3
    np.testing.assert_allclose(log["gpnn_bound"][:, :, 1], log["segment_distance"][:, :, 1],
                               rtol=0, atol=1e-12)  # fmt: skip


def test_geom_obstacle_errors_name_the_fix():
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    spec.worldbody.add_geom(
        name="post", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05] * 3, pos=[-0.6, 0, 0.3]
    )
    with pytest.raises(UnknownNameError, match="'pillar'"):
        build_simulation(
            _pa10([ObstacleSpec("p", shape="geom", geom="pillar", path="static")], model=spec)
        )
    with pytest.raises(GeometryError, match="static in the model, so it cannot follow path 'line'"):
        build_simulation(
            _pa10([ObstacleSpec("p", shape="geom", geom="post", path="line")], model=spec)
        )
    with pytest.raises(GeometryError, match="is part of the arm"):
        build_simulation(_pa10([ObstacleSpec("p", shape="geom", geom="forearm", path="static")]))
    with pytest.raises(GeometryError, match="type mjGEOM_PLANE"):
        build_simulation(_pa10([ObstacleSpec("p", shape="geom", geom="floor", path="static")]))


def test_callback_motion_drives_the_obstacle():
    """A user callback gives the obstacle's world position and velocity; the log follows it."""

    def motion(t):
        return (-0.6 + 0.05 * t, -0.4, 0.5 + 0.02 * np.sin(t)), (0.05, 0.0, 0.02 * np.cos(t))

    ob = ObstacleSpec("bee", shape="capsule", size=(0.02, 0.04), path="callback", motion=motion)
    res = run(_pa10([ob], duration=0.4))
    t = res.log["t"]
    np.testing.assert_allclose(res.log["obstacle_pos"][:, 0, 0], -0.6 + 0.05 * t, atol=1e-12)
    np.testing.assert_allclose(res.log["obstacle_pos"][:, 0, 2], 0.5 + 0.02 * np.sin(t), atol=1e-12)


def test_oscillate_path_is_a_loop_through_its_origin_and_its_velocity_its_derivative(tmp_path):
    """path = "oscillate": amplitude * (sin(2 pi t / period + phase) - sin(phase)) per axis,
    from a TOML file: the obstacle starts at its origin, returns there after each period, and
    the logged velocity is the derivative of the logged position (central differences)."""
    src = load_scenario("pa10-crossing").source
    text = (
        open(src)
        .read()
        .replace(
            'path = "paper-half-circle"',
            """path = "oscillate"
amplitude = [0.05, 0.02, 0.03]
period = 0.25
phase = [0.0, 1.0, 2.0]""",
        )
    )
    path = tmp_path / "osc.toml"
    path.write_text(text.replace("duration = 10.0", "duration = 0.5"))
    sc = load_scenario(path)
    ob = sc.obstacles[0]
    times = np.array([0.0, 0.25, 0.5, 0.1])
    pos, vel = ob.frame_table(times)
    np.testing.assert_allclose(pos[:3], np.broadcast_to(ob.base(), (3, 3)), atol=1e-12)
    expected = ob.base() + np.array(ob.amplitude) * (
        np.sin(2 * np.pi * 0.1 / 0.25 + np.array(ob.phase)) - np.sin(ob.phase)
    )
    np.testing.assert_allclose(pos[3], expected, atol=1e-12)
    h = 1e-6
    fd = (ob.frame_table([0.1 + h])[0] - ob.frame_table([0.1 - h])[0]) / (2 * h)
    np.testing.assert_allclose(vel[3], fd[0], atol=1e-6)
    with pytest.raises(ParameterError, match="period must be > 0 s"):
        dataclasses.replace(ob, period=0.0)


@pytest.fixture(scope="module")
def three_runs():
    sc = load_scenario("pa10-three")
    runs = {m: run(sc.with_method(m)) for m in ("none", "smooth")}
    runs["replay"] = run(dataclasses.replace(sc.with_method("none"), obstacle_collides=False))
    return runs


def test_three_obstacles_of_different_shapes_at_once(three_runs):
    """pa10-three: a sphere, a cylinder and a box moving at once.  Each one's path crosses the
    arm (replayed without collisions, each penetrates a link); without avoidance the arm is
    hit; with it there is no contact, tracking stays within 1 mm, and the sphere and the box
    came inside d2 (the avoidance acted on them; having moved round the sphere, the arm passes
    the cylinder 106 mm away, beyond d2)."""
    replay, none, smooth = three_runs["replay"], three_runs["none"], three_runs["smooth"]
    assert (replay.log["clearance"].min(axis=(0, 1)) < 0).all()
    assert none.metrics["contact_steps"] > 0
    m = smooth.metrics
    assert m["contact_steps"] == 0
    assert (smooth.log["clearance"] >= 0).all()
    assert m["max_position_error_m"] < 1e-3
    d1, d2 = smooth.scenario.controller.d1, smooth.scenario.controller.d2
    closest = smooth.log["segment_distance"].min(axis=(0, 1))
    assert (closest >= d1 - 0.005).all()
    assert (closest < d2).sum() >= 2
    assert set(m["obstacle_approximation_error_m"]) == {"ball", "can", "brick"}
    assert m["obstacle_approximation_error_m"]["brick"] == 0.0
    assert m["obstacle_approximation_error_m"]["ball"] == 0.0  # a sphere: exact
    assert 0 < m["obstacle_approximation_error_m"]["can"] <= 0.005


def test_an_obstacle_through_the_pedestal_is_a_contact_of_the_base():
    """A cube passing 40 mm deep through the PA10's pedestal (a world-fixed body: MuJoCo
    collides no two world-fixed bodies, and no joint can move it away) counts as contact steps,
    and the safety check labels the case unavoidable, naming the pedestal (#27 item 1)."""
    from neuroavoid.campaign.cases import _classify

    cube = ObstacleSpec("cube", shape="box", size=(0.03, 0.03, 0.03), origin=(-0.5, 0.0, 0.1),
                        path="line", velocity=(0.25, 0.0, 0.0))  # fmt: skip
    res = run(dataclasses.replace(_pa10([cube], duration=3.0), obstacle_collides=False))
    hit = np.flatnonzero(res.log["contact_steps"] > 0)
    assert res.metrics["contact_steps"] > 0 and hit.size
    # inside the pedestal (a cylinder of radius 0.09 m at the origin) while the cube overlaps it
    t = res.log["t"][hit]
    assert t.min() > (0.5 - 0.09 - 0.03) / 0.25 - 0.01 and t.max() < (0.5 + 0.09 + 0.03) / 0.25
    case = _classify(res)
    assert case.outcome == "unavoidable" and "base_pedestal" in case.reason
