"""The argument parser of ``neuroavoid``: every command, its options and their checks."""

from __future__ import annotations

import argparse

from neuroavoid.arm.chain import DEFAULT_LINKS
from neuroavoid.arm.pa10 import SCENE_XML
from neuroavoid.campaign.spec import CONTROLLERS
from neuroavoid.cli import commands
from neuroavoid.control.config import METHODS
from neuroavoid.errors import NeuroavoidError

__all__ = ["build_parser", "DESCRIPTION"]

DESCRIPTION = "Command line: ``neuroavoid run | compare | list | info | arm | place``."
NO_FIGURES = (
    "skip Figs. 2-7 (about 0.3-0.8 s each): the log, metrics and report (and the video with its "
    "still frame, unless --no-video)"
)


def _fps(text: str) -> int:
    try:
        fps = int(text)
    except ValueError:
        fps = 0
    if not 1 <= fps <= 240:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a whole number of frames, 1..240")
    return fps


def _size(text: str) -> tuple[int, int]:
    from neuroavoid.report.video import parse_size

    try:
        return parse_size(text)
    except NeuroavoidError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--video-size ")) from None


def _video_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--video-fps", type=_fps, default=30, metavar="FPS",
                   help="frames per second of the MP4 (default 30)")  # fmt: skip
    p.add_argument("--video-size", type=_size, default=(640, 480), metavar="WxH",
                   help="frame size of the MP4, even numbers (default 640x480)")  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command (each sets ``func``, its command function)."""
    parser = argparse.ArgumentParser(prog="neuroavoid", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="load a model and print a summary")
    info.add_argument("--model", default=str(SCENE_XML), help="MJCF scene (default: bundled PA10)")
    info.set_defaults(func=commands._info)
    arm = sub.add_parser("arm", help="the arm neuroavoid derives from an MJCF model")
    arm.add_argument("model", help="MJCF file of the arm")
    arm.add_argument("--ee", required=True, help="end-effector site or body")
    arm.add_argument("--picture", help="PNG of the link pieces drawn over the arm")
    arm.add_argument(
        "--links",
        choices=("geoms", "capsules"),
        default=DEFAULT_LINKS,
        help="the pieces: the arm's collision geoms (default) or one capsule per body",
    )
    arm.add_argument("--force", action="store_true", help="replace an existing --picture file")
    arm.set_defaults(func=commands._arm)
    place = sub.add_parser("place", help="shifts of a scenario's obstacle that cross a link")
    place.add_argument("scenario", help="bundled scenario name or a .toml path")
    place.add_argument("--link", required=True, help="link name or index")
    place.add_argument(
        "--window",
        type=float,
        nargs=2,
        metavar=("T0", "T1"),
        help="crossing time window [s] (default 30-80 %% of the duration)",
    )
    place.add_argument(
        "--grid",
        type=float,
        nargs=6,
        default=[-0.5, 1.0, -0.5, 0.5, -0.3, 0.6],
        metavar=("X0", "X1", "Y0", "Y1", "Z0", "Z1"),
        help="shift ranges per axis [m] (default -0.5 1 -0.5 0.5 -0.3 0.6)",
    )
    place.add_argument("--step", type=float, default=0.05, help="grid step [m]")
    place.add_argument("--sample", type=float, default=0.2, help="time between checks [s]")
    place.set_defaults(func=commands._place)
    chk = sub.add_parser("check", help="validate a scenario without running it")
    chk.add_argument("scenario", nargs="?", help="bundled scenario name or a .toml path")
    chk.add_argument("--schema", action="store_true", help="print the scenario file's schema")
    chk.set_defaults(func=commands._check)
    camp = sub.add_parser("campaign", help="many seeded random safety cases into a database")
    camp.add_argument("scenario", help="crossing scenario whose arm and settings the cases use")
    camp.add_argument("--cases", type=int, required=True, help="number of seeds")
    camp.add_argument("--db", required=True, help="SQLite file (created; reruns resume)")
    camp.add_argument("--workers", type=int, help="local processes (default: all cores)")
    camp.add_argument("--cluster", help="Dask scheduler address (tcp://host:8786)")
    camp.add_argument("--first-seed", type=int, default=0)
    camp.add_argument("--report", help="write the campaign's report into this folder")
    camp.add_argument(
        "--max-fail-rate",
        type=_rate,
        help="exit 1 unless the 95 %% upper bound "
        "on the silent-failure rate is within this (default: exit 1 on any)",
    )
    camp.add_argument("--force", action="store_true", help="replace an existing report")
    camp.add_argument("--quiet", action="store_true", help="no progress bar")
    rep = sub.add_parser("campaign-report", help="report or export a campaign's database")
    rep.add_argument("--db", required=True)
    rep.add_argument("--campaign", help="campaign id (when the database holds several)")
    rep.add_argument("--out", help="folder for report.md, report.json, campaign.png")
    rep.add_argument("--csv", help="export the cases to this CSV file")
    rep.add_argument("--force", action="store_true", help="replace an existing CSV or report")
    rep.add_argument("--compare", action="store_true",
                     help="every campaign of the database side by side (e.g. neuroavoid and "
                     "mink on the same cases)")  # fmt: skip
    rep.set_defaults(func=commands._campaign_report)
    case = sub.add_parser("case", help="run one seeded case of a campaign (with video)")
    case.add_argument("scenario", help="crossing scenario of the campaign")
    case.add_argument("--seed", type=int, required=True)
    case.add_argument("--out", required=True, help="output folder")
    case.add_argument("--no-video", action="store_true", help="skip the MP4")
    case.add_argument("--no-figures", action="store_true", help=NO_FIGURES)
    case.add_argument("--force", action="store_true", help="overwrite a previous run's outputs")
    case.add_argument("--quiet", action="store_true", help="no progress bar")
    _video_options(case)
    for p in (camp, case):
        p.add_argument("--controller", choices=CONTROLLERS, default="neuroavoid",
                       help="mink: mink 1.3 in neuroavoid's place (bench extra)")  # fmt: skip
        p.add_argument("--shapes", choices=("polytopes", "curved"), default="polytopes")
        p.add_argument("--speed", type=float, nargs=2, default=[0.03, 0.1],
                       metavar=("LO", "HI"), help="obstacle speed range [m/s]")  # fmt: skip
    camp.set_defaults(func=commands._campaign)
    case.set_defaults(func=commands._case)
    vw = sub.add_parser("view", help="MuJoCo's viewer: a scenario live, or a saved run (--log)")
    vw.add_argument("scenario", nargs="?", help="bundled scenario name or a .toml path")
    vw.add_argument("--log", metavar="DIR", help="replay the run saved in DIR (log.npz)")
    vw.add_argument("--method", choices=METHODS, help="override the scenario's method (live)")
    vw.add_argument("--speed", type=float, default=1.0, help="playback speed (1: real time)")
    vw.add_argument("--loop", action="store_true", help="replay the log again and again")
    vw.add_argument("--seconds", type=float, help="close the window after this many seconds")
    vw.set_defaults(func=commands._view)
    lst = sub.add_parser("list", help="list the bundled scenarios")
    lst.set_defaults(func=commands._list)
    ex = sub.add_parser("examples", help="list the examples that ship with the package")
    ex.set_defaults(func=commands._examples)
    for name, func, text in (
        ("run", commands._run, "run a scenario: metrics, log, figures, video"),
        ("compare", commands._compare, "run all methods on a scenario and compare them"),
    ):
        p = sub.add_parser(name, help=text)
        p.add_argument("scenario", help="bundled scenario name (see `list`) or a .toml path")
        p.add_argument("--out", required=True, help="output folder")
        if name == "run":
            p.add_argument("--method", choices=METHODS, help="override the scenario's method")
            p.add_argument("--no-figures", action="store_true", help=NO_FIGURES)
            p.add_argument(
                "--log",
                choices=("default", "full"),
                default="default",
                help="full: also log J_e, the task velocity, L, b, the box, O, C, pair ids and "
                "obstacle velocities per tick (enough to rebuild and re-solve problem (8))",
            )
        p.add_argument("--no-video", action="store_true", help="skip the MP4")
        p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")
        p.add_argument("--quiet", action="store_true", help="no progress bars")
        _video_options(p)
        p.set_defaults(func=func)
    return parser


def _rate(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a rate in [0, 1]")
    return value
