"""The bundled derived-arm scenarios with capsule pieces and with the arm's own geoms.

    python scripts/compare_pieces.py [SCENARIO ...]

Each scenario (default: every bundled one with ``preset = "auto"``) runs twice with ``run()``,
``links = "capsules"`` (one fitted capsule per body) and ``links = "geoms"`` (one piece per
collision geom, the geom itself).  Prints per run the contact steps (every arm geom, MuJoCo's
ground truth), the smallest real clearance between the obstacle and any arm geom, the
infeasible ticks ((8) had no solution, every row kept), the unsafe ticks (not even the rows and
the joints' box had a common point), the largest hand error and the controller tick's p50.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def main() -> None:
    names = sys.argv[1:] or sorted(
        p.stem for p in SCENARIOS.glob("*.toml") if 'preset = "auto"' in p.read_text()
    )
    print(f"{'scenario':22s} {'links':9s} {'contacts':>8s} {'clearance mm':>12s} "
          f"{'infeasible':>10s} {'unsafe':>7s} {'hand err mm':>11s} "
          f"{'tick p50 us':>11s}")  # fmt: skip
    for name in names:
        base = load_scenario(name)
        for links in ("capsules", "geoms"):
            result = run(replace(base, links=links))
            log, m = result.log, result.metrics
            err = float(np.linalg.norm(log["r_des"] - log["r"], axis=1).max()) * 1e3
            gap = log["clearance"]
            clearance = float(np.nanmin(gap)) * 1e3 if gap.size else float("nan")
            print(f"{name:22s} {links:9s} {m['contact_steps']:8d} {clearance:12.1f} "
                  f"{m['infeasible_ticks']:10d} {m['unsafe_ticks']:7d} {err:11.1f} "
                  f"{m['controller_tick_us']['p50']:11.0f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
