"""Every bundled scenario run twice, the IDNN started from its predicted state
(``idnn_predict = true``, the default) and from its last one (the paper's network): the
outcomes side by side.

    python scripts/predict_effect.py [SCENARIO ...]      (default: every bundled scenario)

Prints per scenario and setting: contact steps, the smallest link clearance [mm], the largest
hand error [mm], the infeasible / unsafe / lagging ticks, the largest command step [rad/s]
and the controller's tick p50 [us].
"""

from __future__ import annotations

import dataclasses
import sys

from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import list_scenarios, load_scenario


def row(name: str, predict: bool) -> str:
    sc = load_scenario(name)
    cfg = dataclasses.replace(sc.controller, idnn_predict=predict)
    m = run(dataclasses.replace(sc, controller=cfg)).metrics
    clearance = min(
        (c for c in m["min_clearance_m"].values() if c is not None), default=float("inf")
    )
    return (
        f"| {name} | {'on' if predict else 'off'} | {m['contact_steps']} | "
        f"{clearance * 1e3:.1f} | {m['max_position_error_m'] * 1e3:.2f} | "
        f"{m['infeasible_ticks']} / {m['unsafe_ticks']} / {m['lagging_ticks']} | "
        f"{m['max_joint_velocity_step_radps']:.3f} | {m['controller_tick_us']['p50']:.0f} |"
    )


def main() -> None:
    names = sys.argv[1:] or [p.stem for p in list_scenarios()]
    print("| scenario | prediction | contact steps | clearance mm | hand error mm | "
          "infeasible / unsafe / lagging | step rad/s | tick p50 us |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for name in names:
        for predict in (True, False):
            print(row(name, predict), flush=True)


if __name__ == "__main__":
    main()
