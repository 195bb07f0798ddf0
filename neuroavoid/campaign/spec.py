"""What a campaign is: its spec (the base scenario, the obstacle shapes, the speed range),
its id, the outcomes a case can have, and the Wilson bound on a rate."""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from neuroavoid.errors import ParameterError

__all__ = [
    "CampaignSpec",
    "CONTROLLERS",
    "STATUSES",
    "spec_of",
    "wilson_interval",
    "campaign_gate",
    "check_counts",
]

#: The controllers a campaign can run: this package's, or mink in its place
#: (:mod:`neuroavoid.campaign.peers`).
CONTROLLERS = ("neuroavoid", "mink")

#: Outcomes of a case: the classifier's (neuroavoid.campaign.cases) and ``error`` (the case raised).
STATUSES = ("pass", "infeasible", "unsafe", "unavoidable", "blocked", "physics", "fail", "error")


#: The most local worker processes a campaign starts (more is refused: each is a process of
#: about 115 MB, and the cores, not the processes, bound the rate).
MAX_WORKERS = max(64, 4 * (os.cpu_count() or 1))
#: The most cases one call runs, and the largest seed (SQLite's integer).
MAX_CASES = 10**7
MAX_SEED = 2**63 - 1


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign's cases are drawn from (see
    :func:`neuroavoid.campaign.cases.random_case`)."""

    scenario: str = "pa10-crossing"  # bundled crossing scenario or a .toml path
    shapes: str = "polytopes"  # or "curved" (spheres and capsules)
    speed: tuple[float, float] = (0.03, 0.1)  # obstacle speed range [m/s]
    #: A scenario file's TOML text, read where the spec is made: it travels to the workers
    #: with each case (a cluster's workers need not see this machine's files).
    text: str = field(default="", compare=False, repr=False)
    controller: str = "neuroavoid"  # or "mink" in its place (neuroavoid.campaign.peers)

    def __post_init__(self) -> None:
        from neuroavoid.campaign.cases import SHAPES

        if self.controller not in CONTROLLERS:
            raise ParameterError(
                f"unknown controller {self.controller!r}; choose one of {CONTROLLERS}"
            )

        if not self.text and Path(self.scenario).suffix and Path(self.scenario).is_file():
            source = Path(self.scenario).resolve()
            object.__setattr__(self, "scenario", str(source))
            object.__setattr__(self, "text", source.read_bytes().decode("utf-8"))

        if self.shapes not in SHAPES:
            raise ParameterError(f"unknown shapes {self.shapes!r}; choose one of {SHAPES}")
        lo, hi = self.speed
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
            raise ParameterError(
                f"speed range [{lo}, {hi}] m/s: give 0 < low <= high (default 0.03 0.1)"
            )

    def scenario_hash(self) -> str:
        from neuroavoid.sim.scenario import load_scenario

        if self.text:
            return hashlib.sha256(self.text.encode("utf-8")).hexdigest()[:16]
        source = load_scenario(self.scenario).source
        return hashlib.sha256(Path(source).read_bytes()).hexdigest()[:16]

    def controller_key(self) -> str:
        """What decides the controller's behaviour besides the scenario's text, as JSON text
        (stored with the campaign; :meth:`controller_digest` is its digest).
        For neuroavoid: its configuration as the base scenario resolves it (the code's
        defaults for every setting the file leaves out), so a default changed in the code
        changes the campaign's id and its rows never join those of the old one.  For mink:
        the same configuration and the installed versions of mink and its solver.  The peer
        loop reads only ``d1``, ``d2`` and the control period of it
        (:func:`neuroavoid.campaign.peers.mink_case`), but its cases move with all of it:
        the generator aims each obstacle at the arm's motion without obstacles, which this
        package's controller computes (:func:`neuroavoid.campaign.cases.random_case`), and
        another default can move that motion and so the obstacle (on the PA10, by 2.6 um
        median and 10 um at most over 1,000 seeds, when the IDNN's predicted start came in)."""
        from dataclasses import asdict

        from neuroavoid.campaign.cases import _load_base

        config = asdict(_load_base(self.scenario, self.text).controller)
        key: list = [sorted(config.items())]
        if self.controller == "mink":
            from importlib.metadata import PackageNotFoundError, version

            for package in ("mink", "daqp", "qpsolvers"):
                try:
                    key.append(version(package))
                except PackageNotFoundError:
                    key.append(None)
        return json.dumps(key, default=repr)

    def controller_digest(self) -> str:
        """The digest of :meth:`controller_key`."""
        return hashlib.sha256(self.controller_key().encode()).hexdigest()[:16]

    def campaign_id(self, digest: str | None = None) -> str:
        """The campaign's id: the scenario's text, the shapes and speeds, the package version,
        the case generator's version, the controller and its resolved configuration
        (:meth:`controller_digest`, or ``digest`` in its place: the id under another
        definition of the key, as ``scripts/adopt_mink_rows.py`` checks an earlier one)."""
        from neuroavoid.campaign.cases import GENERATOR
        from neuroavoid.version import __version__

        key = [self.scenario_hash(), self.shapes, list(self.speed), __version__, GENERATOR]
        key += [self.controller, digest if digest is not None else self.controller_digest()]
        return hashlib.sha256(json.dumps(key).encode()).hexdigest()[:12]

    def replay_command(self, seed: int) -> str:
        extra = f" --shapes {self.shapes}" if self.shapes != "polytopes" else ""
        if tuple(self.speed) != (0.03, 0.1):
            extra += f" --speed {self.speed[0]:g} {self.speed[1]:g}"
        if self.controller != "neuroavoid":
            extra += f" --controller {self.controller}"
        return f"neuroavoid case {self.scenario} --seed {seed}{extra} --out case-{seed}"


def spec_of(campaign_row: dict) -> CampaignSpec:
    return CampaignSpec(
        campaign_row["scenario"],
        campaign_row["shapes"],
        (campaign_row["speed_lo"], campaign_row["speed_hi"]),
        controller=campaign_row.get("controller") or "neuroavoid",
    )


def tested_cases(counts) -> int:
    """The cases that tested the controller: every status but ``error`` (a case that could not
    run tests nothing, so it is no trial of the rates' bounds)."""
    return sum(v for k, v in counts.items() if k != "error")


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a rate from ``k`` events in ``n`` trials (two-sided, 95 % by
    default): what "k failures in n cases" supports about the true rate."""
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def campaign_gate(fails: int, tested: int, upper: float, errors: int, limit: float | None):
    """``(exit code, text)`` a CI job can gate on: 1 when cases could not be tested (error
    rows), or when silent failures are above what ``limit`` allows (the largest 95 % upper
    bound on their rate; None: no silent failure at all), else 0."""
    if errors:
        return 1, f"FAILED, {errors} cases could not be tested (error rows)"
    if limit is None:
        if fails:
            return 1, f"FAILED, {fails} silent failures (--max-fail-rate R allows a rate)"
        return 0, "passed, no silent failure"
    verdict = "above" if not tested or upper > limit else "within"
    text = f"the 95 % upper bound {upper:.2e} is {verdict} --max-fail-rate {limit:g}"
    return (1, "FAILED, " + text) if verdict == "above" else (0, "passed, " + text)


def check_counts(cases: int, first_seed: int, workers: int) -> int:
    """Refuse counts a campaign cannot run (``workers`` is returned)."""
    if cases < 1:
        raise ParameterError(f"--cases must be >= 1, got {cases} (the number of seeds to run)")
    if first_seed < 0:
        raise ParameterError(f"--first-seed must be >= 0, got {first_seed} (seeds are 0 ...)")
    if cases > MAX_CASES:
        raise ParameterError(
            f"--cases {cases} is above the limit of {MAX_CASES:,} per call; run the campaign in "
            "parts with --first-seed (the rows of one campaign add up in its database)"
        )
    if first_seed + cases - 1 > MAX_SEED:
        raise ParameterError(
            f"--first-seed {first_seed} with --cases {cases} goes past the largest seed "
            f"{MAX_SEED} (a 64-bit SQLite integer); the largest --first-seed for --cases "
            f"{cases} is {MAX_SEED - cases + 1}"
        )
    if workers < 0 or workers > MAX_WORKERS:
        raise ParameterError(
            f"--workers must be between 0 and {MAX_WORKERS} (4 per core, at least 64), got "
            f"{workers}; the cores bound the rate, not the processes"
        )
    return workers
