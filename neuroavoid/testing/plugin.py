"""pytest plugin (entry point ``pytest11``): fixtures and options for collision-free tests.

Fixtures:
    ``neuroavoid_run``: ``neuroavoid_run(scenario, method=None, **overrides)`` runs a bundled
        scenario name or a TOML path (``overrides``: Scenario fields such as ``duration``) and
        returns the :class:`~neuroavoid.sim.runner.RunResult`.
    ``neuroavoid_artifacts``: a folder for figures and logs of failing runs (under
        ``--neuroavoid-artifacts`` if given, else pytest's tmp_path; videos too with
        ``--neuroavoid-video``); made only when a failing assertion writes into it.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("neuroavoid")
    group.addoption(
        "--neuroavoid-artifacts",
        default=None,
        help="folder for figures and videos of failing neuroavoid runs",
    )
    group.addoption(
        "--neuroavoid-video",
        action="store_true",
        help="also render a video of each failing run (slow: about a minute each)",
    )


def pytest_configure(config: pytest.Config) -> None:
    if config.getoption("--neuroavoid-video", default=False):
        os.environ["NEUROAVOID_ARTIFACT_VIDEO"] = "1"  # neuroavoid.testing.VIDEO_ENV


@pytest.fixture
def neuroavoid_artifacts(request: pytest.FixtureRequest, tmp_path: Path) -> Path:
    base = request.config.getoption("--neuroavoid-artifacts")
    if base:
        return Path(base) / request.node.name  # a passing test leaves no empty folder
    return tmp_path / "neuroavoid-artifacts"


@pytest.fixture
def neuroavoid_run():
    from neuroavoid.sim.runner import run
    from neuroavoid.sim.scenario import load_scenario

    def _run(scenario, method: str | None = None, **overrides):
        sc = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
        if method:
            sc = sc.with_method(method)
        if overrides:
            sc = dataclasses.replace(sc, **overrides)
        return run(sc)

    return _run
