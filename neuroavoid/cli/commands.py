"""The commands of ``neuroavoid``: each takes the parsed arguments, calls the package and
prints; returns the exit code."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from neuroavoid.arm.pa10 import pa10_arm
from neuroavoid.cli.summary import _mm, _summary
from neuroavoid.control.config import METHODS
from neuroavoid.errors import NeuroavoidError
from neuroavoid.report.html import command_line
from neuroavoid.report.outputs import check_out, holds_complete_run, locked, refuse_special
from neuroavoid.report.save import VideoOptions, save_comparison, save_run_folder
from neuroavoid.report.signals import SIGNALS, exit_code, signals_deferred


def _info(args: argparse.Namespace) -> int:
    from neuroavoid.control import core

    path = Path(args.model)
    if not path.is_file():
        raise NeuroavoidError(f"model file {str(path)!r} not found")
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise NeuroavoidError(f"MuJoCo could not load {str(path)!r}: {exc}") from None
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_kinematics(model, data)
    print(f"mujoco     {mujoco.__version__}; compiled core {core.LIB._name}")
    print(f"model      {path}")
    print(
        f"joints     {model.njnt}, actuators {model.nu}, bodies {model.nbody}, geoms "
        f"{model.ngeom}, timestep {model.opt.timestep * 1e3:g} ms"
    )
    try:
        arm = pa10_arm(model)
    except NeuroavoidError:
        print("arm        (not the bundled PA10: `neuroavoid arm MODEL --ee NAME` derives one)")
        return 0
    arm.update(data)
    q = np.rad2deg(arm.q(data)).round(1)
    print(f"pose       {model.key(0).name if model.nkey else 'qpos0'}: q = {q} deg")
    print(f"ee         {arm.ee_position(data).round(4)} m")
    for spec, seg in zip(arm.links, arm.segments(data), strict=True):
        length = np.linalg.norm(seg[1] - seg[0])
        print(
            f"link       {spec.name:<10} "
            + (f"sphere at {spec.start}" if spec.end is None else f"{spec.start}->{spec.end}")
            + f"  length {length:.3f} m  "
            f"radius {spec.radius:.3f} m"
        )
    return 0


def _arm(args: argparse.Namespace) -> int:
    """The arm neuroavoid derives from a model: joints, link pieces, what each covers."""
    from neuroavoid.arm.chain import prepare_arm
    from neuroavoid.report.arm_view import arm_picture, link_coverage

    picture = Path(args.picture) if args.picture else None
    if picture is not None and (picture.is_dir() or picture.suffix.lower() != ".png"):
        raise NeuroavoidError(f"--picture {args.picture!r}: give a file name ending in .png")
    if picture is not None:
        refuse_special(picture)  # a device, pipe or link: --force would not help either
    if picture is not None and picture.exists() and not args.force:
        raise NeuroavoidError(
            f"--picture {args.picture!r} exists; give a new file name, or --force to replace it"
        )
    prepared = prepare_arm(args.model, args.ee, links=args.links)
    print(f"model      {args.model}  (end effector {args.ee!r})")
    print(f"joints     {', '.join(prepared.joints)}")
    print(f"speeds     {np.round(prepared.velocity_limits, 3).tolist()} rad/s (servo ctrlrange)")
    for row in link_coverage(prepared):
        print(
            f"link       {row.name:<10} body {row.body:<12} {row.kind:<16} "
            f"{'covering capsule' if row.kind.startswith('hull') else 'radius'} "
            f"{row.radius * 100:5.1f} cm  length {row.length * 100:5.1f} cm  volume {row.ratio}  "
            f"covers {row.covers}"
        )
    for line in prepared.changes:
        print(f"changed    {line}")
    if picture is not None:
        arm_picture(prepared, picture)
        print(f"picture    {args.picture}")
    return 0


def _place(args: argparse.Namespace) -> int:
    """Shifts of the scenario's obstacle path that cross a link mid-task."""
    from neuroavoid.sim.placement import find_crossings
    from neuroavoid.sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    link = int(args.link) if args.link.isdigit() else args.link
    window = tuple(args.window) if args.window else None
    g = args.grid
    grid = ((g[0], g[1]), (g[2], g[3]), (g[4], g[5]))
    result = find_crossings(scenario, link, window, grid, step=args.step, sample=args.sample)
    if not result.crossings:
        print(f"no crossing found: {result.reason}")
        return 1
    for c in result.crossings[:10]:
        shift = np.round(c.shift, 3).tolist()
        print(f"shift {shift}  depth {c.depth * 1e3:.1f} mm  t = {c.time:.2f} s")
    return 0


def _list(args: argparse.Namespace) -> int:
    from neuroavoid.sim.scenario import list_scenarios, load_scenario

    for path in list_scenarios():
        sc = load_scenario(path)
        print(f"{sc.name:<16} {sc.description}")
    return 0


def _examples(args: argparse.Namespace) -> int:
    from neuroavoid.examples import EXAMPLES

    for name, text in EXAMPLES.items():
        print(f"python -m neuroavoid.examples.{name:<9} {text}")
    return 0


def _check(args: argparse.Namespace) -> int:
    """Validate a scenario as ``run`` would (the schema, the model, names, joint ranges, reach,
    memory) without running it."""
    from neuroavoid.sim.schema_doc import describe

    if args.schema:
        from neuroavoid.sim.scenario import scenario_defaults

        print(describe(scenario_defaults()))
        return 0
    if not args.scenario:
        raise NeuroavoidError("check needs a scenario (a bundled name or a .toml path)")
    from neuroavoid.sim.runner import build_simulation, check_memory
    from neuroavoid.sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    sim = build_simulation(scenario)
    need = check_memory(sim)
    arm, cfg = sim.arm, scenario.controller
    ticks = int(round(scenario.duration / cfg.control_period))
    print(f"scenario {scenario.name!r} is valid")
    print(f"  arm         {arm.n} joints, links {[k.name for k in arm.links]}")
    print(f"  obstacles   {[ob.name for ob in scenario.obstacles]}")
    print(
        f"  run         {scenario.duration:g} s, {ticks} ticks, peak memory about "
        f"{need / 2**20:.0f} MiB"
    )
    return 0


def _campaign(args: argparse.Namespace) -> int:
    from neuroavoid.campaign.engine import CampaignSpec, run_campaign, wilson_interval
    from neuroavoid.campaign.peers import require
    from neuroavoid.campaign.spec import campaign_gate, tested_cases

    require(args.controller)
    spec = CampaignSpec(args.scenario, args.shapes, tuple(args.speed), controller=args.controller)
    result = run_campaign(
        spec,
        args.cases,
        args.db,
        workers=args.workers,
        cluster=args.cluster,
        first_seed=args.first_seed,
        progress=not args.quiet,
    )
    counts = ", ".join(f"{k} {v}" for k, v in sorted(result.counts.items()))
    fails, tested = result.counts.get("fail", 0), tested_cases(result.counts)
    _, upper = wilson_interval(fails, tested)
    print(
        f"campaign {result.campaign}: {result.done} of {result.cases} cases in {args.db} "
        f"({result.ran} run now in {result.wall_s:.1f} s, {result.rate:.2f} cases/s)"
    )
    print(f"  {counts}")
    errors = result.counts.get("error", 0)
    untested = f" ({errors} error cases tested nothing)" if errors else ""
    if tested:
        print(f"  silent failures {fails} of {tested}{untested}: 95 % upper bound on the rate "
              f"{upper:.2e}")  # fmt: skip
    else:
        print(f"  no case tested the controller{untested}: no bound on the failure rate")
    if args.report:
        from neuroavoid.campaign.report import write_report

        report = write_report(args.db, args.report, result.campaign, force=args.force)
        print(f"  report: {report}")
    code, text = campaign_gate(fails, tested, upper, errors, args.max_fail_rate)
    print(f"  gate: {text}")
    return exit_code(result.interrupted) or code


def _campaign_report(args: argparse.Namespace) -> int:
    from neuroavoid.campaign.engine import campaign_rows, export_csv
    from neuroavoid.campaign.report import write_report

    if args.compare:
        from neuroavoid.campaign.report import compare_campaigns

        print(compare_campaigns(args.db))
        if not (args.csv or args.out):
            return 0
    if not (args.csv or args.out):
        raise NeuroavoidError("campaign-report needs --out DIR, --csv FILE or --compare")
    if args.csv:
        rows = campaign_rows(args.db, args.campaign)[1]
        export_csv(rows, args.csv, force=args.force, db=args.db)
        print(f"cases: {args.csv}")
    if args.out:
        print(f"report: {write_report(args.db, args.out, args.campaign, force=args.force)}")
    return 0


def _case(args: argparse.Namespace) -> int:
    """One seeded case of a campaign, run and saved like ``run`` (with its video)."""
    from neuroavoid.campaign.cases import random_case
    from neuroavoid.campaign.engine import MAX_SEED

    if not 0 <= args.seed <= MAX_SEED:
        raise NeuroavoidError(f"--seed {args.seed}: a case's seed is between 0 and {MAX_SEED}")
    scenario = random_case(args.seed, args.scenario, args.shapes, tuple(args.speed))
    if args.controller == "mink":
        from neuroavoid.campaign.peers import mink_case, require

        require("mink")
        row = mink_case(scenario)
        print("\n".join(f"{k:24s} {v}" for k, v in row.items()))
        return 0
    return _run_scenario(args, scenario)


def _video(args: argparse.Namespace) -> VideoOptions | None:
    """The video options of a command (None: no video)."""
    if getattr(args, "no_video", False):
        return None
    return VideoOptions(
        getattr(args, "video_fps", 30),
        getattr(args, "video_size", (640, 480)),
        getattr(args, "quiet", True),
    )


def _note(args: argparse.Namespace) -> str:
    if getattr(args, "command", "") == "case":
        return f"A seeded random case (seed {args.seed}) built on the scenario file shown."
    return ""


def _view(args: argparse.Namespace) -> int:
    """MuJoCo's viewer: the scenario run live at real time, or a saved run replayed."""
    from neuroavoid.report import view

    if not (math.isfinite(args.speed) and args.speed > 0):
        raise NeuroavoidError(f"--speed {args.speed:g}: expected a finite factor > 0")
    if args.seconds is not None and not (math.isfinite(args.seconds) and args.seconds > 0):
        raise NeuroavoidError(f"--seconds {args.seconds:g}: expected a finite time > 0 [s]")
    view.check_display()  # before any work: one line and exit 2 where no window can open
    if args.log:
        shown = view.view_log(Path(args.log), args.scenario, args.speed, args.loop, args.seconds)
        print(f"replayed {args.log}/log.npz ({shown} frames shown)")
        _end_after_viewer(0)
    if not args.scenario:
        raise NeuroavoidError("view needs a scenario (a bundled name or a .toml path) or --log DIR")
    from neuroavoid.sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if args.method:
        scenario = scenario.with_method(args.method)
    metrics = view.view_live(scenario, args.speed, args.seconds)
    clear = ", ".join(f"{k} {_mm(v)}" for k, v in metrics["min_clearance_m"].items())
    contacts = metrics["contact_steps"]
    print(f"viewed {metrics['scenario']} ({metrics['method']}): {metrics['duration_s']:.2f} s "
          f"simulated, min clearance [mm] {clear}, contact steps {contacts}")  # fmt: skip
    _end_after_viewer(exit_code(False))  # closing the window ends a view (143 after SIGTERM)
    return 0  # not reached


def _end_after_viewer(code: int) -> None:
    """End the process now: everything is printed and nothing is left to write, and the
    viewer's OpenGL teardown at interpreter exit can crash under software GL (seen as a
    segmentation fault after a complete view on a loaded machine)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _run(args: argparse.Namespace) -> int:
    from neuroavoid.sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if args.method:
        scenario = scenario.with_method(args.method)
    return _run_scenario(args, scenario)


def _run_scenario(args: argparse.Namespace, scenario) -> int:
    out = Path(args.out)
    check_out(out, args.force)  # before the run: a refused folder costs nothing
    with locked(out):  # one command at a time writes there
        check_out(out, args.force)
        return _run_locked(args, scenario, out)


def _run_locked(args: argparse.Namespace, scenario, out: Path) -> int:
    from neuroavoid.sim.runner import run

    result = run(scenario, progress=not args.quiet, log=getattr(args, "log", "default"))
    with signals_deferred():  # from here a signal is recorded: the run is saved whole
        if result.interrupted and holds_complete_run(out):  # a --force rerun, stopped
            print(f"neuroavoid: the interrupted rerun was not saved: {str(out)!r} keeps its "
                  "previous complete run", file=sys.stderr)  # fmt: skip
            return exit_code(True)
        video = None if result.interrupted or SIGNALS else _video(args)
        figures = not getattr(args, "no_figures", False)
        command = command_line(args.argv)
        metrics = save_run_folder(result, out, video, command, _note(args), figures)
        _summary(metrics, out, video=video is not None and metrics.get("video") != "interrupted")
        print(f"report              {out / 'report.html'}")
        if SIGNALS and not result.interrupted:
            print("neuroavoid: interrupted after the last tick: the run is saved whole, "
                  "without its video", file=sys.stderr)  # fmt: skip
    if result.physics_error:
        return 3
    return exit_code(result.interrupted)


def _compare(args: argparse.Namespace) -> int:
    from neuroavoid.sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    out = Path(args.out)
    check_out(out, args.force)
    with locked(out):
        check_out(out, args.force)
        return _compare_locked(args, scenario, out)


def _compare_locked(args: argparse.Namespace, scenario, out: Path) -> int:
    from neuroavoid.sim.runner import run

    results: dict[str, Any] = {}
    for method in METHODS:
        print(f"--- {method}")
        try:
            res = run(scenario.with_method(method), progress=not args.quiet)
        except KeyboardInterrupt:  # before this method's loop: the methods run so far stay
            if not results:
                raise
            break
        results[method] = res
        if res.physics_error:
            print(f"{method}: {res.physics_error}", file=sys.stderr)
        if res.interrupted:
            break
    with signals_deferred():  # from here a signal is recorded: the comparison is saved whole
        missing = [m for m in METHODS if m not in results or results[m].interrupted]
        if missing:
            print(f"interrupted: {', '.join(missing)} did not run to the end", file=sys.stderr)
        return _write_comparison(args, out, results, missing)


def _write_comparison(args, out: Path, results, missing) -> int:
    table, report = save_comparison(out, results, missing, _video(args), command_line(args.argv))
    print(table)
    print(f"outputs: {out}/ (one folder per method, figures/fig4_compare.png, comparison.md)")
    if report is not None:
        print(f"report: {report}")
    return exit_code(bool(missing))
