"""Shared fixtures (the bundled PA10-7C model) and the order of the tests."""

from __future__ import annotations

import os
import signal

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; read when mujoco is imported

# pytest-xdist's workers ignore SIGINT, and so does a suite started in the background by a
# non-interactive shell (`cmd &`); a process inherits an ignored signal, and Python then turns
# no Ctrl-C into KeyboardInterrupt, so the commands the tests start would never see the SIGINT
# they send.  Restore it here (a handler, unlike SIG_IGN, is not inherited).
if os.environ.get("PYTEST_XDIST_WORKER") or signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

import mujoco  # noqa: E402
import pytest  # noqa: E402

from neuroavoid.arm.pa10 import SCENE_XML, pa10_arm  # noqa: E402


@pytest.fixture
def pa10_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(SCENE_XML))


@pytest.fixture
def pa10_data(pa10_model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(pa10_model)
    mujoco.mj_resetDataKeyframe(pa10_model, data, pa10_model.key("home").id)
    mujoco.mj_forward(pa10_model, data)
    return data


@pytest.fixture
def pa10(pa10_model: mujoco.MjModel):
    return pa10_arm(pa10_model)


def pytest_collection_modifyitems(config, items) -> None:
    """The tests marked slow first (otherwise in their order): with pytest-xdist, the long ones
    then start early and the short ones fill the processes up at the end."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def pytest_addoption(parser) -> None:
    parser.addoption(
        "--neuroavoid-cases",
        type=int,
        default=2,
        help="number of seeded random cases in this project's safety suite (default 2)",
    )


@pytest.fixture
def neuroavoid_cases(request) -> int:
    """The number of randomised cases of tests/test_safety_suite.py (``--neuroavoid-cases``)."""
    return int(request.config.getoption("--neuroavoid-cases"))
