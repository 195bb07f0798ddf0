/* ======================================================================================
 * The GPNN (10) for a hull piece: problem (1) with both points free.  The link piece is the
 * convex hull of one of the arm's collision geoms, {x : B x <= f}; the obstacle is a polytope
 * {z : A z <= e} or an exact sphere or capsule S.  With w = (z, x) in R^3 x R^3,
 *     min 1/2 |z - x|^2   s.t.  A z <= e (or z in S),  B x <= f,
 * so Q = [[I, -I], [-I, I]] (eigenvalues 0 and 2, as the segment network's Q has at most 2),
 * K = blockdiag(A, B) (no A block for an exact shape), Pi = (-inf, e] x (-inf, f], and W =
 * R^3 x R^3, or S x R^3 for an exact shape (closed form projection, capsule_project).  The
 * network is the segment network's: the bracket r = P_{W x Pi}((N - M) u) - N u (the KKT
 * residual of (1)), then u += c (M + N)^T r with (M + N)^T = [[Q + I, K^T], [-K, I]]; its
 * Euler step is that of the segment network with ||K|| = max(||A||, ||B||) (gpnn_h_over_eps).
 * Multipliers nu (obstacle facets) and mu (link facets) are <= 0 at the solution.
 * ====================================================================================== */
#include "_hull.h"

NA_INLINE void hull_parts(const hull_problem *restrict hp, const double *restrict z,
                          const double *restrict x, const double *restrict nu,
                          const double *restrict mu, double *restrict rz, double *restrict rx,
                          double *restrict rn, double *restrict rm) {
    double an[3] = {0, 0, 0}, bm[3] = {0, 0, 0};
    for (ptrdiff_t i = 0; i < hp->nf; i++) {
        const double *row = hp->A + 3 * i;
        double kz = row[0] * z[0] + row[1] * z[1] + row[2] * z[2];
        an[0] += row[0] * nu[i], an[1] += row[1] * nu[i], an[2] += row[2] * nu[i];
        double t = kz - nu[i];
        rn[i] = (t < hp->e[i] ? t : hp->e[i]) - kz;
    }
    for (ptrdiff_t i = 0; i < hp->nb; i++) {
        const double *row = hp->B + 3 * i;
        double kx = row[0] * x[0] + row[1] * x[1] + row[2] * x[2];
        bm[0] += row[0] * mu[i], bm[1] += row[1] * mu[i], bm[2] += row[2] * mu[i];
        double t = kx - mu[i];
        rm[i] = (t < hp->f[i] ? t : hp->f[i]) - kx;
    }
    /* w - Q w + K^T nu = (x + A^T nu, z + B^T mu); z projected onto S for an exact shape. */
    if (hp->nf > 0) {
        for (int j = 0; j < 3; j++) rz[j] = x[j] + an[j] - z[j];
    } else {
        double pz[3];
        capsule_project(x, hp->p, hp->v, hp->h, hp->r, pz);
        for (int j = 0; j < 3; j++) rz[j] = pz[j] - z[j];
    }
    for (int j = 0; j < 3; j++) rx[j] = z[j] + bm[j] - x[j];
}

static void hull_steps(const hull_problem *hp, double *restrict z, double *restrict x,
                       double *restrict nu, double *restrict mu, double c, ptrdiff_t n_steps,
                       double *restrict rn, double *restrict rm) {
    for (ptrdiff_t s = 0; s < n_steps; s++) {
        double rz[3], rx[3], dz[3], dx[3];
        hull_parts(hp, z, x, nu, mu, rz, rx, rn, rm);
        for (int j = 0; j < 3; j++) dz[j] = 2.0 * rz[j] - rx[j], dx[j] = 2.0 * rx[j] - rz[j];
        for (ptrdiff_t i = 0; i < hp->nf; i++) {
            const double *row = hp->A + 3 * i;
            dz[0] += row[0] * rn[i], dz[1] += row[1] * rn[i], dz[2] += row[2] * rn[i];
            nu[i] += c * (rn[i] - (row[0] * rz[0] + row[1] * rz[1] + row[2] * rz[2]));
        }
        for (ptrdiff_t i = 0; i < hp->nb; i++) {
            const double *row = hp->B + 3 * i;
            dx[0] += row[0] * rm[i], dx[1] += row[1] * rm[i], dx[2] += row[2] * rm[i];
            mu[i] += c * (rm[i] - (row[0] * rx[0] + row[1] * rx[1] + row[2] * rx[2]));
        }
        for (int j = 0; j < 3; j++) z[j] += c * dz[j], x[j] += c * dx[j];
    }
}

static double hull_residual(const hull_problem *hp, const double *z, const double *x,
                            const double *nu, const double *mu, double *rn, double *rm) {
    double rz[3], rx[3], worst = 0.0;
    hull_parts(hp, z, x, nu, mu, rz, rx, rn, rm);
    for (int j = 0; j < 3; j++) worst = fmax(worst, fmax(fabs(rz[j]), fabs(rx[j])));
    for (ptrdiff_t i = 0; i < hp->nf; i++) worst = fmax(worst, fabs(rn[i]));
    for (ptrdiff_t i = 0; i < hp->nb; i++) worst = fmax(worst, fabs(rm[i]));
    return worst;
}

/* The certified bound, for any state: along g = x - z (obstacle point to link point), every
 * link point y has g . y >= min over the piece's vertices W (nw x 3, world) of g . w, and
 * every obstacle point has g . y <= h(g), its support: the maximum over its vertices V (nv x
 * 3, in the frame R, pos) or, for an exact capsule, g . p + h |g . v| + r |g|.  So the plane
 * normal to g separates, and distance >= (min g . w - h(g)) / |g|; exact at the solution,
 * where g is the true direction.  Every vertex enters (pruning never weakens this bound). */
static double hull_bound(const double *z, const double *x, const double *W, ptrdiff_t nw,
                         const double *V, ptrdiff_t nv, const double *R, const double *pos,
                         const hull_problem *hp) {
    double g[3] = {x[0] - z[0], x[1] - z[1], x[2] - z[2]};
    return hull_bound_along(g, W, nw, V, nv, R, pos, hp, NULL);
}

/* hull_bound along the direction g; with s (not NULL, and the bound defined: g nonzero, both
 * sides with vertices or an exact shape), also the Minkowski difference's (piece less other
 * side) support point least along g, the two points the bound's minimum and maximum met: the
 * piece's vertex least along g less the other side's point farthest along it. */
static double hull_bound_along(const double *g, const double *W, ptrdiff_t nw, const double *V,
                               ptrdiff_t nv, const double *R, const double *pos,
                               const hull_problem *hp, double *s) {
    double gn = sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
    if (!(gn > 0.0) || nw == 0) return 0.0;
    double lo = INFINITY, h, q[3];
    ptrdiff_t kw = 0;
    for (ptrdiff_t k = 0; k < nw; k++) {
        double d = g[0] * W[3 * k] + g[1] * W[3 * k + 1] + g[2] * W[3 * k + 2];
        if (d < lo) lo = d, kw = k;
    }
    if (hp->nf > 0) {
        if (nv == 0) return 0.0;
        double gl[3]; /* R^T g */
        ptrdiff_t kv = 0;
        for (int j = 0; j < 3; j++) gl[j] = R[j] * g[0] + R[3 + j] * g[1] + R[6 + j] * g[2];
        h = -INFINITY;
        for (ptrdiff_t k = 0; k < nv; k++) {
            double d = gl[0] * V[3 * k] + gl[1] * V[3 * k + 1] + gl[2] * V[3 * k + 2];
            if (d > h) h = d, kv = k;
        }
        h += g[0] * pos[0] + g[1] * pos[1] + g[2] * pos[2];
        if (s)
            for (int j = 0; j < 3; j++)
                q[j] = pos[j] + R[3 * j] * V[3 * kv] + R[3 * j + 1] * V[3 * kv + 1] +
                       R[3 * j + 2] * V[3 * kv + 2];
    } else {
        const double *p = hp->p, *v = hp->v;
        double gv = g[0] * v[0] + g[1] * v[1] + g[2] * v[2];
        h = g[0] * p[0] + g[1] * p[1] + g[2] * p[2] + hp->h * fabs(gv) + hp->r * gn;
        if (s)
            for (int j = 0; j < 3; j++)
                q[j] = p[j] + (gv >= 0.0 ? hp->h : -hp->h) * v[j] + hp->r * g[j] / gn;
    }
    if (s)
        for (int j = 0; j < 3; j++) s[j] = W[3 * kw + j] - q[j];
    return fmax(0.0, (lo - h) / gn);
}

/* Directions that may certify more than g0 (3): Gilbert's iteration on the Minkowski
 * difference D, from D's support point along g0, `rounds` times y <- the point of the
 * segment [y, s(y)] nearest the origin (s(y): D's support least along y), each y's
 * separating plane measured as hull_bound measures it (hull_bound_along, which gives s(y)
 * from the same pass).  Returns the largest bound met (g0's included),
 * its direction in best (3).  Any direction's bound is certified; this only looks for a
 * better one where the network's points leave a gap (flow_run). */
static double hull_refine(const double *g0, int rounds, const double *W, ptrdiff_t nw,
                          const double *V, ptrdiff_t nv, const double *R, const double *pos,
                          const hull_problem *hp, double *best) {
    double y[3] = {0.0, 0.0, 0.0}, s[3];
    double top = hull_bound_along(g0, W, nw, V, nv, R, pos, hp, y);
    for (int j = 0; j < 3; j++) best[j] = g0[j];
    for (int k = 0; k < rounds; k++) {
        if (!(y[0] * y[0] + y[1] * y[1] + y[2] * y[2] > 0.0)) break; /* no support point */
        double b = hull_bound_along(y, W, nw, V, nv, R, pos, hp, s);
        if (b > top) top = b, best[0] = y[0], best[1] = y[1], best[2] = y[2];
        double d[3] = {s[0] - y[0], s[1] - y[1], s[2] - y[2]};
        double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        double lam = dd > 0.0 ? -(y[0] * d[0] + y[1] * d[1] + y[2] * d[2]) / dd : 0.0;
        if (!(lam > 0.0)) break; /* y is D's point nearest the origin */
        if (lam > 1.0) lam = 1.0;
        for (int j = 0; j < 3; j++) y[j] += lam * d[j];
    }
    return top;
}
