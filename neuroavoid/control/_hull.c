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
 * Euler step c = 1.5 / L2 with L2 >= ||M + N||^2 in closed form from ||K|| = max(||A||,
 * ||B||) (hull_h_over_eps).
 * Multipliers nu (obstacle facets) and mu (link facets) are <= 0 at the solution.
 * ====================================================================================== */
#include "_hull.h"

/* The points' brackets from the sums an = A^T nu and bm = B^T mu: (rz, rx) = (x + A^T nu - z,
 * z + B^T mu - x), w - Q w + K^T nu less w, z's part projected onto S for an exact shape. */
NA_INLINE void hull_point_brackets(const hull_problem *restrict hp, const double *restrict z,
                                   const double *restrict x, const double *restrict an,
                                   const double *restrict bm, double *restrict rz,
                                   double *restrict rx) {
    if (hp->nf > 0) {
        for (int j = 0; j < 3; j++) rz[j] = x[j] + an[j] - z[j];
    } else {
        double pz[3];
        capsule_project(x, hp->p, hp->v, hp->h, hp->r, pz);
        for (int j = 0; j < 3; j++) rz[j] = pz[j] - z[j];
    }
    for (int j = 0; j < 3; j++) rx[j] = z[j] + bm[j] - x[j];
}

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
    hull_point_brackets(hp, z, x, an, bm, rz, rx);
}

static void hull_columns(const double *restrict A, ptrdiff_t n, hull_cols *restrict hc) {
    memset(hc->G, 0, sizeof hc->G);
    for (ptrdiff_t i = 0; i < n; i++) {
        const double *row = A + 3 * i;
        hc->x[i] = row[0], hc->y[i] = row[1], hc->z[i] = row[2];
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++) hc->G[3 * a + b] += row[a] * row[b];
    }
}

/* One side's facets in one Euler step, at its point p with its point bracket rp (rz or rx):
 * each facet's bracket r_i = min(a_i . p - nu_i, e_i) - a_i . p, then nu_i += c (r_i -
 * a_i . rp); the sum A^T r in s. */
NA_INLINE void hull_side(const hull_cols *restrict hc, const double *restrict e, ptrdiff_t n,
                         const double *restrict p, const double *restrict rp,
                         double *restrict nu, double c, double *restrict s) {
    const double *restrict ax = hc->x, *restrict ay = hc->y, *restrict az = hc->z;
    double p0 = p[0], p1 = p[1], p2 = p[2], r0 = rp[0], r1 = rp[1], r2 = rp[2];
    double s0 = 0.0, s1 = 0.0, s2 = 0.0;
#pragma omp simd reduction(+ : s0, s1, s2)
    for (ptrdiff_t i = 0; i < n; i++) {
        double k = ax[i] * p0 + ay[i] * p1 + az[i] * p2, t = k - nu[i];
        double r = (t < e[i] ? t : e[i]) - k;
        s0 += ax[i] * r, s1 += ay[i] * r, s2 += az[i] * r;
        nu[i] += c * (r - (ax[i] * r0 + ay[i] * r1 + az[i] * r2));
    }
    s[0] = s0, s[1] = s1, s[2] = s2;
}

/* The network's Euler steps (the bracket and update of hull_parts, in one pass over each
 * side's facets): the brackets' sums A^T nu and B^T mu are carried from step to step, A^T
 * nu' = A^T nu + c (A^T rn - G_A rz) (and B's alike), from their exact values at the call's
 * start, so a step needs no pass for them.  ca, cb: hp's facets by coordinate with their
 * Gram matrices (hull_columns; the caller's, made once for the facets a flow runs on). */
static void hull_steps(const hull_problem *hp, const hull_cols *ca, const hull_cols *cb,
                       double *restrict z, double *restrict x, double *restrict nu,
                       double *restrict mu, double c, ptrdiff_t n_steps) {
    double an[3] = {0, 0, 0}, bm[3] = {0, 0, 0};
    for (ptrdiff_t i = 0; i < hp->nf; i++)
        for (int j = 0; j < 3; j++) an[j] += hp->A[3 * i + j] * nu[i];
    for (ptrdiff_t i = 0; i < hp->nb; i++)
        for (int j = 0; j < 3; j++) bm[j] += hp->B[3 * i + j] * mu[i];
    for (ptrdiff_t s = 0; s < n_steps; s++) {
        double rz[3], rx[3], ez[3] = {0, 0, 0}, ex[3];
        hull_point_brackets(hp, z, x, an, bm, rz, rx);
        if (hp->nf > 0) hull_side(ca, hp->e, hp->nf, z, rz, nu, c, ez);
        hull_side(cb, hp->f, hp->nb, x, rx, mu, c, ex);
        for (int j = 0; j < 3; j++) {
            const double *ga = ca->G + 3 * j, *gb = cb->G + 3 * j;
            an[j] += c * (ez[j] - (ga[0] * rz[0] + ga[1] * rz[1] + ga[2] * rz[2]));
            bm[j] += c * (ex[j] - (gb[0] * rx[0] + gb[1] * rx[1] + gb[2] * rx[2]));
        }
        for (int j = 0; j < 3; j++) {
            double dz = 2.0 * rz[j] - rx[j] + ez[j], dx = 2.0 * rx[j] - rz[j] + ex[j];
            z[j] += c * dz, x[j] += c * dx;
        }
    }
}

static double hull_residual(const hull_problem *hp, const double *z, const double *x,
                            const double *nu, const double *mu, double *rn, double *rm) {
    double rz[3], rx[3], worst = 0.0;
    hull_parts(hp, z, x, nu, mu, rz, rx, rn, rm);
    for (int j = 0; j < 3; j++) worst = na_fmax(worst, na_fmax(fabs(rz[j]), fabs(rx[j])));
    for (ptrdiff_t i = 0; i < hp->nf; i++) worst = na_fmax(worst, fabs(rn[i]));
    for (ptrdiff_t i = 0; i < hp->nb; i++) worst = na_fmax(worst, fabs(rm[i]));
    return worst;
}

/* The certified bound, for any state: along g = x - z (obstacle point to link point), every
 * link point y has g . y >= min over the piece's vertices W of g . w, and every obstacle point
 * has g . y <= h(g), its support: the maximum over its vertices V (nv x 3, in the frame R,
 * pos) or, for an exact capsule, g . p + h |g . v| + r |g|.  So the plane normal to g
 * separates, and distance >= (min g . w - h(g)) / |g|; exact at the solution, where g is the
 * true direction.  Every vertex enters (pruning never weakens this bound). */
static double hull_bound(const double *z, const double *x, const hull_verts *W,
                         const double *V, ptrdiff_t nv, const double *R, const double *pos,
                         const hull_problem *hp) {
    double g[3] = {x[0] - z[0], x[1] - z[1], x[2] - z[2]};
    return hull_bound_along(g, W, V, nv, R, pos, hp, NULL);
}

/* min over the piece's vertices of g . w (world): g . pos + the minimum of (R^T g) . w over
 * the vertices in the piece's frame (in vector lanes); with kw (not NULL), also the index of a
 * vertex that attains it. */
static double verts_min(const double *g, const hull_verts *W, ptrdiff_t *kw) {
    const double *R = W->R, *wx = W->x, *wy = W->y, *wz = W->z;
    double l0 = R[0] * g[0] + R[3] * g[1] + R[6] * g[2];
    double l1 = R[1] * g[0] + R[4] * g[1] + R[7] * g[2];
    double l2 = R[2] * g[0] + R[5] * g[1] + R[8] * g[2];
    double lo = INFINITY;
    if (kw) {
        for (ptrdiff_t k = 0; k < W->n; k++) {
            double d = l0 * wx[k] + l1 * wy[k] + l2 * wz[k];
            if (d < lo) lo = d, *kw = k;
        }
    } else {
#pragma omp simd reduction(min : lo)
        for (ptrdiff_t k = 0; k < W->n; k++) {
            double d = l0 * wx[k] + l1 * wy[k] + l2 * wz[k];
            lo = d < lo ? d : lo;
        }
    }
    return lo + (g[0] * W->pos[0] + g[1] * W->pos[1] + g[2] * W->pos[2]);
}

/* hull_bound along the direction g; with s (not NULL, and the bound defined: g nonzero, both
 * sides with vertices or an exact shape), also the Minkowski difference's (piece less other
 * side) support point least along g, the two points the bound's minimum and maximum met: the
 * piece's vertex least along g less the other side's point farthest along it. */
static double hull_bound_along(const double *g, const hull_verts *W, const double *V,
                               ptrdiff_t nv, const double *R, const double *pos,
                               const hull_problem *hp, double *s) {
    double gn = sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
    if (!(gn > 0.0) || W->n == 0) return 0.0;
    double h, q[3];
    ptrdiff_t kw = 0;
    double lo = verts_min(g, W, s ? &kw : NULL);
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
    if (s) { /* the vertex in the world */
        const double *Rw = W->R, *pw = W->pos;
        double w[3] = {W->x[kw], W->y[kw], W->z[kw]};
        for (int j = 0; j < 3; j++)
            s[j] = pw[j] + Rw[3 * j] * w[0] + Rw[3 * j + 1] * w[1] + Rw[3 * j + 2] * w[2] - q[j];
    }
    return na_fmax(0.0, (lo - h) / gn);
}

/* Directions that may certify more than g0 (3): Gilbert's iteration on the Minkowski
 * difference D, from D's support point along g0, `rounds` times y <- the point of the
 * segment [y, s(y)] nearest the origin (s(y): D's support least along y), each y's
 * separating plane measured as hull_bound measures it (hull_bound_along, which gives s(y)
 * from the same pass).  Returns the largest bound met (g0's included),
 * its direction in best (3).  Any direction's bound is certified; this only looks for a
 * better one where the network's points leave a gap (flow_run). */
static double hull_refine(const double *g0, int rounds, const hull_verts *W, const double *V,
                          ptrdiff_t nv, const double *R, const double *pos,
                          const hull_problem *hp, double *best) {
    double y[3] = {0.0, 0.0, 0.0}, s[3];
    double top = hull_bound_along(g0, W, V, nv, R, pos, hp, y);
    for (int j = 0; j < 3; j++) best[j] = g0[j];
    for (int k = 0; k < rounds; k++) {
        if (!(y[0] * y[0] + y[1] * y[1] + y[2] * y[2] > 0.0)) break; /* no support point */
        double b = hull_bound_along(y, W, V, nv, R, pos, hp, s);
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
