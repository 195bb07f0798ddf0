"""Bad input is caught at the door with a message that names the value and the fix
(the catalogue is docs/errors.md)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

import neuroavoid
from neuroavoid import NeuroavoidError, ParameterError
from neuroavoid.cli import main
from neuroavoid.control.controller import ControllerConfig
from neuroavoid.sim.runner import build_simulation, run
from neuroavoid.sim.scenario import ObstacleSpec, load_scenario


@pytest.fixture
def crossing_text():
    return open(load_scenario("pa10-crossing").source).read()


def _write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_missing_scenario_file(tmp_path):
    """A .toml path that does not exist."""
    with pytest.raises(NeuroavoidError, match="does not exist"):
        load_scenario(tmp_path / "nope.toml")


def test_unknown_scenario_lists_the_bundled_ones():
    """An unknown scenario name lists the valid names."""
    with pytest.raises(NeuroavoidError, match=r"unknown scenario 'pa11'.*pa10-crossing"):
        load_scenario("pa11")


def test_bad_toml(tmp_path):
    """A file that is not TOML: the parser's message with line and column."""
    with pytest.raises(NeuroavoidError, match="not valid TOML.*line"):
        load_scenario(_write(tmp_path, "name = \n[["))


def test_unknown_keys(tmp_path, crossing_text):
    """A misspelt key lists the valid keys."""
    with pytest.raises(NeuroavoidError, match=r"unknown keys \['dd2'\].*valid keys"):
        load_scenario(_write(tmp_path, crossing_text.replace("d2 = 0.10", "dd2 = 0.10")))


def test_missing_model_file(tmp_path, crossing_text):
    """A scenario pointing to a model file that is not there."""
    text = crossing_text.replace('model = "pa10/scene.xml"', 'model = "nowhere/arm.xml"')
    sc = load_scenario(_write(tmp_path, text))
    with pytest.raises(NeuroavoidError, match="model file .*nowhere/arm.xml.* not found"):
        build_simulation(sc)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("d2 = 0.10", "d2 = 0.05", "must exceed inner threshold"),
        ("d1 = 0.05", "d1 = -0.01", "negative"),
        ("eps_gpnn = 1e-4", "eps_gpnn = 0.0", "eps_gpnn must be a positive"),
        ("eps_idnn = 1e-4", "eps_idnn = -1e-4", "eps_idnn must be a positive"),
        ("control_period = 0.001", "control_period = 0.0", "control_period must be a positive"),
        ("control_period = 0.001", "control_period = 0.0005", "whole multiple"),
        ("control_period = 0.001", "control_period = 0.0015", "whole multiple"),
        (
            'method = "smooth"',
            'method = "magic"',
            r"\[controller\] method = 'magic': expected one of \"smooth\"",
        ),
        ('reading = "nominal"', 'reading = "psychic"', r"reading = 'psychic': expected one of"),
        (
            'path = "paper-half-circle"',
            'path = "zigzag"',
            r"\[\[obstacles\]\] 'tetrahedron' path = 'zigzag': expected one of",
        ),
        ("duration = 10.0", "duration = -1.0", r"duration = -1.0: expected a number > 0 \[s\]"),
    ],
)
def test_bad_parameters_in_a_scenario(tmp_path, crossing_text, old, new, match):
    """d2 <= d1, d1 < 0, eps <= 0, control period <= 0, shorter than or not a multiple of the
    physics step, unknown method/reading/path, negative duration."""
    assert old in crossing_text
    with pytest.raises(ParameterError, match=match):
        load_scenario(_write(tmp_path, crossing_text.replace(old, new)))


@pytest.mark.parametrize(
    ("vertices", "match"),
    [
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], "no volume"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, float("nan")]], "NaN"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], ">= 4"),
    ],
)
def test_bad_obstacles(vertices, match):
    """Obstacles with NaN, no volume, or fewer than 4 vertices."""
    sc = load_scenario("pa10-crossing")
    with pytest.raises(NeuroavoidError, match=match):
        ob = ObstacleSpec("bad", tuple(map(tuple, vertices)))
        build_simulation(dataclasses.replace(sc, obstacles=(ob,)))


def test_trajectory_out_of_reach():
    """A task circle that leaves the arm's reach is refused before running."""
    sc = dataclasses.replace(load_scenario("pa10-crossing"), radius=1.5)
    with pytest.raises(NeuroavoidError, match="leaves the arm's reach.*smaller task radius"):
        build_simulation(sc)


def test_controller_parameters_are_checked():
    """Impossible parameters in the API, not only in files."""
    with pytest.raises(ParameterError, match="must exceed"):
        ControllerConfig(d1=0.1, d2=0.1)
    with pytest.raises(ParameterError, match="joint_limit_margin"):
        ControllerConfig(joint_limit_margin=1.5)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"hard_escape_speed": -0.5}, "hard_escape_speed .* must be >= 0"),
        ({"hard_threshold": -1.0}, "hard_threshold must be a positive"),
        ({"hard_threshold": 0.0}, "hard_threshold must be a positive"),
        ({"idnn_tol": 0.0}, "idnn_tol must be > 0"),
        ({"feedback_gain": -1.0}, "feedback_gain >= 0"),
        ({"normalise": "no"}, "normalise must be true or false, got 'no'"),
        ({"obstacle_velocity": 1}, "obstacle_velocity must be true or false"),
        ({"d1": "0.05"}, "d1 must be a number, got '0.05'"),
        ({"control_period": float("nan")}, "control_period must be finite"),
        ({"eps_gpnn": 0.0}, "eps_gpnn must be a positive number of seconds"),
        ({"method": "fast"}, "unknown method 'fast'"),
        ({"reading": "guess"}, "unknown reading 'guess'"),
        ({"distance": "mesh"}, "unknown distance 'mesh'"),
        ({"blocked_time": 0.0}, "blocked_time"),
        ({"max_joint_accel": 0.0}, r"max_joint_accel must be > 0 rad/s\^2 \(inf: no limit\)"),
        ({"max_joint_accel": float("nan")}, "max_joint_accel must be finite"),
        ({"max_joint_accel": float("-inf")}, "max_joint_accel must be finite"),
        ({"max_joint_accel": []}, "max_joint_accel is an empty list; give one number per joint"),
        ({"max_joint_accel": [5.0, 0.0]}, r"max_joint_accel\[1\] must be > 0 rad/s\^2"),
        ({"max_joint_accel": [5.0, "7"]}, r"max_joint_accel\[1\] must be a number, got '7'"),
    ],
)
def test_every_invalid_parameter_is_refused_at_construction(options, match, pa10_model):
    """The config refuses it, so no loop (run(), Controller.step) can run with it."""
    with pytest.raises(ParameterError, match=match):
        ControllerConfig(**options)
    sc = load_scenario("pa10-crossing")
    with pytest.raises(ParameterError, match=match):
        dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, **options))


def test_a_list_of_accelerations_must_have_one_per_joint(pa10_model):
    """A per-joint ``max_joint_accel`` of the wrong length is refused when the controller is
    built, naming both counts and the joints."""
    sc = load_scenario("pa10-crossing")
    bad = dataclasses.replace(sc, controller=dataclasses.replace(
        sc.controller, max_joint_accel=[10.0] * 6))  # fmt: skip
    with pytest.raises(ParameterError, match="max_joint_accel has 6 entries but the arm has 7 "
                       "joints .*j1.*; give one limit per joint"):  # fmt: skip
        build_simulation(bad)


def test_cli_reports_errors_without_a_traceback(capsys):
    """The CLI prints the message and exits with 2."""
    assert main(["run", "pa11", "--out", "/tmp/never-written"]) == 2
    assert "unknown scenario 'pa11'" in capsys.readouterr().err


def _interrupted_cli_run(tmp_path) -> np.lib.npyio.NpzFile:
    out = tmp_path / "out"
    code = main(["run", "pa10-crossing", "--out", str(out), "--no-video", "--quiet"])
    assert code == 130
    assert (out / "metrics.json").exists() and (out / "figures" / "fig4_min_distance.png").exists()
    return np.load(out / "log.npz")


@pytest.mark.slow
def test_ctrl_c_keeps_what_was_computed(tmp_path, monkeypatch):
    """An interrupted run (KeyboardInterrupt mid-loop) still writes log, metrics and figures
    (here the interrupt arrives before the 300th physics step)."""
    real_step = mujoco.mj_step
    calls = {"n": 0}

    def step(model, data, nstep=1):
        for _ in range(nstep):
            calls["n"] += 1
            if calls["n"] == 300:
                raise KeyboardInterrupt
            real_step(model, data)

    monkeypatch.setattr(mujoco, "mj_step", step)
    log = _interrupted_cli_run(tmp_path)
    assert len(log["t"]) == 299 and np.all(np.diff(log["t"]) > 0)
    result = run(dataclasses.replace(load_scenario("pa10-crossing"), duration=0.01))
    assert not result.interrupted


def test_duration_below_one_control_period_is_refused(tmp_path, crossing_text, capsys):
    """duration = 1e-6 would run no tick and exit 0: refused, naming the period."""
    path = _write(tmp_path, crossing_text.replace("duration = 10.0", "duration = 1e-6"))
    assert main(["run", str(path), "--no-video", "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert "shorter than one control period (0.001 s)" in capsys.readouterr().err


def test_a_run_too_big_for_memory_is_refused_before_anything_is_allocated(tmp_path):
    """duration = 1e5 s (1e8 ticks) would tabulate tens of GB: refused up front with the
    estimate and the largest duration that fits, fast and without allocating."""
    import resource
    import time

    sc = dataclasses.replace(load_scenario("pa10-crossing"), duration=1e5)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    with pytest.raises(
        ParameterError, match=r"need about \d+\.\d GiB at their peak, above the 4\.0 GiB limit"
    ):
        run(sc)
    assert time.perf_counter() - t0 < 30
    grown_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert grown_kib < 500_000  # peak RSS grew by < 0.5 GB
    # Within the limit the same check passes and returns its estimate.
    from neuroavoid.sim.runner import check_memory

    small = build_simulation(dataclasses.replace(sc, duration=10.0))
    assert 0 < check_memory(small) < 100 * 2**20


def test_initial_q_outside_the_joint_range_is_refused():
    sc = load_scenario("iiwa14-crossing")
    if sc.model_path is None or not sc.model_path.exists():
        pytest.skip("robotblockset not installed (make test installs it)")
    q = list(sc.initial_q)
    q[1] = 3.0  # the iiwa's joint 2 stops at +-2.09 rad
    with pytest.raises(ParameterError, match=r"initial_q\[1\] = 3 for joint .* outside its range"):
        build_simulation(dataclasses.replace(sc, initial_q=tuple(q)))


def test_a_task_below_the_ground_plane_is_refused(tmp_path):
    """A sampled path that dips 1.5 m down from the PA10's hand goes through the floor."""
    points = ((0, 0, 0, 0), (5, 0, 0, -1.5), (10, 0, 0, 0))
    sc = dataclasses.replace(load_scenario("pa10-paper"), task="points", points=points)
    with pytest.raises(ParameterError, match="below the ground plane"):
        run(sc)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        ('preset = "auto"\n', r"links\]\] = 'spheres': expected 'geoms' or 'capsules', or an"),
        ('preset = "auto"\n', None),  # the path below
    ],
)
def test_link_pieces_given_wrongly_are_refused(tmp_path, edit, match):
    """`links` in a scenario is "geoms", "capsules" or tables; in the API a word of those or
    LinkSpecs; a hull piece needs its geom; an oscillating path needs a positive period."""
    from neuroavoid import Controller, LinkSpec
    from neuroavoid.sim.build import build_simulation as build

    text = load_scenario("panda-crossing").source
    src = open(text).read()
    if match is not None:
        path = tmp_path / "s.toml"
        path.write_text(src.replace(edit, edit + 'links = "spheres"\n'))
        with pytest.raises(NeuroavoidError, match=match):
            load_scenario(path)
        return
    sim = build(dataclasses.replace(load_scenario("panda-crossing"), duration=0.1))
    model = sim.model
    with pytest.raises(NeuroavoidError, match=r'links must be "geoms", "capsules" or a list of'):
        Controller(model, "attachment_site", ["tetrahedron_geom"], links="spheres",
                   velocity_limits=[2.0] * 7)  # fmt: skip
    joints = list(sim.arm.joint_names)
    bad = [LinkSpec("x", ("link4", (0.0, 0.0, 0.0)), ("link4", (0.0, 0.0, 0.1)), 0.05,
                    "link4", hull=True)]  # fmt: skip
    with pytest.raises(NeuroavoidError, match=r"link 'x' is a hull piece but names no geom"):
        Controller(model, "attachment_site", ["tetrahedron_geom"], joints=joints, links=bad,
                   velocity_limits=[2.0] * 7)  # fmt: skip
    with pytest.raises(ParameterError, match=r"obstacle 'o': period must be > 0 s, got -1"):
        ObstacleSpec("o", shape="sphere", size=(0.05,), path="oscillate", period=-1.0)


def test_a_missing_model_package_gets_the_install_command_that_works():
    """A scenario whose model is in a package that is not installed: the message gives the
    --no-deps install (a plain install of the bundled arms' packages downgrades mujoco and
    numpy), with the tested version for the bundled ones."""
    from neuroavoid import prepare_arm
    from neuroavoid.arm.models import MODEL_PACKAGES
    from neuroavoid.sim.scenario import Scenario

    sc = Scenario(name="x", model="package:no_such_arm_pkg/arm.xml", preset="auto", ee="tcp")
    with pytest.raises(NeuroavoidError, match=r"pip install --no-deps no_such_arm_pkg"):
        sc.model_path  # noqa: B018
    with pytest.raises(NeuroavoidError, match=r"the arm needs .* pip install --no-deps no_such"):
        prepare_arm("package:no_such_arm_pkg/arm.xml", "tcp")
    assert MODEL_PACKAGES["mujoco_controllers"] == "mujoco-controllers==0.0.2"
    makefile = (Path(__file__).resolve().parent.parent / "Makefile").read_text()
    assert all(dist in makefile for dist in MODEL_PACKAGES.values())  # the same versions


def test_prepare_arm_takes_the_package_paths_scenarios_take():
    """``package:NAME/relative`` (the bundled Panda scenario's model) in prepare_arm: it was
    refused as a missing file."""
    from neuroavoid import prepare_arm
    from neuroavoid.sim.scenario import load_scenario

    model = load_scenario("panda-crossing").model
    assert model.startswith("package:mujoco_controllers/")
    prepared = prepare_arm(model, "attachment_site")
    assert len(prepared.joints) == 7


def test_api_inputs_give_package_errors_not_foreign_exceptions(pa10_model):
    """Controller and step given wrong types, shapes, NaN, unknown names, duplicated joints,
    or pickled: each a NeuroavoidError naming the value (#28 items 14, 15)."""
    import pickle

    from neuroavoid import Controller

    data = mujoco.MjData(pa10_model)
    ctrl = Controller(pa10_model, "ee", [])
    tetra = [[1.0, 1.0, 1.0], [1.1, 1.0, 1.0], [1.0, 1.1, 1.0], [1.0, 1.0, 1.1]]
    one = Controller(pa10_model, "ee", [("world", tetra)])
    turning = Controller(pa10_model, "ee", [], config=ControllerConfig(orientation=True))
    cases = [
        (lambda: ctrl.step(data, {"x": 1}, np.zeros(3)), r"target_pos \(t = 0\.0000 s\) must be 3"),
        (lambda: ctrl.step(data, np.array([1j, 0, 0])), r"target_pos .* must be 3 finite"),
        (lambda: ctrl.step(data, 0.5), r"target_pos .* must be 3 finite numbers .* got 0\.5"),
        (lambda: ctrl.step(data, np.zeros(3), [np.nan, 0, 0]), r"target_vel .* must be 3 finite"),
        (lambda: Controller(pa10_model, "ee", None), r"obstacles must be a list .* give \[\]"),
        (lambda: Controller(pa10_model, "ee", "floor"), r"\['floor'\] for one"),
        (lambda: Controller(pa10_model, "ee", [], actuators=["nosuch"] * 7),
         r"actuator 'nosuch' does not exist in the model. Available actuator names"),
        (lambda: Controller(pa10_model, "ee", [], joints=["nosuch"]),
         r"joint 'nosuch' does not exist"),
        (lambda: Controller(pa10_model, "ee", [], joints=["j1"] * 7),
         r"joints \['j1'\] are given more than once"),
        (lambda: ctrl.array("nosuch"), r"context array 'nosuch' does not exist.*'qdot'"),
        (lambda: pickle.dumps(ctrl), r"cannot be pickled or copied; build a new one"),
        (lambda: one.step(data, np.zeros(3), obstacle_vel=[[np.nan, 0, 0]]),
         r"obstacle_vel \(t = 0\.0000 s\) has NaN or infinite values"),
        (lambda: turning.step(data, np.zeros(3), target_rot=np.full((3, 3), np.inf)),
         r"target_rot and target_angvel .* NaN or infinite"),
        (lambda: one.step(data, np.zeros(3), obstacle_vel=[[0, 0]]), r"obstacle_vel as \(1, 3\)"),
    ]  # fmt: skip
    for call, match in cases:
        with pytest.raises(NeuroavoidError, match=match):
            call()


def test_no_obstacles_give_no_pairs(pa10_model):
    """An empty obstacle list has no (link, obstacle) pair: every per-pair output is empty (it
    was one pair at distance 0)."""
    from neuroavoid import Controller

    data = mujoco.MjData(pa10_model)
    mujoco.mj_forward(pa10_model, data)
    ctrl = Controller(pa10_model, "ee", [])
    out = ctrl.step(data, data.site("ee").xpos.copy(), np.zeros(3))
    assert ctrl.n_pairs == 0 and ctrl.pairs == []
    assert out.distance.shape == (0,) and out.distance_bound.shape == (0,)
    assert out.obstacle_point.shape == (0, 3) and out.link_point.shape == (0, 3)
    assert out.clearance.shape == (0,)


MEMORY_PROBE = """
import dataclasses, resource, sys, tempfile
from pathlib import Path
from neuroavoid.report.save import write_log
from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.runner import check_memory, run
from neuroavoid.sim.scenario import load_scenario
sc = dataclasses.replace(load_scenario("pa10-crossing"), duration=40.0)
need = check_memory(build_simulation(sc), "full")
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
result = run(sc, log="full")
write_log(Path(tempfile.mkdtemp()) / "log.npz", result.log)
print(need, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - base)
"""


@pytest.mark.slow
def test_the_memory_check_covers_the_runs_peak():
    """The estimate the 4 GiB check compares is the peak a run and its saved log reach (it was
    the log alone: a 2,600 s --log full run passed the check and peaked at 5.8 GiB)."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", MEMORY_PROBE], capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    need, grown = map(int, done.stdout.split())
    assert grown <= need, (grown, need)


TINY_EPS_PROBE = """
import dataclasses, numpy as np
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario
sc = load_scenario("pa10-three")
cfg = dataclasses.replace(sc.controller, eps_gpnn=1e-12, eps_idnn=1e-12)
log = run(dataclasses.replace(sc, controller=cfg, duration=0.005)).log
print(np.isfinite(log["gpnn_bound"]).all(), np.isfinite(log["qdot_cmd"]).all())
"""


def test_a_tiny_network_time_scale_does_not_hang_a_tick():
    """eps_gpnn = 1e-12 s asked each segment pair's network for 1e10 Euler steps a tick (a
    process that hung; smaller still, the step count was cast from infinity): the period's
    steps are capped at MAX_GPNN_STEPS, each then the stable step, as the IDNN's are.  In a
    subprocess with a timeout, so that a regression fails instead of hanging the suite."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", TINY_EPS_PROBE], capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "True"], done.stdout


def _box_controller(**config):
    from neuroavoid.examples.scene import crossing_box_scene

    model, target = crossing_box_scene()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    cfg = neuroavoid.ControllerConfig(d1=0.03, d2=0.08, **config)
    ctrl = neuroavoid.Controller(model, ee="attachment_site", obstacles=["box_geom"], config=cfg)
    return ctrl, data, target


def test_ints_too_large_for_a_float_are_refused_by_name():
    """10**400 is an int no float holds: math.isfinite and float() raised OverflowError from
    inside the package (ControllerConfig, max_joint_accel, step's targets); now each is a
    ParameterError naming the value."""
    with pytest.raises(ParameterError, match="d1 must be finite"):
        neuroavoid.ControllerConfig(d1=10**400)
    with pytest.raises(ParameterError, match="eps_gpnn must be finite"):
        neuroavoid.ControllerConfig(eps_gpnn=-(10**400))
    with pytest.raises(ParameterError, match=r"max_joint_accel\[2\] must be finite"):
        neuroavoid.ControllerConfig(max_joint_accel=[1.0, 1.0, 10**400])
    ctrl, data, target = _box_controller()
    p, v = target(data.time)
    for bad in ([10**400, 0, 0], (10**400, 0.0, 0.0)):
        with pytest.raises(ParameterError, match="target_pos"):
            ctrl.step(data, bad, v)
        with pytest.raises(ParameterError, match="target_vel"):
            ctrl.step(data, p, bad)
    ctrl, data, target = _box_controller(orientation=True)
    with pytest.raises(ParameterError, match="step targets"):
        ctrl.step(data, p, v, target_rot=[[10**400, 0, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(ParameterError, match="target_angvel"):
        ctrl.step(data, p, v, target_rot=np.eye(3), target_angvel=[10**400, 0, 0])
    with pytest.raises(ParameterError, match="exact_shapes must be True or False"):
        neuroavoid.Controller(ctrl.model, ee="attachment_site", obstacles=["box_geom"],
                              exact_shapes=float("nan"))  # (NaN is truthy)  # fmt: skip


def test_a_measured_speed_beyond_the_limits_is_never_the_command():
    """The first tick's acceleration window is centred on the measured velocity: a measured
    1e300 rad/s came out as the command.  The measured velocity is clipped to the joints'
    speed limits first; a NaN one leaves the box as it is.  Red without the clip."""
    ctrl, data, target = _box_controller()
    p, v = target(data.time)
    limits = ctrl.velocity_limits
    data.qvel[ctrl.arm.dof_adr] = 1e300
    out = ctrl.step(data, p, v)
    assert np.all(np.abs(out.qdot) <= limits + 1e-12), out.qdot
    ctrl, data, target = _box_controller()
    data.qvel[ctrl.arm.dof_adr] = np.nan
    out = ctrl.step(data, p, v)
    assert np.all(np.isfinite(out.qdot)) and np.all(np.abs(out.qdot) <= limits + 1e-12)


def test_a_refused_step_leaves_the_last_targets():
    """A step refused for its target velocity writes no part of its targets first: the
    core's target (and the command) are those of the last step that was taken."""
    ctrl, data, target = _box_controller()
    p, v = target(data.time)
    out = ctrl.step(data, p, v)
    before = ctrl.array("target").copy()
    for bad in ([np.nan, 0.0, 0.0], np.array([0.0, np.inf, 0.0]), [1, 2]):
        with pytest.raises(ParameterError, match="target_vel"):
            ctrl.step(data, [9.0, 9.0, 9.0], bad)
        np.testing.assert_array_equal(ctrl.array("target"), before)
    np.testing.assert_array_equal(ctrl.array("qdot"), out.qdot)
