"""A fuzz of the newer commands' options (campaign, campaign-report, case, arm, place, check,
info): seeded argument lists drawn from valid and hostile values (negative, zero, huge, NaN,
inf, text where numbers go, missing files, folders, files that are not what they should be).
Every call must end with an exit code (0, 1, 2: a refused input, or argparse's usage error),
never with another exception, and each within 60 s."""

from __future__ import annotations

import contextlib
import io
import random
import signal
from pathlib import Path

import pytest

from neuroavoid.cli import main

NUMBERS = ["0", "1", "-1", "2", "1e-9", "1e9", "nan", "inf", "-inf", "9223372036854775807",
           "18446744073709551616", "abc", "", "0.5", "-0.3"]  # fmt: skip


def _paths(tmp: Path) -> list[str]:
    (tmp / "text.xml").write_text("not xml at all")
    (tmp / "empty.db").write_bytes(b"")
    (tmp / "junk.db").write_bytes(b"SQLite format 3\x00" + b"\x00" * 200)
    (tmp / "folder").mkdir(exist_ok=True)
    (tmp / "bad.toml").write_text('name = "x"\nduration = "ten"\n')
    names = ("missing.db", "text.xml", "empty.db", "junk.db", "folder", "bad.toml")
    return [str(tmp / n) for n in names] + ["/dev/null", ""]


def _argv(rng: random.Random, tmp: Path, paths: list[str]) -> list[str]:
    def num() -> str:
        return rng.choice(NUMBERS)

    def path() -> str:
        return rng.choice(paths + [str(tmp / f"new{rng.randrange(10**6)}")])

    scenario = rng.choice(["pa10-crossing", "panda-crossing", "nosuch", str(tmp / "bad.toml"),
                           str(tmp / "folder"), ""])  # fmt: skip
    command = rng.choice(["campaign", "campaign-report", "case", "arm", "place", "check", "info"])
    if command == "campaign":
        # a case that runs is rare: most draws refuse before any simulation
        cases = "1" if rng.random() < 0.03 else rng.choice(["-1", "10000000000", "abc", "2**70"])
        argv = [command, scenario, "--cases", cases, "--db", path(), "--workers",
                rng.choice(["0", "-1", "100000", "x"]), "--quiet"]  # fmt: skip
        for opt in rng.sample(["--first-seed", "--max-fail-rate", "--speed", "--shapes",
                               "--controller", "--report"], k=rng.randrange(3)):  # fmt: skip
            argv += {"--speed": [opt, num(), num()], "--shapes": [opt, rng.choice(["x", "curved"])],
                     "--controller": [opt, rng.choice(["mink", "y"])],
                     "--report": [opt, path()]}.get(opt, [opt, num()])  # fmt: skip
        return argv
    if command == "campaign-report":
        argv = [command, "--db", path()]
        for opt in rng.sample(["--campaign", "--out", "--csv", "--compare", "--force"],
                              k=rng.randrange(4)):  # fmt: skip
            argv += [opt] if opt in ("--compare", "--force") else [opt, path()]
        return argv
    if command == "case":
        return [command, scenario, "--seed", rng.choice(["-1", "abc", "9223372036854775808",
                "nan"]), "--out", path(), "--no-video", "--quiet"]  # fmt: skip
    if command == "arm":
        argv = [command, path(), "--ee", rng.choice(["ee", "", "nosuch"])]
        if rng.random() < 0.5:
            argv += ["--picture", rng.choice([path(), str(tmp / "folder"), "/dev/full"])]
        return argv
    if command == "place":
        argv = [command, scenario, "--link", rng.choice(["forearm", "99", "-1", "", "x"])]
        for opt in rng.sample(["--sample", "--step", "--grid", "--window"], k=rng.randrange(3)):
            n = {"--grid": 6, "--window": 2}.get(opt, 1)
            argv += [opt, *[num() for _ in range(n)]]
        if "--sample" not in argv:  # the default check of the full grid is seconds of work
            argv += ["--sample", rng.choice(["1e-9", "-1", "nan", "abc", "0"])]
        return argv
    if command == "check":
        return [command, rng.choice([scenario, path()])]
    return [command, "--model", path()]


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_the_commands_options_end_in_an_exit_code(tmp_path, seed, monkeypatch):
    monkeypatch.chdir(tmp_path)
    paths = _paths(tmp_path)
    rng = random.Random(seed)
    bad = []
    previous = signal.signal(signal.SIGALRM, _alarm)
    try:
        for _ in range(60):
            argv = _argv(rng, tmp_path, paths)
            out, err = io.StringIO(), io.StringIO()
            signal.alarm(60)
            try:
                with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                    code = main(argv)
            except SystemExit as exc:  # argparse's usage error
                code = exc.code
            except _Hang:
                bad.append((argv, "no exit within 60 s"))
                continue
            except Exception as exc:  # noqa: BLE001 - what the test is for
                bad.append((argv, f"{type(exc).__name__}: {exc}"))
                continue
            finally:
                signal.alarm(0)
            if code not in (0, 1, 2) or "Traceback" in err.getvalue():
                bad.append((argv, f"exit {code}: {err.getvalue()[-300:]}"))
    finally:
        signal.signal(signal.SIGALRM, previous)
    assert not bad, "\n".join(f"{a}: {b}" for a, b in bad)
