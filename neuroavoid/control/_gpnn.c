/* ======================================================================================
 * GPNN (10) for one (link, obstacle) pair, problem (1) with the link point on its segment
 * parameter: the link point is a + s u (u the unit direction, s in [0, len]), the obstacle
 * point is a + z (coordinates shifted to the segment start a).  Problem (1) reads
 *     min 1/2 |z - s u|^2   s.t.  A z <= e' (= e - A a),  w = (z, s) in W = R^3 x [0, len],
 * so Q = [[I, -u], [-u^T, 1]] (eigenvalues 0, 1, 1, 2 whatever the direction), K = A and
 * Pi = (-inf, e'].  State w (4), nu (nf); A (nf x 3) row-major with unit rows; c = h / eps.
 * ====================================================================================== */
#include "_gpnn.h"

/* The bracket of (10), P_{W x Pi}((N - M) u) - N u (the KKT residual of (1)). */
NA_INLINE void gpnn_parts(const double *restrict w, const double *restrict nu,
                          const double *restrict A, const double *restrict e,
                          const double *restrict u, double len, ptrdiff_t nf,
                          double *restrict rw, double *restrict rn) {
    double atn[3] = {0, 0, 0};
    for (ptrdiff_t i = 0; i < nf; i++) {
        const double *row = A + 3 * i;
        double kw = row[0] * w[0] + row[1] * w[1] + row[2] * w[2];
        atn[0] += row[0] * nu[i], atn[1] += row[1] * nu[i], atn[2] += row[2] * nu[i];
        rn[i] = na_fmin(kw - nu[i], e[i]) - kw;
    }
    /* w - Q w + K^T nu: (s u + A^T nu, u . z); the z part is unbounded, s is clipped. */
    for (int j = 0; j < 3; j++) rw[j] = w[3] * u[j] + atn[j] - w[j];
    rw[3] = na_clip(u[0] * w[0] + u[1] * w[1] + u[2] * w[2], 0.0, len) - w[3];
}

static void gpnn_steps(double *restrict w, double *restrict nu, const double *restrict A,
                       const double *restrict e, const double *restrict u, double len,
                       double c, ptrdiff_t nf, ptrdiff_t n_steps, double *restrict rn) {
    for (ptrdiff_t s = 0; s < n_steps; s++) {
        double rw[4], du[4];
        gpnn_parts(w, nu, A, e, u, len, nf, rw, rn);
        /* (M + N)^T = [[Q + I, K^T], [-K, I]] */
        double ur = u[0] * rw[0] + u[1] * rw[1] + u[2] * rw[2];
        for (int j = 0; j < 3; j++) du[j] = 2.0 * rw[j] - u[j] * rw[3];
        du[3] = 2.0 * rw[3] - ur;
        for (ptrdiff_t i = 0; i < nf; i++) {
            const double *row = A + 3 * i;
            du[0] += row[0] * rn[i], du[1] += row[1] * rn[i], du[2] += row[2] * rn[i];
            nu[i] += c * (rn[i] - (row[0] * rw[0] + row[1] * rw[1] + row[2] * rw[2]));
        }
        for (int j = 0; j < 4; j++) w[j] += c * du[j];
    }
}

static double gpnn_residual(const double *w, const double *nu, const double *A, const double *e,
                            const double *u, double len, ptrdiff_t nf, double *rn) {
    double rw[4], worst = 0.0;
    gpnn_parts(w, nu, A, e, u, len, nf, rw, rn);
    for (int j = 0; j < 4; j++) worst = na_fmax(worst, fabs(rw[j]));
    for (ptrdiff_t i = 0; i < nf; i++) worst = na_fmax(worst, fabs(rn[i]));
    return worst;
}

/* A lower bound on the segment-polytope distance that holds for any state: with
 * lambda = max(-nu, 0) and g = A^T lambda, every obstacle point x has g . x <= lambda . e', so
 * the plane normal to g separates and distance >= (min over the segment of g . y -
 * lambda . e') / |g|.  At the network's equilibrium g = C - O and the bound is |OC|. */
static double gpnn_bound(const double *nu, const double *A, const double *e, const double *u,
                         double len, ptrdiff_t nf) {
    double g[3] = {0, 0, 0}, le = 0.0;
    for (ptrdiff_t i = 0; i < nf; i++) {
        double lam = nu[i] < 0.0 ? -nu[i] : 0.0;
        g[0] += A[3 * i] * lam, g[1] += A[3 * i + 1] * lam, g[2] += A[3 * i + 2] * lam;
        le += lam * e[i];
    }
    double gn = sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
    if (!(gn > 0.0)) return 0.0;
    double gu = len * (g[0] * u[0] + g[1] * u[1] + g[2] * u[2]);
    return na_fmax(0.0, (na_fmin(0.0, gu) - le) / gn);
}

/* The primal bound: along the direction g = C - O of the network's points, the obstacle's
 * support h(g) = max over its vertices V (nv x 3, in a frame with rotation R and origin pos)
 * of g . x; every obstacle point then has g . x <= h(g), so distance >= (min over the segment
 * a + s u, s in [0, len], of g . y - h(g)) / |g|.  Exact when g is the true direction. */
static double primal_bound(const double *O, const double *C, const double *a, const double *u,
                           double len, const double *V, ptrdiff_t nv, const double *R,
                           const double *pos) {
    double g[3] = {C[0] - O[0], C[1] - O[1], C[2] - O[2]};
    double gn = sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
    if (!(gn > 0.0) || nv == 0) return 0.0;
    double gl[3], h = -INFINITY; /* R^T g */
    for (int j = 0; j < 3; j++) gl[j] = R[j] * g[0] + R[3 + j] * g[1] + R[6 + j] * g[2];
    for (ptrdiff_t v = 0; v < nv; v++)
        h = na_fmax(h, gl[0] * V[3 * v] + gl[1] * V[3 * v + 1] + gl[2] * V[3 * v + 2]);
    h += g[0] * pos[0] + g[1] * pos[1] + g[2] * pos[2];
    double ga = g[0] * a[0] + g[1] * a[1] + g[2] * a[2];
    double gu = len * (g[0] * u[0] + g[1] * u[1] + g[2] * u[2]);
    return na_fmax(0.0, (ga + na_fmin(0.0, gu) - h) / gn);
}

/* Each pair its own stable Euler step: h / eps = 1.5 s / (3 + max(||A||, 1))^2. */
static double gpnn_h_over_eps(double a_norm, double step_scale) {
    double bound = 3.0 + na_fmax(a_norm, 1.0);
    return 1.5 * step_scale / (bound * bound);
}

/* A hull network's stable Euler step (_flow.c), from k_norm >= ||K||_2 = max(||A||, ||B||):
 * h / eps = 1.5 s / L2 with L2 >= ||M + N||_2^2, so that c ||M + N||^2 <= 1.5 < 2, the
 * condition under which each step brings u no farther from any solution (the projection and
 * contraction argument: (u - u*)^T (M + N)^T r <= -|r|^2, so |u' - u*|^2 <= |u - u*|^2 - c (2
 * - c ||M + N||^2) |r|^2).  With P = Q + I (||P|| = 3, ||Q|| = 2) and k = ||K||^2,
 * (M + N)(M + N)^T = [[P^2 + K^T K, Q K^T], [K Q, I + K K^T]], whose norm is at most that of
 * the 2 x 2 matrix of its blocks' norms [[9 + k, 2 sqrt(k)], [2 sqrt(k), 1 + k]]: L2 = 5 + k +
 * 2 sqrt(4 + k).  That is 1.5-1.7 times less than the triangle bound (3 + ||K||)^2 of the
 * segment network's step (gpnn_h_over_eps): 1.64 for a box, 1.71 at most (k near 5.6;
 * tests/test_hull_steps.py). */
static double hull_h_over_eps(double k_norm, double step_scale) {
    double k = k_norm * k_norm;
    return 1.5 * step_scale / (5.0 + k + 2.0 * sqrt(4.0 + k));
}

/* Facet pruning.  A polytope of more than NA_PRUNE_ABOVE facets runs its GPNN on a subset of
 * them each tick: the set W_S = {x : A_S x <= e_S} contains the obstacle, so its distance is
 * never above the true one (the dual bound of the subset stays a valid lower bound; the primal
 * bound uses every vertex).  The subset: its first NA_PRUNE_SKELETON facets (the controller
 * orders them first: for each of 26 directions the facet farthest along it, so that W_S is
 * bounded and close to the obstacle everywhere) and the NA_PRUNE_LOCAL other facets with the
 * largest a_i . C - e_i at the network's current link point C (at the critical point the
 * closest facet has the largest value, d; its neighbours follow), those with a multiplier
 * (lambda = -nu > 0: active at the previous tick) first.  ||A_S||_2 <= sqrt(k) for unit rows,
 * so the Euler step is that of a 42-facet polytope whatever the mesh. */

/* The kept facets of nf (nf > NA_PRUNE_ABOVE) in idx, ascending; returns their number. */
NA_EXPORT long long na_prune_select(const double *A, const double *e, const double *nu,
                                    const double *u, double s, long long nf, long long *idx) {
    double C[3] = {s * u[0], s * u[1], s * u[2]};
    return prune_at(A, NULL, 0, e, nu, C, nf, NA_PRUNE_SKELETON, NA_PRUNE_LOCAL, 0, idx);
}

/* The kept facets' min-heap of the n_local best scores (v, i): push, or replace its least. */
NA_INLINE void prune_push(double *heap, long long *hid, long long *k, long long n_local,
                          double v, long long i) {
    long long j;
    if (*k < n_local) {
        j = (*k)++;
        while (j > 0 && heap[(j - 1) / 2] > v) {
            heap[j] = heap[(j - 1) / 2], hid[j] = hid[(j - 1) / 2];
            j = (j - 1) / 2;
        }
        heap[j] = v, hid[j] = i;
    } else if (v > heap[0]) {
        j = 0;
        for (;;) {
            long long l = 2 * j + 1, r = l + 1, m = j;
            double mv = v;
            if (l < *k && heap[l] < mv) m = l, mv = heap[l];
            if (r < *k && heap[r] < mv) m = r;
            if (m == j) break;
            heap[j] = heap[m], hid[j] = hid[m];
            j = m;
        }
        heap[j] = v, hid[j] = i;
    }
}

/* The scores of m facets at C (x, y, z: the rows' coordinates, gap apart for each next row;
 * inlined with gap 1 or 3, so each caller's loop is compiled for its own layout): a . C - e,
 * viol more for a facet C lies outside of, 1e6 more for one with a multiplier (active at the
 * previous tick). */
NA_INLINE void prune_scores(const double *x, const double *y, const double *z, ptrdiff_t gap,
                            const double *e, const double *nu, const double *C, double viol,
                            long long m, double *sc) {
    for (long long i = 0; i < m; i++) {
        double v = x[gap * i] * C[0] + y[gap * i] * C[1] + z[gap * i] * C[2] - e[i];
        v += v > NA_HULL_FEAS ? viol : 0.0;
        sc[i] = v + (nu[i] < 0.0 ? 1e6 : 0.0);
    }
}

/* The same selection around any point C, of n_skel + n_local facets; violated_first: facets
 * that C lies outside of come first (a hull pair chooses each side's facets at its own point:
 * an equilibrium outside a dropped facet is then never kept).  The scores are computed a chunk
 * at a time; a chunk's facets scoring below the least of its n_local lanes' maxima (facets i,
 * i + n_local, ...) have n_local others above them and cannot be kept, so only the others
 * enter the heap (the same facets as a heap over all of them, but where scores tie at the
 * last kept place).  soa (not NULL): the same rows by coordinate, x, y and z rows stride
 * apart, which the scores then read. */
#define NA_PRUNE_CHUNK 512
static long long prune_at(const double *A, const double *soa, long long stride, const double *e,
                          const double *nu, const double *C, long long nf, long long n_skel,
                          long long n_local, int violated_first, long long *idx) {
    double heap[NA_PRUNE_LOCAL], sc[NA_PRUNE_CHUNK];
    long long hid[NA_PRUNE_LOCAL], k = 0;
    const double viol = violated_first ? 2e6 : 0.0; /* C outside it: it must enter */
    for (long long base = n_skel; base < nf; base += NA_PRUNE_CHUNK) {
        long long m = nf - base < NA_PRUNE_CHUNK ? nf - base : NA_PRUNE_CHUNK;
        const double *eb = e + base, *nb = nu + base;
        if (soa) /* the rows by coordinate: in vector lanes */
            prune_scores(soa + base, soa + stride + base, soa + 2 * stride + base, 1, eb, nb,
                         C, viol, m, sc);
        else
            prune_scores(A + 3 * base, A + 3 * base + 1, A + 3 * base + 2, 3, eb, nb, C, viol,
                         m, sc);
        double t = -INFINITY;
        if (m >= n_local) {
            t = INFINITY;
            for (long long l = 0; l < n_local; l++) {
                double top = -INFINITY;
                for (long long i = l; i < m; i += n_local) top = sc[i] > top ? sc[i] : top;
                t = top < t ? top : t;
            }
        }
        for (long long i = 0; i < m; i++)
            if (sc[i] >= t) prune_push(heap, hid, &k, n_local, sc[i], base + i);
    }
    long long n = 0;
    for (long long i = 0; i < n_skel; i++) idx[n++] = i;
    for (long long i = 0; i < k; i++) idx[n++] = hid[i];
    for (long long i = n_skel + 1; i < n; i++) /* a fixed order of rows */
        for (long long j = i; j > n_skel && idx[j - 1] > idx[j]; j--) {
            long long t = idx[j];
            idx[j] = idx[j - 1], idx[j - 1] = t;
        }
    return n;
}
