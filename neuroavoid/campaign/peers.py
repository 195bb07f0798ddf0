"""A peer controller in ``run()``'s place, for campaigns that compare: mink (the ``bench``
extra: ``pip install 'neuroavoid[bench]'``).

The scenario is built as ``run()`` builds it (the rewritten arm with velocity servos, the
obstacles as mocap bodies on their paths).  Every control period mink's ``solve_ik`` (daqp,
damping 1e-3) gets the measured configuration and the task's target one period ahead
(``FrameTask`` on the end effector, position only, cost 1), with ``ConfigurationLimit``,
``VelocityLimit`` (the servos' limits) and ``CollisionAvoidanceLimit`` over every (arm collision
geom, obstacle geom) pair, the scenario's ``d1`` as its minimum distance and ``d2`` as its
detection distance, both on the geoms' surfaces; its velocity is the servos' command and
MuJoCo steps the physics.  The ground truth is ``run()``'s: ``mj_geomDistance`` between every
colliding geom of the arm (those of its fixed base too) and every obstacle at every physics
step.  Where mink's problem has no solution it raises ``NoSolutionFound``: the arm is stopped
for that tick (zero velocity, what a loop around it would do), the tick is counted in
``infeasible_ticks``, and a contact of a moving link within ``FLAG_WINDOW_S`` after it is
flagged (``infeasible``), as this package's flagged contacts are; any other contact of a
moving link is a silent failure (``fail``), a contact of the base alone ``unavoidable``.
"""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np

from neuroavoid.campaign.cases import FLAG_WINDOW_S
from neuroavoid.errors import NeuroavoidError

__all__ = ["TRUTH_RANGE_M", "mink_case", "require"]

#: [m] The peer loop's ground truth reads distances up to this (the minimum clearance of a
#: case that never came nearer is this value).
TRUTH_RANGE_M = 0.5


def require(controller: str) -> None:
    """Refuse mink where it is not installed, with the command that installs it (an unknown
    controller: :class:`neuroavoid.campaign.spec.CampaignSpec` refuses it)."""
    if controller == "mink":
        try:
            import mink  # noqa: F401
        except ImportError as exc:
            raise NeuroavoidError(
                f"--controller mink needs mink ({exc}); install the bench extra: pip install "
                "'neuroavoid[bench]' (mink==1.3.0 with daqp and qpsolvers)"
            ) from exc


#: [m] The truth's cull leaves a pair out only where its bounding spheres are this much
#: farther apart than what the pair could still change (far beyond ``mj_geomDistance``'s error).
CULL_SLACK_M = 1e-3


def _radii(model, geoms) -> np.ndarray:
    """The bounding-sphere radius of each of ``geoms`` (``inf`` for an unbounded one, a plane:
    rbound 0), once per case for :func:`_near`."""
    rbound = model.geom_rbound[geoms]
    return np.where(rbound > 0, rbound, np.inf)


def _near(
    data, geoms, obstacles, radii, is_link, clearance: float, cull: bool = True
) -> list[tuple[int, int]]:
    """The (index into ``geoms``, obstacle geom) pairs, in scan order, whose distance could
    lower the case's ``clearance`` (a link geom) or be a contact: the others' bounding spheres
    are more than that plus :data:`CULL_SLACK_M` apart, so their distance cannot (the scan's
    result is the full scan's; ``tests/test_campaign_mink.py`` compares the two).  ``radii``:
    :func:`_radii` of ``geoms`` and of ``obstacles``."""
    centres = data.geom_xpos
    geom_radii, obstacle_radii = radii
    gap = (
        np.linalg.norm(centres[geoms][:, None, :] - centres[obstacles][None, :, :], axis=2)
        - geom_radii[:, None]
        - obstacle_radii[None, :]
    )
    reach = np.where(is_link, max(clearance, 0.0), 0.0)[:, None] + CULL_SLACK_M
    if not cull:
        reach = np.full_like(reach, np.inf)
    rows, cols = np.nonzero(gap <= reach)
    return [(int(i), obstacles[int(j)]) for i, j in zip(rows, cols, strict=True)]


def mink_case(scenario, *, truth: str = "broad") -> dict[str, Any]:
    """Run ``scenario`` with mink in the controller's place; the campaign row's results.

    ``truth``: ``"broad"`` culls the ground truth's far pairs (:func:`_near`), ``"full"``
    queries every pair at every step (the same row, slower: for the test that proves it)."""
    if truth not in ("broad", "full"):
        raise NeuroavoidError(f"truth must be 'broad' or 'full', got {truth!r}")
    import mink
    from mink.exceptions import NoSolutionFound

    from neuroavoid.arm.bodies import base_collision_geoms
    from neuroavoid.sim.build import build_simulation

    sim = build_simulation(scenario)
    model, data, arm, cfg = sim.model, sim.data, sim.arm, scenario.controller
    substeps = int(round(cfg.control_period / model.opt.timestep))
    link_geoms = sorted({g for gs in sim.link_collision for g in gs})
    base = [g for g in base_collision_geoms(model, arm.joint_ids) if g not in link_geoms]
    obstacles = list(sim.obstacle_geoms)
    configuration = mink.Configuration(model)
    task = mink.FrameTask(arm.ee_site, "site", position_cost=1.0, orientation_cost=0.0)
    collision = mink.CollisionAvoidanceLimit(
        model=model, geom_pairs=[(link_geoms, obstacles)],
        minimum_distance_from_collisions=cfg.d1, collision_detection_distance=cfg.d2,
    )  # fmt: skip
    limits = dict(zip(arm.joint_names, sim.controller.velocity_limits, strict=True))
    constraints = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, limits), collision]
    mujoco.mj_forward(model, data)
    reference = scenario.reference(data.site(arm.ee_site).xpos.copy())
    n_ticks = int(round(scenario.duration / cfg.control_period))
    actuators = sim.controller.actuators
    errors, ticks, last, step = np.zeros(n_ticks), np.zeros(n_ticks), np.zeros(arm.n), 0.0
    clearance, contact_steps, first, no_solution = TRUTH_RANGE_M, 0, None, 0
    raised: list[float] = []  # times of the ticks mink raised NoSolutionFound
    # The obstacles' path per tick (one table: the same values obstacle_state(t) gives), and
    # the geoms' bounding spheres for the truth's cull (_near).
    positions = sim.obstacle_table(np.arange(n_ticks) * cfg.control_period)[0]
    geoms = np.array(link_geoms + base, dtype=int)
    is_link = np.arange(len(geoms)) < len(link_geoms)
    radii = _radii(model, geoms), _radii(model, obstacles)
    cull = truth == "broad"
    for k in range(n_ticks):
        t = k * cfg.control_period
        target = np.asarray(reference(t + cfg.control_period)[0], dtype=float)
        configuration.update(data.qpos.copy())
        rot = configuration.get_transform_frame_to_world(arm.ee_site, "site").rotation()
        task.set_target(mink.SE3.from_rotation_and_translation(rot, target))
        tic = time.perf_counter()
        try:
            v = mink.solve_ik(configuration, [task], cfg.control_period, "daqp", damping=1e-3,
                              limits=constraints)  # fmt: skip
            qdot = v[arm.dof_adr]
        except NoSolutionFound:  # its limits have no common point: the arm is stopped
            qdot, no_solution = np.zeros(arm.n), no_solution + 1
            raised.append(t)
        ticks[k] = time.perf_counter() - tic
        data.ctrl[actuators] = qdot
        step, last = max(step, float(np.abs(qdot - last).max())) if k else 0.0, qdot
        for j, m in enumerate(sim.mocap_ids):
            if m >= 0:
                data.mocap_pos[m] = positions[k, j]
        for _ in range(substeps):
            mujoco.mj_step(model, data)
            hit = None
            for i, o in _near(data, geoms, obstacles, radii, is_link, clearance, cull):
                g = int(geoms[i])
                d = mujoco.mj_geomDistance(model, data, g, o, TRUTH_RANGE_M, None)
                if is_link[i]:
                    clearance = min(clearance, d)
                if d < 0 and (hit is None or hit[0] in base):
                    hit = (g, o)
            if hit is not None:
                contact_steps += 1
                if first is None or (first[1] in base and hit[0] in link_geoms):
                    first = (float(data.time), hit[0], hit[1])
        errors[k] = np.linalg.norm(data.site(arm.ee_site).xpos - target)
    row: dict[str, Any] = {
        "min_clearance_m": float(clearance),
        "max_position_error_m": float(errors.max(initial=0.0)),
        "infeasible_ticks": no_solution, "unsafe_ticks": 0, "lagging_ticks": 0,
        "contact_steps": contact_steps,
        "max_command_step_radps": step,
        "tick_p50_us": float(np.median(ticks)) * 1e6 if n_ticks else 0.0,
    }  # fmt: skip
    row["status"], row["reason"] = "pass", ""
    if first is not None:
        when, g, o = first
        name = model.geom(g).name or f"#{g}"
        row.update(first_contact_t=when, first_contact_link=name,
                   first_contact_obstacle=model.geom(o).name or f"#{o}")  # fmt: skip
        moving = g in link_geoms
        flagged = [r for r in raised if when - FLAG_WINDOW_S <= r <= when]
        row["status"] = ("infeasible" if flagged else "fail") if moving else "unavoidable"
        row["reason"] = (
            f"mink raised NoSolutionFound from t = {flagged[0]:.3f} s; contact of geom "
            f"{name!r} at t = {when:.3f} s"
            if moving and flagged
            else f"unflagged contact of geom {name!r} at t = {when:.3f} s"
            if moving
            else f"contact of the base geom {name!r} at t = {when:.3f} s only"
        )
    return row
