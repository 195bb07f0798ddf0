"""Safety campaigns: many seeded random cases of a scenario, in parallel, results in SQLite.

A campaign is a base crossing scenario (bundled or a user's TOML), the obstacle shapes and the
speed range of :func:`neuroavoid.campaign.cases.random_case`, and the package version; its id is a
hash
of these and of the scenario file's text, so two different campaigns never share rows and a
rerun of the same one skips the seeds already in the database (one row per seed: the primary
key is (campaign, seed) and rows are inserted with ``INSERT OR IGNORE``).

Each case is deterministic from its seed and runs in a worker: local worker processes by
default (``concurrent.futures``, one per core, nothing to start by hand), or the workers of a
Dask distributed cluster given by its address.  Dask rather than Ray: it is a pure-Python
install from the package index (Ray is a ~100 MB native wheel with its own object store and
dashboard), its ``LocalCluster`` runs the same client code in the tests, and a worker that dies
has its running tasks rescheduled on the others.  Rows are written by the submitting process
as cases finish, one transaction each, so Ctrl-C (or a crash) loses only the cases running.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import json
import math
import multiprocessing
import os
import signal
import sys
import time
import traceback
from collections import Counter
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from neuroavoid.campaign.db import (
    CASE_COLUMNS,
    campaign_rows,
    connect,
    export_csv,
    insert,
    register,
)
from neuroavoid.campaign.dbfile import guarded
from neuroavoid.campaign.provenance import check_row_code, check_same_code, code_digest, host
from neuroavoid.campaign.spec import (
    MAX_CASES,
    MAX_SEED,
    MAX_WORKERS,
    STATUSES,
    CampaignSpec,
    check_counts,
    spec_of,
    wilson_interval,
)
from neuroavoid.errors import NeuroavoidError

__all__ = [
    "CampaignSpec",
    "CampaignResult",
    "run_campaign",
    "run_one",
    "campaign_rows",
    "wilson_interval",
    "export_csv",
    "spec_of",
    "connect",
    "STATUSES",
    "CASE_COLUMNS",
    "MAX_CASES",
    "MAX_SEED",
    "MAX_WORKERS",
]


def _shape_of(ob) -> tuple[str, float]:
    """The obstacle's kind and size [m]: radius of its vertex hull about the centroid, or the
    primitive's radius."""
    if ob.shape == "hull":
        v = np.asarray(ob.vertices)
        return f"hull{len(v)}", float(np.linalg.norm(v - v.mean(axis=0), axis=1).max())
    return ob.shape, float(ob.size[0])


def run_one(spec: CampaignSpec, seed: int) -> dict[str, Any]:
    """Run case ``seed`` of the campaign and return its row (a case that raises is a row with
    status ``error`` and the message)."""
    from neuroavoid.campaign.cases import case_params, classify, random_case
    from neuroavoid.sim.runner import run
    from neuroavoid.version import __version__

    start = time.perf_counter()
    row: dict[str, Any] = {"seed": seed, "version": __version__, "code": code_digest(),
                           "host": host()}  # fmt: skip
    try:
        scenario = random_case(seed, spec.scenario, spec.shapes, spec.speed, spec.text)
        ob = scenario.obstacles[0]
        shape, size = _shape_of(ob)
        speed = float(np.linalg.norm(ob.velocity))
        row.update(shape=shape, size_m=size, speed_mps=speed)
        row["params"] = case_params(scenario)
        if spec.controller == "mink":
            from neuroavoid.campaign.peers import mink_case

            row.update(mink_case(scenario))
            row["wall_s"] = time.perf_counter() - start
            return row
        res = run(scenario)
        if res.interrupted:
            raise KeyboardInterrupt  # an interrupted run is not a result
        case = classify(res, seed)
        m, log = res.metrics, res.log
        row.update(
            status=case.outcome,
            reason=case.reason,
            min_clearance_m=case.min_clearance_m,
            min_clearance_per_link=json.dumps(m["min_clearance_m"]),
            max_position_error_m=m["max_position_error_m"],
            infeasible_ticks=m["infeasible_ticks"],
            unsafe_ticks=m["unsafe_ticks"],
            lagging_ticks=m["lagging_ticks"],
            contact_steps=m["contact_steps"],
            max_command_step_radps=m["max_joint_velocity_step_radps"],
            tick_p50_us=m["controller_tick_us"]["p50"],
            # the hand's error while (8) had no solution, and the longest time back within
            # 1 mm after such a stretch (None: never back)
            infeasible_position_error_m=m["infeasible_position_error_m"],
            recovery_time_s=m["recovery_time_s"],
        )
        row.update(_first_contact(res, log))
    except NeuroavoidError as exc:
        row.update(status="error", reason=str(exc))
    except Exception as exc:  # a bug: recorded, and the campaign goes on
        row.update(
            status="error",
            reason=f"{type(exc).__name__}: {exc}; "
            + traceback.format_exc(limit=-2).replace("\n", " | "),
        )
    row["wall_s"] = time.perf_counter() - start
    return row


def _first_contact(res, log) -> dict[str, Any]:
    """Time, link (or base geom) and obstacle of the first contact, if any."""
    link_hit = (log["clearance"].min(axis=(1, 2)) < 0) | (log["swept_steps"] > 0)
    any_hit = link_hit | (log["contacts"] > 0)
    if not any_hit.any():
        return {}
    k = int(np.argmax(any_hit))
    if link_hit[k]:
        touching = log["clearance"][k].min(axis=1) < 0
        link = ",".join(res.link_names[i] for i in np.flatnonzero(touching)) or "(swept)"
        obstacles = np.flatnonzero(log["clearance"][k].min(axis=0) < 0)
        obstacle = ",".join(res.obstacle_names[j] for j in obstacles) or res.obstacle_names[0]
    else:
        sim = res.simulation
        geom = int(log["contact_geom"][k])
        link = sim.model.geom(geom).name if sim is not None and geom >= 0 else "(base)"
        obstacle = res.obstacle_names[0]
    return {
        "first_contact_t": float(log["t"][k]),
        "first_contact_link": link,
        "first_contact_obstacle": obstacle,
    }


@dataclass
class CampaignResult:
    campaign: str
    cases: int  # asked for
    done: int  # rows now in the database for the asked seeds
    ran: int  # run by this call (the others were already there)
    wall_s: float
    interrupted: bool
    counts: dict[str, int]

    @property
    def rate(self) -> float:
        return self.ran / self.wall_s if self.wall_s > 0 else float("nan")


#: Cases in flight per worker: more are submitted only as rows are written, so a campaign of
#: millions of seeds starts at once and holds a bounded number of futures.
IN_FLIGHT_PER_WORKER = 4
#: prctl's option that sends a signal to this process when its parent dies (Linux).
_PR_SET_PDEATHSIG = 1


def _worker_init(parent: int) -> None:
    """Each local worker ignores Ctrl-C (the submitting process handles it) and dies with the
    submitting process ``parent`` (Linux: PR_SET_PDEATHSIG), so a killed campaign leaves no
    worker behind holding the caller's pipes.  SIGKILL, not SIGTERM: a worker forked from the
    command line inherits its SIGTERM handler (SIGTERM like Ctrl-C), so SIGTERM only stopped
    the case it ran, and the worker then waited on the dead campaign's pipe for ever."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform != "linux":
        return
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # no prctl (another libc): the check below still holds
        pass
    if os.getppid() != parent:  # the campaign died before prctl took effect
        os._exit(1)


class _Progress:
    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.done, self.enabled = total, 0, enabled
        self.start = time.perf_counter()

    def step(self, status: str) -> None:
        self.done += 1
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        eta_text = time.strftime("%H:%M:%S", time.gmtime(eta)) if math.isfinite(eta) else "?"
        sys.stderr.write(
            f"\r{self.done}/{self.total} cases  {rate:.2f} cases/s  ETA {eta_text}  "
            f"last: {status:<11}"
        )
        sys.stderr.flush()
        if self.done == self.total:
            sys.stderr.write("\n")


@contextlib.contextmanager
def _executor(workers: int, cluster: Any) -> Iterator[tuple[Any, Any]]:
    """(submit, wait for one finished future of a set) for local processes, a Dask cluster, or
    in-process (0)."""
    if cluster is not None:
        try:
            from distributed import Client
            from distributed import wait as dask_wait
        except ImportError as exc:
            raise NeuroavoidError(
                "--cluster needs Dask distributed: pip install 'neuroavoid[cluster]'"
            ) from exc
        try:
            client = Client(cluster, timeout="20s")
        except OSError as exc:
            raise NeuroavoidError(f"cannot reach the Dask scheduler at {cluster!r}: {exc}") from exc
        try:
            yield (
                lambda fn, *a: client.submit(fn, *a, pure=False),
                lambda fs: next(iter(dask_wait(list(fs), return_when="FIRST_COMPLETED").done)),
            )
        finally:
            client.close()
        return
    if workers == 0:
        yield (_Inline, lambda fs: next(iter(fs)))
        return
    # fork (Linux): the workers start with the package imported and the base scenario's
    # nominal motion computed (run_campaign warms it here); elsewhere each worker warms up.
    ctx = multiprocessing.get_context("fork" if sys.platform == "linux" else "spawn")
    pool = concurrent.futures.ProcessPoolExecutor(
        workers, mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(),)
    )
    try:
        yield pool.submit, _first_done
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _first_done(futures: set[Any]) -> Any:
    """One finished future of ``futures`` (local process pool)."""
    done, _ = concurrent.futures.wait(futures, return_when=concurrent.futures.FIRST_COMPLETED)
    return next(iter(done))


class _Inline:
    """A finished 'future' of a case run in this process (workers = 0: the one-process
    baseline and a debugger-friendly path)."""

    def __init__(self, fn, *args) -> None:
        self.fn, self.args = fn, args

    def result(self):
        return self.fn(*self.args)

    def cancel(self) -> bool:
        return True


def run_campaign(
    spec: CampaignSpec,
    cases: int,
    db: str | Path,
    workers: int | None = None,
    cluster: Any = None,
    first_seed: int = 0,
    progress: bool = False,
) -> CampaignResult:
    """Run seeds ``first_seed .. first_seed + cases - 1`` of ``spec`` that ``db`` does not hold
    yet, writing each row as it finishes.  ``workers``: local processes (default: the number of
    cores; 0 runs in this process); ``cluster``: a Dask scheduler address or ``Cluster``
    object instead.  Ctrl-C stops, keeping every finished case (``interrupted`` is set).
    Everything is checked before the database is opened: a refusal writes nothing."""
    from neuroavoid.campaign.cases import check_base_scenario

    if workers is None:
        workers = os.cpu_count() or 1
    workers = check_counts(cases, first_seed, workers)
    check_base_scenario(spec.scenario, spec.text)
    with guarded(db):
        return _run(spec, cases, db, workers, cluster, first_seed, progress)


def _run(
    spec: CampaignSpec,
    cases: int,
    db: str | Path,
    workers: int,
    cluster: Any,
    first_seed: int,
    progress: bool,
) -> CampaignResult:
    """:func:`run_campaign` once its arguments are checked."""
    con = connect(db)
    cid, digest = spec.campaign_id(), spec.scenario_hash()
    register(con, spec, cid)
    seeds = range(first_seed, first_seed + cases)
    last = seeds[-1]  # the bounds in SQL: first_seed + cases may pass SQLite's integer
    have = {  # an error row is no result: its case runs again
        s
        for (s,) in con.execute(
            "SELECT seed FROM cases WHERE campaign = ? AND seed BETWEEN ? AND ?"
            " AND status != 'error'",
            (cid, first_seed, last),
        )
    }
    code = code_digest()
    if len(seeds) > len(have):  # rows to add: the stored ones must be this code's cases
        from neuroavoid.campaign.cases import check_same_cases

        check_same_code(con, cid, db, code)
        check_same_cases(con, spec, cid, db)
    todo = (s for s in seeds if s not in have)  # lazily: a million seeds start at once
    bar = _Progress(len(seeds) - len(have), progress and len(seeds) > len(have))
    start, ran, interrupted = time.perf_counter(), 0, False
    if len(seeds) > len(have) and cluster is None:
        from neuroavoid.campaign.cases import _nominal_motion

        _nominal_motion(spec.scenario, spec.text)  # once here: forked workers inherit it
    window = max(1, workers) * IN_FLIGHT_PER_WORKER if cluster is None else 256
    with _executor(workers, cluster) as (submit, wait_one):
        pending: set[Any] = set()
        try:
            while True:
                while len(pending) < window:
                    seed = next(todo, None)
                    if seed is None:
                        break
                    pending.add(submit(run_one, spec, seed))
                if not pending:
                    break
                future = wait_one(pending)
                pending.discard(future)  # released once its row is written
                row = future.result()
                del future
                check_row_code(row, cid, code)
                ran += insert(con, cid, row, digest)
                bar.step(row["status"])
        except KeyboardInterrupt:
            interrupted = True
            for future in pending:
                future.cancel()
            if progress:
                sys.stderr.write(f"\ninterrupted: {ran} cases of this call kept\n")
    wall = time.perf_counter() - start
    counts = Counter(
        status
        for (status,) in con.execute(
            "SELECT status FROM cases WHERE campaign = ? AND seed BETWEEN ? AND ?",
            (cid, first_seed, last),
        )
    )
    con.close()
    return CampaignResult(cid, cases, sum(counts.values()), ran, wall, interrupted, dict(counts))


def as_dict(result: CampaignResult) -> dict[str, Any]:
    return {**asdict(result), "rate_cases_per_s": result.rate}
