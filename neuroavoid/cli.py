"""Command line: ``neuroavoid info`` (model summary)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import mujoco
import numpy as np

from neuroavoid.errors import NeuroavoidError
from neuroavoid.pa10 import SCENE_XML, pa10_arm

__all__ = ["main"]


def _info(args: argparse.Namespace) -> int:
    model = mujoco.MjModel.from_xml_path(str(args.model))
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    arm = pa10_arm(model)
    arm.update(data)
    print(f"model      {args.model}")
    print(
        f"joints     {model.njnt}, actuators {model.nu}, timestep {model.opt.timestep * 1e3:g} ms"
    )
    q = np.rad2deg(arm.q(data)).round(1)
    print(f"pose       {model.key(0).name if model.nkey else 'qpos0'}: q = {q} deg")
    print(f"ee         {arm.ee_position(data).round(4)} m")
    for spec, seg in zip(arm.links, arm.segments(data), strict=True):
        length = np.linalg.norm(seg[1] - seg[0])
        print(
            f"link       {spec.name:<10} {spec.start}->{spec.end}  length {length:.3f} m  "
            f"radius {spec.radius:.3f} m"
        )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="neuroavoid", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="load a PA10 scene and print a summary")
    info.add_argument("--model", default=str(SCENE_XML), help="MJCF scene (default: bundled PA10)")
    info.set_defaults(func=_info)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except NeuroavoidError as exc:
        print(f"neuroavoid: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
