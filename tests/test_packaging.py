"""Packaging: ``pip install .`` (pip's wheel) and ``pip install -e .`` ship the bundled models and
scenarios (the top-level ``models/`` and ``scenarios/``, mapped into the package at build time).

Each install goes into a fresh virtual environment in a temporary folder, made from a copy of the
working tree (an in-tree build would write build/ and *.egg-info into the checkout).  Builds use
pip's build isolation (the build requirements from the package index or pip's cache); the fresh
environment gets its run-time dependencies (numpy, mujoco, ...) from the environment running the
tests through a ``.pth`` file listing that environment's site-packages.  A path line in a ``.pth``
file is only put on ``sys.path``: the ``.pth`` files in that folder, among them the finder of the
checkout's editable install, are not processed, so the neuroavoid under test is the fresh
environment's own (each test checks ``neuroavoid.__file__``).  The installed command runs from a
folder outside the repository, so that the checkout's ``./neuroavoid`` is not imported.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
#: The bundled data as the repository holds it: every file under models/, scenarios/*.toml.
MODEL_FILES = sorted(
    p.relative_to(REPO / "models").as_posix() for p in REPO.glob("models/**/*") if p.is_file()
)
SCENARIO_FILES = sorted(p.name for p in REPO.glob("scenarios/*.toml"))
#: Not copied with the working tree: build outputs and local state (as in .gitignore).
IGNORED = (".git", ".venv", "__pycache__", "*.egg-info", ".pytest_cache", ".ruff_cache", "out")
IGNORED += ("build", "*.so", "MUJOCO_LOG.TXT", "run")

#: Prints where the imported neuroavoid and its bundled data are.
PROBE = """
import json
import neuroavoid
from neuroavoid.arm.pa10 import MODEL_DIR, SCENE_XML
from neuroavoid.sim.scenario import SCENARIO_DIR, list_scenarios
print(json.dumps({
    "file": neuroavoid.__file__,
    "model_dir": str(MODEL_DIR),
    "scene_exists": SCENE_XML.is_file(),
    "scenario_dir": str(SCENARIO_DIR),
    "scenarios": [p.name for p in list_scenarios()],
}))
"""


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    return env | {"PYTHONNOUSERSITE": "1", "PIP_DISABLE_PIP_VERSION_CHECK": "1"} | extra


def _run(args, cwd: Path, env: dict[str, str] | None = None) -> str:
    """Run ``args`` in ``cwd``; its stdout (the test fails with its output if it fails)."""
    args = [str(a) for a in args]
    proc = subprocess.run(
        args, cwd=cwd, env=env or _env(), capture_output=True, text=True, timeout=600, check=False
    )
    assert proc.returncode == 0, (
        f"{' '.join(args)} (in {cwd}) exited {proc.returncode}\n"
        f"--- stdout\n{proc.stdout[-4000:]}\n--- stderr\n{proc.stderr[-4000:]}"
    )
    return proc.stdout


def _copy_tree(dest: Path) -> Path:
    """A copy of the working tree (committed and new files, no build outputs) at ``dest``."""
    shutil.copytree(REPO, dest, ignore=shutil.ignore_patterns(*IGNORED))
    return dest


def _fresh_venv(folder: Path) -> Path:
    """An empty virtual environment (no pip of its own: the outer pip installs into it); its
    python."""
    venv.EnvBuilder(with_pip=False, symlinks=True).create(folder)
    return folder / "bin" / "python"


def _purelib(python: Path) -> Path:
    return Path(
        _run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], REPO).strip()
    )


def _pip(python: Path, *args, cwd: Path) -> None:
    _run([sys.executable, "-m", "pip", "--python", python, *args], cwd)


def _lend_dependencies(python: Path) -> None:
    """Put the outer environment's site-packages on the fresh one's sys.path, after its own.
    Done after the install, so that pip sees an empty environment."""
    outer = sorted({sysconfig.get_path("purelib"), sysconfig.get_path("platlib")})
    (_purelib(python) / "zz_outer_site_packages.pth").write_text("".join(f"{p}\n" for p in outer))


def _check_installed(python: Path, package_root: Path, work: Path) -> dict:
    """The neuroavoid of ``python`` lies under ``package_root`` and finds its models and
    scenarios there; its command lists, describes and runs them from ``work``, outside the
    repository.  Returns the probe's answer."""
    work.mkdir()
    root = package_root.resolve()
    probe = json.loads(_run([python, "-c", PROBE], work))
    for key in ("file", "model_dir", "scenario_dir"):
        assert Path(probe[key]).resolve().is_relative_to(root), (key, probe)
    assert probe["scene_exists"], probe
    assert probe["scenarios"] == SCENARIO_FILES, probe

    command = python.parent / "neuroavoid"
    listed = _run([command, "list"], work)
    for name in ("pa10-crossing", "pa10-paper", "pa10-shoulder", "pa10-three"):
        assert name in listed, listed
    info = _run([command, "info"], work)
    assert str(Path(probe["model_dir"]) / "pa10" / "scene.xml") in info, info

    # The installed pa10-crossing shortened to 1 s (to keep the test short), run by path: its
    # model "pa10/scene.xml" is not next to it, so it is the one in the installed MODEL_DIR.
    text = (Path(probe["scenario_dir"]) / "pa10-crossing.toml").read_text()
    assert "\nduration = 10.0\n" in text
    short = work / "short-crossing.toml"
    short.write_text(text.replace("\nduration = 10.0\n", "\nduration = 1.0\n"))
    out = work / "run-out"
    _run([command, "run", short, "--out", out, "--no-video", "--no-figures", "--quiet"], work)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["max_position_error_m"] < 1e-3, metrics
    return probe


@pytest.mark.slow
def test_packaging_pip_install_dot_ships_models_and_scenarios(tmp_path: Path) -> None:
    """`pip install .` (not editable) is pip's wheel of the tree, installed: built here with
    `pip wheel` (build isolation, as `pip install .` does), the wheel holds models/ and
    scenarios/ as neuroavoid/models and neuroavoid/scenarios and the compiled core; installed
    into a fresh environment, its command lists and runs them, and the README's own-loop
    snippet runs as written."""
    source = _copy_tree(tmp_path / "src")
    _pip(sys.executable, "wheel", "--no-deps", "--wheel-dir", tmp_path / "dist", ".", cwd=source)
    (wheel,) = (tmp_path / "dist").glob("neuroavoid-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {"neuroavoid/models/pa10/pa10.xml", "neuroavoid/models/pa10/scene.xml"}
    expected |= {"neuroavoid/models/pa10/README.md", "neuroavoid/scenarios/pa10-crossing.toml"}
    expected |= {f"neuroavoid/models/{f}" for f in MODEL_FILES}
    expected |= {f"neuroavoid/scenarios/{f}" for f in SCENARIO_FILES}
    assert not expected - names, f"{wheel.name} lacks {sorted(expected - names)}"
    assert not [n for n in names if n.startswith(("models/", "scenarios/"))], sorted(names)
    core = [n for n in names if n.startswith("neuroavoid/control/_core.") and n.endswith(".so")]
    assert core, names

    assert {"neuroavoid/examples/scene.py", "neuroavoid/examples/own_loop.py"} <= names

    python = _fresh_venv(tmp_path / "venv")
    _pip(python, "install", "--no-deps", wheel, cwd=tmp_path)
    _lend_dependencies(python)
    _check_installed(python, _purelib(python) / "neuroavoid", tmp_path / "work")
    # A newcomer's first hour: the README's own-loop snippet, as written, with the installed
    # wheel, from a folder outside the checkout: the box never touches the arm.
    from test_readme_loop import readme_loop, run_snippet

    hits, _, used = run_snippet(readme_loop(), python, tmp_path / "work")
    assert hits == 0
    assert Path(used).resolve().is_relative_to(_purelib(python).resolve()), used


@pytest.mark.slow
def test_packaging_editable_install_uses_the_checkout(tmp_path: Path) -> None:
    """`pip install -e .` (as `make setup` does) into a fresh environment: the package, models and
    scenarios are those of the (copied) checkout."""
    source = _copy_tree(tmp_path / "src")
    python = _fresh_venv(tmp_path / "venv")
    _pip(python, "install", "--no-deps", "-e", ".", cwd=source)
    _lend_dependencies(python)
    probe = _check_installed(python, source, tmp_path / "work")
    assert Path(probe["model_dir"]) == (source / "models").resolve(), probe
    assert Path(probe["scenario_dir"]) == (source / "scenarios").resolve(), probe


def test_packaging_checkout_without_install(tmp_path: Path) -> None:
    """A checkout on PYTHONPATH with nothing installed: models and scenarios are the repository's
    top-level folders."""
    python = _fresh_venv(tmp_path / "venv")
    _lend_dependencies(python)
    probe = json.loads(_run([python, "-c", PROBE], tmp_path, env=_env(PYTHONPATH=str(REPO))))
    assert Path(probe["file"]).resolve() == REPO / "neuroavoid" / "__init__.py", probe
    assert Path(probe["model_dir"]) == REPO / "models", probe
    assert Path(probe["scenario_dir"]) == REPO / "scenarios", probe
    assert probe["scene_exists"], probe
    assert probe["scenarios"] == SCENARIO_FILES, probe
