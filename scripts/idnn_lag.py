"""How far the IDNN's command lies from the exact solution of (8) in a scenario: the share of
solvable ticks above each tolerance, and the lagging share for other eps_idnn, with the
network started from its predicted state (``idnn_predict``, the default) and from its last
one (the paper's network); the period's steps alone (``idnn_max_steps = 0``: the rounds past
the period are measured by ``predict_effect.py --rounds``).

    python scripts/idnn_lag.py SCENARIO [--eps 1e-4 2e-5 5e-6]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--eps", type=float, nargs="*", default=[])
    args = parser.parse_args()
    sc = load_scenario(args.scenario)
    runs = [(eps, predict) for eps in [sc.controller.eps_idnn, *args.eps] for predict in (1, 0)]
    for eps, predict in runs:
        cfg = dataclasses.replace(sc.controller, eps_idnn=eps, idnn_predict=bool(predict),
                                  idnn_max_steps=0)  # the period alone  # fmt: skip
        result = run(dataclasses.replace(sc, controller=cfg))
        st, err, m = result.log["status"], result.log["idnn_error"], result.metrics
        solvable = err[np.isfinite(err)]
        shares = ", ".join(f"> {t:g}: {np.mean(solvable > t):.3f}"
                           for t in (1e-3, 2e-3, 5e-3, 1e-2))  # fmt: skip
        print(f"{sc.name} eps_idnn {eps:g}, idnn_predict {bool(predict)}: ok "
              f"{np.mean(st == 0):.3f} lagging {np.mean(st == 1):.3f} infeasible "
              f"{np.mean(st == 2):.4f} unsafe {np.mean(st == 3):.4f}; IDNN "
              f"{m['stage_us_per_tick']['idnn']:.1f} us/tick, tick p50 "
              f"{m['controller_tick_us']['p50']:.0f} us")  # fmt: skip
        print(f"  {len(solvable)} solvable ticks, error [rad/s] {shares}, p99 "
              f"{np.percentile(solvable, 99):.2e}")  # fmt: skip


if __name__ == "__main__":
    main()
