"""neuroavoid: obstacle avoidance for redundant arms with two recurrent neural networks.

The method of Hu, Wang and Zhang: a general projection neural network (GPNN) finds the critical
points between links and convex obstacles, an improved dual neural network (IDNN) solves the
joint-velocity QP with a smoothed escape constraint.  MuJoCo supplies kinematics and ground truth.
"""

import os

# Headless rendering by default (EGL: Mesa on CPU machines, the driver on GPUs).  MuJoCo reads
# this when it is first imported; a value set by the user wins.
os.environ.setdefault("MUJOCO_GL", "egl")

from typing import TYPE_CHECKING, Any

from neuroavoid.errors import (
    GeometryError,
    NeuroavoidError,
    ParameterError,
    ThresholdInsideLinkWarning,
    UnknownNameError,
)
from neuroavoid.version import __version__ as __version__

if TYPE_CHECKING:
    from neuroavoid.arm.adapter import ArmAdapter, LinkSpec
    from neuroavoid.arm.chain import prepare_arm
    from neuroavoid.control.config import ControllerConfig
    from neuroavoid.control.controller import Controller, StepResult
    from neuroavoid.sim.runner import RunResult, build_simulation, run
    from neuroavoid.sim.scenario import ObstacleSpec, Scenario, load_scenario

#: The public names and the modules that define them, imported on first use: ``import
#: neuroavoid`` alone loads neither MuJoCo nor numpy, so the command line can check its
#: environment (``MUJOCO_GL``) and take Ctrl-C before they load.
_LAZY = {
    "ArmAdapter": "neuroavoid.arm.adapter",
    "LinkSpec": "neuroavoid.arm.adapter",
    "prepare_arm": "neuroavoid.arm.chain",
    "ControllerConfig": "neuroavoid.control.config",
    "Controller": "neuroavoid.control.controller",
    "StepResult": "neuroavoid.control.controller",
    "RunResult": "neuroavoid.sim.runner",
    "build_simulation": "neuroavoid.sim.runner",
    "run": "neuroavoid.sim.runner",
    "ObstacleSpec": "neuroavoid.sim.scenario",
    "Scenario": "neuroavoid.sim.scenario",
    "load_scenario": "neuroavoid.sim.scenario",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'neuroavoid' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "ArmAdapter",
    "LinkSpec",
    "Controller",
    "StepResult",
    "ControllerConfig",
    "ObstacleSpec",
    "Scenario",
    "RunResult",
    "build_simulation",
    "load_scenario",
    "prepare_arm",
    "run",
    "NeuroavoidError",
    "UnknownNameError",
    "GeometryError",
    "ParameterError",
    "ThresholdInsideLinkWarning",
]
