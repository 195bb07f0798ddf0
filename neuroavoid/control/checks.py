"""Checks of a controller's arm, obstacles and thresholds at construction (every loop: the
:class:`neuroavoid.Controller` and run())."""

from __future__ import annotations

import warnings

import mujoco
import numpy as np

from neuroavoid.arm.adapter import ArmAdapter
from neuroavoid.arm.bodies import moving_bodies
from neuroavoid.control.config import ControllerConfig
from neuroavoid.errors import GeometryError, ThresholdInsideLinkWarning

__all__ = ["warn_threshold_inside_links", "refuse_arm_obstacles"]


def warn_threshold_inside_links(arm: ArmAdapter, config: ControllerConfig) -> None:
    """Under the segment reading, d1 below a link's radius lies inside that link."""
    if config.distance != "segment" or not len(arm.radii):
        return
    thick = int(np.argmax(arm.radii))
    radius = float(arm.radii[thick])
    if config.d1 < radius:
        warnings.warn(
            f"d1 = {config.d1:g} m is measured from the link segments (distance = 'segment'), "
            f"but link {arm.link_names[thick]!r} has radius {radius:.3g} m: d1 lies "
            f"{radius - config.d1:.3g} m inside that link, and an obstacle can reach its surface "
            "before the rows hold it off. Use distance = 'surface' (the default: thresholds "
            f"from the links' surface) or a d1 above {radius:.3g} m",
            ThresholdInsideLinkWarning,
            stacklevel=4,
        )


def refuse_arm_obstacles(model: mujoco.MjModel, arm: ArmAdapter, obstacles) -> None:
    """An obstacle on a body the arm's joints move is part of the arm (it would sit at distance
    0 from its own link and hold the arm still)."""
    moved = set(moving_bodies(model, list(arm.joint_ids)))
    for frame in obstacles:
        body = int(model.geom_bodyid[frame.id]) if frame.kind == "geom" else int(frame.id)
        if body in moved:
            raise GeometryError(
                f"obstacle {frame.name!r} is part of the arm: its body {model.body(body).name!r} "
                "is moved by the arm's joints; an obstacle must be outside the arm (keep the "
                "arm's own links apart with ControllerConfig(self_collision=True))"
            )
