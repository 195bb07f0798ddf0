"""``--log full``: what an outsider needs to rebuild and re-solve problem (8) at every tick.

Each logged quantity is recomputed here from MuJoCo and the paper's formulas (not from the
controller's code): J_e with ``mj_jacSite`` at the logged joint angles, the commanded task
velocity from the logged targets, each escape row from ``mj_jac`` at the logged critical point,
the box from the joint limits; then (8) is solved by quadprog and compared with the command.
"""

from __future__ import annotations

import numpy as np
import pytest
import quadprog

from neuroavoid.arm.pa10 import JOINT_LIMITS, SCENE_XML, VELOCITY_LIMITS
from neuroavoid.cli import main
from neuroavoid.sim.scenario import load_scenario


@pytest.mark.slow
def test_full_log_rebuilds_problem_8(tmp_path):
    from pathlib import Path

    import mujoco

    toml = Path(load_scenario("pa10-crossing").source).read_text()
    assert "duration = 10.0" in toml
    path = tmp_path / "short.toml"
    path.write_text(toml.replace("duration = 10.0", "duration = 3.3"))
    out = tmp_path / "out"
    args = ["run", str(path), "--out", str(out), "--no-video", "--no-figures", "--quiet"]
    assert main([*args, "--log", "full"]) == 0
    log = np.load(out / "log.npz")
    cfg = load_scenario(str(path)).controller
    model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    data = mujoco.MjData(model)
    active = np.flatnonzero(log["active_rows"] > 0)
    assert active.size > 100
    worst_qp, solved = 0.0, 0
    for k in active[::10]:
        data.qpos[:7] = log["q"][k]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        jacp = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, None, model.site("ee").id)
        np.testing.assert_allclose(log["J"][k], jacp[:, :7], atol=1e-12)
        r = data.site("ee").xpos
        rdot = log["rdot_des"][k] + cfg.feedback_gain * (log["r_des"][k] - r)
        np.testing.assert_allclose(log["rdot_cmd"][k], rdot, atol=1e-12)
        hi = np.minimum(VELOCITY_LIMITS, 0.99 * JOINT_LIMITS - log["q"][k])
        lo = np.maximum(-VELOCITY_LIMITS, -0.99 * JOINT_LIMITS - log["q"][k])
        a_dt = cfg.max_joint_accel * cfg.control_period
        if np.isfinite(a_dt):  # within a_dt of the last command (the first tick: measured)
            prev = log["qdot_cmd"][k - 1] if k else log["qdot"][0]
            low, high = prev - a_dt, prev + a_dt
            miss_below, miss_above = hi < low, lo > high  # then: the window's nearer end
            lo, hi = np.maximum(lo, low), np.minimum(hi, high)
            lo = np.where(miss_below, low, np.where(miss_above, high, lo))
            hi = np.where(miss_below, low, np.where(miss_above, high, hi))
        np.testing.assert_allclose(log["hi"][k], hi, atol=1e-12)
        np.testing.assert_allclose(log["lo"][k], lo, atol=1e-12)
        rows = int(log["active_rows"][k])
        L, b = log["L"][k, :rows], log["b"][k, :rows]
        assert np.all(log["row_pair"][k, rows:] == -1) and np.all(np.isnan(log["b"][k, rows:]))
        for i, pair in enumerate(log["row_pair"][k, :rows]):
            O, C = log["O"][k, pair], log["C"][k, pair]
            body = model.site(["shoulder", "elbow", "wrist"][pair]).bodyid
            jac = np.zeros((3, model.nv))
            mujoco.mj_jac(model, data, jac, None, C, int(np.asarray(body).item()))
            n = (C - O) / np.linalg.norm(C - O)
            np.testing.assert_allclose(L[i], -n @ jac[:, :7], atol=1e-9)
            d = log["gpnn_distance"][k].ravel()[pair]
            assert d == pytest.approx(np.linalg.norm(C - O), abs=1e-12)
            d = min(d, log["gpnn_bound"][k].ravel()[pair])  # the certified distance
            s = np.sin(np.pi / 2 * np.clip((d - cfg.d1) / (cfg.d2 - cfg.d1), 0, 1)) ** 2
            v_obst = n @ log["point_vel"][k, pair]
            nominal = np.linalg.pinv(log["J"][k]) @ rdot
            approach = -n @ jac[:, :7] @ nominal + v_obst
            assert b[i] == pytest.approx(s * max(0.0, approach) - v_obst, abs=1e-9)
        if log["status"][k] > 1:  # ok (the network's command) or lagging (the exact one)
            continue
        # (8): min |v|^2 / 2 s.t. J v = rdot, L v <= b, lo <= v <= hi (quadprog: C^T x >= b).
        J = log["J"][k]
        Cmat = np.vstack([J, -L, np.eye(7), -np.eye(7)]).T
        bvec = np.concatenate([rdot, -b, lo, -hi])
        v = quadprog.solve_qp(np.eye(7), np.zeros(7), Cmat, bvec, meq=3)[0]
        worst_qp = max(worst_qp, float(np.abs(v - log["qdot_cmd"][k]).max()))
        solved += 1
    assert solved > 10
    # Every pair's obstacle point velocity is logged, not only the rows' pairs': the
    # tetrahedron translates, so each tick's are its one velocity, which changes as it moves.
    pv = log["point_vel"]
    np.testing.assert_allclose(pv, np.repeat(pv[:, :1], pv.shape[1], axis=1), atol=1e-12)
    assert np.abs(pv[:, 0]).max() > 0.01 and np.abs(np.diff(pv[:, 0], axis=0)).max() > 0
    # Every command is within the stated tolerance [rad/s] of the exact solution of (8).
    print(f"{solved} ticks re-solved, worst |v - v_qp| = {worst_qp:.2e} rad/s")
    assert worst_qp <= cfg.idnn_tol + 1e-9, worst_qp


def test_full_log_infeasible_ticks_carry_their_certificate():
    """Random safety case 2 (an obstacle driven at the PA10's upper arm) has ticks where (8)
    has no solution; the full log's Farkas vector proves it from the logged problem alone:
    y >= 0 on the inequalities, J^T y_J + L^T y_L + y_hi - y_lo = 0 and
    rdot^T y_J + b^T y_L + hi^T y_hi - lo^T y_lo < 0."""
    from neuroavoid.campaign.cases import random_case
    from neuroavoid.sim.runner import run

    log = run(random_case(2), log="full").log
    bad = np.flatnonzero(log["status"] >= 2)
    assert bad.size > 10
    assert np.all(np.isnan(log["farkas"][log["status"] < 2]))
    m, n = log["J"].shape[1:]
    P = log["L"].shape[1]
    for k in bad:
        y = log["farkas"][k]
        yJ, yL, yh, yl = y[:m], y[m : m + P], y[m + P : m + P + n], y[m + P + n :]
        rows = int(log["active_rows"][k])
        assert np.all(yL[rows:] == 0)
        L, b = log["L"][k, :rows], log["b"][k, :rows]
        assert np.all(yL >= 0) and np.all(yh >= 0) and np.all(yl >= 0)
        combo = log["J"][k].T @ yJ + L.T @ yL[:rows] + yh - yl
        assert np.abs(combo).max() < 1e-9, (k, combo)
        value = log["rdot_cmd"][k] @ yJ + b @ yL[:rows] + log["hi"][k] @ yh - log["lo"][k] @ yl
        assert value < 0 and value == pytest.approx(-log["infeasibility_margin"][k], rel=1e-9)
