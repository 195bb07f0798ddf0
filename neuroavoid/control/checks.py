"""Checks of a controller's arm, obstacles and thresholds at construction (every loop: the
:class:`neuroavoid.Controller` and run())."""

from __future__ import annotations

import math
import warnings

import mujoco
import numpy as np
from numpy.typing import NDArray

from neuroavoid.arm.adapter import ArmAdapter, lookup_id
from neuroavoid.arm.bodies import moving_bodies
from neuroavoid.control.config import ControllerConfig
from neuroavoid.errors import GeometryError, ParameterError, ThresholdInsideLinkWarning

__all__ = [
    "warn_threshold_inside_links",
    "refuse_arm_obstacles",
    "vec3",
    "check_obstacle_list",
    "actuator_ids",
    "write_targets",
]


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


def vec3(value, what: str, t: float | None = None):
    """Three finite real numbers (returned as given), or a ParameterError naming the value (and
    the time ``t`` [s] of the step)."""
    if type(value) is np.ndarray and value.shape == (3,) and value.dtype.kind in "iuf":
        x, y, z = value.tolist()  # the fast paths of a control loop: no new array
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
            return value
    elif type(value) in (list, tuple) and len(value) == 3:
        if all(type(v) is float and math.isfinite(v) or type(v) is int and abs(v) < 2**53
               for v in value):  # fmt: skip
            return value
    if t is not None:
        what = f"{what} (t = {t:.4f} s)"
    try:
        arr = np.asarray(value)
        ok = arr.dtype.kind in "iuf" and arr.shape == (3,)
        out = arr.astype(float) if ok else None
    except (TypeError, ValueError, OverflowError):
        ok, out = False, None
    if out is None or not np.all(np.isfinite(out)):
        shown = repr(value)[:80]
        raise ParameterError(f"{what} must be 3 finite numbers [m or m/s], got {shown}")
    return out


def check_obstacle_list(obstacles) -> None:
    """``obstacles`` must be a sequence (of names, pairs or frames), not None or one string."""
    if obstacles is None or isinstance(obstacles, str | bytes):
        name = obstacles.decode(errors="replace") if isinstance(obstacles, bytes) else obstacles
        one = ("a list of one name, e.g. ['box_geom'], for one" if name is None
               else f"[{name!r}] for one")  # fmt: skip
        raise ParameterError(
            f"obstacles must be a list of geom or body names, (body, vertices) pairs or "
            f"ObstacleFrames, got {obstacles!r}; give [] for no obstacles, {one}"
        )


def actuator_ids(model: mujoco.MjModel, actuators) -> NDArray[np.intp]:
    """Actuator ids from ids or names (an unknown name: the list of valid ones), each in the
    model's range and named once; a bool is not an id."""
    if isinstance(actuators, str | bytes) or not hasattr(actuators, "__len__"):
        raise ParameterError(
            f"actuators must be a list of actuator ids or names, one per joint, got {actuators!r}"
        )
    ids = [_actuator_id(model, i, a) for i, a in enumerate(actuators)]
    given = [a if isinstance(a, str) else int(a) for a in actuators]
    twice = sorted({a for a, k in zip(given, ids, strict=True) if ids.count(k) > 1}, key=str)
    if twice:
        raise ParameterError(
            f"actuators {twice} are given more than once in {given}; give each joint its own "
            "actuator (apply writes one command to each)"
        )
    return np.array(ids, dtype=np.intp)


def _actuator_id(model: mujoco.MjModel, i: int, a) -> int:
    if isinstance(a, str):
        return lookup_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "actuator", model.nu, a)
    if isinstance(a, bool | np.bool_):
        raise ParameterError(
            f"actuators[{i}] = {a!r} is a bool, not an actuator id; give an actuator id (int) "
            "or name"
        )
    if not isinstance(a, int | np.integer):
        raise ParameterError(
            f"actuators[{i}] = {a!r} ({type(a).__name__}): give an actuator id (int) or name"
        )
    if not 0 <= a < model.nu:
        has = f"it has {model.nu} actuators, ids 0..{model.nu - 1}" if model.nu else "it has none"
        raise ParameterError(
            f"actuators[{i}] = {a!r} is not an actuator id of the model ({has}); give ids in "
            "that range or actuator names"
        )
    return int(a)


def write_targets(
    t, vel_in, n_obst: int, orientation: bool, time: float,
    target_pos, target_vel, target_rot, target_angvel, obstacle_vel,
) -> int:  # fmt: skip
    """Check a step's targets and write them into the core's views: ``t`` (r, rdot, R, omega:
    18) and ``vel_in`` (obstacle velocities, (n_obst, 3) and more).  Returns ``vel_given``."""
    if target_rot is None and target_angvel is None and obstacle_vel is None and not orientation:
        # a plain control loop's targets: both checked (3 numbers each, so no write fails)
        # before either is written, so a refused step leaves the last targets
        pos = vec3(target_pos, "target_pos", time)
        vel = 0.0 if target_vel is None else vec3(target_vel, "target_vel", time)
        t[0:3], t[3:6] = pos, vel
        return 0
    if (target_rot is not None or target_angvel is not None) and not orientation:
        raise ParameterError(
            "step was given target_rot/target_angvel, but config.orientation is False: "
            "the orientation is not tracked; build the controller with "
            "ControllerConfig(orientation=True), or leave them out"
        )
    target_pos = vec3(target_pos, "target_pos", time)
    target_vel = None if target_vel is None else vec3(target_vel, "target_vel", time)
    if target_angvel is not None:
        target_angvel = vec3(target_angvel, "target_angvel", time)
    if obstacle_vel is not None:
        obstacle_vel = _obstacle_vel(obstacle_vel, n_obst, time)
    try:
        t[0:3] = target_pos
        t[3:6] = 0.0 if target_vel is None else target_vel
        if orientation:
            if target_rot is None:
                raise ParameterError("orientation tracking needs target_rot (3x3) each step")
            t[6:15] = np.asarray(target_rot, dtype=float).reshape(9)
            t[15:18] = 0.0 if target_angvel is None else target_angvel
        if obstacle_vel is not None:
            vel_in[:n_obst] = obstacle_vel
    except (ValueError, TypeError, OverflowError) as exc:
        raise ParameterError(
            f"step targets: {exc}; give target_pos and target_vel as 3 numbers, "
            f"target_rot as 3x3, obstacle_vel as ({n_obst}, 3)"
        ) from None
    checked = [("target_rot and target_angvel", t[6:18])] if orientation else []
    if obstacle_vel is not None:
        checked.append(("obstacle_vel", vel_in[:n_obst]))
    for name, value in checked:
        if not np.isfinite(value).all():
            raise ParameterError(
                f"{name} (t = {time:.4f} s) has NaN or infinite values: {np.asarray(value)!r}"
                "; give finite numbers"
            )
    return int(obstacle_vel is not None)


def _obstacle_vel(value, n_obst: int, time: float):
    """``value`` as the (n_obst, 3) real array the docs give: no broadcasting of a scalar or
    of one velocity to every obstacle (NaN is refused after the write, naming the values)."""
    if type(value) is np.ndarray and value.shape == (n_obst, 3) and value.dtype.kind in "iuf":
        return value  # the fast path of a control loop
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        arr = None
    if arr is not None and n_obst == 0 and arr.size == 0:
        return np.zeros((0, 3))
    if arr is None or arr.dtype.kind not in "iuf" or arr.shape != (n_obst, 3):
        got = f"shape {arr.shape}, dtype {arr.dtype}" if arr is not None else type(value).__name__
        raise ParameterError(
            f"obstacle_vel (t = {time:.4f} s) must be ({n_obst}, 3): one linear velocity "
            f"[m/s] per obstacle, real numbers; got {repr(value)[:80]} ({got}); give "
            f"obstacle_vel as ({n_obst}, 3), or leave it out to estimate it from the poses"
        )
    return arr
