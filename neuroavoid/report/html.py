"""``report.html`` beside a run's or a comparison's outputs: one page to open in a browser.

The page holds the metrics as a table, the figures, the video (``<video>``), the scenario file
(its text, escaped) and the command that reproduces the run.  It is self-contained: styles are
inline, every ``src`` is a relative path to a file in the output folder, nothing is fetched.
"""

from __future__ import annotations

import html
import os
import shlex
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from neuroavoid.report.outputs import atomic_path

__all__ = ["REPORT", "command_line", "write_run_report", "write_comparison_report"]

REPORT = "report.html"

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222;
       padding: 0 1em; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
pre { background: #f4f4f4; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
figure { display: inline-block; margin: 0.5em; } figure img { max-width: 520px; width: 100%; }
figcaption { font-size: 0.8em; color: #555; }
video { max-width: 100%; background: #000; }
.note { color: #a33; }
.videos { display: flex; flex-wrap: wrap; gap: 1em; } .videos > div { flex: 1 1 320px; }
"""


def command_line(argv: Sequence[str]) -> str:
    """The shell command that runs ``neuroavoid`` with ``argv``, from the current folder."""
    return f"cd {shlex.quote(os.getcwd())} && {shlex.join(['neuroavoid', *argv])}"


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _src(path: Path, root: Path) -> str:
    """A relative, URL-quoted src for ``path`` (inside ``root``)."""
    from urllib.parse import quote

    return quote(path.relative_to(root).as_posix())


def _fmt(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return "-" if value is None else str(value).lower()
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (list, tuple)):
        return ", ".join(_fmt(v) for v in value)
    return str(value)


def _rows(metrics: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    rows: list[tuple[str, Any]] = []
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            rows.extend(_rows(value, name + " / "))
        else:
            rows.append((name, value))
    return rows


def _metrics_table(metrics: Mapping[str, Any]) -> str:
    cells = []
    for name, value in _rows(metrics):
        num = isinstance(value, (int, float)) and not isinstance(value, bool)
        cls = ' class="num"' if num else ""
        cells.append(f"<tr><th>{_e(name)}</th><td{cls}>{_e(_fmt(value))}</td></tr>")
    return "<table>\n" + "\n".join(cells) + "\n</table>"


def _figures(folder: Path, root: Path) -> str:
    if not folder.is_dir():
        return "<p>No figures.</p>"
    items = [
        f'<figure><a href="{_src(p, root)}"><img src="{_src(p, root)}" alt="{_e(p.stem)}"></a>'
        f"<figcaption>{_e(p.name)}</figcaption></figure>"
        for p in sorted(folder.glob("*.png"))
    ]
    return "\n".join(items) or "<p>No figures.</p>"


def _video(path: Path, root: Path, metrics: Mapping[str, Any] | None = None) -> str:
    if path.is_file():
        src = _src(path, root)
        return (
            f'<video controls preload="metadata" src="{src}"></video>'
            f'<p><a href="{src}">{_e(path.relative_to(root))}</a></p>'
        )
    if metrics is not None and metrics.get("video") == "interrupted":
        return '<p class="note">The video was interrupted (Ctrl-C); no video was kept.</p>'
    return "<p>No video (run without <code>--no-video</code> to render one).</p>"


def _scenario_text(scenario) -> str:
    source = getattr(scenario, "source", "")
    try:
        text = Path(source).read_text() if source else ""
    except OSError as exc:
        text = f"(could not read {source}: {exc})"
    caption = f"<p>File: <code>{_e(source)}</code></p>" if source else ""
    body = text or "(the scenario was built in Python; no file)"
    return f"{caption}\n<pre>{_e(body)}</pre>"


def _page(title: str, sections: Sequence[tuple[str, str]]) -> str:
    body = "\n".join(f"<h2>{_e(head)}</h2>\n{content}" for head, content in sections)
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{_e(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
        f"<h1>{_e(title)}</h1>\n{body}\n</body>\n</html>\n"
    )


def _write(path: Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def _command(command: str, note: str = "") -> str:
    extra = f"<p>{_e(note)}</p>" if note else ""
    return f"<pre>{_e(command)}</pre>{extra}"


def write_run_report(
    out: Path, metrics: Mapping[str, Any], scenario, command: str, note: str = ""
) -> Path:
    """``out/report.html`` for one run (its figures, video and metrics in ``out``)."""
    out = Path(out)
    title = f"neuroavoid: {metrics.get('scenario', scenario.name)} ({metrics.get('method', '')})"
    sections = [
        ("Video", _video(out / "video.mp4", out, metrics)),
        ("Metrics", _metrics_table(metrics)),
        ("Figures", _figures(out / "figures", out)),
        ("Scenario", _scenario_text(scenario)),
        ("Reproduce", _command(command, note)),
    ]
    return _write(out / REPORT, _page(title, sections))


def write_comparison_report(
    out: Path,
    results: Mapping[str, Any],
    table: Sequence[tuple[str, Sequence[str]]],
    scenario,
    command: str,
    missing: Sequence[str] = (),
) -> Path:
    """``out/report.html`` for ``compare``: the table of the methods, the overlay figures,
    every method's video, links to each method's own report."""
    out = Path(out)
    methods = list(results)
    head = "<tr><th>quantity</th>" + "".join(f"<th>{_e(m)}</th>" for m in methods) + "</tr>"
    rows = [
        f"<tr><th>{_e(label)}</th>" + "".join(f'<td class="num">{_e(c)}</td>' for c in cells)
        + "</tr>"
        for label, cells in table
    ]  # fmt: skip
    summary = "<table>\n" + "\n".join([head, *rows]) + "\n</table>"
    if missing:
        names = _e(", ".join(missing))
        summary += f'<p class="note">Interrupted: {names} did not run to the end.</p>'
    videos = []
    for method, res in results.items():
        link = out / method / REPORT
        more = f' (<a href="{_src(link, out)}">its report</a>)' if link.is_file() else ""
        clip = _video(out / method / "video.mp4", out, getattr(res, "metrics", None))
        videos.append(f"<div><h3>{_e(method)}{more}</h3>\n{clip}</div>")
    title = f"neuroavoid: comparison on {scenario.name}"
    sections = [
        ("Summary", summary),
        ("Figures", _figures(out / "figures", out)),
        ("Videos", '<div class="videos">\n' + "\n".join(videos) + "\n</div>"),
        ("Scenario", _scenario_text(scenario)),
        ("Reproduce", _command(command)),
    ]
    return _write(out / REPORT, _page(title, sections))
