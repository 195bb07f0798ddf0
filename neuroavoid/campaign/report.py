"""The report of a safety campaign: counts with confidence bounds, figures, the worst cases."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np

from neuroavoid.campaign.db import campaign_rows
from neuroavoid.campaign.spec import STATUSES, spec_of, tested_cases, wilson_interval
from neuroavoid.errors import NeuroavoidError

__all__ = ["write_report"]

COLOURS = {
    "pass": "C2",
    "infeasible": "C1",
    "unsafe": "C3",
    "unavoidable": "C7",
    "blocked": "C4",
    "physics": "C5",
    "fail": "k",
    "error": "C6",
}


def summary(rows: list[dict]) -> dict:
    """Counts by status and 95 % Wilson bounds for the silent-failure rate (``fail``: a contact
    the controller did not flag) and for the rate of any contact."""
    counts = Counter(r["status"] for r in rows)
    n = len(rows)
    tested = tested_cases(counts)  # error rows are no trials
    contact = tested - counts["pass"] - counts["physics"]
    fail_lo, fail_hi = wilson_interval(counts["fail"], tested)
    any_lo, any_hi = wilson_interval(contact, tested)
    walls = [r["wall_s"] for r in rows if r["wall_s"] is not None]
    return {
        "cases": n,
        "tested": tested,
        "counts": {s: counts[s] for s in STATUSES},
        "silent_failure_rate_95": [fail_lo, fail_hi],
        "contact_cases": contact,
        "contact_rate_95": [any_lo, any_hi],
        "mean_case_wall_s": float(np.mean(walls)) if walls else None,
    }


def _drawn(row: dict) -> float:
    """Where a case is drawn [m]: its links' min clearance, at most 0 for a case with a
    contact (one of the fixed base alone leaves the links clear: drawn at 0, not among the
    passes)."""
    contact = row["status"] not in ("pass", "physics", "error") or bool(row.get("contact_steps"))
    return min(row["min_clearance_m"], 0.0) if contact else row["min_clearance_m"]


def _figure(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    statuses = [s for s in STATUSES if any(r["status"] == s for r in rows)]
    clear = {
        s: [_drawn(r) * 1e3 for r in rows if r["status"] == s and r["min_clearance_m"] is not None]
        for s in statuses
    }
    values = [v for vs in clear.values() for v in vs]
    bins = np.linspace(min(values, default=0), max(values, default=1), 40)
    axes[0].hist(
        [clear[s] for s in statuses],
        bins=bins,
        stacked=True,
        color=[COLOURS[s] for s in statuses],
        label=statuses,
    )
    axes[0].axvline(0, color="r", lw=0.8)
    axes[0].set_xlabel("min clearance of the case [mm] (<= 0: contact; the base's alone at 0)")
    axes[0].set_ylabel("cases")
    axes[0].legend(fontsize=7)
    for ax, key, label, scale in (
        (axes[1], "speed_mps", "obstacle speed [m/s]", 1.0),
        (axes[2], "size_m", "obstacle size (radius) [mm]", 1e3),
    ):
        for s in statuses:
            pts = [
                (r[key] * scale, _drawn(r) * 1e3)
                for r in rows
                if r["status"] == s and r[key] is not None and r["min_clearance_m"] is not None
            ]
            if pts:
                x, y = np.array(pts).T
                ax.scatter(
                    x,
                    y,
                    s=4 if s == "pass" else 14,
                    c=COLOURS[s],
                    label=s,
                    alpha=0.5 if s == "pass" else 0.9,
                )
        ax.axhline(0, color="r", lw=0.8)
        ax.set_xlabel(label)
        ax.set_ylabel("min clearance [mm]")
    axes[1].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


#: The files a campaign report writes into its folder.
REPORT_FILES = ("report.md", "report.json", "campaign.png")


def _configuration(info: dict) -> list[str]:
    """The report's lines on the controller's configuration the campaign stored (none for a
    database written before it was stored)."""
    if not info.get("controller_config"):
        return []
    return [
        f"Controller `{info.get('controller') or 'neuroavoid'}`, configuration digest "
        f"{info['controller_digest']}, case generator {info.get('generator')}; its settings "
        "as resolved (the digest's text):",
        "",
        f"    {info['controller_config']}",
        "",
    ]


def _tally(rows: list[dict], key: str) -> str:
    """How many rows record each value of ``key`` (``code`` or ``host``), most first; rows of
    a database older than the column record none."""
    counts = Counter(r.get(key) for r in rows)
    found = [f"`{value}` ({k})" for value, k in counts.most_common() if value is not None]
    if None in counts:
        found.append(f"not recorded ({counts[None]})")
    return ", ".join(found)


def write_report(
    db: str | Path, out: str | Path, campaign: str | None = None, force: bool = False
) -> Path:
    """Write ``report.md``, ``report.json`` and ``campaign.png`` for a campaign into ``out``;
    returns the Markdown file's path.  Existing files of those names are refused unless
    ``force`` (a folder may hold a user's own report.md)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise NeuroavoidError(f"report folder {str(out)!r} is a file; give a folder")
    existing = [name for name in REPORT_FILES if (out / name).exists()]
    if existing and not force:
        raise NeuroavoidError(
            f"report folder {str(out)!r} already holds {existing}; give another folder, or "
            "--force to replace them"
        )
    info, rows = campaign_rows(db, campaign)
    spec = spec_of(info)
    out.mkdir(parents=True, exist_ok=True)
    s = summary(rows)
    n = s["cases"]
    title = (
        f"campaign {info['id']}: {info['scenario']}, {info['shapes']}, speeds "
        f"{info['speed_lo']:g}-{info['speed_hi']:g} m/s, {n} cases"
    )
    if rows:
        _figure(rows, out / "campaign.png", title)
    lo, hi = s["silent_failure_rate_95"]
    lines = [
        f"# Safety campaign {info['id']}",
        "",
        f"Scenario `{info['scenario']}` (file hash {info['scenario_hash']}), obstacle shapes "
        f"`{info['shapes']}`, speeds {info['speed_lo']:g}-{info['speed_hi']:g} m/s, neuroavoid "
        f"{info['version']}; {n} cases (seeds {rows[0]['seed'] if rows else '-'}-"
        f"{rows[-1]['seed'] if rows else '-'}).",
        "",
        *_configuration(info),
        "| status | cases | share |",
        "|---|---|---|",
    ]
    for status, k in s["counts"].items():
        lines.append(f"| {status} | {k} | {k / n:.2%} |" if n else f"| {status} | 0 | - |")
    k_fail, tested = s["counts"]["fail"], s["tested"]
    errors = f" ({n - tested} error cases tested nothing and are not counted)" if n > tested else ""
    lines += [
        "",
        f"Silent failures (a contact the controller did not flag within the window): {k_fail} "
        f"in {tested} tested cases{errors}. 95 % Wilson interval for the true rate: "
        f"[{lo:.2e}, {hi:.2e}]; {k_fail} in {tested} supports a rate of at most {hi:.2e} at 95 % "
        "confidence."
        if tested
        else f"No case tested the controller{errors}: there is no bound on the failure rate.",
        f"Any contact (flagged or not): 95 % interval [{s['contact_rate_95'][0]:.2e}, "
        f"{s['contact_rate_95'][1]:.2e}].",
    ]
    if s["mean_case_wall_s"] is not None:
        lines.append(f"Mean wall time of a case in its worker: {s['mean_case_wall_s']:.2f} s.")
    if rows:
        lines.append(
            f"Rows computed by code {_tally(rows, 'code')}; on {_tally(rows, 'host')} "
            "(`campaign/provenance.py`)."
        )
    lines += ["", "![campaign](campaign.png)", "", "## Worst cases", ""]
    bad = [r for r in rows if r["status"] in ("fail", "error")]
    contact = sorted(
        (
            r
            for r in rows
            if r["status"] not in ("pass", "fail", "error") and r["min_clearance_m"] is not None
        ),
        key=lambda r: r["min_clearance_m"],
    )
    closest = sorted(
        (r for r in rows if r["status"] == "pass" and r["min_clearance_m"] is not None),
        key=lambda r: r["min_clearance_m"],
    )
    worst = bad + contact[:10] + closest[:5]
    if not worst:
        lines.append("(none)")
    lines += [
        "| seed | status | min clearance [mm] | first contact | reason | replay (with video) |",
        "|---|---|---|---|---|---|",
    ]
    for r in worst:
        first = (
            f"{r['first_contact_link']} at {r['first_contact_t']:.3f} s"
            if r["first_contact_t"] is not None
            else "-"
        )
        clear = f"{r['min_clearance_m'] * 1e3:.1f}" if r["min_clearance_m"] is not None else "-"
        reason = (r["reason"] or "").replace("|", "/")[:160]
        lines.append(
            f"| {r['seed']} | {r['status']} | {clear} | {first} | {reason} | "
            f"`{spec.replay_command(r['seed'])}` |"
        )
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    (out / "report.json").write_text(json.dumps({"campaign": info, **s}, indent=2) + "\n")
    return path


def compare_campaigns(db) -> str:
    """Every campaign of ``db`` side by side (a markdown table): its controller, the cases it
    tested, the rate of cases with any contact and of silent failures (95 % Wilson intervals),
    the median over cases of the largest hand error, the largest command step and the median
    controller cost per tick; and how many seeds all the campaigns share."""
    from neuroavoid.campaign.db import open_existing
    from neuroavoid.campaign.dbfile import guarded

    con = open_existing(db)
    try:
        with guarded(db):
            ids = [r[0] for r in con.execute("SELECT id FROM campaigns ORDER BY created, id")]
    finally:
        con.close()
    lines = [
        "| campaign | controller | scenario | tested | any contact (95 %) | silent failures "
        "(95 %) | hand error, median of max [mm] | command step, max [rad/s] | tick p50, "
        "median [us] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    seeds = None
    for cid in ids:
        info, rows = campaign_rows(db, cid)
        s = summary(rows)
        tested = [r for r in rows if r["status"] != "error"]
        seeds = (
            {r["seed"] for r in tested} if seeds is None else seeds & {r["seed"] for r in tested}
        )

        def med(key, scale=1.0, rows=tested):
            vals = [r.get(key) for r in rows if r.get(key) is not None]
            return f"{np.median(vals) * scale:.3g}" if vals else "-"

        steps = [float(r["max_command_step_radps"]) for r in tested
                 if r.get("max_command_step_radps") is not None]  # fmt: skip
        step = f"{max(steps):.3g}" if steps and len(steps) == len(tested) else "-"
        lo, hi = s["contact_rate_95"]
        flo, fhi = s["silent_failure_rate_95"]
        contact = f"{s['contact_cases']} [{lo:.3f}, {hi:.3f}]"
        silent = f"{s['counts']['fail']} [{flo:.3f}, {fhi:.3f}]"
        lines.append(
            f"| {cid} | {info.get('controller') or 'neuroavoid'} | "
            f"{Path(info['scenario']).stem} ({info['shapes']}) | {s['tested']} | {contact} | "
            f"{silent} | {med('max_position_error_m', 1e3)} | {step} | {med('tick_p50_us')} |"
        )
    lines.append(f"\nseeds tested by every campaign: {len(seeds or ())}")
    return "\n".join(lines)
