"""How long the GPNN takes to settle (network time in eps) against a link's tilt from a
coordinate axis and an obstacle's shape quality, with the error against an exact solver.

    python scripts/gpnn_convergence.py [--out out/gpnn_convergence.png] [--max-steps 200000]

Cases (converged mode, tol 1e-10 m on the KKT residual, from a cold start):
- a 0.4 m link tilted by 0 .. 0.1 rad from the z axis, 0.1 m beside a 0.2 m cube;
- a tetrahedron flattened to shape quality 6V / l^3 from 1e-1 to 1e-4 (a sliver), with the link
  above its middle.
The exact distance comes from quadprog on problem (1) in the variables (x, t):
min |x - (a + t (b - a))|^2 / 2 s.t. A x <= e, 0 <= t <= 1.  Prints a table and draws both
curves.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import quadprog  # noqa: E402

from neuroavoid.geometry.polytope import Polytope, pad_polytopes, pad_vertices  # noqa: E402
from neuroavoid.reference.gpnn import GPNN  # noqa: E402


def exact_distance(poly: Polytope, a, b) -> float:
    """Segment-polytope distance by quadprog (a tiny ridge on t keeps the QP strictly convex;
    its effect on the distance is below 1e-9 m here)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    P = np.zeros((4, 4))
    P[:3, :3] = np.eye(3)
    P[:3, 3] = P[3, :3] = -d
    P[3, 3] = d @ d + 1e-12
    q = np.concatenate([a, [-(a @ d)]])
    C = np.vstack([np.hstack([-poly.A, np.zeros((poly.n_facets, 1))]), [[0, 0, 0, 1]],
                   [[0, 0, 0, -1]]]).T  # fmt: skip
    lower = np.concatenate([-poly.e, [0.0, -1.0]])
    sol = quadprog.solve_qp(P + 1e-12 * np.eye(4), q, C, lower)[0]
    x, t = sol[:3], sol[3]
    return float(np.linalg.norm(x - (a + t * d)))


def settle(poly: Polytope, a, b, max_steps: int) -> tuple[float, float, float, bool]:
    """(network time until the KKT residual is <= 1e-10 m [eps], network time until the
    distance is within 1e-6 m of the exact one [eps], final |distance - exact| [m], settled)
    from a cold start, in chunks of 50 Euler steps."""
    A, e = pad_polytopes([poly])
    net = GPNN(1, A.shape[1])
    net.set_problem(A, e, np.array([[a, b]], dtype=float), vertices=pad_vertices([poly]))
    exact = exact_distance(poly, a, b)
    h = float(net._h_over_eps[0])
    accurate_at = settled_at = None
    steps = 0
    while steps <= max_steps:
        out = net.output()
        if accurate_at is None and abs(out.distance[0] - exact) <= 1e-6:
            accurate_at = steps * h
        if out.residual[0] <= 1e-10:
            settled_at = steps * h
            break
        net.converge(tol=1e-10, max_steps=50, chunk=50)
        steps += 50
    error = abs(float(net.output().distance[0]) - exact)
    nan = float("nan")
    return (
        settled_at if settled_at is not None else steps * h,
        accurate_at if accurate_at is not None else nan,
        error,
        settled_at is not None,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/gpnn_convergence.png")
    parser.add_argument("--max-steps", type=int, default=200_000)
    args = parser.parse_args()
    cube = Polytope.box([0.1, 0.1, 0.1])
    tilts = [0.0, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 3e-3, 1e-2, 1e-1]
    head = f"{'settle [eps]':>13} {'1e-6 m [eps]':>13} {'error [m]':>10}  settled"
    print(f"{'tilt [rad]':>10} {head}")
    tilt_rows = []
    for tilt in tilts:
        a = np.array([0.2, 0.0, -0.2])
        b = a + 0.4 * np.array([np.sin(tilt), 0.0, np.cos(tilt)])
        row = settle(cube, a, b, args.max_steps)
        tilt_rows.append(row)
        print(f"{tilt:>10.0e} {row[0]:>13.1f} {row[1]:>13.1f} {row[2]:>10.1e}  {row[3]}")
    qualities = [1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4]
    print(f"\n{'quality':>10} {head}")
    sliver_rows = []
    base = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.1, 0.17, 0.0]])
    for quality in qualities:
        # height h of the apex for 6 V / l^3 = quality, l = 0.2 m the longest edge
        area = 0.5 * 0.2 * 0.17
        h = quality * 0.2**3 / (2.0 * area)
        tetra = Polytope.from_vertices(np.vstack([base, [0.1, 0.06, h]]))
        a, b = np.array([0.1, 0.06, h + 0.05]), np.array([0.13, 0.08, h + 0.35])
        row = settle(tetra, a, b, args.max_steps)
        sliver_rows.append(row)
        print(f"{quality:>10.0e} {row[0]:>13.1f} {row[1]:>13.1f} {row[2]:>10.1e}  {row[3]}")
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    xs = [max(t, 1e-9) for t in tilts]
    left.semilogy(xs, [r[0] for r in tilt_rows], "-", color="C0", label="KKT residual 1e-10 m")
    left.semilogy(xs, [r[1] for r in tilt_rows], "--", color="C2", label="distance within 1e-6 m")
    left.legend(loc="lower left")
    for x, r in zip(xs, tilt_rows, strict=True):
        left.plot(x, r[0], "o", color="C0", fillstyle="full" if r[3] else "none")
    left.set_xscale("log")
    left.set(xlabel="tilt from the z axis [rad] (0 drawn at 1e-9)", ylabel="settling time [eps]",
             title="0.4 m link beside a 0.2 m cube")  # fmt: skip
    right.loglog(qualities, [r[0] for r in sliver_rows], "-", color="C1", label="KKT 1e-10 m")
    right.loglog(qualities, [r[1] for r in sliver_rows], "--", color="C2", label="within 1e-6 m")
    right.legend(loc="lower left")
    for x, r in zip(qualities, sliver_rows, strict=True):
        right.plot(x, r[0], "o", color="C1", fillstyle="full" if r[3] else "none")
    right.set(xlabel="tetrahedron quality 6V / l^3", ylabel="settling time [eps]",
              title="link above a flattened tetrahedron")  # fmt: skip
    right.invert_xaxis()
    for ax, rows in ((left, tilt_rows), (right, sliver_rows)):
        cap = args.max_steps
        if not all(r[3] for r in rows):
            ax.text(0.02, 0.95, f"open marks: not settled within {cap} steps",
                    transform=ax.transAxes, va="top")  # fmt: skip
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print(f"\nplot: {args.out}")


if __name__ == "__main__":
    main()
