"""The fused run loop (``neuroavoid/_loop.c``): controller, ground truth, log and physics of
many ticks per call, the same computation as the runner's Python loop.

The loop is used when it was built (a C compiler and the MuJoCo headers at install time) against
the MuJoCo version that is running; :func:`unavailable` says why not otherwise, and the runner
then takes the Python loop.  ``NEUROAVOID_LOOP=python`` (or ``NEUROAVOID_KERNELS=numpy``) forces
the Python loop.  What the C code needs from Python is tabulated before the run: the desired
end-effector states per tick and the obstacle positions per physics step (both depend on time
only), the obstacles' world normals (constant: rigid obstacles with a fixed orientation) and the
arm's joint tree.  The networks' state lives in arrays shared with the C code.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from neuroavoid.divergence import FATAL_INDEX, mujoco_error, new_warning
from neuroavoid.errors import GeometryError, NeuroavoidError, ParameterError
from neuroavoid.external import moving_bodies

__all__ = ["unavailable", "FusedLoop"]

_METHODS = ("smooth", "hard-threshold", "none")
_READINGS = ("self", "measured", "nominal")
_MAX_JOINTS = 16  # the C code's fixed scratch for a reference velocity
_OK, _PHYSICS, _SEGMENT, _NONFINITE, _MUJOCO, _NOMEM = range(6)  # _loop.c's codes


def _load():
    """The library and its context structure type; or None and why not."""
    spec = importlib.util.find_spec("neuroavoid._loop")
    if spec is None or spec.origin is None:
        return None, "neuroavoid._loop was not built (no C compiler or MuJoCo headers at install)"
    lib = ctypes.CDLL(spec.origin)
    lib.na_header_version.restype = ctypes.c_longlong
    built, running = int(lib.na_header_version()), int(mujoco.mj_version())
    if built != running:
        return None, (
            f"neuroavoid._loop was built against MuJoCo {built} but {running} is running; "
            "reinstall neuroavoid (pip install -e .) to rebuild it"
        )
    lib.na_ctx_fields.restype = ctypes.c_char_p
    lib.na_ctx_size.restype = ctypes.c_longlong
    kinds = {"p": ctypes.c_void_p, "i": ctypes.c_longlong, "d": ctypes.c_double}
    fields = [
        (name, kinds[kind])
        for name, kind in (f.split(":") for f in lib.na_ctx_fields().decode().split())
    ]
    context = type("Context", (ctypes.Structure,), {"_fields_": fields})
    if ctypes.sizeof(context) != lib.na_ctx_size():
        return None, "neuroavoid._loop's context layout does not match (rebuild the package)"
    lib.na_run.restype = ctypes.c_longlong
    lib.na_run.argtypes = [ctypes.POINTER(context), ctypes.c_longlong, ctypes.c_longlong]
    return (lib, context), None


_LOADED, _REASON = _load()


def _libmujoco() -> ctypes.CDLL:
    """The libmujoco the bindings loaded (same file, so the same library in the process)."""
    folder = Path(mujoco.__file__).parent
    found = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    if not found:
        raise NeuroavoidError(f"no libmujoco library next to {mujoco.__file__}")
    return ctypes.CDLL(str(found[0]))


def unavailable() -> str | None:
    """Why the fused loop cannot run here, or None when it can."""
    if os.environ.get("NEUROAVOID_LOOP", "c") == "python":
        return "disabled by NEUROAVOID_LOOP=python"
    if os.environ.get("NEUROAVOID_KERNELS", "c") == "numpy":
        return "disabled by NEUROAVOID_KERNELS=numpy"
    return _REASON


def _address(array: NDArray) -> int:
    return array.ctypes.data


class FusedLoop:
    """One run of the fused loop over a built simulation.

    Args:
        sim: the simulation (``neuroavoid.runner.build_simulation``), at its start state.
        log: the runner's per-tick log arrays (written in place).
        reference: the end-effector task per tick, ``Scenario.reference_table``'s
            ``(r, rdot, R or None, omega or None)``.
        R0: the end-effector orientation kept when the task gives none.
        arm_geoms, obstacle_geoms: geoms whose contacts count as arm-obstacle contacts.
        warned: MuJoCo's fatal warning counts at the start.
    """

    def __init__(self, sim, log, reference, R0, arm_geoms, obstacle_geoms, warned) -> None:
        if _LOADED is None:
            raise NeuroavoidError(f"the fused loop is unavailable: {_REASON}")
        self._lib, context = _LOADED
        model, data, arm, ctrl = sim.model, sim.data, sim.arm, sim.controller
        sc, cfg = sim.scenario, sim.controller.config
        if arm.n > _MAX_JOINTS:
            raise NeuroavoidError(f"the fused loop takes at most {_MAX_JOINTS} arm joints")
        self.sim = sim
        dt, h = cfg.control_period, sc.timestep
        n_ticks, substeps = len(log["t"]), int(round(dt / h))
        n, n_obst, n_pairs = arm.n, len(sim.obstacles), ctrl.n_pairs
        keep = self._keep = []  # arrays the C code points into

        def arr(values, dtype=np.float64) -> int:
            a = np.ascontiguousarray(values, dtype=dtype)
            keep.append(a)
            return _address(a)

        # Inputs that depend on time only, tabulated.
        times = np.arange(n_ticks)[:, None] * dt + np.arange(substeps)[None, :] * h
        frames, vels = sim.obstacle_table(times.ravel())  # per physics step
        vels = vels.reshape(n_ticks, substeps, n_obst, 3)[:, 0]  # per tick (its first step)
        r_des, rdot_des, R_table, w_table = reference
        R_des = np.broadcast_to(R0.ravel(), (n_ticks, 9)) if R_table is None else R_table
        w_des = np.zeros((n_ticks, 3)) if w_table is None else w_table
        # Obstacles: world normals (constant) and offsets e = e_base + A frame.
        poses, frames0, _ = sim.move_obstacles(0.0)
        q = ctrl.n_facets
        A_world = np.zeros((n_obst, q, 3))
        e_base = np.ones((n_obst, q))
        for j, (poly, (R, pos)) in enumerate(zip(sim.obstacles, poses, strict=True)):
            moved = poly.transformed(R, np.asarray(pos) - frames0[j])
            A_world[j, : poly.n_facets], e_base[j, : poly.n_facets] = moved.A, moved.e
        ctrl.prime(data, poses)
        gpnn = ctrl.gpnn
        k = q + 2
        self._gw = gpnn.w if gpnn is not None else np.zeros((0, 6))
        self._gnu = gpnn.nu if gpnn is not None else np.zeros((0, k))
        normal = gpnn.normal if gpnn is not None else None
        self._normal = np.ascontiguousarray(normal if normal is not None else np.zeros((0, 3)))
        m_task = 6 if cfg.orientation else 3
        self.rho_pair, self.rho_present = np.zeros(n_pairs), np.zeros(n_pairs, dtype=np.uint8)
        self.sigma, self.last_v = np.zeros(m_task), np.zeros(n)
        self.off_ticks = np.zeros(n, dtype=np.int64)
        ends = arm.segment_ends
        end_kind = [[int(kind == "body") for kind, _ in e] for e in ends]
        end_id = [[idx for _, idx in e] for e in ends]
        moved = [set(moving_bodies(model, [j])) for j in arm.joint_ids]
        link_mask = [[int(b) in bodies for bodies in moved] for b in arm.link_body_ids]
        ee_body = int(model.site_bodyid[arm.ee_site_id])
        ee_mask = [ee_body in bodies for bodies in moved]
        slide = model.jnt_type[arm.joint_ids] == int(mujoco.mjtJoint.mjJNT_SLIDE)
        coll_start = np.cumsum([0] + [len(g) for g in sim.link_collision])
        coll_geom = [g for geoms in sim.link_collision for g in geoms]
        geom_class = np.zeros(model.ngeom, dtype=np.uint8)
        geom_class[arm_geoms] = 1
        geom_class[obstacle_geoms] = 2
        self._warned = warned
        lib = _libmujoco()

        def fn(name: str) -> int:
            return ctypes.cast(getattr(lib, name), ctypes.c_void_p).value

        self._message = ctypes.create_string_buffer(512)
        for key, dtype in (("contacts", np.int64), ("infeasible", np.bool_)):
            if log[key].dtype != dtype:
                raise ParameterError(f"log[{key!r}] must be {dtype}, got {log[key].dtype}")
        c = self.context = context()
        c.m, c.d = model._address, data._address
        c.fn_kinematics, c.fn_step = fn("mj_kinematics"), fn("mj_step")
        c.fn_geom_distance = fn("mj_geomDistance")
        c.fn_mat2quat, c.fn_quat2vel = fn("mju_mat2Quat"), fn("mju_quat2Vel")
        c.user_error = ctypes.addressof(ctypes.c_void_p.in_dll(lib, "mju_user_error"))
        c.n, c.n_links, c.n_obst, c.n_pairs, c.q = n, len(arm.links), n_obst, n_pairs, q
        c.m_task, c.n_ticks, c.substeps = m_task, n_ticks, substeps
        c.method, c.reading = _METHODS.index(cfg.method), _READINGS.index(cfg.reading)
        c.normalise, c.obstacle_velocity = int(cfg.normalise), int(cfg.obstacle_velocity)
        c.joint_limits, c.surface = int(cfg.joint_limits), int(cfg.distance == "surface")
        c.orientation = int(cfg.orientation)
        c.d1, c.d2, c.eps_gpnn, c.eps_idnn = cfg.d1, cfg.d2, cfg.eps_gpnn, cfg.eps_idnn
        c.step_scale = gpnn.step_scale if gpnn is not None else 1.0
        c.dt, c.timestep, c.feedback_gain = dt, h, cfg.feedback_gain
        c.hard_threshold, c.hard_escape_speed = cfg.hard_threshold, cfg.hard_escape_speed
        c.idnn_tol, c.jl_gain, c.jl_margin = (
            ctrl.solver.tol,
            cfg.joint_limit_gain,
            cfg.joint_limit_margin,
        )
        c.blocked_tolerance, c.blocked_time = cfg.blocked_tolerance, cfg.blocked_time
        i64, u8 = np.int64, np.uint8
        c.qpos_adr, c.dof_adr = arr(arm.qpos_adr, i64), arr(arm.dof_adr, i64)
        c.actuator, c.jnt_id = arr(ctrl.actuators, i64), arr(arm.joint_ids, i64)
        c.jnt_slide, c.ee_site, c.ee_mask = arr(slide, i64), arm.ee_site_id, arr(ee_mask, u8)
        c.end_kind, c.end_id = arr(end_kind, i64), arr(end_id, i64)
        c.link_mask, c.radii = arr(link_mask, u8), arr(arm.radii)
        c.vel_limits, c.q_range = arr(ctrl.velocity_limits), arr(ctrl.q_range)
        c.q_limited = arr(ctrl.q_limited, u8)
        c.pair_link, c.pair_obst = arr(ctrl.pair_link, i64), arr(ctrl.pair_obstacle, i64)
        c.a_norms, c.A_world, c.e_base = arr(ctrl.a_norms), arr(A_world), arr(e_base)
        c.n_facets = arr([poly.n_facets for poly in sim.obstacles] or [0], i64)
        c.mocap_id, c.obst_geom = arr(sim.mocap_ids, i64), arr(sim.obstacle_geoms, i64)
        c.frames, c.vels = arr(frames), arr(vels)
        c.r_des, c.rdot_des, c.R_des, c.w_des = arr(r_des), arr(rdot_des), arr(R_des), arr(w_des)
        c.probe_geom = arr([g for g, _ in sim.link_probes], i64)
        c.probe_radius = arr([r for _, r in sim.link_probes])
        c.coll_start, c.coll_geom = arr(coll_start, i64), arr(coll_geom or [0], i64)
        c.geom_class = arr(geom_class, u8)
        c.fatal_warning, c.warning_seen = arr(FATAL_INDEX, i64), arr(warned, i64)
        for name, a in (("gw", self._gw), ("gnu", self._gnu), ("normal", self._normal),
                        ("rho_pair", self.rho_pair), ("rho_present", self.rho_present),
                        ("sigma", self.sigma), ("last_v", self.last_v),
                        ("off_ticks", self.off_ticks)):  # fmt: skip
            if not a.flags.c_contiguous:
                raise NeuroavoidError(f"state array {name} is not contiguous")
            setattr(c, name, _address(a))
        for key, value in log.items():
            field = f"log_{key}"
            if hasattr(c, field):
                if not value.flags.c_contiguous:
                    raise NeuroavoidError(f"log[{key!r}] is not contiguous")
                setattr(c, field, _address(value))
        c.message, c.message_size = ctypes.addressof(self._message), len(self._message)

    @property
    def done(self) -> int:
        """Ticks logged so far."""
        return int(self.context.done)

    @property
    def contact_steps(self) -> int:
        return int(self.context.contact_steps)

    def stage_seconds(self) -> dict[str, float]:
        c = self.context
        return {
            "kinematics": c.stage_kinematics,
            "gpnn": c.stage_gpnn,
            "rows": c.stage_rows,
            "idnn": c.stage_idnn,
        }

    def run(self, k0: int, k1: int) -> str | None:
        """Run ticks ``[k0, k1)``; returns the message that stopped it (diverging physics, an
        error inside MuJoCo), or None.

        Raises the error the Python loop would raise for bad geometry or NaNs; the ticks before
        it stay logged (:attr:`done`).
        """
        code = int(self._lib.na_run(ctypes.byref(self.context), k0, k1))
        if code == _OK:
            return None
        c = self.context
        t = c.done * c.dt
        if code == _PHYSICS:
            return new_warning(self.sim.data, self._warned.copy(), c.error_time)
        if code == _SEGMENT:
            name = self.sim.arm.link_names[c.error_index]
            raise GeometryError(
                f"link {name!r} has zero length at t = {t:.4f} s; a link segment needs two "
                "distinct end points"
            )
        if code == _NONFINITE:
            raise GeometryError(
                f"NaN or infinite values in the controller's inputs at t = {t:.4f} s (link "
                "segments, obstacle half-spaces or the joint-velocity problem)"
            )
        if code == _MUJOCO:
            return mujoco_error(t, self._message.value.decode())
        if code == _NOMEM:
            raise MemoryError("the fused loop could not allocate its work arrays")
        raise NeuroavoidError(f"the fused loop stopped with code {code}")
