"""IDNN time constants and tracking lag for the PA10 at theta(0) (paper's eps, 1 ms control).

Near an equilibrium with the active set fixed, the dual state (rho_A, sigma) obeys
eps d/dt = -(A A^T)(.) + ..., A = [L_A; J] restricted to the unclipped joints, so each mode decays
with time constant tau_i = eps / lambda_i(A A^T).  The script prints the modes for the end-effector
equality alone and with one escape row (a forearm point, raw and normalised by |OC|), how many
time constants one control tick covers, and the measured lag of the network in tracking mode on
the paper's circle (fixed Jacobian, 2 s).

    python scripts/idnn_time_constants.py [--eps 1e-4] [--dt 1e-3]
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from neuroavoid.arm.pa10 import SCENE_XML, VELOCITY_LIMITS, pa10_arm
from neuroavoid.reference.idnn import IDNN


def paper_rdot(t: float) -> np.ndarray:
    phi = 2 * np.pi * np.sin(np.pi * t / 20) ** 2
    dphi = 2 * np.pi * 2 * np.sin(np.pi * t / 20) * np.cos(np.pi * t / 20) * np.pi / 20
    return (
        0.2
        * dphi
        * np.array([-np.sin(phi), np.cos(phi) * np.cos(np.pi / 6), np.cos(phi) * np.sin(np.pi / 6)])
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--eps", type=float, default=1e-4)
    parser.add_argument("--dt", type=float, default=1e-3)
    args = parser.parse_args()
    model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    arm = pa10_arm(model)
    arm.update(data)
    J = arm.ee_jacobian(data)
    seg = arm.segments(data)[1]
    C = seg.mean(axis=0)
    oc = np.array([0.0, 0.07, 0.0])  # obstacle 7 cm beside the forearm's midpoint
    row_raw = -oc @ arm.point_jacobian(data, 1, C)
    row_norm = row_raw / np.linalg.norm(oc)
    print(f"eps = {args.eps:g} s, control period dt = {args.dt:g} s")
    print(f"{'constraint set':<34} {'lambda':>10} {'tau [ms]':>10} {'taus per tick':>13}")
    for label, A in [
        ("J_e (3 rows)", J),
        ("J_e + forearm row, raw |OC|=7cm", np.vstack([J, row_raw])),
        ("J_e + forearm row, normalised", np.vstack([J, row_norm])),
    ]:
        lam = np.linalg.eigvalsh(A @ A.T)
        for k, value in enumerate(lam):
            tau = args.eps / value
            name = label if k == 0 else ""
            print(f"{name:<34} {value:>10.4g} {tau * 1e3:>10.4g} {args.dt / tau:>13.3g}")
    # Tracking lag on the paper's circle, Jacobian frozen at theta(0).
    net = IDNN(eps=args.eps)
    ticks = int(2.0 / args.dt)
    err = np.empty(ticks)
    for i in range(ticks):
        t = (i + 1) * args.dt
        rdot = paper_rdot(t)
        net.set_problem(J, rdot, np.zeros((0, 7)), [], -VELOCITY_LIMITS, VELOCITY_LIMITS)
        v = net.advance(args.dt)[0]
        err[i] = np.linalg.norm(J @ v - rdot)
    rddot = np.linalg.norm(paper_rdot(2.0) - paper_rdot(2.0 - 1e-4)) / 1e-4
    slow = args.eps / np.linalg.eigvalsh(J @ J.T)[0]
    print(
        f"tracking on the paper's circle: |J v - rdot| at t = 2 s: {err[-1] * 1e3:.4f} mm/s, "
        f"max over 0.1-2 s: {err[int(0.1 / args.dt) :].max() * 1e3:.4f} mm/s"
    )
    print(
        f"first-order prediction for the slowest mode: tau * |d(rdot)/dt| = "
        f"{slow * rddot * 1e3:.4f} mm/s (|d(rdot)/dt| = {rddot:.4f} m/s^2); "
        f"lag of the velocity command ~ tau_slow = {slow * 1e3:.3f} ms"
    )


if __name__ == "__main__":
    main()
