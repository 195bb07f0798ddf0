"""Compare two run folders (``neuroavoid run ... --out DIR``): every array of ``log.npz`` equal
(NaN equal to NaN) and every entry of ``metrics.json`` equal, except the measured times.

    python scripts/compare_runs.py BEFORE_DIR AFTER_DIR

Exit status 0 when identical, 1 otherwise (the differing keys are printed).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

#: Log arrays and metrics that are wall-clock measurements, not results.
TIMING_LOG = {"tick_s", "physics_s", "truth_s"}
TIMING_METRICS = {"wall_time_s", "real_time_factor", "controller_tick_us", "stage_us_per_tick"}


def compare(before: Path, after: Path) -> list[str]:
    diffs = []
    a, b = np.load(before / "log.npz"), np.load(after / "log.npz")
    if list(a.files) != list(b.files):
        diffs.append(f"log keys differ: {sorted(set(a.files) ^ set(b.files))} or their order")
    for key in a.files:
        if key in TIMING_LOG or key not in b.files:
            continue
        x, y = a[key], b[key]
        same = x.shape == y.shape and x.dtype == y.dtype
        if same and x.dtype.kind == "f":
            same = np.array_equal(x, y, equal_nan=True)
        elif same:
            same = np.array_equal(x, y)
        if not same:
            diffs.append(f"log[{key!r}] differs")
    ma = json.loads((before / "metrics.json").read_text())
    mb = json.loads((after / "metrics.json").read_text())
    if list(ma) != list(mb):
        diffs.append("metrics keys differ in name or order")
    for key in sorted(set(ma) | set(mb)):
        if key in TIMING_METRICS:
            continue
        if key == "null_reasons":
            va = {k: v for k, v in ma.get(key, {}).items() if k.split(".")[0] not in TIMING_METRICS}
            vb = {k: v for k, v in mb.get(key, {}).items() if k.split(".")[0] not in TIMING_METRICS}
        else:
            va, vb = ma.get(key), mb.get(key)
        if va != vb:
            diffs.append(f"metrics[{key!r}]: {va!r} != {vb!r}")
    return diffs


def main() -> int:
    before, after = (Path(p) for p in sys.argv[1:3])
    diffs = compare(before, after)
    for line in diffs:
        print(line)
    print(f"{before} vs {after}: {'identical' if not diffs else f'{len(diffs)} differences'}")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
