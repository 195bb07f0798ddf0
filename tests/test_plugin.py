"""The pytest plugin as a user's suite meets it (a pytest run in a folder outside this project):
a failure shows the user's assertion and its message, not the package's frames or the whole
RunResult; a passing test leaves no artifact folder; the options are the user's only."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

USER_TESTS = """
from neuroavoid.testing import assert_collision_free


def test_passes(neuroavoid_run, neuroavoid_artifacts):
    result = neuroavoid_run("pa10-crossing", duration=0.2)
    assert_collision_free(result, artifacts=neuroavoid_artifacts)


def test_fails(neuroavoid_run, neuroavoid_artifacts):
    result = neuroavoid_run("pa10-crossing", method="none", duration=4.0)
    assert_collision_free(result, artifacts=neuroavoid_artifacts)
"""


def _pytest(folder, *args):
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONDONTWRITEBYTECODE": "1"}
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-p", "no:xdist", *args],
        cwd=folder, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@pytest.mark.slow
def test_a_users_suite_sees_its_own_assertion_and_no_empty_folders(tmp_path):
    user = tmp_path / "user"
    user.mkdir()
    (user / "test_arm.py").write_text(USER_TESTS)
    artifacts = tmp_path / "artifacts"
    done = _pytest(user, "--neuroavoid-artifacts", str(artifacts), "-q")
    out = done.stdout
    assert done.returncode == 1, out + done.stderr
    assert "1 failed, 1 passed" in out
    assert "arm-obstacle contact" in out or "comes within" in out, out
    assert "assert_collision_free(result, artifacts=neuroavoid_artifacts)" in out
    assert "def _fail" not in out and "raise AssertionError" not in out, out
    assert "log={" not in out and "array(" not in out, out  # no RunResult dump
    assert len(out.splitlines()) < 60, out
    assert sorted(p.name for p in artifacts.iterdir()) == ["test_fails"]
    assert (artifacts / "test_fails" / "log.npz").is_file()


def test_the_projects_own_options_are_not_in_a_users_help(tmp_path):
    done = _pytest(tmp_path, "--help")
    assert done.returncode == 0, done.stderr
    assert "--neuroavoid-artifacts" in done.stdout and "--neuroavoid-video" in done.stdout
    assert "--neuroavoid-cases" not in done.stdout
