"""The IDNN's lag against its time constant: each scenario with ``eps_idnn`` 1e-4 (the paper's
and the default), 2e-5, 1e-5, 5e-6 and 2e-6, the predicted start on (the default), the
period's steps alone (``idnn_max_steps = 0``).

    python scripts/idnn_eps.py [SCENARIO ...]      (default: panda-clutter iiwa14-clutter)

Prints per run the shares of ok, lagging, infeasible and unsafe ticks, the IDNN stage's cost
per tick, the tick's p50, contacts and the hand's largest error.  The Euler steps per tick are
``control_period / (h eps)`` with ``h = 1 / max(1, ||[L; J]||_F^2)``, at most 2,000 (past that
the network covers less than the period).
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np

from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def scan(name: str) -> None:
    sc = load_scenario(name)
    for eps in (1e-4, 2e-5, 1e-5, 5e-6, 2e-6):
        # the period alone (idnn_max_steps = 0): what a smaller eps buys without the rounds
        cfg = dataclasses.replace(sc.controller, eps_idnn=eps, idnn_max_steps=0)
        r = run(dataclasses.replace(sc, controller=cfg))
        st, m = r.log["status"], r.metrics
        print(f"{name} eps {eps:g}: lagging {np.mean(st == 1):.4f} ok {np.mean(st == 0):.4f} "
              f"infeasible {np.mean(st == 2):.4f} unsafe {np.mean(st == 3):.4f}; idnn "
              f"{m['stage_us_per_tick']['idnn']:.1f} us/tick, p50 "
              f"{m['controller_tick_us']['p50']:.0f} us, contacts {m['contact_steps']}, hand "
              f"{m['max_position_error_m'] * 1e3:.2f} mm", flush=True)  # fmt: skip


if __name__ == "__main__":
    for name in sys.argv[1:] or ["panda-clutter", "iiwa14-clutter"]:
        scan(name)
