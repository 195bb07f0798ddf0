"""The paper's figures 2-7 from a run's log (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["FIGURES", "draw_figures", "draw_comparison"]

FIGURES = (
    "fig2_paths.png",
    "fig3_joint_velocities.png",
    "fig4_min_distance.png",
    "fig5_velocity_error.png",
    "fig6_position_error.png",
    "fig7_objective.png",
)


def fixed_margins(fig) -> None:
    """Margins in inches: room for the tick labels and label on the left, the x label below
    and the title above."""
    w, h = fig.get_size_inches()
    left, right, bottom, top = 1.1, 0.15, 0.5, 0.35  # [in]
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h)


#: The longest axes title the fixed margins hold on a 7 in figure (a longer one, e.g. of a
#: campaign case's scenario name, gets the cropped layout, which fits it).
FIXED_TITLE_CHARS = 64


def _save(fig, path: Path, fixed: bool = True) -> None:
    """Write ``fig`` to ``path`` (atomically).  ``fixed``: margins set in inches (one draw),
    unless a title is too long for them; else cropped to the drawn content
    (``bbox_inches="tight"`` draws twice; the 3-D figure's projection leaves uneven white
    space)."""
    tmp = path.with_suffix(".tmp.png")
    if fixed and all(len(ax.get_title()) <= FIXED_TITLE_CHARS for ax in fig.axes):
        fixed_margins(fig)
        fig.savefig(tmp, dpi=110)
    else:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)


#: Fig. 4 draws a panel per link up to this many; an arm of more pieces (one per collision
#: geom) gets the pieces that came nearest an obstacle and one panel with the others' minimum.
MAX_PANELS = 8


def _panels(seg, names) -> list[tuple[str, list[int]]]:
    """(label, link columns) per panel of Fig. 4."""
    n = len(names)
    if n <= MAX_PANELS:
        return [(names[i], [i]) for i in range(n)]
    order = [int(i) for i in np.argsort(np.min(seg, axis=0, initial=np.inf), kind="stable")]
    near = sorted(order[: MAX_PANELS - 1])
    rest = sorted(order[MAX_PANELS - 1 :])
    return [(names[i], [i]) for i in near] + [(f"{len(rest)} others", rest)]


def draw_figures(result, out_dir: Path) -> list[Path]:
    """Write Figs. 2-7 of the paper for one run into ``out_dir``; returns the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    log, cfg = result.log, result.scenario.controller
    t = log["t"]
    title = f"{result.scenario.name} / {cfg.method}"
    paths = [out_dir / name for name in FIGURES]

    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*log["r_des"].T, "k--", lw=1, label="desired end-effector path")
    ax.plot(*log["r"].T, "C0", lw=1.5, label="end effector")
    for j, name in enumerate(result.obstacle_names):
        ax.plot(*log["obstacle_pos"][:, j].T, "C3", lw=1.5, label=f"obstacle {name} (body origin)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"Fig. 2  paths  ({title})")
    ax.legend(fontsize=7)
    _save(fig, paths[0], fixed=False)

    fig, ax = plt.subplots(figsize=(7, 4))
    for i in range(log["qdot_cmd"].shape[1]):
        ax.plot(t, log["qdot_cmd"][:, i], lw=1, label=f"joint {i + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("joint velocity command [rad/s]")
    ax.set_title(f"Fig. 3  joint velocities  ({title})")
    ax.legend(fontsize=7, ncol=4)
    _save(fig, paths[1])

    # no obstacles: no distance to draw (inf); culled pairs are NaN in the GPNN's column
    seg = np.fmin.reduce(log["segment_distance"], axis=2, initial=np.inf)
    gpnn_all = np.fmin.reduce(log["gpnn_distance"], axis=2, initial=np.inf)
    panels = _panels(seg, result.link_names)
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 2.2 * len(panels)), sharex=True)
    for i, (ax, (name, cols)) in enumerate(zip(np.atleast_1d(axes), panels, strict=True)):
        ax.plot(t, seg[:, cols].min(axis=1), "C0", label="ground truth (mj_geomDistance + radius)")
        if np.isfinite(log["gpnn_distance"]).any():
            gpnn = gpnn_all[:, cols].min(axis=1)
            ax.plot(t, np.where(np.isfinite(gpnn), gpnn, np.nan), "C1--", lw=1, label="GPNN")
        ax.axhline(cfg.d1, color="r", lw=0.8, ls=":", label="d1")
        ax.axhline(cfg.d2, color="g", lw=0.8, ls=":", label="d2")
        ax.set_ylabel(f"{name} [m]")
        if i == 0:
            ax.set_title(f"Fig. 4  minimum link-obstacle distance  ({title})")
            ax.legend(fontsize=7)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    _save(fig, paths[2])

    for path, key_des, key, label, num in (
        (paths[3], "rdot_des", "rdot", "end-effector velocity error [m/s]", 5),
        (paths[4], "r_des", "r", "end-effector position error [m]", 6),
    ):
        fig, ax = plt.subplots(figsize=(7, 3.5))
        err = log[key_des] - log[key]
        for c, axis in enumerate("xyz"):
            ax.plot(t, err[:, c], lw=1, label=axis)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(label)
        ax.set_title(f"Fig. {num}  {label.split(' [')[0]}  ({title})")
        ax.legend(fontsize=7)
        _save(fig, path)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, log["objective"], "C0")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("1/2 |qdot|^2 [rad^2/s^2]")
    ax.set_title(f"Fig. 7  objective  ({title})")
    _save(fig, paths[5])
    return paths


def draw_comparison(results: dict, out_dir: Path) -> list[Path]:
    """Fig. 4 and Fig. 7 with every method overlaid (the paper's with/without avoidance)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    first = next(iter(results.values()))
    cfg = first.scenario.controller
    segs = {m: np.fmin.reduce(r.log["segment_distance"], axis=2, initial=np.inf)
            for m, r in results.items()}  # fmt: skip
    panels = _panels(np.minimum.reduce(list(segs.values())), first.link_names)
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 2.2 * len(panels)), sharex=True)
    for method, res in results.items():
        for ax, (_, cols) in zip(np.atleast_1d(axes), panels, strict=True):
            ax.plot(res.log["t"], segs[method][:, cols].min(axis=1), lw=1.2, label=method)
    for i, (ax, (name, _)) in enumerate(zip(np.atleast_1d(axes), panels, strict=True)):
        ax.axhline(cfg.d1, color="r", lw=0.8, ls=":", label="d1" if i == 0 else None)
        ax.axhline(cfg.d2, color="g", lw=0.8, ls=":", label="d2" if i == 0 else None)
        ax.set_ylabel(f"{name} [m]")
    np.atleast_1d(axes)[0].set_title(
        f"Fig. 4  minimum distance, methods compared ({first.scenario.name})"
    )
    np.atleast_1d(axes)[0].legend(fontsize=7)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    p4 = out_dir / "fig4_compare.png"
    _save(fig, p4)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for method, res in results.items():
        ax.plot(res.log["t"], res.log["objective"], lw=1.2, label=method)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("1/2 |qdot|^2 [rad^2/s^2]")
    ax.set_title(f"Fig. 7  objective, methods compared ({first.scenario.name})")
    ax.legend(fontsize=7)
    p7 = out_dir / "fig7_compare.png"
    _save(fig, p7)
    return [p4, p7]
