"""Every bundled scenario run twice, the IDNN started from its predicted state
(``idnn_predict = true``, the default) and from its last one (the paper's network), or with
``--rounds`` its rounds past the period on (``idnn_max_steps``, the default 2000) and off (0):
the outcomes side by side.

    python scripts/predict_effect.py [--rounds] [SCENARIO ...]   (default: every bundled one)

Prints per scenario and setting: contact steps, the smallest link clearance [mm], the largest
hand error [mm], the infeasible / unsafe / lagging ticks, the largest command step [rad/s]
and the controller's tick p50 and p99 [us].
"""

from __future__ import annotations

import dataclasses
import sys

from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import list_scenarios, load_scenario


def row(name: str, key: str, value) -> str:
    sc = load_scenario(name)
    on = value == getattr(sc.controller, key)
    cfg = dataclasses.replace(sc.controller, **{key: value})
    m = run(dataclasses.replace(sc, controller=cfg)).metrics
    clearance = min(
        (c for c in m["min_clearance_m"].values() if c is not None), default=float("inf")
    )
    tick = m["controller_tick_us"]
    return (
        f"| {name} | {value}{' (its own)' if on else ''} | {m['contact_steps']} | "
        f"{clearance * 1e3:.1f} | {m['max_position_error_m'] * 1e3:.2f} | "
        f"{m['infeasible_ticks']} / {m['unsafe_ticks']} / {m['lagging_ticks']} | "
        f"{m['max_joint_velocity_step_radps']:.3f} | {tick['p50']:.0f} / {tick['p99']:.0f} |"
    )


def main() -> None:
    args = sys.argv[1:]
    rounds = "--rounds" in args
    names = [a for a in args if a != "--rounds"] or [p.stem for p in list_scenarios()]
    key, values = ("idnn_max_steps", (2000, 0)) if rounds else ("idnn_predict", (True, False))
    print(f"| scenario | {key} | contact steps | clearance mm | hand error mm | "
          "infeasible / unsafe / lagging | step rad/s | tick p50 / p99 us |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for name in names:
        for value in values:
            print(row(name, key, value), flush=True)


if __name__ == "__main__":
    main()
