"""Command line: ``neuroavoid run | compare | list | info | arm | place``."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path

import mujoco
import numpy as np

from neuroavoid.arm.pa10 import SCENE_XML, pa10_arm
from neuroavoid.control.controller import METHODS
from neuroavoid.errors import NeuroavoidError
from neuroavoid.report.outputs import check_out, clear_previous, locked

__all__ = ["main"]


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
            f"link       {spec.name:<10} {spec.start}->{spec.end}  length {length:.3f} m  "
            f"radius {spec.radius:.3f} m"
        )
    return 0


def _arm(args: argparse.Namespace) -> int:
    """The arm neuroavoid derives from a model: joints, link capsules, what each covers."""
    from scipy.spatial import ConvexHull, QhullError

    from neuroavoid.arm.capsules import geom_balls
    from neuroavoid.arm.chain import link_collision_geoms, prepare_arm

    prepared = prepare_arm(args.model, args.ee)
    model = prepared.spec.compile()
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_kinematics(model, data)
    arm = prepared.adapter(model)
    print(f"model      {args.model}  (end effector {args.ee!r})")
    print(f"joints     {', '.join(prepared.joints)}")
    print(f"speeds     {np.round(prepared.velocity_limits, 3).tolist()} rad/s (servo ctrlrange)")
    segments = arm.segments(data)
    for link, seg, body in zip(arm.links, segments, arm.link_body_ids, strict=True):
        geoms, inside = [], []  # the piece's collision geoms inside this capsule, their points
        for g in link_collision_geoms(model, int(body)):
            centres, radii = geom_balls(model, data, g)
            d = seg[1] - seg[0]
            t = np.clip((centres - seg[0]) @ d / (d @ d), 0.0, 1.0)
            dist = np.linalg.norm(centres - (seg[0] + t[:, None] * d), axis=1) + radii
            if np.all(dist <= link.radius + 1e-9):
                geoms.append(g)
                inside.append(centres)
        pts = np.vstack(inside) if inside else None
        length = float(np.linalg.norm(seg[1] - seg[0]))
        volume = np.pi * link.radius**2 * length + 4 / 3 * np.pi * link.radius**3
        try:
            ratio = f"{volume / ConvexHull(pts).volume:.2f}x hull" if pts is not None else "-"
        except (QhullError, ValueError):
            ratio = "- (flat geoms)"
        names = ", ".join(model.geom(g).name or f"#{g}" for g in geoms)
        print(
            f"link       {link.name:<10} body {link.body:<12} radius {link.radius * 100:5.1f} cm  "
            f"length {length * 100:5.1f} cm  volume {ratio}  covers {names}"
        )
    for line in prepared.changes:
        print(f"changed    {line}")
    if args.picture:
        _arm_picture(prepared, Path(args.picture))
        print(f"picture    {args.picture}")
    return 0


def _arm_picture(prepared, path: Path) -> None:
    """The link capsules drawn over the arm (EGL, offscreen)."""
    import imageio.v2 as imageio

    spec = prepared.spec
    for link in prepared.links:
        a, b = spec.site(link.start).pos, spec.site(link.end).pos
        spec.body(link.body).add_geom(
            name=f"neuroavoid_{link.name}_capsule", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[*a, *b], size=[link.radius, 0, 0], contype=0, conaffinity=0,
            rgba=[0.2, 0.6, 1.0, 0.35], group=2,
        )  # fmt: skip
    model = spec.compile()
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = model.stat.center
    camera.distance = 2.2 * model.stat.extent
    camera.azimuth, camera.elevation = 135.0, -20.0
    with mujoco.Renderer(model, 480, 640) as renderer:
        renderer.update_scene(data, camera)
        path.parent.mkdir(parents=True, exist_ok=True)
        imageio.imwrite(path, renderer.render())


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


def _check(args: argparse.Namespace) -> int:
    """Validate a scenario as ``run`` would (the schema, the model, names, joint ranges, reach,
    memory) without running it."""
    from neuroavoid.sim.schema import describe

    if args.schema:
        print(describe())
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
    print(f"  run         {scenario.duration:g} s, {ticks} ticks, log about {need / 2**20:.0f} MiB")
    return 0


def _campaign(args: argparse.Namespace) -> int:
    from neuroavoid.campaign.engine import CampaignSpec, run_campaign, wilson_interval

    spec = CampaignSpec(args.scenario, args.shapes, tuple(args.speed))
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
    fails = result.counts.get("fail", 0)
    _, upper = wilson_interval(fails, result.done)
    print(
        f"campaign {result.campaign}: {result.done} of {result.cases} cases in {args.db} "
        f"({result.ran} run now in {result.wall_s:.1f} s, {result.rate:.2f} cases/s)"
    )
    print(f"  {counts}")
    print(f"  silent failures {fails} of {result.done}: 95 % upper bound on the rate {upper:.2e}")
    if args.report:
        from neuroavoid.campaign.report import write_report

        print(f"  report: {write_report(args.db, args.report, result.campaign)}")
    return _exit_code(result.interrupted)


def _campaign_report(args: argparse.Namespace) -> int:
    from neuroavoid.campaign.engine import campaign_rows, export_csv
    from neuroavoid.campaign.report import write_report

    if args.csv:
        export_csv(campaign_rows(args.db, args.campaign)[1], args.csv)
        print(f"cases: {args.csv}")
    if args.out:
        print(f"report: {write_report(args.db, args.out, args.campaign)}")
    if not (args.csv or args.out):
        raise NeuroavoidError("campaign-report needs --out DIR and/or --csv FILE")
    return 0


def _case(args: argparse.Namespace) -> int:
    """One seeded case of a campaign, run and saved like ``run`` (with its video)."""
    from neuroavoid.campaign.cases import random_case

    scenario = random_case(args.seed, args.scenario, args.shapes, tuple(args.speed))
    return _run_scenario(args, scenario)


def _write_json(path: Path, payload: dict) -> None:
    from neuroavoid.report.outputs import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(payload, indent=2, default=float, allow_nan=False) + "\n")


def _save_run(result, out: Path, video: bool, args: argparse.Namespace | None = None) -> dict:
    return _save_runs([(result, out)], video, args)[0]


def _save_runs(items, video: bool, args: argparse.Namespace | None = None) -> list[dict]:
    """Log and figures of each (result, folder), then their videos (rendered together, in
    worker processes), then each metrics.json."""
    from neuroavoid.report.figures import draw_figures
    from neuroavoid.report.outputs import atomic_path

    for result, out in items:
        out.mkdir(parents=True, exist_ok=True)
        with _signals_deferred():  # a signal now waits until the log and figures are written
            with atomic_path(out / "log.npz") as tmp:
                np.savez_compressed(tmp, **result.log)
            draw_figures(result, out / "figures")
    if video:
        _render_videos([(r, o) for r, o in items if len(r.log["t"]) and not r.interrupted], args)
    for result, out in items:
        with _signals_deferred():  # metrics.json last: its presence means the outputs are complete
            _write_json(out / "metrics.json", result.metrics)
    return [result.metrics for result, _ in items]


def _render_videos(items, args: argparse.Namespace | None) -> None:
    from neuroavoid.report.video import render_videos, video_job
    from neuroavoid.sim.runner import build_simulation

    fps = getattr(args, "video_fps", 30)
    width, height = getattr(args, "video_size", (640, 480))
    jobs = [
        video_job(
            result.simulation or build_simulation(result.scenario),
            result.log,
            out / "video.mp4",
            fps,
            width,
            height,
            still=out / "figures" / "still.png",
        )
        for result, out in items
    ]
    try:
        render_videos(jobs, progress=not getattr(args, "quiet", True))
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM while rendering: no video, the rest kept
        if not _SIGNALS:
            _SIGNALS.append(int(signal.SIGINT))
        for (result, _), job in zip(items, jobs, strict=True):
            if not job.path.exists():
                result.metrics["video"] = "interrupted"
        print("neuroavoid: video interrupted; log, metrics and figures kept",
              file=sys.stderr)  # fmt: skip


def _finish_out(out: Path) -> None:
    """The manifest of everything now in ``out`` (only this run's files are there)."""
    from neuroavoid.report.outputs import write_manifest

    write_manifest(out, out.rglob("*"))


def _run_report(args, out: Path, metrics: dict, scenario, note: str = "") -> Path:
    from neuroavoid.report.html import command_line, write_run_report

    if getattr(args, "command", "") == "case" and not note:
        note = f"A seeded random case (seed {args.seed}) built on the scenario file shown."
    return write_run_report(out, metrics, scenario, command_line(args.argv), note)


def _view(args: argparse.Namespace) -> int:
    """MuJoCo's viewer: the scenario run live at real time, or a saved run replayed."""
    from neuroavoid.report import view

    view.check_display()  # before any work: one line and exit 2 where no window can open
    if args.speed <= 0:
        raise NeuroavoidError(f"--speed {args.speed:g}: expected a factor > 0")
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
    _end_after_viewer(_exit_code(False))  # closing the window ends a view (143 after SIGTERM)
    return 0  # not reached


def _end_after_viewer(code: int) -> None:
    """End the process now: everything is printed and nothing is left to write, and the
    viewer's OpenGL teardown at interpreter exit can crash under software GL (seen as a
    segmentation fault after a complete view on a loaded machine)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _mm(value: float | None) -> str:
    return "-" if value is None else f"{value * 1e3:.1f}"


def _smallest(values: dict) -> float:
    present = [v for v in values.values() if v is not None]
    return min(present) if present else float("nan")


def _summary(metrics: dict, out: Path, video: bool = True) -> None:
    dist = ", ".join(f"{k} {_mm(v)}" for k, v in metrics["min_distance_m"].items())
    clear = ", ".join(f"{k} {_mm(v)}" for k, v in metrics["min_clearance_m"].items())
    tick = metrics["controller_tick_us"]
    print(f"scenario            {metrics['scenario']}  (method {metrics['method']})")
    print(f"simulated           {metrics['duration_s']:.3f} s in {metrics['wall_time_s']:.1f} s")
    print(f"min distance [mm]   {dist}")
    print(f"min clearance [mm]  {clear}")
    print(f"contact steps       {metrics['contact_steps']}")
    if metrics.get("self_pairs"):
        print(
            f"self distance [mm]  min {_mm(metrics['min_self_distance_m'])}, "
            f"{metrics['self_contact_steps']} self-contact ticks"
        )
    print(
        f"position error      max {metrics['max_position_error_m'] * 1e3:.3f} mm, "
        f"rms {metrics['rms_position_error_m'] * 1e3:.3f} mm"
    )
    print(f"velocity error      max {metrics['max_velocity_error_mps'] * 1e3:.3f} mm/s")
    print(f"max command step    {metrics['max_joint_velocity_step_radps']:.4f} rad/s per tick")
    print(
        f"GPNN distance error max {metrics['max_gpnn_distance_error_m'] * 1e3:.4f} mm; "
        f"certified distance: over by {metrics['max_certified_distance_excess_m'] * 1e3:.1e}"
        f" mm, under by {metrics['max_certified_distance_deficit_m'] * 1e3:.3f} mm at worst"
    )
    print(f"infeasible ticks    {metrics['infeasible_ticks']}  (unsafe {metrics['unsafe_ticks']})")
    print(
        f"lagging ticks       {metrics['lagging_ticks']}  (network farther than idnn_tol "
        f"from the exact QP: exact sent; worst {metrics['max_idnn_error_radps']:.1e} rad/s)"
    )
    print(f"blocked ticks       {metrics['blocked_ticks']}  (arm not following the command)")
    if metrics.get("excluded_geoms"):
        print(
            f"excluded geoms      {', '.join(metrics['excluded_geoms'])}: left out of the link "
            "capsules (not avoided; contacts with them still count)"
        )
    if metrics.get("filtered_contact_geoms"):
        print(
            f"filtered geoms      {', '.join(metrics['filtered_contact_geoms'])}: MuJoCo's "
            "contype/conaffinity create no contact with the obstacles (penetration counted)"
        )
    if metrics.get("physics_error"):
        print(f"STOPPED             {metrics['physics_error']}")
    print(
        f"controller tick     mean {tick['mean']:.0f} us, p50 {tick['p50']:.0f} us, "
        f"p99 {tick['p99']:.0f} us;  real-time factor {metrics['real_time_factor']:.2f} "
        f"({metrics.get('loop', 'compiled')} tick)"
    )
    files = "metrics.json, log.npz, figures/" + (", video.mp4" if video else "")
    print(f"outputs             {out}/ ({files})")


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: the run stops between chunks and keeps its ticks."""


_SIGNALS: list[int] = []  # signals received during this command


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings as one line each, like the errors (no source file and line)."""
    print(f"neuroavoid: warning: {message} [{category.__name__}]", file=file or sys.stderr)


def _on_terminate(signum, frame) -> None:
    _SIGNALS.append(signum)
    raise Terminated()


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """While outputs are written, SIGINT and SIGTERM are recorded, not raised: the save
    finishes (each file is written to a temporary name and renamed), then the command exits
    with the signal's code."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig in previous:
        signal.signal(sig, lambda signum, frame: _SIGNALS.append(signum))
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _exit_code(interrupted: bool) -> int:
    """130 after Ctrl-C, 143 after SIGTERM (128 + the signal), 0 otherwise."""
    if signal.SIGTERM in _SIGNALS:
        return 128 + int(signal.SIGTERM)
    return 128 + int(signal.SIGINT) if interrupted or _SIGNALS else 0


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
    video = not args.no_video and not result.interrupted
    with _signals_deferred():
        clear_previous(out)  # only what an earlier run listed in its manifest
    metrics = _save_run(result, out, video=video, args=args)
    with _signals_deferred():
        _run_report(args, out, metrics, scenario)
        _finish_out(out)
    _summary(metrics, out, video=video and metrics.get("video") != "interrupted")
    print(f"report              {out / 'report.html'}")
    if result.physics_error:
        return 3
    return _exit_code(result.interrupted)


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

    results = {}
    for method in METHODS:
        print(f"--- {method}")
        res = run(scenario.with_method(method), progress=not args.quiet)
        results[method] = res
        if res.physics_error:
            print(f"{method}: {res.physics_error}", file=sys.stderr)
        if res.interrupted:
            break
    missing = [m for m in METHODS if m not in results or results[m].interrupted]
    if missing:
        print(f"interrupted: {', '.join(missing)} did not run to the end", file=sys.stderr)
    return _write_comparison(args, out, results, missing)


def _write_comparison(args, out: Path, results, missing) -> int:
    from neuroavoid.report.figures import draw_comparison

    with _signals_deferred():
        clear_previous(out)
    # Every method's video, rendered together (one pool of worker processes).
    _save_runs([(res, out / method) for method, res in results.items()],
               video=not args.no_video, args=args)  # fmt: skip
    draw_comparison(results, out / "figures")
    rows = [
        ("min distance [mm]", lambda m: _smallest(m["min_distance_m"]) * 1e3, "{:.1f}"),
        ("min clearance [mm]", lambda m: _smallest(m["min_clearance_m"]) * 1e3, "{:.1f}"),
        ("contact steps", lambda m: m["contact_steps"], "{:d}"),
        ("max position error [mm]", lambda m: m["max_position_error_m"] * 1e3, "{:.3f}"),
        ("max command step [rad/s]", lambda m: m["max_joint_velocity_step_radps"], "{:.4f}"),
        ("infeasible ticks", lambda m: m["infeasible_ticks"], "{:d}"),
        ("lagging ticks", lambda m: m["lagging_ticks"], "{:d}"),
        ("blocked ticks", lambda m: m["blocked_ticks"], "{:d}"),
        ("real-time factor", lambda m: m["real_time_factor"], "{:.2f}"),
    ]
    lines = ["| quantity | " + " | ".join(results) + " |", "|---|" + "---|" * len(results)]
    cells_by_row = []
    for label, get, fmt in rows:
        cells = [fmt.format(get(r.metrics)) for r in results.values()]
        cells_by_row.append((label, cells))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    if missing:
        lines.append("")
        lines.append(f"Interrupted: {', '.join(missing)} did not run to the end.")
    table = "\n".join(lines) + "\n"
    (out / "comparison.md").write_text(table)
    _write_json(out / "comparison.json", {k: r.metrics for k, r in results.items()})
    with _signals_deferred():
        from neuroavoid.report.html import command_line, write_comparison_report

        for method, res in results.items():
            _run_report(args, out / method, res.metrics, res.scenario,
                        note=f"Method {method!r} of the comparison this command runs.")  # fmt: skip
        scenario = next(iter(results.values())).scenario if results else None
        if scenario is not None:
            report = write_comparison_report(
                out, results, cells_by_row, scenario, command_line(args.argv), missing
            )
        _finish_out(out)
    print(table)
    print(f"outputs: {out}/ (one folder per method, figures/fig4_compare.png, comparison.md)")
    if results:
        print(f"report: {report}")
    return _exit_code(bool(missing))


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


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="neuroavoid", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="load a model and print a summary")
    info.add_argument("--model", default=str(SCENE_XML), help="MJCF scene (default: bundled PA10)")
    info.set_defaults(func=_info)
    arm = sub.add_parser("arm", help="the arm neuroavoid derives from an MJCF model")
    arm.add_argument("model", help="MJCF file of the arm")
    arm.add_argument("--ee", required=True, help="end-effector site or body")
    arm.add_argument("--picture", help="PNG of the link capsules over the arm")
    arm.set_defaults(func=_arm)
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
    place.set_defaults(func=_place)
    chk = sub.add_parser("check", help="validate a scenario without running it")
    chk.add_argument("scenario", nargs="?", help="bundled scenario name or a .toml path")
    chk.add_argument("--schema", action="store_true", help="print the scenario file's schema")
    chk.set_defaults(func=_check)
    camp = sub.add_parser("campaign", help="many seeded random safety cases into a database")
    camp.add_argument("scenario", help="crossing scenario whose arm and settings the cases use")
    camp.add_argument("--cases", type=int, required=True, help="number of seeds")
    camp.add_argument("--db", required=True, help="SQLite file (created; reruns resume)")
    camp.add_argument("--workers", type=int, help="local processes (default: all cores)")
    camp.add_argument("--cluster", help="Dask scheduler address (tcp://host:8786)")
    camp.add_argument("--first-seed", type=int, default=0)
    camp.add_argument("--report", help="write the campaign's report into this folder")
    camp.add_argument("--quiet", action="store_true", help="no progress bar")
    rep = sub.add_parser("campaign-report", help="report or export a campaign's database")
    rep.add_argument("--db", required=True)
    rep.add_argument("--campaign", help="campaign id (when the database holds several)")
    rep.add_argument("--out", help="folder for report.md, report.json, campaign.png")
    rep.add_argument("--csv", help="export the cases to this CSV file")
    rep.set_defaults(func=_campaign_report)
    case = sub.add_parser("case", help="run one seeded case of a campaign (with video)")
    case.add_argument("scenario", help="crossing scenario of the campaign")
    case.add_argument("--seed", type=int, required=True)
    case.add_argument("--out", required=True, help="output folder")
    case.add_argument("--no-video", action="store_true", help="skip the MP4")
    case.add_argument("--force", action="store_true", help="overwrite a previous run's outputs")
    case.add_argument("--quiet", action="store_true", help="no progress bar")
    _video_options(case)
    for p in (camp, case):
        p.add_argument("--shapes", choices=("polytopes", "curved"), default="polytopes")
        p.add_argument("--speed", type=float, nargs=2, default=[0.03, 0.1],
                       metavar=("LO", "HI"), help="obstacle speed range [m/s]")  # fmt: skip
    camp.set_defaults(func=_campaign)
    case.set_defaults(func=_case)
    vw = sub.add_parser("view", help="MuJoCo's viewer: a scenario live, or a saved run (--log)")
    vw.add_argument("scenario", nargs="?", help="bundled scenario name or a .toml path")
    vw.add_argument("--log", metavar="DIR", help="replay the run saved in DIR (log.npz)")
    vw.add_argument("--method", choices=METHODS, help="override the scenario's method (live)")
    vw.add_argument("--speed", type=float, default=1.0, help="playback speed (1: real time)")
    vw.add_argument("--loop", action="store_true", help="replay the log again and again")
    vw.add_argument("--seconds", type=float, help="close the window after this many seconds")
    vw.set_defaults(func=_view)
    lst = sub.add_parser("list", help="list the bundled scenarios")
    lst.set_defaults(func=_list)
    for name, func, text in (
        ("run", _run, "run a scenario: metrics, log, figures, video"),
        ("compare", _compare, "run all methods on a scenario and compare them"),
    ):
        p = sub.add_parser(name, help=text)
        p.add_argument("scenario", help="bundled scenario name (see `list`) or a .toml path")
        p.add_argument("--out", required=True, help="output folder")
        if name == "run":
            p.add_argument("--method", choices=METHODS, help="override the scenario's method")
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
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for the report's command line
    _SIGNALS.clear()
    shown, warnings.showwarning = warnings.showwarning, _show_warning
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_terminate) if main_thread else None
    try:
        return int(args.func(args))
    except NeuroavoidError as exc:
        print(f"neuroavoid: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # during setup, before the run's own loop could keep ticks
        print("neuroavoid: interrupted before the run started; nothing was written",
              file=sys.stderr)  # fmt: skip
        return _exit_code(True)
    finally:
        warnings.showwarning = shown
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
