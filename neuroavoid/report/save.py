"""A run's or a comparison's folder: the log, the figures, the videos, ``metrics.json``, the
HTML report and the manifest, each file written to a temporary name and renamed, with SIGINT
and SIGTERM deferred while they are written (:mod:`neuroavoid.report.signals`)."""

from __future__ import annotations

import json
import signal
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from neuroavoid.report.outputs import atomic_path, clear_previous, write_manifest
from neuroavoid.report.signals import SIGNALS, signals_deferred, signals_raising

__all__ = [
    "VideoOptions",
    "write_json",
    "write_log",
    "save_runs",
    "save_run_folder",
    "comparison_table",
    "save_comparison",
]


@dataclass(frozen=True)
class VideoOptions:
    """How the videos are rendered: frames per second, (width, height), progress bar off."""

    fps: int = 30
    size: tuple[int, int] = (640, 480)
    quiet: bool = True


def write_json(path: Path, payload: dict) -> None:
    """Strict JSON (no NaN), written atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(payload, indent=2, default=float, allow_nan=False) + "\n")


def write_log(path: Path, log: dict) -> None:
    """A run's log as compressed ``.npz``, written atomically."""
    # As Mapping[str, Any]: numpy's stub checks ``**`` arrays against its ``allow_pickle: bool``
    # keyword, which no log key is.
    arrays: Mapping[str, Any] = log
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **arrays)


def save_runs(
    items: Sequence[tuple[Any, Path]],
    video: VideoOptions | None,
    written: list[Path],
    figures: bool = True,
) -> list[dict]:
    """Log and figures of each (result, folder; no figures when ``figures`` is false), then
    their videos (rendered together, in worker processes; none when ``video`` is None), then
    each metrics.json.  Every file written is appended to ``written`` (the manifest lists
    those, nothing else)."""
    from neuroavoid.report.figures import draw_figures

    for result, out in items:
        out.mkdir(parents=True, exist_ok=True)
        with signals_deferred():  # a signal now waits until the log and figures are written
            write_log(out / "log.npz", result.log)
            written.append(out / "log.npz")
            if figures:
                written.extend(draw_figures(result, out / "figures"))
    if video is not None and SIGNALS:  # a signal came while the log was saved: no video
        for result, _ in items:
            result.metrics["video"] = "interrupted"
        video = None
    if video is not None:
        jobs = _render_videos(
            [(r, o) for r, o in items if len(r.log["t"]) and not r.interrupted], video
        )
        written.extend(p for job in jobs for p in (job.path, job.still) if p is not None)
    for result, out in items:
        with signals_deferred():  # metrics.json last: its presence means the outputs are complete
            write_json(out / "metrics.json", result.metrics)
            written.append(out / "metrics.json")
    return [result.metrics for result, _ in items]


def _render_videos(items: Sequence[tuple[Any, Path]], options: VideoOptions) -> list[Any]:
    from neuroavoid.report.video import render_videos, video_job
    from neuroavoid.sim.build import build_simulation

    width, height = options.size
    jobs: list[Any] = []
    try:
        with signals_raising():  # the one part of a save that a signal stops
            for result, out in items:
                sim = result.simulation or build_simulation(result.scenario)
                still = out / "figures" / "still.png"
                jobs.append(video_job(sim, result.log, out / "video.mp4", options.fps, width,
                                      height, still=still))  # fmt: skip
            render_videos(jobs, progress=not options.quiet)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM while rendering: no video, the rest kept
        if not SIGNALS:
            SIGNALS.append(int(signal.SIGINT))
        for k, (result, _) in enumerate(items):  # jobs[k] is items[k]'s, if it was made
            if k >= len(jobs) or not jobs[k].path.exists():
                result.metrics["video"] = "interrupted"
        print("neuroavoid: video interrupted; log, metrics and figures kept",
              file=sys.stderr)  # fmt: skip
    return jobs


def _finish_out(out: Path, written: list[Path]) -> None:
    """The manifest of the files this command wrote into ``out`` (a file someone else saved
    there meanwhile is not listed, so a later --force keeps it)."""
    write_manifest(out, [p for p in written if p.is_file()])


def _run_report(out: Path, metrics: dict, scenario: Any, command: str, note: str) -> Path:
    from neuroavoid.report.html import write_run_report

    return write_run_report(out, metrics, scenario, command, note)


def save_run_folder(
    result: Any,
    out: Path,
    video: VideoOptions | None,
    command: str,
    note: str = "",
    figures: bool = True,
) -> dict:
    """Replace an earlier run's outputs in ``out`` by ``result``'s (the folder was checked and
    locked by the caller; no figures when ``figures`` is false); returns the metrics."""
    with signals_deferred():
        clear_previous(out)  # only what an earlier run listed in its manifest
    written: list[Path] = []
    metrics = save_runs([(result, out)], video, written, figures)[0]
    with signals_deferred():
        written.append(_run_report(out, metrics, result.scenario, command, note))
        _finish_out(out, written)
    return metrics


def _smallest(values: dict) -> float:
    present = [v for v in values.values() if v is not None]
    return min(present) if present else float("nan")


#: The rows of a comparison: label, the value from a run's metrics, its format.
COMPARISON_ROWS: tuple[tuple[str, Callable[[dict], Any], str], ...] = (
    ("min distance [mm]", lambda m: _smallest(m["min_distance_m"]) * 1e3, "{:.1f}"),
    ("min clearance [mm]", lambda m: _smallest(m["min_clearance_m"]) * 1e3, "{:.1f}"),
    ("contact steps", lambda m: m["contact_steps"], "{:d}"),
    ("max position error [mm]", lambda m: m["max_position_error_m"] * 1e3, "{:.3f}"),
    ("max command step [rad/s]", lambda m: m["max_joint_velocity_step_radps"], "{:.4f}"),
    ("infeasible ticks", lambda m: m["infeasible_ticks"], "{:d}"),
    ("lagging ticks", lambda m: m["lagging_ticks"], "{:d}"),
    ("blocked ticks", lambda m: m["blocked_ticks"], "{:d}"),
    ("real-time factor", lambda m: m["real_time_factor"], "{:.2f}"),
)


def comparison_table(results: dict, missing: Sequence[str]):
    """The comparison as a Markdown table, and its cells by row (for the HTML report)."""
    lines = ["| quantity | " + " | ".join(results) + " |", "|---|" + "---|" * len(results)]
    cells_by_row = []
    for label, get, fmt in COMPARISON_ROWS:
        cells = [fmt.format(get(r.metrics)) for r in results.values()]
        cells_by_row.append((label, cells))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    if missing:
        lines.append("")
        lines.append(f"Interrupted: {', '.join(missing)} did not run to the end.")
    return "\n".join(lines) + "\n", cells_by_row


def save_comparison(
    out: Path, results: dict, missing: Sequence[str], video: VideoOptions | None, command: str
) -> tuple[str, Path | None]:
    """Every method's folder, the overlaid figures, ``comparison.md``/``.json`` and the
    report; returns the table and the report's path (None when nothing ran)."""
    from neuroavoid.report.figures import draw_comparison
    from neuroavoid.report.html import write_comparison_report

    with signals_deferred():
        clear_previous(out)
    written: list[Path] = []
    # Every method's video, rendered together (one pool of worker processes).
    save_runs([(res, out / method) for method, res in results.items()], video, written)
    written.extend(draw_comparison(results, out / "figures"))
    table, cells_by_row = comparison_table(results, missing)
    (out / "comparison.md").write_text(table)
    write_json(out / "comparison.json", {k: r.metrics for k, r in results.items()})
    written += [out / "comparison.md", out / "comparison.json"]
    report = None
    with signals_deferred():
        for method, res in results.items():
            written.append(_run_report(out / method, res.metrics, res.scenario, command,
                           f"Method {method!r} of the comparison this command runs."))  # fmt: skip
        scenario = next(iter(results.values())).scenario if results else None
        if scenario is not None:
            report = write_comparison_report(out, results, cells_by_row, scenario, command, missing)
            written.append(report)
        _finish_out(out, written)
    return table, report
