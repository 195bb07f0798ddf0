/* ======================================================================================
 * Problem (1) on an exact sphere or capsule (no facets, no approximation error).  A capsule is
 * the set of points within r of its axis segment p + t v (v unit, t in [-h, h]); a sphere is
 * the capsule with h = 0.  Both have a closed-form Euclidean projection.  In the segment's
 * shifted frame (obstacle point O = a + z, link point C = a + s u, capsule centre p' = p - a):
 *     min f(w) = 1/2 |z - s u|^2   s.t.  w = (z, s) in W = Capsule(p', v, h, r) x [0, len],
 * grad f = Q w with the same Q = [[I, -u], [-u^T, 1]] as the polytope network (eigenvalues 0, 1,
 * 1, 2).  The projection network is
 *     eps dw/dt = -w + T(w),   T(w) = P_W(w - alpha grad f(w)),   alpha = 1/2 = 1/lambda_max(Q),
 * whose equilibria w = T(w) are exactly the minimisers of (1) on W.
 * Stability of explicit Euler, w <- w + c (T(w) - w) with c = h / eps: w - alpha Q w is
 * 1/2-averaged (alpha <= 1/L, L = lambda_max(Q) = 2, the Lipschitz constant of grad f) and P_W
 * is firmly nonexpansive (1/2-averaged), so T is 2/3-averaged; the relaxed (Krasnosel'skii-Mann)
 * iteration with c in (0, 3/2) is then Fejer-monotone (|w - w*| never grows for any minimiser
 * w*) and converges to a minimiser.  The controller takes c <= step_scale <= 1 (h = step_scale *
 * eps, shortened so that whole steps fill a control period), and c in (0, 1] also keeps w in W
 * once it is there (a convex combination of w and a point of W).
 * ====================================================================================== */
#include "_exact.h"
#include "_segments.h"

/* The Euclidean projection of x onto the capsule (p, v, h, r). */
NA_INLINE void capsule_project(const double *x, const double *p, const double *v, double h,
                               double r, double *out) {
    double d[3] = {x[0] - p[0], x[1] - p[1], x[2] - p[2]};
    double t = na_clip(d[0] * v[0] + d[1] * v[1] + d[2] * v[2], -h, h);
    double e[3] = {d[0] - t * v[0], d[1] - t * v[1], d[2] - t * v[2]};
    double n = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    double k = n > r ? r / n : 1.0;
    for (int j = 0; j < 3; j++) out[j] = p[j] + t * v[j] + k * e[j];
}

/* T(w) - w (the residual of the projection equation), shifted frame. */
NA_INLINE void exact_parts(const double *w, const double *p, const double *v, double h,
                           double r, const double *u, double len, double *rw) {
    double uz = u[0] * w[0] + u[1] * w[1] + u[2] * w[2], y[3], pz[3];
    for (int j = 0; j < 3; j++) y[j] = 0.5 * (w[j] + w[3] * u[j]); /* z - (z - s u) / 2 */
    capsule_project(y, p, v, h, r, pz);
    for (int j = 0; j < 3; j++) rw[j] = pz[j] - w[j];
    rw[3] = na_clip(0.5 * (w[3] + uz), 0.0, len) - w[3]; /* s - (s - u . z) / 2 */
}

static void exact_steps(double *w, const double *p, const double *v, double h, double r,
                        const double *u, double len, double c, ptrdiff_t n_steps) {
    for (ptrdiff_t s = 0; s < n_steps; s++) {
        double rw[4];
        exact_parts(w, p, v, h, r, u, len, rw);
        for (int j = 0; j < 4; j++) w[j] += c * rw[j];
    }
}

static double exact_residual(const double *w, const double *p, const double *v, double h,
                             double r, const double *u, double len) {
    double rw[4], worst = 0.0;
    exact_parts(w, p, v, h, r, u, len, rw);
    for (int j = 0; j < 4; j++) worst = na_fmax(worst, fabs(rw[j]));
    return worst;
}

/* The exact segment-capsule distance (segment a + s u, s in [0, len]; capsule centre p, axis v,
 * half length h, radius r; world frame): the certified bound of an exact pair.  It does not
 * depend on the network's state at all: it is the true distance (up to rounding). */
static double exact_bound(const double *a, const double *u, double len, const double *p,
                          const double *v, double h, double r) {
    double d1[3], p2[3], d2[3];
    for (int j = 0; j < 3; j++) d1[j] = len * u[j], p2[j] = p[j] - h * v[j], d2[j] = 2 * h * v[j];
    return na_fmax(0.0, segment_segment(a, d1, p2, d2) - r);
}
