"""What ``neuroavoid run`` prints when a run ends: its metrics, one line per kind."""

from __future__ import annotations

from pathlib import Path


def _mm(value: float | None) -> str:
    return "-" if value is None else f"{value * 1e3:.1f}"


def _summary(metrics: dict, out: Path, video: bool = True) -> None:
    dist = ", ".join(f"{k} {_mm(v)}" for k, v in metrics["min_distance_m"].items())
    clear = ", ".join(f"{k} {_mm(v)}" for k, v in metrics["min_clearance_m"].items())
    tick = metrics["controller_tick_us"]
    print(f"scenario            {metrics['scenario']}  (method {metrics['method']})")
    print(f"simulated           {metrics['duration_s']:.3f} s in {metrics['wall_time_s']:.1f} s")
    print(f"min distance [mm]   {dist}")
    print(f"min clearance [mm]  {clear}")
    print(f"contact steps       {metrics['contact_steps']}")
    if metrics.get("self_pairs"):
        print(
            f"self distance [mm]  min {_mm(metrics['min_self_distance_m'])}, "
            f"{metrics['self_contact_steps']} self-contact ticks"
        )
    if metrics.get("self_narrowed"):
        pairs = ", ".join("-".join(p) for p in metrics["self_narrowed"])
        print(f"self band narrowed  {pairs} (inside self_d2 at the start)")
    print(
        f"position error      max {metrics['max_position_error_m'] * 1e3:.3f} mm, "
        f"rms {metrics['rms_position_error_m'] * 1e3:.3f} mm"
    )
    print(f"velocity error      max {metrics['max_velocity_error_mps'] * 1e3:.3f} mm/s")
    print(f"max command step    {metrics['max_joint_velocity_step_radps']:.4f} rad/s per tick")
    print(
        f"GPNN distance error max {metrics['max_gpnn_distance_error_m'] * 1e3:.4f} mm; "
        f"certified distance: over by {metrics['max_certified_distance_excess_m'] * 1e3:.1e}"
        f" mm, under by {metrics['max_certified_distance_deficit_m'] * 1e3:.3f} mm at worst"
    )
    print(f"infeasible ticks    {metrics['infeasible_ticks']}  (unsafe {metrics['unsafe_ticks']})")
    if metrics["infeasible_ticks"] or metrics["unsafe_ticks"]:
        back = metrics["recovery_time_s"]
        back_text = "never back" if back is None else f"back within 1 mm {back:.3f} s after"
        print(f"  task meanwhile    hand error up to "
              f"{metrics['infeasible_position_error_m'] * 1e3:.2f} mm; {back_text}")  # fmt: skip
    print(
        f"lagging ticks       {metrics['lagging_ticks']}  (network farther than idnn_tol "
        f"from the exact QP: exact sent; worst {metrics['max_idnn_error_radps']:.1e} rad/s)"
    )
    print(f"blocked ticks       {metrics['blocked_ticks']}  (arm not following the command)")
    if metrics.get("excluded_geoms"):
        print(
            f"excluded geoms      {', '.join(metrics['excluded_geoms'])}: left out of the link "
            "capsules (not avoided; contacts with them still count)"
        )
    if metrics.get("filtered_contact_geoms"):
        print(
            f"filtered geoms      {', '.join(metrics['filtered_contact_geoms'])}: MuJoCo's "
            "contype/conaffinity create no contact with the obstacles (penetration counted)"
        )
    if metrics.get("physics_error"):
        print(f"STOPPED             {metrics['physics_error']}")
    print(
        f"controller tick     p50 {tick['p50']:.0f} us, p99 {tick['p99']:.0f} us, max "
        f"{tick['max']:.0f} us (the first tick runs the networks to equilibrium), mean "
        f"{tick['mean']:.0f} us;  real-time factor {metrics['real_time_factor']:.2f} "
        f"({metrics.get('loop', 'compiled')} tick)"
    )
    files = "metrics.json, log.npz, figures/" + (", video.mp4" if video else "")
    print(f"outputs             {out}/ ({files})")
