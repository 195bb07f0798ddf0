"""What the velocity servos and their torque limits let each joint accelerate, beside the
controller's ``max_joint_accel``: the numbers behind its default.

    python scripts/servo_accel.py [SCENARIO ...]     (default: every bundled *-crossing arm)

For each arm as ``run()`` builds it (the velocity servos of the scenario, at its start): the
servo gain ``kv`` [N m s/rad], the torque limit where the model has one (the actuator's
``forcerange`` or the joint's ``actuatorfrcrange``), the joint-space inertia's diagonal
``M_jj`` [kg m^2] and the gravity torque ``g_j`` [N m].  From those: the acceleration a joint
alone can reach from rest, ``(tau_max - |g_j|) / M_jj`` (no limit: inf), and the velocity step
after which the servo saturates, ``tau_max / kv``.  A velocity step of ``dv`` asks the servo
for ``kv dv`` of torque at once, so without a torque limit the model itself bounds nothing.
"""

from __future__ import annotations

import sys

import mujoco
import numpy as np

from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.scenario import list_scenarios, load_scenario


def inertia_diagonal(model: mujoco.MjModel, data: mujoco.MjData, dofs) -> np.ndarray:
    out = []
    for j in dofs:
        unit, column = np.zeros(model.nv), np.zeros(model.nv)
        unit[j] = 1.0
        mujoco.mj_mulM(model, data, column, unit)
        out.append(column[j])
    return np.array(out)


def torque_limits(model: mujoco.MjModel, actuators, joints) -> np.ndarray:
    limit = np.full(len(actuators), np.inf)
    for i, (a, j) in enumerate(zip(actuators, joints, strict=True)):
        if model.actuator_forcelimited[a]:
            limit[i] = np.abs(model.actuator_forcerange[a]).max()
        if model.jnt_actfrclimited[j]:
            limit[i] = min(limit[i], np.abs(model.jnt_actfrcrange[j]).max())
    return limit


def main() -> None:
    names = sys.argv[1:] or [p.stem for p in list_scenarios() if p.stem.endswith("-crossing")]
    for name in names:
        sim = build_simulation(load_scenario(name))
        model, data, arm = sim.model, sim.data, sim.arm
        mujoco.mj_forward(model, data)
        acts = np.asarray(sim.controller.actuators)
        kv = model.actuator_gainprm[acts, 0]
        tau = torque_limits(model, acts, arm.joint_ids)
        m_jj = inertia_diagonal(model, data, arm.dof_adr)
        gravity = np.abs(data.qfrc_bias[arm.dof_adr])
        reach = np.where(np.isfinite(tau), (tau - gravity) / m_jj, np.inf)
        a = sim.scenario.controller.max_joint_accel  # a number, or one per joint
        shown = ", ".join(f"{x:g}" for x in a) if isinstance(a, tuple) else f"{a:g}"
        print(f"{name} (max_joint_accel {shown} rad/s^2)")
        print(f"  kv            {np.round(kv, 1).tolist()}")
        print(f"  torque limit  {np.round(tau, 1).tolist()} N m")
        print(f"  M_jj          {np.round(m_jj, 3).tolist()} kg m^2")
        print(f"  gravity       {np.round(gravity, 1).tolist()} N m")
        print(f"  from rest     {np.round(reach, 1).tolist()} rad/s^2")
        print(f"  saturates at  {np.round(tau / kv, 3).tolist()} rad/s of velocity step")


if __name__ == "__main__":
    main()
