"""neuroavoid.Controller in a user's own loop, checked from outside: against run() on the same
scenario, against MuJoCo's distances for obstacles of every kind read from MjData, and against
the physics for the obstacles' velocities."""

from __future__ import annotations

import dataclasses
import warnings

import mujoco
import numpy as np
import pytest

import neuroavoid
from neuroavoid.arm.pa10 import EE_SITE, SCENE_XML, pa10_arm
from neuroavoid.errors import ParameterError, UnknownNameError
from neuroavoid.sim.runner import build_simulation, run
from neuroavoid.sim.scenario import load_scenario

BOX = [0.04, 0.05, 0.06]  # [m] half sizes


def _scene() -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The PA10 with a box on a free body, one on a slide joint, a static one and a mocap body
    carrying a box (the (body, vertices) obstacle; the box geom there is its oracle)."""
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    wb = spec.worldbody
    box = {"type": mujoco.mjtGeom.mjGEOM_BOX, "size": BOX}
    free = wb.add_body(name="free_box", pos=[0.45, 0.3, 0.9])
    free.add_freejoint(name="free_box_joint")
    free.add_geom(name="free_geom", contype=0, conaffinity=0, **box)
    slider = wb.add_body(name="slider", pos=[-0.4, 0.35, 0.5])
    slider.add_joint(name="slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    slider.add_geom(name="slider_geom", contype=0, conaffinity=0, **box)
    wb.add_geom(name="pillar", pos=[0.5, -0.4, 0.4], contype=0, conaffinity=0, **box)
    carried = wb.add_body(
        name="carried", mocap=True, pos=[-0.3, -0.4, 0.9], quat=[0.9, 0.1, 0.3, 0.2]
    )
    carried.add_geom(name="carried_oracle", contype=0, conaffinity=0, group=4, **box)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    data.qvel[model.joint("slide").dofadr[0]] = 0.3
    mujoco.mj_forward(model, data)
    return model, data


def _corners() -> np.ndarray:
    return np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * BOX


OBSTACLES = ["free_geom", "slider_geom", "pillar", ("carried", _corners())]
ORACLE_GEOMS = ["free_geom", "slider_geom", "pillar", "carried_oracle"]


def _controller(model, **kw):
    links = pa10_arm(model).links
    return neuroavoid.Controller(model, EE_SITE, OBSTACLES, links=links, **kw)


def test_distances_of_every_obstacle_kind_match_mujoco():
    """The first step runs the GPNN to its equilibrium: each pair's distance is MuJoCo's
    distance to the link's capsule plus its radius (the segment distance), for a free body,
    a body on a slide joint, a static geom and vertices carried by a mocap body."""
    model, data = _scene()
    ctrl = _controller(model)
    r = data.site(EE_SITE).xpos.copy()
    out = ctrl.step(data, r, np.zeros(3))
    arm = ctrl.arm
    for pair, (link, obst) in enumerate(zip(ctrl.pair_link, ctrl.pair_obstacle, strict=True)):
        capsule = model.geom(arm.links[link].geom).id
        oracle = model.geom(ORACLE_GEOMS[obst]).id
        d = mujoco.mj_geomDistance(model, data, oracle, capsule, 10.0, None) + arm.radii[link]
        assert out.distance[pair] == pytest.approx(d, abs=1e-6), (link, obst)


def test_moving_obstacles_are_followed_with_their_velocities():
    """Physics moves the free box (falling) and the slider; the controller reads both from
    MjData each step, and its finite-difference velocities are the bodies' real ones."""
    model, data = _scene()
    # Every pair runs its network (the broad phase would pause these far pairs).
    ctrl = _controller(model, config=neuroavoid.ControllerConfig(broad_phase=False))
    r = data.site(EE_SITE).xpos.copy()
    for _ in range(200):
        out = ctrl.step(data, r, np.zeros(3))
        ctrl.apply(data, out)
        mujoco.mj_step(model, data)
    out = ctrl.step(data, r, np.zeros(3))
    frame_pos, frame_vel = ctrl.array("frame_pos"), ctrl.array("frame_vel")
    free = model.joint("free_box_joint")
    np.testing.assert_allclose(frame_pos[0], data.geom_xpos[model.geom("free_geom").id])
    # A backward difference over one 1 ms step: off by g dt / 2 = 4.9 mm/s.
    np.testing.assert_allclose(frame_vel[0, :3], data.qvel[free.dofadr[0] : free.dofadr[0] + 3],
                               atol=6e-3)  # fmt: skip
    assert frame_vel[0, 2] < -1.5  # it has been falling for 0.2 s
    slide_speed = data.qvel[model.joint("slide").dofadr[0]]
    assert frame_vel[1, 2] == pytest.approx(slide_speed, rel=1e-3)
    np.testing.assert_allclose(frame_vel[2], 0.0)  # the pillar stands still
    for pair, (link, obst) in enumerate(zip(ctrl.pair_link, ctrl.pair_obstacle, strict=True)):
        capsule = model.geom(ctrl.arm.links[link].geom).id
        oracle = model.geom(ORACLE_GEOMS[obst]).id
        d = mujoco.mj_geomDistance(model, data, oracle, capsule, 10.0, None) + ctrl.arm.radii[link]
        assert out.distance[pair] == pytest.approx(d, abs=2e-3)  # tracking, 1 ms per step


def test_broad_phase_pauses_far_pairs_with_a_certified_distance():
    """In the same scene with the broad phase on, pairs farther than d2 + margin (bounding
    balls) pause their network; their distance is a bound, never above MuJoCo's, and the
    command equals the one without the broad phase (far pairs give no escape row)."""
    model, data = _scene()
    data_off = mujoco.MjData(model)
    mujoco.mj_copyData(data_off, model, data)
    on = _controller(model)
    off = _controller(model, config=neuroavoid.ControllerConfig(broad_phase=False))
    r = data.site(EE_SITE).xpos.copy()
    paused = 0
    for _ in range(100):
        a, b = on.step(data, r, np.zeros(3)), off.step(data_off, r, np.zeros(3))
        np.testing.assert_allclose(a.qdot, b.qdot, atol=1e-12)
        culled = on.array("culled").astype(bool)
        paused += int(culled.sum())
        for pair in np.flatnonzero(culled):
            link, obst = on.pair_link[pair], on.pair_obstacle[pair]
            capsule = model.geom(on.arm.links[link].geom).id
            oracle = model.geom(ORACLE_GEOMS[obst]).id
            d = mujoco.mj_geomDistance(model, data, oracle, capsule, 10.0, None)
            d += on.arm.radii[link]
            assert a.distance[pair] <= d + 1e-9
            assert a.distance[pair] > on.config.d2 + on.config.broad_phase_margin
        on.apply(data, a)
        off.apply(data_off, b)
        mujoco.mj_step(model, data)
        mujoco.mj_step(model, data_off)
    assert paused > 100  # the broad phase acted


def test_given_obstacle_velocities_replace_the_finite_differences():
    model, data = _scene()
    ctrl = _controller(model)
    r = data.site(EE_SITE).xpos.copy()
    given = np.arange(12.0).reshape(4, 3)
    ctrl.step(data, r, np.zeros(3), obstacle_vel=given)
    np.testing.assert_array_equal(ctrl.array("frame_vel")[:, :3], given)
    with pytest.raises(ParameterError, match=r"obstacle_vel as \(4, 3\)"):
        ctrl.step(data, r, np.zeros(3), obstacle_vel=np.zeros(2))


def test_own_loop_equals_run():
    """Controller.step in a plain mj_step loop (the scenario's obstacle path written to the
    mocap body, its velocity given) reproduces run()'s log: the same compiled tick."""
    sc = dataclasses.replace(load_scenario("pa10-crossing"), duration=3.3)
    result = run(sc)
    assert result.log["active_rows"].max() > 0
    sim = build_simulation(sc)
    model, data = sim.model, sim.data
    geom = model.geom(sim.obstacle_geoms[0]).name
    ctrl = neuroavoid.Controller(model, EE_SITE, [geom], sc.controller, links=sim.arm.links)
    n = len(result.log["t"])
    frames, vels = sim.obstacle_table(np.arange(n + 1) * sc.timestep)
    mocap = sim.mocap_ids[0]
    for k in range(n):
        data.mocap_pos[mocap] = frames[k, 0]
        out = ctrl.step(data, result.log["r_des"][k], result.log["rdot_des"][k],
                        obstacle_vel=vels[k])  # fmt: skip
        np.testing.assert_allclose(out.qdot, result.log["qdot_cmd"][k], rtol=1e-12, atol=1e-12)
        ctrl.apply(data, out)
        mujoco.mj_step(model, data)


def test_reset_and_bad_data():
    model, data = _scene()
    ctrl = _controller(model)
    r = data.site(EE_SITE).xpos.copy()
    first = ctrl.step(data, r, np.zeros(3))
    ctrl.reset()
    again = ctrl.step(data, r, np.zeros(3))
    np.testing.assert_array_equal(first.qdot, again.qdot)
    other = mujoco.MjData(mujoco.MjModel.from_xml_path(str(SCENE_XML)))
    with pytest.raises(ParameterError, match="MjData of another model"):
        ctrl.step(other, r, np.zeros(3))
    with pytest.raises(ParameterError, match="target_pos"):
        ctrl.step(data, [0.0, 1.0], np.zeros(3))
    with pytest.raises(UnknownNameError, match="'nowhere'"):
        neuroavoid.Controller(model, EE_SITE, ["nowhere"])


def test_nan_target_is_refused_with_the_time():
    model, data = _scene()
    ctrl = _controller(model)
    match = r"target_pos \(t = 0\.0000 s\) must be 3 finite numbers \[m or m/s\], got \[nan"
    with pytest.raises(neuroavoid.ParameterError, match=match):
        ctrl.step(data, [np.nan, 0.0, 0.0], np.zeros(3))


def test_arm_without_velocity_actuators():
    """A raw model with no actuators: the chain and links are derived, ``step`` computes qdot
    for the user's own servo with the given limits, and ``apply`` says what is missing."""
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    for act in list(spec.actuators):
        spec.delete(act)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    with pytest.raises(ParameterError, match="pass velocity_limits"):
        neuroavoid.Controller(model, EE_SITE)
    ctrl = neuroavoid.Controller(model, EE_SITE, velocity_limits=[1.0] * 7)
    assert ctrl.actuators is None and len(ctrl.arm.links) >= 2
    mujoco.mj_kinematics(model, data)
    r = data.site(EE_SITE).xpos.copy()
    out = ctrl.step(data, r, [0.01, 0.0, 0.0])
    J = ctrl.array("J")
    # no rows and the box not reached: (8)'s solution is J^+ rdot; the command is the
    # network's within idnn_tol of it (ok) or that solution itself (lagging)
    exact = np.linalg.pinv(J) @ [0.01, 0.0, 0.0]
    assert np.all(np.abs(exact) < 0.05)  # inside the first tick's acceleration window
    gap = np.abs(out.qdot - exact).max()
    assert gap <= (ctrl.config.idnn_tol if out.status == "ok" else 1e-9), (out.status, gap)
    with pytest.raises(neuroavoid.NeuroavoidError, match="no velocity actuators"):
        ctrl.apply(data, out)


def test_a_reset_simulation_or_new_data_starts_a_new_episode():
    """After mj_resetData (time goes back) or with a new MjData, the networks cold-start: the
    first step equals a fresh controller's first step, bit for bit."""
    model, data = _scene()
    ctrl = _controller(model)
    r = data.site(EE_SITE).xpos.copy()
    first = ctrl.step(data, r, np.zeros(3))
    for _ in range(300):
        out = ctrl.step(data, r + [0.05, 0.0, 0.0], np.zeros(3))
        ctrl.apply(data, out)
        mujoco.mj_step(model, data)
    fresh_data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, fresh_data, model.key("home").id)
    fresh_data.qvel[model.joint("slide").dofadr[0]] = 0.3
    mujoco.mj_forward(model, fresh_data)
    again = ctrl.step(fresh_data, r, np.zeros(3))  # another MjData
    np.testing.assert_array_equal(again.distance, first.distance)
    np.testing.assert_array_equal(again.qdot, first.qdot)
    for _ in range(50):
        mujoco.mj_step(model, fresh_data)
        ctrl.step(fresh_data, r, np.zeros(3))
    mujoco.mj_resetDataKeyframe(model, fresh_data, model.key("home").id)
    fresh_data.qvel[model.joint("slide").dofadr[0]] = 0.3
    mujoco.mj_forward(model, fresh_data)
    again = ctrl.step(fresh_data, r, np.zeros(3))  # time went back to 0
    np.testing.assert_array_equal(again.distance, first.distance)


def test_run_refuses_what_its_callback_cannot_serve():
    """RK4 calls the control callback four times a step; with actuation disabled it is never
    called: both are refused instead of logging a wrong or empty run."""
    sc = load_scenario("pa10-crossing")
    spec = mujoco.MjSpec.from_file(str(sc.model_path))
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    with pytest.raises(neuroavoid.NeuroavoidError, match="RK4"):
        build_simulation(dataclasses.replace(sc, model=spec))
    spec = mujoco.MjSpec.from_file(str(sc.model_path))
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION
    with pytest.raises(neuroavoid.NeuroavoidError, match="never called the control callback"):
        run(dataclasses.replace(sc, model=spec, duration=0.05))


def test_thresholds_default_to_the_links_surface():
    """d1 and d2 are measured from the links' surface unless a scenario asks for the paper's
    segment reading (the bundled PA10 scenarios do)."""
    assert neuroavoid.ControllerConfig().distance == "surface"
    assert load_scenario("pa10-paper").controller.distance == "segment"
    model, _ = _scene()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the default reading warns about nothing here
        _controller(model, config=neuroavoid.ControllerConfig(d1=0.03, d2=0.08))


def test_segment_reading_warns_when_d1_lies_inside_a_link():
    """PA10 radii: 0.04, 0.035, 0.03 m.  The paper's d1 = 0.05 m is outside every link; 0.035 m
    is inside the upper arm."""
    model, _ = _scene()
    inside = neuroavoid.ControllerConfig(d1=0.035, d2=0.1, distance="segment")
    with pytest.warns(neuroavoid.ThresholdInsideLinkWarning, match=r"radius 0\.04 m: d1 lies"):
        _controller(model, config=inside)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _controller(model, config=neuroavoid.ControllerConfig(distance="segment"))


@pytest.mark.slow
def test_default_thresholds_keep_a_thick_arm_clear():
    """The Menagerie Panda's capsules (5-10 cm thick) with a user's d1 = 3 cm, d2 = 8 cm:
    measured from the surface (the default) the tetrahedron never touches the arm; the same
    numbers on the segments lie inside the links and it does (measured: 3438 contact steps).
    With the arm's own geoms (the default pieces) both readings are the hulls' surface."""
    sc = load_scenario("panda-crossing")
    surface = neuroavoid.ControllerConfig(d1=0.03, d2=0.08)
    assert run(dataclasses.replace(sc, controller=surface)).metrics["contact_steps"] == 0
    sc = dataclasses.replace(sc, links="capsules")
    assert run(dataclasses.replace(sc, controller=surface)).metrics["contact_steps"] == 0
    segment = dataclasses.replace(surface, distance="segment")
    with pytest.warns(neuroavoid.ThresholdInsideLinkWarning):
        hit = run(dataclasses.replace(sc, controller=segment))
    assert hit.metrics["contact_steps"] > 0


def test_a_loop_at_another_rate_than_the_control_period_is_refused():
    """A 1 ms model stepped twice per call (2 ms) under a 1 ms control period is refused on the
    second call, with both periods and the fix; a 2 ms period on the same loop is accepted, and
    so are calls that do not advance data.time."""
    model, data = _scene()
    assert model.opt.timestep == pytest.approx(0.001)
    target = np.array([0.3, 0.0, 1.0])
    ctrl = _controller(model, config=neuroavoid.ControllerConfig(control_period=0.001))
    ctrl.step(data, target)
    ctrl.step(data, target)  # data.time did not move: allowed
    mujoco.mj_step(model, data, nstep=2)
    refused = r"0\.002 s of data\.time .*control_period is 0\.001 s"
    with pytest.raises(ParameterError, match=refused):
        ctrl.step(data, target)
    model, data = _scene()
    ctrl = _controller(model, config=neuroavoid.ControllerConfig(control_period=0.002))
    for _ in range(5):
        ctrl.step(data, target)
        mujoco.mj_step(model, data, nstep=2)


@pytest.mark.parametrize("obstacle", ["link4", "forearm", ("link5", _corners())])
def test_a_part_of_the_arm_is_refused_as_an_obstacle(obstacle):
    """A body the arm's joints move, one of its geoms, or a hull carried by it."""
    model, _ = _scene()
    links = pa10_arm(model).links
    with pytest.raises(neuroavoid.GeometryError, match=r"is part of the arm: its body 'link\d'"):
        neuroavoid.Controller(model, EE_SITE, [obstacle], links=links)


def test_target_rot_without_orientation_tracking_is_refused():
    model, data = _scene()
    ctrl = _controller(model)
    with pytest.raises(ParameterError, match="config.orientation is False"):
        ctrl.step(data, [0.3, 0.0, 1.0], target_rot=np.eye(3))
    ctrl.step(data, [0.3, 0.0, 1.0])  # the same call without it runs


def test_pairs_name_the_link_and_obstacle_of_each_output():
    """Each (link, "pillar") entry of out.distance is MuJoCo's distance from that link's geom
    (the PA10's link geoms carry the link names) to the pillar, plus the link's radius (with
    the broad phase off: a paused far pair reports a bound)."""
    model, data = _scene()
    ctrl = _controller(model, config=neuroavoid.ControllerConfig(broad_phase=False))
    for _ in range(200):  # data.time does not advance: the networks converge on one state
        out = ctrl.step(data, [0.3, 0.0, 1.0], kinematics=False)
    links, names = list(ctrl.arm.link_names), ["free_geom", "slider_geom", "pillar", "carried"]
    assert len(ctrl.pairs) == ctrl.n_pairs == len(out.distance)
    assert set(ctrl.pairs) == {(link, ob) for link in links for ob in names}
    pillar, checked = model.geom("pillar").id, 0
    for i, (link, obstacle) in enumerate(ctrl.pairs):
        if obstacle == "pillar":
            k = links.index(link)
            truth = mujoco.mj_geomDistance(model, data, model.geom(link).id, pillar, 10.0, None)
            assert out.distance[i] == pytest.approx(truth + ctrl.arm.radii[k], abs=1e-6), link
            checked += 1
    assert checked == len(links)


@pytest.mark.parametrize("links", ["capsules", "geoms"])
def test_a_paused_pairs_points_are_its_held_state_where_its_link_is_now(links):
    """A culled pair (its network paused) reports its held state tick after tick: the same
    obstacle point, and as link point its held parameter on the link's segment where the link
    is now (a capsule piece) or its held point (a hull piece, whose network holds a world
    point).  Its points are rewritten only where they change."""
    from neuroavoid.examples.scene import crossing_box_scene

    model, target = crossing_box_scene()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    cfg = neuroavoid.ControllerConfig(d1=0.03, d2=0.08)
    ctrl = neuroavoid.Controller(model, "attachment_site", ["box_geom"], cfg, links=links)
    culled = ctrl._arrays["culled"][: ctrl.n_pairs]
    qadr = model.jnt_qposadr[ctrl.arm.joint_ids]
    seen = 0
    prev = None
    for _ in range(4):
        out = ctrl.step(data, *target(data.time))
        held = culled.astype(bool).copy()
        if prev is not None and (held & prev[0]).any():
            both = held & prev[0]
            seen += int(both.sum())
            np.testing.assert_array_equal(out.obstacle_point[both], prev[1][both])
            if links == "geoms":
                np.testing.assert_array_equal(out.link_point[both], prev[2][both])
            else:
                seg = ctrl.arm.segments(data)[ctrl.pair_link]
                a, b = seg[:, 0], seg[:, 1]
                s = np.einsum("pj,pj->p", out.link_point - a, b - a) / np.einsum(
                    "pj,pj->p", b - a, b - a
                )
                on = a + np.clip(s, 0, 1)[:, None] * (b - a)
                assert np.abs(out.link_point - on)[both].max() < 1e-12
                # the link moved: its point with it
                assert np.abs(out.link_point - prev[2])[both].max() > 1e-3
        prev = (held, out.obstacle_point.copy(), out.link_point.copy())
        data.qpos[qadr[0]] += 0.05  # the arm turns between ticks
        data.time += cfg.control_period
    assert seen > 0


@pytest.mark.parametrize("self_collision", [True, False])
def test_self_distance_is_reported_only_where_self_pairs_are_checked(self_collision):
    from neuroavoid.examples.scene import crossing_box_scene

    model, target = crossing_box_scene()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    cfg = neuroavoid.ControllerConfig(d1=0.03, d2=0.08, self_collision=self_collision)
    ctrl = neuroavoid.Controller(model, "attachment_site", ["box_geom"], cfg)
    assert len(ctrl.self_pairs) > 0
    first = ctrl.step(data, *target(data.time))
    data.time += cfg.control_period
    second = ctrl.step(data, *target(data.time))
    if self_collision:
        assert first.self_distance.shape == (len(ctrl.self_pairs),)
        assert np.all(np.isfinite(first.self_distance)) and np.all(first.self_distance > 0)
        assert first.self_distance is not second.self_distance
    else:
        assert first.self_distance.shape == (0,)


def test_a_still_obstacle_keeps_its_world_facets_and_a_moved_one_is_moved_again():
    """An obstacle frame that has not moved since the last tick keeps that tick's world facets,
    ball and a zero velocity; one that moved (or came back from a non-finite pose, which
    stopped a tick midway) is moved to the world again.  Checked against the facets moved
    here from the frame's pose."""
    from neuroavoid.examples.scene import crossing_box_scene

    model, target = crossing_box_scene()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    cfg = neuroavoid.ControllerConfig(d1=0.03, d2=0.08)
    ctrl = neuroavoid.Controller(model, "attachment_site", ["box_geom"], cfg)
    g = model.geom("box_geom").id
    n_f = int(ctrl.array("n_facets")[0])
    qadr = model.jnt_qposadr[model.joint("box_free").id]

    def check():
        R, pos = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
        A = ctrl.array("A_local")[0, :n_f] @ R.T
        e = ctrl.array("e_local")[0, :n_f] + A @ pos
        np.testing.assert_allclose(ctrl.array("A_world")[0, :n_f], A, rtol=0, atol=1e-15)
        np.testing.assert_allclose(ctrl.array("e_world")[0, :n_f], e, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(ctrl.array("frame_pos")[0], pos)

    def tick(vel=None):
        out = ctrl.step(data, *target(data.time), obstacle_vel=vel)
        data.time += cfg.control_period
        return out

    tick()
    for _ in range(3):  # still: the same facets, a zero velocity
        tick()
        check()
        np.testing.assert_array_equal(ctrl.array("frame_vel")[0], 0.0)
    tick(np.array([[0.1, 0.2, 0.3]]))  # still, with a given velocity
    np.testing.assert_array_equal(ctrl.array("frame_vel")[0], [0.1, 0.2, 0.3, 0, 0, 0])
    data.qpos[qadr : qadr + 3] += [0.01, -0.02, 0.005]  # moved: moved to the world again
    tick()
    check()
    assert np.abs(ctrl.array("frame_vel")[0, :3]).max() > 1.0
    tick()
    check()
    np.testing.assert_array_equal(ctrl.array("frame_vel")[0], 0.0)
    held = data.qpos[qadr : qadr + 3].copy()
    data.qpos[qadr] = np.nan  # a non-finite pose stops the tick
    with pytest.raises(neuroavoid.NeuroavoidError):
        tick()
    data.qpos[qadr : qadr + 3] = held  # back where the last full tick saw it
    tick()
    check()
    assert np.all(np.isfinite(ctrl.array("ball_world")[0]))
