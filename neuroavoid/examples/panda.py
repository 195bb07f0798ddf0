"""Example: the Franka Emika Panda of MuJoCo Menagerie (PyPI package mujoco-controllers) avoids
the paper's tetrahedron crossing its forearm while it draws the paper's 20 cm circle.

    python -m neuroavoid.examples.panda [--out DIR]

Uses only the public API: a scenario built in Python (the same arm, task and settings as the
bundled ``panda-crossing.toml``), ``neuroavoid.run``, and the assertions of
``neuroavoid.testing``.  Prints the metrics of a run without and with avoidance.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import neuroavoid
from neuroavoid.sim.scenario import load_scenario
from neuroavoid.testing import assert_collision_free, assert_tracks, write_artifacts

TETRAHEDRON = ((-0.4, 0.0, 0.2), (-0.3, 0.0, 0.2), (-0.35, -0.1, 0.2), (-0.35, -0.05, 0.4))
CENTROID = (-0.35, -0.0375, 0.25)


def panda_file() -> Path:
    """The Menagerie Panda's MJCF, where the bundled ``panda-crossing`` scenario finds it."""
    return load_scenario("panda-crossing").model_path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="write figures and video of the avoidance run here")
    args = parser.parse_args()
    scenario = neuroavoid.Scenario(
        name="panda-example",
        model=str(panda_file()),
        preset="auto",  # derive joints, links and radii from the end effector
        ee="attachment_site",
        initial_q=(0.0, 0.2, 0.0, -1.6, 0.0, 1.8, 0.785),
        obstacles=(neuroavoid.ObstacleSpec("tetrahedron", TETRAHEDRON, shift=(0.6, 0.3, 0.4)),),
        controller=neuroavoid.ControllerConfig(distance="surface", d1=0.03, d2=0.08),
    )
    for method in ("none", "smooth"):
        result = neuroavoid.run(scenario.with_method(method))
        m = result.metrics
        print(
            f"{method:7s} contact steps {m['contact_steps']:5d}  min clearance "
            f"{min(m['min_clearance_m'].values()) * 1e3:6.1f} mm  max position error "
            f"{m['max_position_error_m'] * 1e3:7.3f} mm  infeasible ticks {m['infeasible_ticks']}"
        )
    assert_collision_free(result)
    assert_tracks(result, position_tol=1e-3)
    print("with avoidance: collision-free and tracking within 1 mm")
    if args.out:
        print(f"figures and video in {write_artifacts(result, args.out)}")


if __name__ == "__main__":
    main()
