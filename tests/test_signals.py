"""Stopping a run: SIGTERM is handled like Ctrl-C (the ticks so far are kept, exit 143), and a
signal while the outputs are written waits until they are complete."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from neuroavoid.report import signals
from neuroavoid.sim.scenario import load_scenario


def _long_scenario(tmp_path, duration=400.0):
    text = open(load_scenario("pa10-crossing").source).read()
    path = tmp_path / "long.toml"
    path.write_text(text.replace("duration = 10.0", f"duration = {duration}"))
    return path


@pytest.mark.slow
def test_sigterm_keeps_the_ticks_done_and_exits_143(tmp_path):
    """SIGTERM as soon as the progress bar shows the first ticks (on stderr, written after
    each chunk of ticks): the outputs are those ticks, not the 400 s run."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "neuroavoid.cli", "run", str(_long_scenario(tmp_path)),
           "--no-video", "--out", str(out)]  # fmt: skip
    errors = tmp_path / "stderr.txt"
    with errors.open("w") as stderr_file:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=stderr_file, text=True)
    deadline = time.monotonic() + 120
    while not re.search(r"\]\s+\d+\.\d%", errors.read_text()):  # ticks are being done
        assert proc.poll() is None, (proc.communicate(), errors.read_text())
        assert time.monotonic() < deadline, "no progress bar: the ticks did not start"
        time.sleep(0.05)
    assert proc.poll() is None, (proc.communicate(), errors.read_text())
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=120)
    stderr = errors.read_text()
    assert proc.returncode == 143, (stdout, stderr)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True
    log = np.load(out / "log.npz")
    done = len(log["t"])
    assert 0 < done < 400_000  # the ticks before the signal, not the whole run
    assert f"interrupted: keeping the first {done} ticks" in stderr, stderr
    assert np.all(np.isfinite(log["q"]))
    assert (out / ".neuroavoid-run.json").exists()


def test_a_signal_while_saving_waits_until_the_files_are_written(tmp_path):
    """Inside the save, SIGINT and SIGTERM are recorded, not raised; the command then exits
    with the signal's code."""
    signals.SIGNALS.clear()
    target = tmp_path / "f.txt"
    with signals.signals_deferred():
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
        target.write_text("complete")  # reached: neither signal interrupted the save
    assert target.read_text() == "complete"
    assert signals.SIGNALS == [signal.SIGINT, signal.SIGTERM]
    assert signals.exit_code(False) == 143
    signals.SIGNALS.clear()
    assert signals.exit_code(False) == 0 and signals.exit_code(True) == 130
    # The handlers are back: Ctrl-C raises again outside the save.
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_signal_after_the_simulation_keeps_the_run(tmp_path, monkeypatch):
    """Ctrl-C (or SIGTERM) while run() computes the metrics after the last tick: the run is
    kept whole, marked interrupted, its folder written (exit 130), not reported as a run that
    never started."""
    import dataclasses

    from neuroavoid.cli import main
    from neuroavoid.sim import runner

    real, calls = runner.finish, []

    def finish_once_interrupted(*args, **kwargs):
        calls.append(args[-1])  # the interrupted flag finish was given
        if len(calls) == 1:
            raise KeyboardInterrupt  # what a Ctrl-C at that moment raises
        return real(*args, **kwargs)

    monkeypatch.setattr(runner, "finish", finish_once_interrupted)
    sc = dataclasses.replace(load_scenario("pa10-crossing"), duration=0.05)
    result = runner.run(sc)
    assert calls == [False, True] and result.interrupted
    assert len(result.log["t"]) == 50  # every tick kept
    calls.clear()
    out = tmp_path / "out"
    path = _long_scenario(tmp_path, duration=0.05)
    assert main(["run", str(path), "--out", str(out), "--no-video", "--quiet"]) == 130
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True and len(np.load(out / "log.npz")["t"]) == 50


def _start(tmp_path, out, *extra, duration=10.0):
    """A `run` subprocess with its stderr in a file (the progress bar); returns both."""
    cmd = [sys.executable, "-m", "neuroavoid.cli", "run",
           str(_long_scenario(tmp_path, duration)), "--out", str(out), *extra]  # fmt: skip
    errors = tmp_path / f"stderr-{len(list(tmp_path.iterdir()))}.txt"
    with errors.open("w") as stderr_file:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=stderr_file, text=True)
    return proc, errors


def _wait_for(proc, errors, pattern: str, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not re.search(pattern, errors.read_text()):
        assert proc.poll() is None, (proc.communicate(), errors.read_text())
        assert time.monotonic() < deadline, f"no {pattern!r} on stderr"
        time.sleep(0.02)


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_once_the_ticks_are_done_keeps_the_whole_run(tmp_path, sig, code):
    """The signal as the progress bar reaches 100 %: whatever it lands in (the metrics, the
    log, the figures, the video), the run is saved whole and the video, which it stops or
    skips, is the only part missing; the command ends soon after, with the signal's code."""
    out = tmp_path / "out"
    proc, errors = _start(tmp_path, out, "--video-fps", "10")
    _wait_for(proc, errors, r"100\.0%")
    time.sleep(0.1)
    proc.send_signal(sig)
    start = time.monotonic()
    stdout, _ = proc.communicate(timeout=120)
    stderr = errors.read_text()
    assert proc.returncode == code, (stdout, stderr)
    assert "nothing was written" not in stderr, stderr
    assert "the run is saved whole, without its video" in stderr, stderr
    assert time.monotonic() - start < 30, "the signal waited for the whole video"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is False and metrics["video"] == "interrupted"
    assert len(np.load(out / "log.npz")["t"]) == 10_000  # every tick
    assert (out / ".neuroavoid-run.json").exists()


@pytest.mark.slow
def test_ctrl_c_during_a_forced_rerun_keeps_the_previous_complete_run(tmp_path):
    """A complete run in --out, then `--force` and Ctrl-C halfway: the complete run stays as
    it was (the partial one is not written over it), and the command says so."""
    out = tmp_path / "out"
    first, _ = _start(tmp_path, out, "--no-video", "--no-figures", duration=2.0)
    assert first.wait(timeout=120) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    proc, errors = _start(tmp_path, out, "--no-video", "--force", duration=400.0)
    _wait_for(proc, errors, r"\]\s+\d+\.\d%")
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=120)
    stderr = errors.read_text()
    assert proc.returncode == 130, stderr
    assert "the interrupted rerun was not saved" in stderr, stderr
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == before


@pytest.mark.slow
def test_two_ctrl_c_keep_the_ticks_the_first_one_stopped(tmp_path):
    """Ctrl-C in the loop, and again 0.4 s later (while the ticks so far are saved): the first
    keeps the ticks done, the second does not throw them away."""
    out = tmp_path / "out"
    proc, errors = _start(tmp_path, out, "--no-video", duration=400.0)
    _wait_for(proc, errors, r"\]\s+\d+\.\d%")
    proc.send_signal(signal.SIGINT)
    time.sleep(0.4)
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=120)
    stderr = errors.read_text()
    assert proc.returncode == 130, stderr
    assert "nothing was written" not in stderr, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True
    assert len(np.load(out / "log.npz")["t"]) > 0
