"""The scenario file's schema and the model-dependent checks: every probe of a careless user
gets a one-line error (exit 2) naming the file or obstacle, the key, the value and the fix; no
traceback, no silent run (catalogue: docs/errors.md)."""

from __future__ import annotations

import os
import warnings

import pytest

from neuroavoid.cli import main
from neuroavoid.sim.runner import InfeasibleTaskWarning, run
from neuroavoid.sim.scenario import load_scenario
from neuroavoid.sim.schema_doc import describe

ARM3 = """<mujoco model="arm3">
  <worldbody>
    <body name="b1" pos="0 0 0.1">
      <joint name="j1" type="hinge" axis="0 0 1" range="-3 3"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.04"/>
      <body name="b2" pos="0 0 0.3">
        <joint name="j2" type="hinge" axis="0 1 0" range="-2 2"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.035"/>
        <body name="b3" pos="0.3 0 0">
          <joint name="j3" type="hinge" axis="0 1 0" range="-2 2"/>
          <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.03"/>
          <site name="ee" pos="0.25 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
TETRA = "vertices = [[-0.4, 0.0, 0.2], [-0.3, 0.0, 0.2], [-0.35, -0.1, 0.2], [-0.35, -0.05, 0.4]]"


@pytest.fixture(scope="module")
def base():
    return open(load_scenario("pa10-crossing").source).read()


def _edit(base: str, old: str, new: str) -> str:
    assert old in base, old  # the probe edits what the bundled file has
    return base.replace(old, new)


#: (name, edit of pa10-crossing.toml, what the message must say)
PROBES = [
    ("duration text", ("duration = 10.0", 'duration = "ten"'),
     r"duration = 'ten': expected a number > 0 \[s\] \(a TOML number, not a string\)"),
    ("d1 text", ("d1 = 0.05", 'd1 = "0.05"'),
     r"\[controller\] d1 = '0.05': expected a number \(a TOML number"),
    ("radius list", ("radius = 0.2", "radius = [0.2]"),
     r"\[task\] radius = \[0.2\]: expected a finite number > 0 \[m\]"),
    ("origin of 2", ("origin = [0.0, 0.0, 0.0]", "origin = [0.0, 0.0]"),
     r"\[\[obstacles\]\] 'tetrahedron' origin = \[0.0, 0.0\]: expected a list of 3 .*got 2"),
    ("normalise text", ("normalise = true", 'normalise = "no"'),
     r"normalise = 'no': expected true or false \(a TOML boolean"),
    ("collides text", ("timestep = 0.001", 'timestep = 0.001\nobstacle_collides = "false"'),
     r"\[physics\] obstacle_collides = 'false': expected true or false"),
    ("timestep text", ("timestep = 0.001", 'timestep = "1ms"'),
     r"\[physics\] timestep = '1ms': expected a number > 0"),
    ("keyframe number", ('keyframe = "home"', "keyframe = 3"),
     r"\[arm\] keyframe = 3: expected a string"),
    ("initial_q text", ('keyframe = "home"', 'keyframe = "home"\ninitial_q = "zero"'),
     r"\[arm\] initial_q = 'zero': expected a list of at least 1 finite numbers"),
    ("name number", ('name = "tetrahedron"', "name = 5"),
     r"\[\[obstacles\]\] #1 name = 5: expected a non-empty string"),
    ("vertex text", ("vertices = [[-0.4, 0.0, 0.2]", 'vertices = ["a", [-0.4, 0.0, 0.2]'),
     r"'tetrahedron' vertices\[0\] = 'a': expected a list of 3 finite numbers"),
    ("task kind number", ('kind = "paper-circle"', "kind = 1"),
     r"\[task\] kind = 1: expected one of \"paper-circle\", \"points\""),
    ("size text", (TETRA, 'shape = "sphere"\nsize = "0.1"'),
     r"'tetrahedron' size = '0.1': expected a list of at least 1 finite numbers > 0"),
    ("negative size", (TETRA, 'shape = "sphere"\nsize = [-0.1]'),
     r"'tetrahedron' size\[0\] = -0.1: expected a number > 0"),
    ("max_error text", ('path = "paper-half-circle"', 'path = "static"\nmax_error = "big"'),
     r"'tetrahedron' max_error = 'big': expected a number > 0 \[m\]"),
    ("description number", ('description = "', 'description = 3\n#"'),
     r"description = 3: expected a string"),
    ("obstacles as a table", ("[[obstacles]]", "[obstacles]"),
     r"\[\[obstacles\]\] = \{.*expected an array of tables \[\[obstacles\]\]"),
    ("NaN velocity", ('path = "paper-half-circle"', 'path = "line"\nvelocity = [nan, 0, 0]'),
     r"'tetrahedron' velocity\[0\] = nan: expected a finite number"),
    ("infinite shift", ("shift = [0.30, 0.30, 0.35]", "shift = [inf, 0.30, 0.35]"),
     r"'tetrahedron' shift\[0\] = inf: expected a finite number"),
    ("callback path in a file", ('path = "paper-half-circle"', 'path = "callback"'),
     r"path = 'callback': expected one of \"paper-half-circle\", \"static\", \"line\""),
    ("unknown key", ("d2 = 0.10", "dd2 = 0.10"),
     r"unknown keys \['dd2'\] in .* \[controller\] \(did you mean 'd2' for 'dd2'\?\); valid keys"),
    ("arm a string", ('[arm]\nmodel = "pa10/scene.xml"\npreset = "pa10"\nkeyframe = "home"',
                      'arm = "pa10"'), r"arm = 'pa10': expected a table \[arm\]"),
    ("obstacle named world", ('name = "tetrahedron"', 'name = "world"'),
     r"an obstacle cannot be named 'world'"),
    ("obstacle named like an arm body", ('name = "tetrahedron"', 'name = "link1"'),
     r"obstacle 'link1': the model already has a body named 'link1'.*another name"),
    ("model a folder", ('model = "pa10/scene.xml"', 'model = "pa10"'),
     r"models/pa10' of scenario .* is a folder; give the MJCF file in it .*scene.xml"),
    ("model missing next to the file", ('model = "pa10/scene.xml"', 'model = "my_arm.xml"'),
     r"model file 'my_arm.xml' .* not found \(looked at '.*/my_arm.xml' and '.*models/my_arm"),
    ("feedback gain a string", ("feedback_gain = 20.0", 'feedback_gain = "high"'),
     r"feedback_gain = 'high': expected a number"),
    ("duration beyond the limit", ("duration = 10.0", "duration = 1e20"),
     r"duration = 1e\+20 s is above the limit of 1e\+06 s"),
    ("tiny physics step", ("timestep = 0.001", "timestep = 1e-300"),
     r"control period 0.001 s is 1e\+297 physics steps of 1e-300 s; at most 10000"),
    ("hard threshold negative", ('method = "smooth"', 'method = "smooth"\nhard_threshold = -1'),
     r"\[controller\] hard_threshold must be a positive distance"),
]  # fmt: skip


@pytest.mark.parametrize(("edit", "match"), [p[1:] for p in PROBES], ids=[p[0] for p in PROBES])
def test_probe_gets_a_clear_error(tmp_path, capsys, base, edit, match):
    """Each probe: exit 2, one line on stderr with the expected words, no traceback, no
    output folder written."""
    path = tmp_path / "s.toml"
    path.write_text(_edit(base, *edit))
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--no-video", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("neuroavoid: error: ") and err.count("\n") == 1, err
    assert __import__("re").search(match, err), err
    assert not out.exists()


def test_duplicate_obstacle_names(tmp_path, base):
    block = base[base.index("[[obstacles]]") : base.index("[controller]")]
    path = tmp_path / "s.toml"
    path.write_text(base + "\n" + block)
    assert main(["check", str(path)]) == 2


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"", "at least 4 vertices"),
        (b"hello world\n", "at least 4 vertices"),
        (bytes(range(256)) * 3, "at least 4 vertices"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n", "coplanar"),
    ],
    ids=["empty", "text", "random bytes", "flat"],
)
def test_bad_mesh_files(tmp_path, capsys, base, content, match):
    """Mesh files that are empty, text, random or flat: the obstacle and file are named."""
    (tmp_path / "m.obj").write_bytes(content)
    path = tmp_path / "s.toml"
    path.write_text(_edit(base, TETRA, 'shape = "mesh"\nmesh = "m.obj"'))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "obstacle 'tetrahedron': MuJoCo cannot use mesh file" in err and "m.obj" in err
    assert match in err


def test_malformed_model(tmp_path, capsys, base):
    (tmp_path / "bad.xml").write_text("<mujoco><worldbody><body></mujoco>")
    path = tmp_path / "s.toml"
    path.write_text(_edit(base, 'model = "pa10/scene.xml"', 'model = "bad.xml"'))
    assert main(["check", str(path)]) == 2
    assert "MuJoCo cannot read model file" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (b'name = "\xff\xfe"\n', r"not UTF-8 text \(byte 0xff at offset 8\)"),
        (b"", r"is empty \(no keys\); a scenario needs"),
        (b"  \n# only a comment\n", r"is empty"),
    ],
    ids=["not utf-8", "empty", "only a comment"],
)
def test_unreadable_files(tmp_path, capsys, data, match):
    path = tmp_path / "s.toml"
    path.write_bytes(data)
    assert main(["check", str(path)]) == 2
    assert __import__("re").search(match, capsys.readouterr().err)


def test_scenario_a_folder(tmp_path, capsys):
    folder = tmp_path / "x.toml"
    folder.mkdir()
    assert main(["check", str(folder)]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_pa10_preset_on_another_arm_points_to_auto(tmp_path, capsys):
    """A user arm with preset 'pa10' is told to use 'auto' (not a bare missing-geom error)."""
    text = open(load_scenario("panda-crossing").source).read()
    text = text.replace('preset = "auto"', 'preset = "pa10"')
    text = "\n".join(
        line for line in text.splitlines() if not line.startswith(("ee =", "exclude_geoms"))
    )
    path = tmp_path / "s.toml"
    path.write_text(text)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "preset 'pa10' needs the bundled PA10's joints" in err and 'preset = "auto"' in err


def test_arm_without_redundancy(tmp_path, capsys):
    """A 3-joint arm for a 3-dimensional task: refused before the run."""
    (tmp_path / "arm3.xml").write_text(ARM3)
    path = tmp_path / "s.toml"
    path.write_text(
        'name = "three"\nduration = 1.0\n[arm]\nmodel = "arm3.xml"\npreset = "auto"\n'
        'ee = "ee"\n[task]\nradius = 0.05\n'
    )
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "the arm has 3 joints ['j1', 'j2', 'j3'] for a position task (m = 3)" in err
    assert "no redundancy" in err


def test_orientation_on_a_six_joint_arm(tmp_path, capsys):
    """UR5e (6 joints) with orientation tracking (m = 6): no redundancy, refused."""
    text = open(load_scenario("ur5e-crossing").source).read()
    text = text.replace("[controller]", "[controller]\norientation = true")
    path = tmp_path / "s.toml"
    path.write_text(text)
    assert main(["check", str(path)]) == 2
    assert "position and orientation task (m = 6)" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["too long", "under a file", "read-only"])
def test_out_that_cannot_be_written(tmp_path, capsys, kind):
    """--out that cannot be written is refused before the simulation runs."""
    if kind == "too long":
        out = tmp_path / ("a" * 300)
        want = "File name too long"
    elif kind == "under a file":
        (tmp_path / "f").write_text("mine")
        out = tmp_path / "f" / "out"
        want = "cannot be used: Not a directory"
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only folders (the other cases cover the probe)")
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        out = ro / "out"
        want = "cannot be written: Permission denied"
    code = main(["run", "pa10-crossing", "--out", str(out), "--no-video", "--quiet"])
    err = capsys.readouterr()
    assert code == 2 and want in err.err, err.err
    assert "simulated" not in err.out  # refused before running
    if kind == "under a file":
        assert (tmp_path / "f").read_text() == "mine"


def test_check_command_accepts_a_good_scenario(capsys):
    assert main(["check", "pa10-crossing"]) == 0
    out = capsys.readouterr().out
    assert "scenario 'pa10-crossing' is valid" in out and "10000 ticks" in out


def test_schema_lists_every_key():
    """`check --schema` prints every key of the format, each with its type."""
    text = describe()
    keys = ["duration", "arm.model", "arm.links.radius", "obstacles.max_error"]
    keys += ["controller.feedback_gain", "physics.obstacle_collides", "task.points"]
    for key in keys:
        assert f"  {key}: " in text


def test_schema_says_defaults_required_keys_and_where_models_are_found(capsys):
    """What a key left out becomes (the preset once defaulted to "pa10" without a word), which
    keys a table needs, and how a relative model path resolves."""
    assert main(["check", "--schema"]) == 0
    text = capsys.readouterr().out
    assert '  arm.preset: one of "pa10", "auto" (default: "pa10")' in text
    assert "  controller.d1: a number (default: 0.05)" in text
    assert '  controller.distance: one of "segment", "surface" (default: "surface")' in text
    assert "  controller.normalise: true or false (default: true)" in text
    assert "  arm.links.name: a non-empty string (required)" in text
    assert "next to the scenario file, then in the bundled models/" in text


def test_a_misspelt_key_gets_the_key_it_resembles(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('name = "x"\nduratoin = 3.0\n[controller]\n')
    assert main(["check", str(path)]) == 2
    assert "(did you mean 'duration' for 'duratoin'?)" in capsys.readouterr().err
    path.write_text('name = "x"\n[controller]\nd_1 = 0.05\nzzz = 1\n')
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "(did you mean 'd1' for 'd_1'?)" in err and "'zzz'" in err and "for 'zzz'" not in err


def test_gain_infeasible_from_the_start_warns(base, tmp_path):
    """feedback_gain = 1e6: problem (8) infeasible from the first ticks with no obstacle
    near: a warning names the gain (the run itself goes on, it is not an error)."""
    path = tmp_path / "s.toml"
    path.write_text(
        _edit(
            _edit(base, "feedback_gain = 20.0", "feedback_gain = 1e6"),
            "duration = 10.0",
            "duration = 0.2",
        )  # fmt: skip
    )
    with pytest.warns(InfeasibleTaskWarning, match=r"feedback_gain = 1e\+06 /s"):
        result = run(load_scenario(path))
    assert result.metrics["infeasible_ticks"] > 100


def test_bundled_gain_does_not_warn(base, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(_edit(base, "duration = 10.0", "duration = 0.2"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", InfeasibleTaskWarning)
        result = run(load_scenario(path))
    assert result.metrics["infeasible_ticks"] == 0


def test_a_far_obstacle_does_not_enter_the_distance_metrics(base, tmp_path):
    """150 m away MuJoCo's distance is capped (10 m), so it cannot judge the network: the
    GPNN and certified-distance metrics count only pairs within reach of an escape row (they
    read 163 m and 1.4e5 mm before)."""
    path = tmp_path / "s.toml"
    text = _edit(base, "shift = [0.30, 0.30, 0.35]", "shift = [150.0, 0.30, 0.35]")
    path.write_text(_edit(text, "duration = 10.0", "duration = 0.2"))
    m = run(load_scenario(path)).metrics
    assert m["max_gpnn_distance_error_m"] < 1e-6
    assert abs(m["max_certified_distance_excess_m"]) < 1e-6
    assert abs(m["max_certified_distance_deficit_m"]) < 1e-6


def test_max_joint_accel_may_be_inf_in_a_file(tmp_path):
    """The acceleration limit's default is finite, so a file must be able to turn it off:
    ``max_joint_accel = inf`` is accepted (every other number must be finite), -inf is not."""
    from neuroavoid.errors import ParameterError
    from neuroavoid.sim.scenario import load_scenario

    path = tmp_path / "s.toml"
    path.write_text('name = "x"\n[controller]\nmax_joint_accel = inf\n')
    assert load_scenario(path).controller.max_joint_accel == float("inf")
    assert load_scenario("pa10-crossing").controller.max_joint_accel == 50.0  # the default
    path.write_text('name = "x"\n[controller]\nmax_joint_accel = -inf\n')
    with pytest.raises(ParameterError, match="max_joint_accel"):
        load_scenario(path)
    path.write_text('name = "x"\n[controller]\nmax_joint_accel = [15, 7.5, 10, inf]\n')
    assert load_scenario(path).controller.max_joint_accel == (15.0, 7.5, 10.0, float("inf"))
    path.write_text('name = "x"\n[controller]\nmax_joint_accel = [15, "fast"]\n')
    with pytest.raises(ParameterError, match=r"max_joint_accel\[1\] = 'fast': expected a number"):
        load_scenario(path)
    path.write_text('name = "x"\n[controller]\nd1 = inf\n')
    with pytest.raises(ParameterError, match="d1 = inf: expected a finite number"):
        load_scenario(path)
