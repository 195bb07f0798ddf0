"""Real-time factor and per-tick breakdown of a scenario run (no video): run() with the
compiled tick, and the same loop with the numpy reference tick (``tests/reference_loop.py``).

    python scripts/bench.py [pa10-paper] [--duration 10] [--repeat 2] [--loop both|compiled]
                            [--against pa10-crossing-sphere]

Runs both alternately on the same machine and prints, per loop, the breakdown measured inside
the run: kinematics (mj_kinematics and the
Jacobians, segments, blocked-joint check), GPNN (problem set-up and Euler steps), escape rows
(point Jacobians, b, velocity box), IDNN (Euler steps, residual check, slow path), ground truth
and logging (mj_geomDistance per pair and the log), physics (mj_step and the contact scan).

Two real-time factors: "loop" is simulated time over the summed per-tick wall time (what the
metrics report); "end to end" is simulated time over the wall time of the whole run() call,
including tabulating the inputs and the Python loop around ``mj_step``.  The
controller tick's p99 includes the IDNN's slow-path ticks (convergence re-check, fallback).

``--against OTHER`` also runs the compiled loop on scenario ``OTHER`` (alternating with the
first, ``--repeat`` times each) and prints both controller ticks and their ratio, e.g.
``pa10-crossing --against pa10-crossing-sphere``: the tetrahedron against a sphere on the same
path (avoided exactly).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
from pathlib import Path

from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))


def _one(sc, loop: str) -> dict:
    if loop == "reference":
        from reference_loop import reference_run

        m = reference_run(sc).metrics
    else:
        m = run(sc).metrics
    return {
        "stages": m["stage_us_per_tick"],
        "rtf": m["real_time_factor"],
        "end_to_end": m["duration_s"] / m["wall_time_s"],
        "tick": m["controller_tick_us"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="pa10-paper")
    parser.add_argument("--duration", type=float, default=10.0, help="[s]")
    parser.add_argument("--repeat", type=int, default=2, help="runs per loop, alternating")
    parser.add_argument("--loop", choices=("both", "compiled", "reference"), default="both")
    parser.add_argument("--against", default=None, help="a second scenario (compiled tick)")
    args = parser.parse_args()
    sc = dataclasses.replace(load_scenario(args.scenario), duration=args.duration)
    loops = ["compiled", "reference"] if args.loop == "both" else [args.loop]
    runs: dict[str, list[dict]] = {loop: [] for loop in loops}
    for _ in range(args.repeat):
        for loop in loops:
            runs[loop].append(_one(sc, loop))
    print(f"scenario {sc.name}, {args.duration:.1f} s simulated, {args.repeat} runs per loop "
          "(medians)")  # fmt: skip
    header = f"{'stage (us/tick)':<18}" + "".join(f"{loop:>10}" for loop in loops)
    print(header)
    stages = list(runs[loops[0]][0]["stages"])
    med = {
        loop: {s: statistics.median(r["stages"][s] for r in rs) for s in stages}
        for loop, rs in runs.items()
    }
    for s in stages:
        print(f"{s:<18}" + "".join(f"{med[loop][s]:>10.1f}" for loop in loops))
    print(f"{'total':<18}" + "".join(f"{sum(med[loop].values()):>10.1f}" for loop in loops))
    for key, label in (("p50", "tick p50 (us)"), ("p99", "tick p99 (us)")):
        values = [statistics.median(r["tick"][key] for r in runs[loop]) for loop in loops]
        print(f"{label:<18}" + "".join(f"{v:>10.0f}" for v in values))
    for key, label in (("rtf", "real-time factor"), ("end_to_end", "end to end")):
        values = [statistics.median(r[key] for r in runs[loop]) for loop in loops]
        print(f"{label:<18}" + "".join(f"{v:>9.2f}x" for v in values))
    if len(loops) == 2:
        ratio = statistics.median(r["rtf"] for r in runs["compiled"]) / statistics.median(
            r["rtf"] for r in runs["reference"]
        )
        print(f"compiled / reference tick: {ratio:.1f}x faster (same machine, same run)")
    if args.against:
        other = dataclasses.replace(load_scenario(args.against), duration=args.duration)
        pair: dict[str, list[dict]] = {sc.name: [], other.name: []}
        for _ in range(args.repeat):
            for s in (sc, other):
                pair[s.name].append(_one(s, "compiled"))
        print(f"compiled tick, {sc.name} against {other.name} ({args.repeat} runs each, medians)")
        p50 = {}
        for name, rs in pair.items():
            p50[name] = statistics.median(r["tick"]["p50"] for r in rs)
            p99 = statistics.median(r["tick"]["p99"] for r in rs)
            gpnn_us = statistics.median(r["stages"]["gpnn"] for r in rs)
            print(f"  {name:<26} tick p50 {p50[name]:7.2f} us  p99 {p99:7.2f} us  "
                  f"gpnn {gpnn_us:6.2f} us/tick")  # fmt: skip
        print(f"  {other.name} / {sc.name} tick p50: {p50[other.name] / p50[sc.name]:.2f}")


if __name__ == "__main__":
    main()
