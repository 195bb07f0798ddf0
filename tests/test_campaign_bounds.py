"""Bounded campaigns: too many workers or cases are refused at once, a campaign of millions of
seeds holds a bounded number of cases in flight (and starts at once), and local workers die
with the process that started them."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from neuroavoid.campaign import engine
from neuroavoid.campaign.engine import MAX_WORKERS, CampaignSpec, run_campaign
from neuroavoid.cli import main
from neuroavoid.errors import ParameterError

SPEC = CampaignSpec("pa10-crossing")


def test_too_many_workers_are_refused_at_once(tmp_path, capsys):
    start = time.perf_counter()
    code = main(["campaign", "pa10-crossing", "--cases", "2", "--workers", "100000",
                 "--db", str(tmp_path / "c.db"), "--quiet"])  # fmt: skip
    assert code == 2
    assert time.perf_counter() - start < 5.0
    assert f"between 0 and {MAX_WORKERS}" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("cases", "first_seed", "match"),
    [(10**9, 0, "above the limit"), (2, 2**63 - 1, "largest seed"), (2, 2**64, "largest seed")],
)
def test_unbounded_cases_and_seeds_are_refused(tmp_path, cases, first_seed, match):
    with pytest.raises(ParameterError, match=match):
        run_campaign(SPEC, cases, tmp_path / "c.db", workers=0, first_seed=first_seed)


def test_millions_of_seeds_keep_a_bounded_number_in_flight(tmp_path, monkeypatch):
    """Cases are submitted as rows are written: before the first row of a 2,000,000-seed
    campaign at most the window of cases exists (it was every seed)."""
    made, ran = [], []

    class Counting(engine._Inline):
        def __init__(self, fn, *args) -> None:
            made.append(args[1])
            super().__init__(fn, *args)

    def fake_run_one(spec, seed):
        ran.append(seed)
        if len(ran) == 3:
            raise KeyboardInterrupt
        return {"seed": seed, "status": "pass", "version": "test"}

    monkeypatch.setattr(engine, "_Inline", Counting)
    monkeypatch.setattr(engine, "run_one", fake_run_one)
    start = time.perf_counter()
    result = run_campaign(SPEC, 2_000_000, tmp_path / "c.db", workers=0)
    assert result.interrupted and result.ran == 2
    assert len(made) <= engine.IN_FLIGHT_PER_WORKER + 3, len(made)
    assert time.perf_counter() - start < 30.0


WORKERS_SCRIPT = """
import sys, time
from neuroavoid.campaign import engine

def slow(spec, seed):
    time.sleep(600)

engine.run_one = slow
engine.run_campaign(engine.CampaignSpec("pa10-crossing"), 2, sys.argv[1], workers=2)
"""


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="PR_SET_PDEATHSIG is Linux's")
def test_workers_die_with_a_killed_campaign(tmp_path):
    psutil = pytest.importorskip("psutil", reason="psutil (with distributed) lists the workers")
    proc = subprocess.Popen([sys.executable, "-c", WORKERS_SCRIPT, str(tmp_path / "c.db")])
    try:
        deadline = time.monotonic() + 120
        children: list = []
        while time.monotonic() < deadline and len(children) < 2:
            time.sleep(0.5)
            children = psutil.Process(proc.pid).children(recursive=True)
        assert len(children) >= 2, "the campaign's workers did not start"
        time.sleep(2.0)  # the workers are inside their (slow) case
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        gone, alive = psutil.wait_procs(children, timeout=20)
        assert not alive, f"workers still running after the campaign was killed: {alive}"
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.parametrize(
    ("statuses", "options", "code", "text"),
    [
        (["pass"] * 4, [], 0, "gate: passed, no silent failure"),
        (["fail"] * 4, [], 1, "gate: FAILED, 4 silent failures"),
        (["pass", "fail", "pass", "pass"], ["--max-fail-rate", "0.9"], 0, "is within"),
        (["pass", "fail", "pass", "pass"], ["--max-fail-rate", "0.1"], 1, "is above"),
        (["pass", "error", "pass", "pass"], [], 1, "1 cases could not be tested"),
    ],
)
def test_campaign_exit_status_gates_on_silent_failures(tmp_path, monkeypatch, capsys, statuses,
                                                       options, code, text):  # fmt: skip
    """A CI job can gate on `neuroavoid campaign`: exit 1 on a silent failure (or above
    --max-fail-rate, by the 95 % upper bound), and on cases that tested nothing (#27 item 6)."""

    def fake_run_one(spec, seed):
        return {"seed": seed, "status": statuses[seed], "version": "test"}

    monkeypatch.setattr(engine, "run_one", fake_run_one)
    args = ["campaign", "pa10-crossing", "--cases", "4", "--workers", "0",
            "--db", str(tmp_path / "c.db"), "--quiet", *options]  # fmt: skip
    assert main(args) == code
    assert text in capsys.readouterr().out
