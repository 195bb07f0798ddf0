"""neuroavoid: obstacle avoidance for redundant arms with two recurrent neural networks.

The method of Hu, Wang and Zhang: a general projection neural network (GPNN) finds the critical
points between links and convex obstacles, an improved dual neural network (IDNN) solves the
joint-velocity QP with a smoothed escape constraint.  MuJoCo supplies kinematics and ground truth.
"""

import os

# Headless rendering by default (EGL: Mesa on CPU machines, the driver on GPUs).  MuJoCo reads
# this when it is first imported; a value set by the user wins.
os.environ.setdefault("MUJOCO_GL", "egl")

from neuroavoid.arm.adapter import ArmAdapter, LinkSpec
from neuroavoid.arm.chain import prepare_arm
from neuroavoid.control.config import ControllerConfig
from neuroavoid.control.controller import Controller, StepResult
from neuroavoid.errors import (
    GeometryError,
    NeuroavoidError,
    ParameterError,
    ThresholdInsideLinkWarning,
    UnknownNameError,
)
from neuroavoid.sim.runner import RunResult, build_simulation, run
from neuroavoid.sim.scenario import ObstacleSpec, Scenario, load_scenario
from neuroavoid.version import __version__ as __version__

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
