"""Fuzz: generated malformed scenarios (tests/fuzz.py) give exit 0 or 2, never a traceback or a
hang.  500 cases through `neuroavoid check` (the schema and every model-dependent check) and
the valid ones among the first 40 through a short `neuroavoid run`.

NEUROAVOID_FUZZ_CASES sets the number of cases (default 500); the counts are printed.
"""

from __future__ import annotations

import collections
import contextlib
import os
import signal
import tomllib
import traceback
import warnings

import fuzz
import pytest

from neuroavoid.cli import main

CASES = int(os.environ.get("NEUROAVOID_FUZZ_CASES", "500"))
LIMIT_S = 30  # per case; a valid check takes well under 1 s


class Hang(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: int):
    def alarm(signum, frame):
        raise Hang(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _call(argv: list[str]) -> int | str:
    """main(argv)'s exit code, or the text of what escaped it."""
    try:
        with time_limit(LIMIT_S), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # warnings are allowed; errors are what is tested
            return main(argv)
    except Exception:  # anything main lets escape is a traceback for the user
        return traceback.format_exc(limit=-3)


@pytest.mark.slow
def test_generated_bad_scenarios(tmp_path, capsys):
    codes: collections.Counter = collections.Counter()
    problems = []
    for seed in range(CASES):
        path = fuzz.case(seed, tmp_path)
        code = _call(["check", str(path)])
        capsys.readouterr()
        codes[code if isinstance(code, int) else "traceback"] += 1
        if code not in (0, 2):
            problems.append((seed, "check", code))
            continue
        if code == 0 and seed < 40:  # valid after all: it must also run (shortened)
            raw = tomllib.loads(path.read_text())
            raw["duration"] = min(float(raw.get("duration", 10.0)), 0.05)
            short = tmp_path / f"short{seed}.toml"
            short.write_text(fuzz.dumps(raw))
            out = tmp_path / f"out{seed}"
            code = _call(["run", str(short), "--out", str(out), "--no-video", "--quiet"])
            capsys.readouterr()
            codes[f"run {code}" if isinstance(code, int) else "run traceback"] += 1
            if code not in (0, 2):
                problems.append((seed, "run", code))
    with capsys.disabled():
        print(f"\nfuzz: {CASES} generated scenarios: {dict(codes)}")
    assert not problems, "\n\n".join(f"seed {s} ({what}): {c}" for s, what, c in problems[:5])
    assert codes[2] > 0.5 * CASES  # the generator does make bad scenarios


def test_the_fuzz_can_see_a_traceback(tmp_path, monkeypatch):
    """The harness reports what escapes main (a bug planted in the schema's number check)."""
    from neuroavoid.sim import schema

    def broken(self, value, where):
        return float(value)  # no type check: float("text") raises ValueError

    monkeypatch.setattr(schema.Number, "check", broken)
    path = tmp_path / "s.toml"
    path.write_text('duration = "ten"\n')
    result = _call(["check", str(path)])
    assert isinstance(result, str) and "ValueError" in result


@pytest.mark.parametrize("seed", [0, 1])
def test_generated_cases_are_deterministic(tmp_path, seed):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    assert fuzz.case(seed, a).read_bytes() == fuzz.case(seed, b).read_bytes()
