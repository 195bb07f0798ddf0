"""The frame question: how close does the paper's obstacle come with each reading of its frame?

    python scripts/frame_question.py

Runs `pa10-paper` (obstacle path in the DH base frame) and `pa10-shoulder` (frame at the
shoulder) without avoidance and with a non-colliding obstacle, and prints the minimum segment
distance per link and when it occurs.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def main() -> None:
    for name in ("pa10-paper", "pa10-shoulder"):
        sc = dataclasses.replace(load_scenario(name).with_method("none"), obstacle_collides=False)
        res = run(sc)
        seg = res.log["segment_distance"].min(axis=2)
        t = res.log["t"]
        parts = [
            f"{link} {seg[:, i].min() * 1e3:.1f} mm at t = {t[np.argmin(seg[:, i])]:.2f} s"
            for i, link in enumerate(res.link_names)
        ]
        print(f"{name:<14} " + ", ".join(parts))


if __name__ == "__main__":
    main()
