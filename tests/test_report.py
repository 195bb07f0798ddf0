"""report.html of a run and of a comparison: every src on disk, listed in the manifest, loaded
by headless Chromium (skipped, with the reason, where Chromium is not installed)."""

from __future__ import annotations

import json
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest

from neuroavoid.cli import main
from neuroavoid.sim.scenario import load_scenario

CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                 if shutil.which(n)), None)  # fmt: skip


class _Sources(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, str]] = []

    def handle_starttag(self, tag, attrs) -> None:
        for name, value in attrs:
            if name in ("src", "href") and value is not None:
                self.tags.append((tag, value))


def _short(tmp_path: Path) -> Path:
    scenario = load_scenario("pa10-crossing")
    text = open(scenario.source).read()
    text = text.replace("duration = 10.0", "duration = 1.0")
    text = text.replace('model = "pa10/scene.xml"', f'model = "{scenario.model_path}"')
    text = "# <b>not markup</b> & more\n" + text
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


def _check_page(out: Path, shot: Path) -> str:
    page = out / "report.html"
    text = page.read_text()
    parser = _Sources()
    parser.feed(text)
    assert any(tag == "img" for tag, _ in parser.tags)
    for tag, src in parser.tags:
        assert "://" not in src and not src.startswith("/"), src  # relative links only
        assert (out / unquote(src)).is_file(), (tag, src)
    listed = json.loads((out / ".neuroavoid-run.json").read_text())["files"]
    assert "report.html" in listed
    assert "&lt;b&gt;not markup&lt;/b&gt; &amp; more" in text  # the scenario text, escaped
    if CHROMIUM is None:
        return text
    base = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
            "--allow-file-access-from-files", "--no-first-run"]  # fmt: skip
    url = page.resolve().as_uri()
    # One browser start for both: the DOM after the page loaded (on stdout) and a screenshot.
    run = subprocess.run([*base, "--window-size=1100,1600", f"--screenshot={shot}",
                          "--dump-dom", url], capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert run.returncode == 0 and shot.is_file(), run.stderr[-2000:]
    assert "<h2>Metrics</h2>" in run.stdout or "<h2>Summary</h2>" in run.stdout
    import imageio.v2 as imageio

    image = imageio.imread(shot)
    assert image.shape[0] >= 1000 and np.asarray(image).std() > 10  # a page, not blank
    return text


def _skip_note() -> None:
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium): the page was "
                    "checked, not loaded in a browser")  # fmt: skip


@pytest.mark.slow
def test_run_report(tmp_path):
    out = tmp_path / "out"
    args = ["run", str(_short(tmp_path)), "--out", str(out), "--quiet", "--video-size", "320x240",
            "--video-fps", "10"]  # fmt: skip
    assert main(args) == 0
    text = _check_page(out, tmp_path / "run.png")
    assert '<video controls preload="metadata" src="video.mp4">' in text
    assert "min_distance_m / forearm" in text
    assert "neuroavoid run " in text and "--video-size 320x240" in text
    _skip_note()


@pytest.mark.slow
def test_comparison_report(tmp_path):
    out = tmp_path / "cmp"
    args = ["compare", str(_short(tmp_path)), "--out", str(out), "--quiet",
            "--video-size", "160x120", "--video-fps", "10"]  # fmt: skip
    assert main(args) == 0
    text = _check_page(out, tmp_path / "compare.png")
    for method in ("smooth", "hard-threshold", "none"):
        assert f'src="{method}/video.mp4"' in text
        assert (out / method / "report.html").is_file()
    assert "figures/fig4_compare.png" in text
    _skip_note()


def test_fig4_of_an_arm_of_many_pieces_has_at_most_eight_panels(tmp_path):
    """An arm of one piece per collision geom (the iiwa14's 20-obstacle scene: more pieces than
    panels): the pieces that came nearest get a panel each, the rest one panel of their
    minimum; no piece's minimum is lost."""
    import dataclasses

    from neuroavoid.report.figures import MAX_PANELS, _panels
    from neuroavoid.sim.runner import run
    from neuroavoid.sim.scenario import load_scenario

    result = run(dataclasses.replace(load_scenario("iiwa14-clutter"), duration=0.05))
    seg = result.log["segment_distance"].min(axis=2)
    assert seg.shape[1] > MAX_PANELS
    panels = _panels(seg, result.link_names)
    assert len(panels) == MAX_PANELS
    cols = sorted(c for _, group in panels for c in group)
    assert cols == list(range(seg.shape[1]))  # every piece in exactly one panel
    nearest = sorted(np.argsort(seg.min(axis=0))[: MAX_PANELS - 1].tolist())
    assert [group for _, group in panels[:-1]] == [[c] for c in nearest]
    assert panels[-1][0] == f"{seg.shape[1] - MAX_PANELS + 1} others"


def test_a_title_too_long_for_the_fixed_margins_gets_the_cropped_layout(tmp_path):
    """The 2-D figures are drawn once with margins in inches (770 px wide at 7 in).  Under
    those margins a title of FIXED_TITLE_CHARS fits inside the figure and a campaign case's
    long one does not; so a figure with a longer title is cropped to its drawn content instead
    (not 770 px wide), which holds it."""
    import imageio.v2 as imageio
    import matplotlib.pyplot as plt

    from neuroavoid.report.figures import FIXED_TITLE_CHARS, _save, fixed_margins

    short = "Fig. 4  minimum link-obstacle distance  (panda-clutter / smooth)"
    long = "Fig. 5  end-effector velocity error  (random-iiwa14-crossing-8636 / hard-threshold)"
    assert len(short) <= FIXED_TITLE_CHARS < len(long)

    def figure(title):
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot([0, 1], [0, 1])
        ax.set_title(title)
        return fig, ax

    for title, fits in ((short, True), (long, False)):
        fig, ax = figure(title)
        fixed_margins(fig)
        fig.canvas.draw()
        extent = ax.title.get_window_extent()
        assert (extent.x0 >= 0 and extent.x1 <= fig.bbox.x1) == fits, (title, extent)
        plt.close(fig)
    widths = {}
    for name, title in (("short", short), ("long", long)):
        _save(figure(title)[0], tmp_path / f"{name}.png")
        widths[name] = imageio.imread(tmp_path / f"{name}.png").shape[1]
    assert widths["short"] == 770 and widths["long"] != 770, widths
