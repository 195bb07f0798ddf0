/* The controller's one implementation: every piece of a control tick, in C.
 *
 * A tick (na_tick) reads the arm's and the obstacles' state from arrays that Python binds once:
 * views of MjData fields (qpos, qvel, xpos, xmat, xanchor, xaxis, geom_xpos, geom_xmat, ctrl).
 * It reads no MuJoCo struct and calls no MuJoCo function, so it does not depend on the MuJoCo
 * version.  Controller.step (a user's own loop) and run() (neuroavoid.sim.loop, through MuJoCo's
 * control callback na_control) both call it.
 *
 * The only MuJoCo symbols used anywhere in this file are, in na_control (run()'s ground truth):
 * mj_geomDistance(const mjModel*, const mjData*, int, int, mjtNum, mjtNum*), through a function
 * pointer that Python looks up in the library the bindings loaded, and the signature of
 * mjcb_control, void (*)(const mjModel*, mjData*); mjModel and mjData are opaque here.
 *
 * Per concept (segment frame, GPNN steps, residual and certified bounds, the exact-shape
 * network and its closed-form distance, smoothing, escape rows, velocity box, minimum-norm
 * velocity, IDNN steps, the exact check of a tick with its fallback, rotation vector) there is
 * one function; the exact dense QP is _qp.h.  The na_k_* wrappers
 * export them for the tests, which compare each with its numpy reference (neuroavoid/reference/gpnn.py,
 * idnn.py, constraints.py, smoothing.py, velocity.py, tests/reference_tick.py) or, for the QP,
 * with quadprog.  Parameter checks live in Python (ControllerConfig): this code trusts its
 * configuration.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#if defined(_WIN32)
#define NA_EXPORT __declspec(dllexport)
#else
#define NA_EXPORT __attribute__((visibility("default")))
#endif

#if defined(__GNUC__) || defined(__clang__)
#define NA_INLINE static inline __attribute__((always_inline))
#else
#define NA_INLINE static inline
#endif

/* ---- constants and enums: the single source (neuroavoid.nets.core reads them) ---- */
#define NA_CONSTANTS(X)                                                                        \
    X(METHOD_SMOOTH, 0) X(METHOD_HARD, 1) X(METHOD_NONE, 2)                                  \
    X(READ_SELF, 0) X(READ_MEASURED, 1) X(READ_NOMINAL, 2)                                   \
    X(STATUS_OK, 0) X(STATUS_LAGGING, 1) X(STATUS_INFEASIBLE, 2) X(STATUS_UNSAFE, 3)          \
    X(ERR_OK, 0) X(ERR_SEGMENT, 2) X(ERR_NONFINITE, 3) X(ERR_NOMEM, 5)                        \
    X(FRAME_BODY, 0) X(FRAME_GEOM, 1) X(MAX_JOINTS, 16) X(MAX_TASK, 6)                       \
    X(SHAPE_POLYTOPE, 0) X(SHAPE_SPHERE, 1) X(SHAPE_CAPSULE, 2)                              \
    X(PRUNE_ABOVE, 64) X(PRUNE_SKELETON, 26) X(PRUNE_LOCAL, 16)
#define NA_ENUM(name, value) NA_##name = value,
enum { NA_CONSTANTS(NA_ENUM) NA_CONSTANTS_END };
#define NA_ENUM_TEXT(name, value) #name "=" #value " "
NA_EXPORT const char *na_constants(void) { return NA_CONSTANTS(NA_ENUM_TEXT); }

#define NA_CONTACT 1e-9     /* [m] below this |OC| a pair has no direction */
#define NA_MIN_SEGMENT 1e-9 /* [m] shortest link segment */
#define NA_SELF_MIN_ROW 1e-9 /* [m/s per rad/s] smallest |n^T (J_a - J_b)| of a self row */
NA_EXPORT double na_contact_distance(void) { return NA_CONTACT; }

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static inline double na_clip(double x, double lo, double hi) {
    return x < lo ? lo : (x > hi ? hi : x);
}

/* ======================================================================================
 * GPNN (10) for one (link, obstacle) pair, problem (1) with the link point on its segment
 * parameter: the link point is a + s u (u the unit direction, s in [0, len]), the obstacle
 * point is a + z (coordinates shifted to the segment start a).  Problem (1) reads
 *     min 1/2 |z - s u|^2   s.t.  A z <= e' (= e - A a),  w = (z, s) in W = R^3 x [0, len],
 * so Q = [[I, -u], [-u^T, 1]] (eigenvalues 0, 1, 1, 2 whatever the direction), K = A and
 * Pi = (-inf, e'].  State w (4), nu (nf); A (nf x 3) row-major with unit rows; c = h / eps.
 * ====================================================================================== */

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
        rn[i] = fmin(kw - nu[i], e[i]) - kw;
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
    for (int j = 0; j < 4; j++) worst = fmax(worst, fabs(rw[j]));
    for (ptrdiff_t i = 0; i < nf; i++) worst = fmax(worst, fabs(rn[i]));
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
    return fmax(0.0, (fmin(0.0, gu) - le) / gn);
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
        h = fmax(h, gl[0] * V[3 * v] + gl[1] * V[3 * v + 1] + gl[2] * V[3 * v + 2]);
    h += g[0] * pos[0] + g[1] * pos[1] + g[2] * pos[2];
    double ga = g[0] * a[0] + g[1] * a[1] + g[2] * a[2];
    double gu = len * (g[0] * u[0] + g[1] * u[1] + g[2] * u[2]);
    return fmax(0.0, (ga + fmin(0.0, gu) - h) / gn);
}

/* The segment's start, unit direction and length; returns ERR_OK, ERR_NONFINITE, ERR_SEGMENT. */
static int segment_frame(const double *p1, const double *p2, double *u, double *len) {
    for (int j = 0; j < 3; j++) u[j] = p2[j] - p1[j];
    *len = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    if (!isfinite(*len) || !isfinite(p1[0] + p1[1] + p1[2])) return NA_ERR_NONFINITE;
    if (*len < NA_MIN_SEGMENT) return NA_ERR_SEGMENT;
    for (int j = 0; j < 3; j++) u[j] /= *len;
    return NA_ERR_OK;
}

/* Each pair its own stable Euler step: h / eps = 1.5 s / (3 + max(||A||, 1))^2. */
static double gpnn_h_over_eps(double a_norm, double step_scale) {
    double bound = 3.0 + fmax(a_norm, 1.0);
    return 1.5 * step_scale / (bound * bound);
}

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
    for (int j = 0; j < 4; j++) worst = fmax(worst, fabs(rw[j]));
    return worst;
}

/* Squared distance from x to the segment q + t d, t in [0, 1] (d may be zero). */
static double point_segment_sq(const double *x, const double *q, const double *d) {
    double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2], e[3];
    double xq[3] = {x[0] - q[0], x[1] - q[1], x[2] - q[2]};
    double t = dd > 0.0 ? na_clip((xq[0] * d[0] + xq[1] * d[1] + xq[2] * d[2]) / dd, 0.0, 1.0)
                        : 0.0;
    for (int j = 0; j < 3; j++) e[j] = xq[j] - t * d[j];
    return e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
}

/* Distance between the segments p1 + s d1 and p2 + t d2 (s, t in [0, 1]; d2 may be zero), in
 * closed form: the stationary pair of the two lines clamped to the segments (Ericson, Real-Time
 * Collision Detection 5.1.9), and the four end-to-segment distances; the smallest.  Each
 * candidate is the distance of a pair of points of the two segments, and the true closest pair
 * is among them (it is either interior to both, the lines' stationary pair, or has an end of
 * one segment), so the minimum is the segment distance up to rounding. */
static double segment_segment(const double *p1, const double *d1, const double *p2,
                              const double *d2) {
    double r[3] = {p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]};
    double a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2];
    double e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2];
    double f = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2];
    double c = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2];
    double b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2];
    double s = 0.0, t = 0.0, best, q1[3], q2[3];
    if (e <= 0.0) {
        s = na_clip(-c / a, 0.0, 1.0);
    } else {
        double denom = a * e - b * b;
        s = denom > 0.0 ? na_clip((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
        t = (b * s + f) / e;
        if (t < 0.0) t = 0.0, s = na_clip(-c / a, 0.0, 1.0);
        else if (t > 1.0) t = 1.0, s = na_clip((b - c) / a, 0.0, 1.0);
    }
    double g[3];
    for (int j = 0; j < 3; j++) g[j] = r[j] + s * d1[j] - t * d2[j];
    best = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
    for (int j = 0; j < 3; j++) q1[j] = p1[j] + d1[j], q2[j] = p2[j] + d2[j];
    best = fmin(best, point_segment_sq(p1, p2, d2));
    best = fmin(best, point_segment_sq(q1, p2, d2));
    best = fmin(best, point_segment_sq(p2, p1, d1));
    best = fmin(best, point_segment_sq(q2, p1, d1));
    return sqrt(best);
}

/* Closest points of the segments p1 + s d1 and p2 + t d2 (s, t in [0, 1]; either may be a
 * point): the candidates of segment_segment (the lines' stationary pair clamped, the four
 * end-to-segment pairs), the closest of them; *s, *t out.  Returns the squared distance. */
static double segment_closest(const double *p1, const double *d1, const double *p2,
                              const double *d2, double *s_out, double *t_out) {
    double r[3] = {p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]};
    double a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2];
    double e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2];
    double f = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2];
    double cs[5], ct[5];
    int k = 0;
    if (a > 0.0 && e > 0.0) {
        double c = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2];
        double b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2];
        double denom = a * e - b * b;
        double s = denom > 0.0 ? na_clip((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
        double t = (b * s + f) / e;
        if (t < 0.0) t = 0.0, s = na_clip(-c / a, 0.0, 1.0);
        else if (t > 1.0) t = 1.0, s = na_clip((b - c) / a, 0.0, 1.0);
        cs[k] = s, ct[k++] = t;
    }
    double q1[3] = {p1[0] + d1[0], p1[1] + d1[1], p1[2] + d1[2]};
    double q2[3] = {p2[0] + d2[0], p2[1] + d2[1], p2[2] + d2[2]};
    const double *ends[4] = {p1, q1, p2, q2};
    for (int i = 0; i < 4; i++) { /* an end of one segment against the other */
        const double *x = ends[i], *q = i < 2 ? p2 : p1, *d = i < 2 ? d2 : d1;
        double dd = i < 2 ? e : a, u = 0.0;
        if (dd > 0.0)
            u = na_clip(((x[0] - q[0]) * d[0] + (x[1] - q[1]) * d[1] + (x[2] - q[2]) * d[2]) / dd,
                        0.0, 1.0);
        cs[k] = i < 2 ? (double)i : u, ct[k++] = i < 2 ? u : (double)(i - 2);
    }
    double best = INFINITY;
    for (int i = 0; i < k; i++) {
        double g = 0.0;
        for (int j = 0; j < 3; j++) {
            double x = r[j] + cs[i] * d1[j] - ct[i] * d2[j];
            g += x * x;
        }
        if (g < best) best = g, *s_out = cs[i], *t_out = ct[i];
    }
    return best;
}

/* The exact segment-capsule distance (segment a + s u, s in [0, len]; capsule centre p, axis v,
 * half length h, radius r; world frame): the certified bound of an exact pair.  It does not
 * depend on the network's state at all: it is the true distance (up to rounding). */
static double exact_bound(const double *a, const double *u, double len, const double *p,
                          const double *v, double h, double r) {
    double d1[3], p2[3], d2[3];
    for (int j = 0; j < 3; j++) d1[j] = len * u[j], p2[j] = p[j] - h * v[j], d2[j] = 2 * h * v[j];
    return fmax(0.0, segment_segment(a, d1, p2, d2) - r);
}

/* ======================================================================================
 * Smoothing (5) and escape rows (6)-(7)
 * ====================================================================================== */
static double smooth_s(double d, double d1, double d2) {
    double x = na_clip((d - d1) / (d2 - d1), 0.0, 1.0);
    double s = sin(0.5 * M_PI * x);
    return s * s;
}

/* One escape row for a pair: row (n) = (O - C)^T Jc (Jc: 3 x n), bound *b.  dist_used: the
 * certified pair distance the thresholds apply to (never above |OC|; minus the radius for
 * surface distances); the row's direction and normalisation use O - C itself.  ref: the
 * reference velocity (reading measured / nominal; unused for self); vo: the obstacle point's
 * velocity (NULL: not used).  Returns 1 when the pair gives a row, 0 when it gives none. */
static int escape_row(const double *O, const double *C, double dist_used, const double *Jc,
                      ptrdiff_t n, int method, int reading, int normalise, double d1, double d2,
                      double hard_threshold, double hard_speed, double radius,
                      const double *ref, const double *vo, double *row, double *b_out) {
    double oc[3] = {C[0] - O[0], C[1] - O[1], C[2] - O[2]};
    double dist = sqrt(oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2]), b;
    if (dist < NA_CONTACT) return 0;
    for (ptrdiff_t j = 0; j < n; j++)
        row[j] = -(oc[0] * Jc[j] + oc[1] * Jc[n + j] + oc[2] * Jc[2 * n + j]);
    if (method == NA_METHOD_HARD) {
        if (!(dist_used < hard_threshold + radius)) return 0;
        b = -hard_speed;
    } else {
        double g = fmax(dist_used - radius, 0.0);
        if (!(g < d2)) return 0;
        double s = smooth_s(g, d1, d2), obst = 0.0;
        if (vo) obst = oc[0] * vo[0] + oc[1] * vo[1] + oc[2] * vo[2];
        if (reading == NA_READ_SELF) {
            b = s < 1.0 ? 0.0 : INFINITY;
        } else {
            double approach = obst;
            for (ptrdiff_t j = 0; j < n; j++) approach += row[j] * ref[j];
            b = s * fmax(0.0, approach);
        }
        b -= obst;
        if (!isfinite(b)) return 0;
    }
    double scale = normalise ? 1.0 / fmax(dist, NA_CONTACT) : 1.0;
    for (ptrdiff_t j = 0; j < n; j++) row[j] *= scale;
    /* The hard threshold's c is a speed of the row as it stands: [m/s] when normalised,
     * [m^2/s] when not; the smooth bound scales with its row. */
    *b_out = method == NA_METHOD_HARD ? b : b * scale;
    return 1;
}

/* Joint velocity box with the joint limits folded in. */
static void velocity_box(ptrdiff_t n, const double *q, const double *vel_limits,
                         const double *q_range, const unsigned char *q_limited, int joint_limits,
                         double k, double a, double *lo, double *hi) {
    for (ptrdiff_t i = 0; i < n; i++) {
        double l = -vel_limits[i], h = vel_limits[i];
        if (joint_limits) {
            if (q_limited[i]) {
                h = fmin(h, k * (a * q_range[2 * i + 1] - q[i]));
                l = fmax(l, k * (a * q_range[2 * i] - q[i]));
            }
            if (l > h) { /* outside a * range: motion back inside only */
                h = fmax(h, 0.0);
                l = fmin(l, 0.0);
            }
            double x = fmin(l, h), y = fmax(l, h);
            l = x, h = y;
        }
        lo[i] = l, hi[i] = h;
    }
}

/* ======================================================================================
 * Small dense linear algebra
 * ====================================================================================== */
static void na_jacobi(double *A, double *V, ptrdiff_t s, double *eig) {
    for (ptrdiff_t i = 0; i < s; i++)
        for (ptrdiff_t j = 0; j < s; j++) V[i * s + j] = i == j;
    for (int sweep = 0; sweep < 60; sweep++) {
        double off = 0.0, diag = 0.0;
        for (ptrdiff_t i = 0; i < s; i++) {
            diag += A[i * s + i] * A[i * s + i];
            for (ptrdiff_t j = i + 1; j < s; j++) off += A[i * s + j] * A[i * s + j];
        }
        if (off <= 1e-32 * diag || off == 0.0) break;
        for (ptrdiff_t a = 0; a < s; a++)
            for (ptrdiff_t b = a + 1; b < s; b++) {
                double apq = A[a * s + b];
                if (apq == 0.0) continue;
                double theta = (A[b * s + b] - A[a * s + a]) / (2.0 * apq);
                double t = (theta >= 0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                double cs = 1.0 / sqrt(t * t + 1.0), sn = t * cs;
                for (ptrdiff_t k = 0; k < s; k++) {
                    double x = A[k * s + a], y = A[k * s + b];
                    A[k * s + a] = cs * x - sn * y;
                    A[k * s + b] = sn * x + cs * y;
                }
                for (ptrdiff_t k = 0; k < s; k++) {
                    double x = A[a * s + k], y = A[b * s + k];
                    A[a * s + k] = cs * x - sn * y;
                    A[b * s + k] = sn * x + cs * y;
                }
                for (ptrdiff_t k = 0; k < s; k++) {
                    double x = V[k * s + a], y = V[k * s + b];
                    V[k * s + a] = cs * x - sn * y;
                    V[k * s + b] = sn * x + cs * y;
                }
            }
    }
    for (ptrdiff_t i = 0; i < s; i++) eig[i] = A[i * s + i];
}

/* Solve M x = r in place (partial pivoting); returns 0 if M is singular. */
static int na_solve(double *M, double *r, ptrdiff_t s) {
    for (ptrdiff_t col = 0; col < s; col++) {
        ptrdiff_t piv = col;
        for (ptrdiff_t i = col + 1; i < s; i++)
            if (fabs(M[i * s + col]) > fabs(M[piv * s + col])) piv = i;
        if (M[piv * s + col] == 0.0) return 0;
        if (piv != col) {
            for (ptrdiff_t j = 0; j < s; j++) {
                double t = M[col * s + j];
                M[col * s + j] = M[piv * s + j];
                M[piv * s + j] = t;
            }
            double t = r[col];
            r[col] = r[piv];
            r[piv] = t;
        }
        for (ptrdiff_t i = col + 1; i < s; i++) {
            double f = M[i * s + col] / M[col * s + col];
            if (f == 0.0) continue;
            for (ptrdiff_t j = col; j < s; j++) M[i * s + j] -= f * M[col * s + j];
            r[i] -= f * r[col];
        }
    }
    for (ptrdiff_t i = s - 1; i >= 0; i--) {
        double t = r[i];
        for (ptrdiff_t j = i + 1; j < s; j++) t -= M[i * s + j] * r[j];
        r[i] = t / M[i * s + i];
    }
    return 1;
}

/* J^T (J J^T + 1e-12 I)^-1 y for an m x n J (m <= 6): the minimum-norm velocity. */
static void min_norm(const double *J, const double *y, ptrdiff_t m, ptrdiff_t n, double *out) {
    double A[36], x[6];
    for (ptrdiff_t a = 0; a < m; a++) {
        for (ptrdiff_t b = 0; b < m; b++) {
            double s = a == b ? 1e-12 : 0.0;
            for (ptrdiff_t j = 0; j < n; j++) s += J[a * n + j] * J[b * n + j];
            A[a * m + b] = s;
        }
        x[a] = y[a];
    }
    int solved = na_solve(A, x, m); /* singular only with NaN entries: NaN out, refused later */
    for (ptrdiff_t j = 0; j < n; j++) {
        double s = 0.0;
        for (ptrdiff_t a = 0; a < m; a++) s += J[a * n + j] * x[a];
        out[j] = solved ? s : NAN;
    }
}

/* J^+ y with numpy.linalg.pinv's cut-off (singular values below max(m, n) eps s_max are 0). */
static void na_pinv_apply(const double *J, const double *y, ptrdiff_t m, ptrdiff_t n,
                          double *out) {
    double A[36], U[36], eig[6], top = 0.0, x[6];
    for (ptrdiff_t a = 0; a < m; a++)
        for (ptrdiff_t b = 0; b < m; b++) {
            double s = 0.0;
            for (ptrdiff_t j = 0; j < n; j++) s += J[a * n + j] * J[b * n + j];
            A[a * m + b] = s;
        }
    na_jacobi(A, U, m, eig);
    for (ptrdiff_t i = 0; i < m; i++) top = fmax(top, sqrt(fmax(eig[i], 0.0)));
    double cut = (double)(m > n ? m : n) * 2.220446049250313e-16 * top;
    for (ptrdiff_t i = 0; i < m; i++) {
        double sv = sqrt(fmax(eig[i], 0.0)), uy = 0.0;
        for (ptrdiff_t a = 0; a < m; a++) uy += U[a * m + i] * y[a];
        x[i] = sv > cut ? uy / eig[i] : 0.0;
    }
    for (ptrdiff_t j = 0; j < n; j++) {
        double s = 0.0;
        for (ptrdiff_t a = 0; a < m; a++) {
            double ux = 0.0;
            for (ptrdiff_t i = 0; i < m; i++) ux += U[a * m + i] * x[i];
            s += J[a * n + j] * ux;
        }
        out[j] = s;
    }
}

/* Rotation vector (axis times angle, [rad]) of a rotation matrix: MuJoCo's mju_mat2Quat then
 * mju_quat2Vel(., ., 1), written out. */
static void rotation_vector(const double *mat, double *out) {
    double q[4];
    if (mat[0] + mat[4] + mat[8] > 0) {
        q[0] = 0.5 * sqrt(1 + mat[0] + mat[4] + mat[8]);
        q[1] = 0.25 * (mat[7] - mat[5]) / q[0];
        q[2] = 0.25 * (mat[2] - mat[6]) / q[0];
        q[3] = 0.25 * (mat[3] - mat[1]) / q[0];
    } else if (mat[0] > mat[4] && mat[0] > mat[8]) {
        q[1] = 0.5 * sqrt(1 + mat[0] - mat[4] - mat[8]);
        q[0] = 0.25 * (mat[7] - mat[5]) / q[1];
        q[2] = 0.25 * (mat[1] + mat[3]) / q[1];
        q[3] = 0.25 * (mat[2] + mat[6]) / q[1];
    } else if (mat[4] > mat[8]) {
        q[2] = 0.5 * sqrt(1 - mat[0] + mat[4] - mat[8]);
        q[0] = 0.25 * (mat[2] - mat[6]) / q[2];
        q[1] = 0.25 * (mat[1] + mat[3]) / q[2];
        q[3] = 0.25 * (mat[5] + mat[7]) / q[2];
    } else {
        q[3] = 0.5 * sqrt(1 - mat[0] - mat[4] + mat[8]);
        q[0] = 0.25 * (mat[3] - mat[1]) / q[3];
        q[1] = 0.25 * (mat[2] + mat[6]) / q[3];
        q[2] = 0.25 * (mat[5] + mat[7]) / q[3];
    }
    double qn = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int i = 0; i < 4; i++) q[i] /= qn;
    double s = sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (s < 1e-15) {
        out[0] = out[1] = out[2] = 0.0;
        return;
    }
    double angle = 2.0 * atan2(s, q[0]);
    if (angle > M_PI) angle -= 2.0 * M_PI;
    for (int i = 0; i < 3; i++) out[i] = q[i + 1] / s * angle;
}

#include "_qp.h" /* the exact dense QP (Goldfarb-Idnani): the check of every tick */

/* ======================================================================================
 * IDNN (11) for one problem: rho (p), sigma (m); L (p x n), b (p), J (m x n), rdot (m),
 * box [lo, hi] (n); c = h / eps.
 * ====================================================================================== */
typedef struct {
    const double *L, *b, *J, *rdot, *lo, *hi;
    ptrdiff_t p, m, n;
} na_qp;

static void idnn_output(const double *r, const double *s, const double *L, const double *J,
                        const double *lo, const double *hi, ptrdiff_t p, ptrdiff_t m, ptrdiff_t n,
                        double *v) {
    for (ptrdiff_t j = 0; j < n; j++) {
        double u = 0.0;
        for (ptrdiff_t i = 0; i < p; i++) u -= L[i * n + j] * r[i];
        for (ptrdiff_t i = 0; i < m; i++) u += J[i * n + j] * s[i];
        v[j] = na_clip(u, lo[j], hi[j]);
    }
}

static void idnn_steps(double *r, double *s, const double *L, const double *b, const double *J,
                       const double *rd, const double *lo, const double *hi, double c,
                       ptrdiff_t p, ptrdiff_t m, ptrdiff_t n, ptrdiff_t n_steps, double *v,
                       double *dr, double *ds) {
    for (ptrdiff_t it = 0; it < n_steps; it++) {
        idnn_output(r, s, L, J, lo, hi, p, m, n, v);
        for (ptrdiff_t i = 0; i < p; i++) {
            double lv = 0.0;
            for (ptrdiff_t j = 0; j < n; j++) lv += L[i * n + j] * v[j];
            double a = r[i] + lv - b[i];
            dr[i] = r[i] - (a > 0.0 ? a : 0.0);
        }
        for (ptrdiff_t i = 0; i < m; i++) {
            double jv = 0.0;
            for (ptrdiff_t j = 0; j < n; j++) jv += J[i * n + j] * v[j];
            ds[i] = jv - rd[i];
        }
        for (ptrdiff_t i = 0; i < p; i++) r[i] -= c * dr[i];
        for (ptrdiff_t i = 0; i < m; i++) s[i] -= c * ds[i];
    }
}

/* Largest KKT residual of (8) at v with multipliers rho: equality, inequality, dual sign,
 * complementarity, box. */
static double kkt_residual(const na_qp *q, const double *rho, const double *v) {
    double worst = 0.0;
    for (ptrdiff_t i = 0; i < q->m; i++) {
        double s = -q->rdot[i];
        for (ptrdiff_t j = 0; j < q->n; j++) s += q->J[i * q->n + j] * v[j];
        worst = fmax(worst, fabs(s));
    }
    for (ptrdiff_t i = 0; i < q->p; i++) {
        double s = -q->b[i];
        for (ptrdiff_t j = 0; j < q->n; j++) s += q->L[i * q->n + j] * v[j];
        worst = fmax(worst, fmax(0.0, s));
        worst = fmax(worst, fmax(0.0, -rho[i]));
        worst = fmax(worst, fabs(rho[i] * s));
    }
    for (ptrdiff_t j = 0; j < q->n; j++)
        worst = fmax(worst, fmax(fmax(q->lo[j] - v[j], v[j] - q->hi[j]), 0.0));
    return worst;
}

/* The exact solution of (8) that checks every tick, and what the check found. */
typedef struct {
    double *work;                            /* na_exact_work_size(n, m, p) doubles */
    double *v_star, *y_eq, *y_in, *y_box;    /* (8)'s solution and multipliers: n, m, p, n */
    double *farkas;                          /* m + p + 2n: the certificate when infeasible */
    double error;  /* |v_network - v*|_inf [rad/s] (NAN: (8) has no solution) */
    double margin; /* the certificate's margin (NAN unless certified infeasible) */
    int iterations;
} na_exact;

NA_EXPORT long long na_exact_work_size(long long n, long long m, long long p) {
    return (long long)na_qp_work_size(n, m, p) + 2 * p + 4 * n + 1;
}

/* The check of a tick whose network output is v (n, in and out), state (rho, sigma):
 * - (8) solved exactly, |v - v*|_inf <= tol: ok, the network's v stands;
 * - solved, farther: lagging, v = v* and the network's state is moved to the exact
 *   multipliers (its equilibrium, v* = P_box(-L^T rho + J^T sigma)): no progress is lost and
 *   the next tick starts converged;
 * - certified infeasible (a Farkas vector, margin > 0): the safe fallback, the velocity
 *   closest to the clipped J^+ rdot that keeps every escape row and the box; sigma restarts
 *   from zero (there is no equality multiplier to wind up towards).  If even the rows and the
 *   box have no common point, every row is relaxed by the least uniform amount that leaves
 *   a velocity (b -> b + t, by bisection): unsafe.
 * Bounded cost: a few active-set changes per row (no iteration to a tolerance).  Returns the
 * status. */
static int idnn_check(const na_qp *q, double *rho, double *sigma, double tol, double *v,
                      na_exact *x) {
    ptrdiff_t p = q->p, m = q->m, n = q->n;
    double *qw = x->work, *scratch = qw + na_qp_work_size(n, m, p);
    double *bs = scratch, *yfall = bs + p, *v_ref = yfall + p, *ybox = v_ref + n;
    double *ffall = x->farkas + m + p + 2 * n, mfall;
    int it2;
    int st = na_qp_solve(n, m, p, q->J, q->rdot, q->L, q->b, q->lo, q->hi, NULL, x->v_star,
                         x->y_eq, x->y_in, x->y_box, x->farkas, &x->margin, qw, &x->iterations);
    if (st == NA_QP_SOLVED) {
        double err = 0.0;
        for (ptrdiff_t j = 0; j < n; j++) err = fmax(err, fabs(v[j] - x->v_star[j]));
        x->error = err;
        if (err <= tol) return NA_STATUS_OK;
        for (ptrdiff_t j = 0; j < n; j++) v[j] = na_clip(x->v_star[j], q->lo[j], q->hi[j]);
        if (p) memcpy(rho, x->y_in, sizeof(double) * (size_t)p);
        if (m) memcpy(sigma, x->y_eq, sizeof(double) * (size_t)m);
        return NA_STATUS_LAGGING;
    }
    x->error = NAN;
    if (st != NA_QP_INFEASIBLE) x->margin = NAN; /* not certified (the solver's cap) */
    for (ptrdiff_t i = 0; i < m; i++) sigma[i] = 0.0;
    na_pinv_apply(q->J, q->rdot, m, n, v_ref);
    for (ptrdiff_t j = 0; j < n; j++) v_ref[j] = na_clip(v_ref[j], q->lo[j], q->hi[j]);
    int fb = na_qp_solve(n, 0, p, NULL, NULL, q->L, q->b, q->lo, q->hi, v_ref, v, NULL, yfall,
                         ybox, ffall, &mfall, qw, &it2);
    if (fb != NA_QP_SOLVED) {
        /* Unsafe: the rows are relaxed by the least uniform amount t that leaves a velocity
         * (bisection; t = max(-b) always does: v = 0 is in the box), then the projection. */
        double t_lo = 0.0, t_hi = 0.0;
        for (ptrdiff_t i = 0; i < p; i++) t_hi = fmax(t_hi, -q->b[i]);
        for (ptrdiff_t j = 0; j < n; j++) v[j] = na_clip(0.0, q->lo[j], q->hi[j]);
        for (int k = 0; k < 30 && t_hi - t_lo > 1e-9 * (1.0 + t_hi); k++) {
            double t = 0.5 * (t_lo + t_hi);
            for (ptrdiff_t i = 0; i < p; i++) bs[i] = q->b[i] + t;
            if (na_qp_solve(n, 0, p, NULL, NULL, q->L, bs, q->lo, q->hi, v_ref, ybox + n, NULL,
                            yfall, ybox, ffall, &mfall, qw, &it2) == NA_QP_SOLVED)
                t_hi = t;
            else
                t_lo = t;
        }
        for (ptrdiff_t i = 0; i < p; i++) bs[i] = q->b[i] + t_hi;
        if (na_qp_solve(n, 0, p, NULL, NULL, q->L, bs, q->lo, q->hi, v_ref, ybox + n, NULL,
                        yfall, ybox, ffall, &mfall, qw, &it2) == NA_QP_SOLVED)
            memcpy(v, ybox + n, sizeof(double) * (size_t)n);
    }
    x->iterations += it2;
    for (ptrdiff_t j = 0; j < n; j++) v[j] = na_clip(v[j], q->lo[j], q->hi[j]); /* rounding */
    double worst = 0.0;
    for (ptrdiff_t i = 0; i < p; i++) {
        double lv = -q->b[i];
        for (ptrdiff_t j = 0; j < n; j++) lv += q->L[i * n + j] * v[j];
        worst = fmax(worst, lv);
    }
    return worst > 1e-6 ? NA_STATUS_UNSAFE : NA_STATUS_INFEASIBLE;
}

/* ======================================================================================
 * The controller context: configuration, the arm, the obstacles, bound MjData views, state,
 * inputs and outputs.  Listed once: P(type, name) a pointer, I(name) an int64, D(name) a
 * double.  neuroavoid.nets.core builds the matching ctypes structure from na_ctrl_fields().
 * ====================================================================================== */
#define NA_CTRL_FIELDS(P, I, D)                                                                \
    /* configuration */                                                                        \
    I(n) I(n_links) I(n_obst) I(n_pairs) I(q) I(m_task) I(method) I(reading) I(normalise)      \
    I(obstacle_velocity) I(joint_limits) I(surface) I(orientation)                             \
    D(d1) D(d2) D(eps_gpnn) D(eps_idnn) D(step_scale) D(dt) D(feedback_gain)                   \
    D(hard_threshold) D(hard_escape_speed) D(idnn_tol) D(jl_gain) D(jl_margin)                 \
    D(blocked_tolerance) D(blocked_time) D(prime_tol) I(prime_steps)                           \
    /* the arm */                                                                              \
    P(long long, qpos_adr) P(long long, dof_adr) P(long long, jnt_id) P(long long, jnt_slide)  \
    I(ee_body) P(double, ee_off) P(double, ee_rot) P(unsigned char, ee_mask)                   \
    P(long long, end_body) P(double, end_off) P(unsigned char, link_mask) P(double, radii)     \
    P(double, vel_limits) P(double, q_range) P(unsigned char, q_limited)                       \
    P(long long, pair_link) P(long long, pair_obst) P(double, a_norms) P(long long, actuator)  \
    /* the obstacles: polytopes in their frames (body or geom) */                              \
    P(long long, obst_kind) P(long long, obst_id) P(double, A_local) P(double, e_local)        \
    P(long long, n_facets) P(double, V_local) P(long long, n_verts) I(nv)                      \
    P(double, ball_local) D(cull_distance)                                                     \
    /* exact shapes in their geom frames (obst_shape: SHAPE_*; obst_size: radius, half length  \
     * along the frame's z axis, 2 per obstacle); a polytope's entries are unused */           \
    P(long long, obst_shape) P(double, obst_size)                                              \
    /* self pairs: link indices (2 per pair), thresholds on the surface distance */            \
    I(n_self) P(long long, self_pair) D(self_d1) D(self_d2)                                    \
    /* views of MjData fields (bound per MjData) */                                            \
    P(double, qpos) P(double, qvel) P(double, xpos) P(double, xmat) P(double, xanchor)         \
    P(double, xaxis) P(double, geom_xpos) P(double, geom_xmat) P(double, ctrl)                 \
    /* inputs of a tick */                                                                     \
    D(time) P(double, target) I(vel_given) P(double, vel_in)                                   \
    /* state */                                                                                \
    I(started) P(double, gw) P(double, gnu) P(double, rho_pair)                                \
    P(unsigned char, rho_present) P(double, sigma) P(double, last_v) P(long long, off_ticks)   \
    I(has_last_v) I(has_prev) D(prev_time) P(double, prev_pos) P(double, prev_mat)             \
    /* outputs */                                                                              \
    P(double, qdot) I(status) D(idnn_residual) P(double, O) P(double, C) P(double, dist)       \
    P(double, gpnn_res) P(double, gpnn_bound) P(unsigned char, culled) I(rows) P(double, L) P(double, b) P(long long, row_pair) P(double, lo) \
    P(double, hi) P(double, J) P(double, rdot_cmd) P(double, r) P(double, R) P(double, qd)     \
    P(double, q_now) P(double, seg) P(double, frame_pos) P(double, frame_vel)                  \
    P(double, point_vel) I(blocked) I(error_index)                                             \
    P(double, self_points) P(double, self_dist)                                                \
    D(stage_kinematics) D(stage_gpnn) D(stage_rows) D(stage_idnn)                              \
    /* work */                                                                                 \
    P(double, gseg) P(double, ge) P(double, rn)                                                \
    P(double, A_world) P(double, e_world) P(double, frame_rot) P(double, Jc) P(double, rho)    \
    P(double, Jc2)                                                                             \
    P(double, dr) P(double, ds) P(double, v) P(double, qp_work) P(double, v_star)             \
    P(double, y_eq) P(double, y_in) P(double, y_box) P(double, farkas) D(idnn_error)           \
    D(infeasibility_margin) I(qp_iterations)

#define NA_PTR(type, name) type *name;
#define NA_INT(name) long long name;
#define NA_DBL(name) double name;
typedef struct {
    NA_CTRL_FIELDS(NA_PTR, NA_INT, NA_DBL)
} na_ctrl;

#define NA_PTR_NAME(type, name) #name ":p "
#define NA_INT_NAME(name) #name ":i "
#define NA_DBL_NAME(name) #name ":d "
NA_EXPORT const char *na_ctrl_fields(void) {
    return NA_CTRL_FIELDS(NA_PTR_NAME, NA_INT_NAME, NA_DBL_NAME);
}
NA_EXPORT long long na_ctrl_size(void) { return (long long)sizeof(na_ctrl); }

/* World point of a body-fixed offset. */
static void body_point(const na_ctrl *c, long long body, const double *off, double *out) {
    const double *x = c->xpos + 3 * body, *R = c->xmat + 9 * body;
    for (int i = 0; i < 3; i++)
        out[i] = x[i] + R[3 * i] * off[0] + R[3 * i + 1] * off[1] + R[3 * i + 2] * off[2];
}

/* Translational (and rotational) Jacobian of a world point moved by the joints in mask, built
 * from joint axes and anchors (hinge: axis x (p - anchor), slide: axis): (3 or 6) x n. */
static void point_jacobian(const na_ctrl *c, const unsigned char *mask, const double *pt,
                           double *out, int rot) {
    long long n = c->n;
    for (long long i = 0; i < n; i++) {
        double col[6] = {0, 0, 0, 0, 0, 0};
        if (mask[i]) {
            const double *ax = c->xaxis + 3 * c->jnt_id[i];
            if (c->jnt_slide[i]) {
                col[0] = ax[0], col[1] = ax[1], col[2] = ax[2];
            } else {
                const double *an = c->xanchor + 3 * c->jnt_id[i];
                double r0 = pt[0] - an[0], r1 = pt[1] - an[1], r2 = pt[2] - an[2];
                col[0] = ax[1] * r2 - ax[2] * r1;
                col[1] = ax[2] * r0 - ax[0] * r2;
                col[2] = ax[0] * r1 - ax[1] * r0;
                col[3] = ax[0], col[4] = ax[1], col[5] = ax[2];
            }
        }
        for (int r = 0; r < (rot ? 6 : 3); r++) out[r * n + i] = col[r];
    }
}

/* Obstacles: world half-spaces from each frame's pose, and the frames' velocities (given, or
 * finite differences of the poses between ticks: linear, and angular from the rotation). */
static int obstacles_tick(na_ctrl *c) {
    long long q = c->q;
    double dt = c->has_prev ? c->time - c->prev_time : 0.0;
    for (long long j = 0; j < c->n_obst; j++) {
        long long id = c->obst_id[j];
        const double *pos = c->obst_kind[j] == NA_FRAME_GEOM ? c->geom_xpos + 3 * id
                                                             : c->xpos + 3 * id;
        const double *R = c->obst_kind[j] == NA_FRAME_GEOM ? c->geom_xmat + 9 * id
                                                           : c->xmat + 9 * id;
        for (int i = 0; i < 3; i++) c->frame_pos[3 * j + i] = pos[i];
        memcpy(c->frame_rot + 9 * j, R, 9 * sizeof(double));
        for (long long i = 0; i < c->n_facets[j]; i++) {
            const double *a = c->A_local + 3 * (q * j + i);
            double *aw = c->A_world + 3 * (q * j + i), e = c->e_local[q * j + i];
            for (int r = 0; r < 3; r++) {
                aw[r] = R[3 * r] * a[0] + R[3 * r + 1] * a[1] + R[3 * r + 2] * a[2];
                e += aw[r] * pos[r];
            }
            if (!isfinite(e) || !isfinite(aw[0] + aw[1] + aw[2])) return NA_ERR_NONFINITE;
            c->e_world[q * j + i] = e;
        }
        double *fv = c->frame_vel + 6 * j;
        if (c->vel_given) {
            for (int i = 0; i < 3; i++) fv[i] = c->vel_in[3 * j + i], fv[3 + i] = 0.0;
        } else if (c->has_prev && dt > 0) {
            const double *pp = c->prev_pos + 3 * j, *pm = c->prev_mat + 9 * j;
            double D[9]; /* R prev^T: the rotation over the interval, in the world */
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++)
                    D[3 * a + b] = R[3 * a] * pm[3 * b] + R[3 * a + 1] * pm[3 * b + 1] +
                                   R[3 * a + 2] * pm[3 * b + 2];
            double w[3];
            rotation_vector(D, w);
            for (int i = 0; i < 3; i++) fv[i] = (pos[i] - pp[i]) / dt, fv[3 + i] = w[i] / dt;
        } else {
            for (int i = 0; i < 6; i++) fv[i] = 0.0;
        }
        memcpy(c->prev_pos + 3 * j, pos, 3 * sizeof(double));
        memcpy(c->prev_mat + 9 * j, R, 9 * sizeof(double));
    }
    c->prev_time = c->time;
    c->has_prev = 1;
    return NA_ERR_OK;
}

/* GPNN problem (1) of pair p for this tick: the segment frame (u, len) and the facet offsets
 * shifted to the segment start. */
static int gpnn_problem(na_ctrl *c, long long p) {
    long long q = c->q, link = c->pair_link[p], ob = c->pair_obst[p];
    const double *p1 = c->seg + 6 * link, *A = c->A_world + 3 * q * ob;
    double *g = c->gseg + 4 * p;
    int err = segment_frame(p1, p1 + 3, g, g + 3);
    if (err) {
        c->error_index = link;
        return err;
    }
    for (long long i = 0; i < c->n_facets[ob]; i++)
        c->ge[q * p + i] = c->e_world[q * ob + i] -
                           (A[3 * i] * p1[0] + A[3 * i + 1] * p1[1] + A[3 * i + 2] * p1[2]);
    return NA_ERR_OK;
}

/* Broad phase: a lower bound on pair p's distance from the obstacle's bounding ball (centre
 * and radius in its frame, ball_local: 4 per obstacle) and the segment a + s u. */
static double ball_bound(const na_ctrl *c, long long p, const double *a, const double *u,
                         double len) {
    long long ob = c->pair_obst[p];
    const double *b = c->ball_local + 4 * ob, *R = c->frame_rot + 9 * ob;
    const double *pos = c->frame_pos + 3 * ob;
    double x[3], t = 0.0, dd = 0.0;
    for (int i = 0; i < 3; i++)
        x[i] = pos[i] + R[3 * i] * b[0] + R[3 * i + 1] * b[1] + R[3 * i + 2] * b[2] - a[i];
    t = na_clip(x[0] * u[0] + x[1] * u[1] + x[2] * u[2], 0.0, len);
    for (int i = 0; i < 3; i++) dd += (x[i] - t * u[i]) * (x[i] - t * u[i]);
    return fmax(0.0, sqrt(dd) - b[3]);
}

/* Pair p against an exact sphere or capsule: the projection network from the carried state
 * (cold start: mid-segment, run to the equilibrium), its points, residual and the exact
 * distance as the certified bound.  The capsule's axis is the frame's z axis. */
/* Carry pair p's network state w (the obstacle point relative to the segment start a, and s)
 * to the next tick and write its O and C; returns |OC|. */
static double store_pair(na_ctrl *c, long long p, const double *a, const double *u,
                         const double *w) {
    double *gw = c->gw + 4 * p, dd = 0.0;
    for (int j = 0; j < 3; j++) {
        gw[j] = w[j] + a[j];
        c->O[3 * p + j] = gw[j];
        c->C[3 * p + j] = a[j] + w[3] * u[j];
        dd += (c->C[3 * p + j] - gw[j]) * (c->C[3 * p + j] - gw[j]);
    }
    gw[3] = w[3];
    return sqrt(dd);
}

static void exact_pair(na_ctrl *c, long long p, const double *a, const double *u, double len) {
    long long ob = c->pair_obst[p];
    const double *R = c->frame_rot + 9 * ob, *pos = c->frame_pos + 3 * ob;
    double r = c->obst_size[2 * ob];
    double h = c->obst_shape[ob] == NA_SHAPE_CAPSULE ? c->obst_size[2 * ob + 1] : 0.0;
    double v[3] = {R[2], R[5], R[8]}, pc[3], w[4], *gw = c->gw + 4 * p;
    for (int j = 0; j < 3; j++) pc[j] = pos[j] - a[j];
    if (!c->started) {
        for (int j = 0; j < 3; j++) w[j] = 0.5 * len * u[j];
        w[3] = 0.5 * len;
        for (long long steps = 0; steps < c->prime_steps; steps += 500) {
            if (!(exact_residual(w, pc, v, h, r, u, len) > c->prime_tol)) break;
            exact_steps(w, pc, v, h, r, u, len, c->step_scale, 500);
        }
    } else {
        for (int j = 0; j < 3; j++) w[j] = gw[j] - a[j];
        w[3] = gw[3];
    }
    double hs = c->step_scale * c->eps_gpnn; /* the stable step (see exact_parts) */
    long long n_steps = (long long)ceil(c->dt / hs - 1e-9);
    double cstep = n_steps ? c->dt / (double)n_steps / c->eps_gpnn : 0.0;
    exact_steps(w, pc, v, h, r, u, len, cstep, n_steps);
    c->gpnn_res[p] = exact_residual(w, pc, v, h, r, u, len);
    double oc = store_pair(c, p, a, u, w);
    double bound = exact_bound(a, u, len, pos, v, h, r);
    c->gpnn_bound[p] = bound;
    c->dist[p] = fmin(oc, bound);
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
#define NA_PRUNE_KEEP (NA_PRUNE_SKELETON + NA_PRUNE_LOCAL)

/* The kept facets of nf (nf > NA_PRUNE_ABOVE) in idx, ascending; returns their number. */
NA_EXPORT long long na_prune_select(const double *A, const double *e, const double *nu,
                                    const double *u, double s, long long nf, long long *idx) {
    double heap[NA_PRUNE_LOCAL], C[3] = {s * u[0], s * u[1], s * u[2]};
    long long hid[NA_PRUNE_LOCAL], k = 0;
    for (long long i = NA_PRUNE_SKELETON; i < nf; i++) { /* a min-heap of the best scores */
        const double *row = A + 3 * i;
        double v = row[0] * C[0] + row[1] * C[1] + row[2] * C[2] - e[i];
        if (nu[i] < 0.0) v += 1e6;
        long long j;
        if (k < NA_PRUNE_LOCAL) {
            j = k++;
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
                if (l < k && heap[l] < mv) m = l, mv = heap[l];
                if (r < k && heap[r] < mv) m = r;
                if (m == j) break;
                heap[j] = heap[m], hid[j] = hid[m];
                j = m;
            }
            heap[j] = v, hid[j] = i;
        }
    }
    long long n = 0;
    for (long long i = 0; i < NA_PRUNE_SKELETON; i++) idx[n++] = i;
    for (long long i = 0; i < k; i++) idx[n++] = hid[i];
    for (long long i = NA_PRUNE_SKELETON + 1; i < n; i++) /* a fixed order of rows */
        for (long long j = i; j > NA_PRUNE_SKELETON && idx[j - 1] > idx[j]; j--) {
            long long t = idx[j];
            idx[j] = idx[j - 1], idx[j - 1] = t;
        }
    return n;
}

static int gpnn_tick(na_ctrl *c) {
    long long P = c->n_pairs, q = c->q;
    for (long long p = 0; p < P; p++) {
        int err = gpnn_problem(c, p);
        if (err) return err;
    }
    for (long long p = 0; p < P; p++) {
        long long ob = c->pair_obst[p], nf = c->n_facets[ob];
        const double *a = c->seg + 6 * c->pair_link[p], *A = c->A_world + 3 * q * ob;
        const double *u = c->gseg + 4 * p, *e = c->ge + q * p;
        double len = u[3], *gw = c->gw + 4 * p, *gnu = c->gnu + q * p, w[4];
        c->culled[p] = 0;
        if (c->started) { /* far beyond the thresholds: the network pauses, the ball bound */
            double lb = ball_bound(c, p, a, u, len);
            if (lb - (c->surface ? c->radii[c->pair_link[p]] : 0.0) > c->cull_distance) {
                c->culled[p] = 1;
                c->dist[p] = c->gpnn_bound[p] = lb;
                c->gpnn_res[p] = NAN;
                for (int j = 0; j < 3; j++) { /* the paused state's points */
                    c->O[3 * p + j] = gw[j];
                    c->C[3 * p + j] = a[j] + gw[3] * u[j];
                }
                continue;
            }
        }
        if (c->obst_shape[ob] != NA_SHAPE_POLYTOPE) {
            exact_pair(c, p, a, u, len);
            continue;
        }
        if (!c->started) { /* cold start at mid-segment */
            for (int j = 0; j < 3; j++) w[j] = 0.5 * len * u[j];
            w[3] = 0.5 * len;
            for (long long i = 0; i < nf; i++) gnu[i] = 0.0;
            if (nf > NA_PRUNE_ABOVE) { /* pruned: start where the link passes the obstacle */
                const double *b = c->ball_local + 4 * ob, *R = c->frame_rot + 9 * ob;
                const double *fp = c->frame_pos + 3 * ob;
                double x[3];
                for (int j = 0; j < 3; j++)
                    x[j] = fp[j] + R[3 * j] * b[0] + R[3 * j + 1] * b[1] + R[3 * j + 2] * b[2] - a[j];
                w[3] = na_clip(x[0] * u[0] + x[1] * u[1] + x[2] * u[2], 0.0, len);
                for (int j = 0; j < 3; j++) w[j] = x[j];
            }
        } else { /* the carried state: obstacle point in the world, s along the link */
            for (int j = 0; j < 3; j++) w[j] = gw[j] - a[j];
            w[3] = gw[3];
        }
        /* Many facets: the network runs on the kept subset (gathered), see na_prune_select. */
        const double *Au = A, *eu = e;
        double *nuu = gnu, a_norm = c->a_norms[p];
        double As[3 * NA_PRUNE_KEEP], es[NA_PRUNE_KEEP], nus[NA_PRUNE_KEEP];
        long long idx[NA_PRUNE_KEEP], nfu = nf;
        if (nf > NA_PRUNE_ABOVE) {
            nfu = na_prune_select(A, e, gnu, u, w[3], nf, idx);
            for (long long i = 0; i < nfu; i++) {
                memcpy(As + 3 * i, A + 3 * idx[i], 3 * sizeof(double));
                es[i] = e[idx[i]], nus[i] = gnu[idx[i]];
            }
            Au = As, eu = es, nuu = nus, a_norm = fmin(a_norm, sqrt((double)nfu));
        }
        if (!c->started) { /* run to the equilibrium */
            double h = gpnn_h_over_eps(a_norm, c->step_scale);
            for (long long steps = 0; steps < c->prime_steps; steps += 500) {
                if (!(gpnn_residual(w, nuu, Au, eu, u, len, nfu, c->rn) > c->prime_tol)) break;
                gpnn_steps(w, nuu, Au, eu, u, len, h, nfu, 500, c->rn);
            }
        }
        double h = gpnn_h_over_eps(a_norm, c->step_scale) * c->eps_gpnn;
        long long n_steps = (long long)ceil(c->dt / h - 1e-9);
        double cstep = n_steps ? c->dt / (double)n_steps / c->eps_gpnn : 0.0;
        gpnn_steps(w, nuu, Au, eu, u, len, cstep, nfu, n_steps, c->rn);
        c->gpnn_res[p] = gpnn_residual(w, nuu, Au, eu, u, len, nfu, c->rn);
        double oc = store_pair(c, p, a, u, w);
        double bound = fmax(gpnn_bound(nuu, Au, eu, u, len, nfu),
                            primal_bound(c->O + 3 * p, c->C + 3 * p, a, u, len,
                                         c->V_local + 3 * c->nv * ob, c->n_verts[ob],
                                         c->frame_rot + 9 * ob, c->frame_pos + 3 * ob));
        if (nfu < nf) { /* only the kept facets carry multipliers to the next tick */
            memset(gnu, 0, (size_t)nf * sizeof(double));
            for (long long i = 0; i < nfu; i++) gnu[idx[i]] = nus[i];
        }
        c->gpnn_bound[p] = bound;
        c->dist[p] = fmin(oc, bound); /* never more than the certified bound */
    }
    c->started = 1;
    return NA_ERR_OK;
}

/* Closest points of the self pairs' segments (self_points: a, b per pair; self_dist: the
 * segment distance), every tick, whether or not a row is built. */
static void self_points_tick(na_ctrl *c) {
    for (long long k = 0; k < c->n_self; k++) {
        const double *sa = c->seg + 6 * c->self_pair[2 * k], *sb = c->seg + 6 * c->self_pair[2 * k + 1];
        double da[3], db[3], s = 0.0, t = 0.0, *pa = c->self_points + 6 * k, *pb = pa + 3;
        for (int j = 0; j < 3; j++) da[j] = sa[3 + j] - sa[j], db[j] = sb[3 + j] - sb[j];
        segment_closest(sa, da, sb, db, &s, &t);
        double dd = 0.0;
        for (int j = 0; j < 3; j++) {
            pa[j] = sa[j] + s * da[j], pb[j] = sb[j] + t * db[j];
            dd += (pa[j] - pb[j]) * (pa[j] - pb[j]);
        }
        c->self_dist[k] = sqrt(dd);
    }
}

/* Self rows after the obstacle rows (ids n_pairs + k): the escape row with C = a, O = b and
 * the relative Jacobian J_a - J_b, the smooth bound on the surface distance (radius: both
 * radii), no obstacle velocity. */
static long long self_rows_tick(na_ctrl *c, const double *ref, long long rows) {
    long long n = c->n;
    for (long long k = 0; k < c->n_self; k++) {
        long long la = c->self_pair[2 * k], lb = c->self_pair[2 * k + 1];
        double radius = c->radii[la] + c->radii[lb];
        const double *pa = c->self_points + 6 * k, *pb = pa + 3;
        if (!(c->self_dist[k] - radius < c->self_d2)) continue;
        point_jacobian(c, c->link_mask + n * la, pa, c->Jc, 0);
        point_jacobian(c, c->link_mask + n * lb, pb, c->Jc2, 0);
        for (long long i = 0; i < 3 * n; i++) c->Jc[i] -= c->Jc2[i];
        /* A pair whose distance no joint changes (rigidly linked points) gives no row. */
        double nn = 0.0, un[3];
        for (int j = 0; j < 3; j++) un[j] = (pa[j] - pb[j]) / fmax(c->self_dist[k], NA_CONTACT);
        for (long long j = 0; j < n; j++) {
            double g = un[0] * c->Jc[j] + un[1] * c->Jc[n + j] + un[2] * c->Jc[2 * n + j];
            nn += g * g;
        }
        if (!(sqrt(nn) >= NA_SELF_MIN_ROW)) continue;
        if (escape_row(pb, pa, c->self_dist[k], c->Jc, n, NA_METHOD_SMOOTH, (int)c->reading,
                       (int)c->normalise, c->self_d1, c->self_d2, 0.0, 0.0, radius, ref, NULL,
                       c->L + n * rows, c->b + rows)) {
            c->row_pair[rows] = c->n_pairs + k;
            rows++;
        }
    }
    return rows;
}

static long long rows_tick(na_ctrl *c) {
    long long n = c->n, rows = 0;
    if (c->method == NA_METHOD_NONE || c->n_pairs + c->n_self == 0) return 0;
    double ref[NA_MAX_JOINTS];
    if (c->reading == NA_READ_MEASURED)
        memcpy(ref, c->qd, sizeof(double) * (size_t)n);
    else if (c->reading == NA_READ_NOMINAL)
        min_norm(c->J, c->rdot_cmd, c->m_task, n, ref);
    for (long long p = 0; p < c->n_pairs; p++) {
        long long link = c->pair_link[p], ob = c->pair_obst[p];
        double radius = c->surface ? c->radii[link] : 0.0;
        const double *O = c->O + 3 * p, *fv = c->frame_vel + 6 * ob, *fp = c->frame_pos + 3 * ob;
        double *pv = c->point_vel + 3 * p, rel[3] = {O[0] - fp[0], O[1] - fp[1], O[2] - fp[2]};
        pv[0] = fv[0] + fv[4] * rel[2] - fv[5] * rel[1]; /* v + w x (O - frame) */
        pv[1] = fv[1] + fv[5] * rel[0] - fv[3] * rel[2];
        pv[2] = fv[2] + fv[3] * rel[1] - fv[4] * rel[0];
        double gap = c->dist[p] - radius;
        if (!(gap < (c->method == NA_METHOD_SMOOTH ? c->d2 : c->hard_threshold))) continue;
        point_jacobian(c, c->link_mask + n * link, c->C + 3 * p, c->Jc, 0);
        if (escape_row(O, c->C + 3 * p, c->dist[p], c->Jc, n, (int)c->method, (int)c->reading,
                       (int)c->normalise, c->d1, c->d2, c->hard_threshold, c->hard_escape_speed,
                       radius, ref, c->obstacle_velocity ? pv : NULL, c->L + n * rows,
                       c->b + rows)) {
            c->row_pair[rows] = p;
            rows++;
        }
    }
    return self_rows_tick(c, ref, rows);
}

/* One control period of the IDNN on problem q from its carried state (rho, sigma): Euler
 * steps, the KKT residual, and the exact check.  v (n) out; scratch dr (p), ds (m).  Returns
 * the status. */
static int qp_tick(const na_qp *q, double *rho, double *sigma, double dt, double eps, double tol,
                   double *v, double *dr, double *ds, double *residual, na_exact *x) {
    ptrdiff_t p = q->p, m = q->m, n = q->n;
    double norm2 = 0.0;
    for (ptrdiff_t i = 0; i < p * n; i++) norm2 += q->L[i] * q->L[i];
    for (ptrdiff_t i = 0; i < m * n; i++) norm2 += q->J[i] * q->J[i];
    double h = 1.0 / fmax(1.0, norm2);
    long long n_steps = (long long)ceil(dt / (h * eps) - 1e-9);
    double cstep = n_steps ? dt / (double)n_steps / eps : 0.0;
    idnn_steps(rho, sigma, q->L, q->b, q->J, q->rdot, q->lo, q->hi, cstep, p, m, n, n_steps, v,
               dr, ds);
    idnn_output(rho, sigma, q->L, q->J, q->lo, q->hi, p, m, n, v);
    *residual = kkt_residual(q, rho, v);
    return idnn_check(q, rho, sigma, tol, v, x);
}

static int idnn_tick(na_ctrl *c) {
    long long n = c->n, m = c->m_task, rows = c->rows;
    double norm2 = 0.0;
    for (long long i = 0; i < rows * n; i++) norm2 += c->L[i] * c->L[i];
    for (long long i = 0; i < m * n; i++) norm2 += c->J[i] * c->J[i];
    for (long long i = 0; i < rows; i++)
        if (!isfinite(c->b[i])) return NA_ERR_NONFINITE;
    if (!isfinite(norm2)) return NA_ERR_NONFINITE;
    for (long long i = 0; i < m; i++)
        if (!isfinite(c->rdot_cmd[i])) return NA_ERR_NONFINITE;
    for (long long i = 0; i < rows; i++) {
        long long p = c->row_pair[i];
        c->rho[i] = c->rho_present[p] ? c->rho_pair[p] : 0.0;
    }
    na_qp qp = {c->L, c->b, c->J, c->rdot_cmd, c->lo, c->hi, rows, m, n};
    na_exact x = {c->qp_work, c->v_star, c->y_eq, c->y_in, c->y_box, c->farkas, 0.0, 0.0, 0};
    c->status = qp_tick(&qp, c->rho, c->sigma, c->dt, c->eps_idnn, c->idnn_tol, c->v, c->dr,
                        c->ds, &c->idnn_residual, &x);
    c->idnn_error = x.error;
    c->infeasibility_margin = x.margin;
    c->qp_iterations = x.iterations;
    for (long long p = 0; p < c->n_pairs + c->n_self; p++) c->rho_present[p] = 0;
    for (long long i = 0; i < rows; i++) {
        c->rho_pair[c->row_pair[i]] = c->rho[i];
        c->rho_present[c->row_pair[i]] = 1;
    }
    return NA_ERR_OK;
}

/* One control tick on the bound views (kinematics must be current).  Returns an error code. */
NA_EXPORT long long na_tick(na_ctrl *c) {
    long long n = c->n;
    double c0 = now();
    for (long long i = 0; i < n; i++) {
        c->q_now[i] = c->qpos[c->qpos_adr[i]];
        c->qd[i] = c->qvel[c->dof_adr[i]];
    }
    body_point(c, c->ee_body, c->ee_off, c->r);
    const double *Rb = c->xmat + 9 * c->ee_body;
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            c->R[3 * a + b] = Rb[3 * a] * c->ee_rot[b] + Rb[3 * a + 1] * c->ee_rot[3 + b] +
                              Rb[3 * a + 2] * c->ee_rot[6 + b];
    point_jacobian(c, c->ee_mask, c->r, c->J, (int)c->orientation);
    for (long long l = 0; l < c->n_links; l++)
        for (int e = 0; e < 2; e++)
            body_point(c, c->end_body[2 * l + e], c->end_off + 6 * l + 3 * e,
                       c->seg + 6 * l + 3 * e);
    c->blocked = 0;
    if (c->has_last_v) {
        for (long long i = 0; i < n; i++) {
            double lv = c->last_v[i];
            int off = fabs(c->qd[i] - lv) > c->blocked_tolerance + 0.2 * fabs(lv);
            c->off_ticks[i] = off ? c->off_ticks[i] + 1 : 0;
            if ((double)c->off_ticks[i] * c->dt >= c->blocked_time - 1e-12) c->blocked = 1;
        }
    }
    int err = obstacles_tick(c);
    if (err) return err;
    double c1 = now();
    if (c->n_pairs) {
        err = gpnn_tick(c);
        if (err) return err;
    }
    self_points_tick(c);
    double c2 = now();
    const double *t = c->target; /* r (3), rdot (3), R (9), omega (3) */
    for (int j = 0; j < 3; j++) c->rdot_cmd[j] = t[3 + j] + c->feedback_gain * (t[j] - c->r[j]);
    if (c->orientation) {
        double E[9], e_o[3]; /* R_des R^T */
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++)
                E[3 * a + b] = t[6 + 3 * a] * c->R[3 * b] + t[6 + 3 * a + 1] * c->R[3 * b + 1] +
                               t[6 + 3 * a + 2] * c->R[3 * b + 2];
        rotation_vector(E, e_o);
        for (int j = 0; j < 3; j++) c->rdot_cmd[3 + j] = t[15 + j] + c->feedback_gain * e_o[j];
    }
    c->rows = rows_tick(c);
    velocity_box(n, c->q_now, c->vel_limits, c->q_range, c->q_limited, (int)c->joint_limits,
                 c->jl_gain, c->jl_margin, c->lo, c->hi);
    double c3 = now();
    err = idnn_tick(c);
    if (err) return err;
    memcpy(c->qdot, c->v, sizeof(double) * (size_t)n);
    if (c->ctrl)
        for (long long i = 0; i < n; i++) c->ctrl[c->actuator[i]] = c->v[i];
    memcpy(c->last_v, c->v, sizeof(double) * (size_t)n);
    c->has_last_v = 1;
    double c4 = now();
    c->stage_kinematics += c1 - c0;
    c->stage_gpnn += c2 - c1;
    c->stage_rows += c3 - c2;
    c->stage_idnn += c4 - c3;
    return NA_ERR_OK;
}

/* ======================================================================================
 * run()'s loop: MuJoCo's control callback runs the tick, the ground truth and the log at every
 * physics step (the tick at every substeps-th).  The run context is bound per thread.
 * ====================================================================================== */
typedef double (*na_geom_distance_fn)(const void *m, const void *d, int g1, int g2,
                                      double distmax, double *fromto);

#define NA_RUN_FIELDS(P, I, D)                                                                 \
    P(na_ctrl, ctrl) P(void, fn_geom_distance) I(substeps) I(n_ticks) I(step) I(done)          \
    I(stop) I(error) D(error_time) D(timestep) P(double, mocap_pos) P(long long, mocap_id)     \
    P(double, frames) P(double, vels) P(double, task) P(int, warn_number)                \
    I(warn_stride) P(long long, fatal_warning) P(long long, warning_seen)                      \
    P(long long, probe_geom) P(double, probe_radius) P(long long, coll_start)                  \
    P(double, swept_prev) D(swept_min_step) P(long long, log_swept_steps)                      \
    P(long long, coll_geom) P(long long, arm_geom) I(n_arm_geoms) P(long long, obst_geom)      \
    I(touching) I(touched) D(last_exit) I(full)                                                \
    I(n_self_truth) P(long long, self_truth) D(self_truth_cap) P(double, log_self_distance)    \
    P(double, log_t) P(double, log_q) P(double, log_qdot_cmd) P(double, log_qdot)              \
    P(double, log_r_des) P(double, log_r) P(double, log_rdot_des) P(double, log_rdot)          \
    P(double, log_orientation_error) P(double, log_obstacle_pos)                               \
    P(double, log_gpnn_distance) P(double, log_gpnn_residual) P(double, log_gpnn_bound)       \
    P(double, log_segment_distance)                                                            \
    P(double, log_clearance) P(long long, log_contacts) P(long long, log_contact_geom)         \
    P(long long, log_contact_steps) P(double, log_objective) P(double, log_idnn_residual) P(double, log_idnn_error)            \
    P(double, log_infeasibility_margin) P(long long, log_status)             \
    P(unsigned char, log_blocked) P(long long, log_active_rows) P(double, log_tick_s)          \
    P(double, log_physics_s) P(double, log_truth_s)                                            \
    P(double, log_J) P(double, log_rdot_cmd) P(double, log_L) P(double, log_b)                 \
    P(long long, log_row_pair) P(double, log_lo) P(double, log_hi) P(double, log_O)            \
    P(double, log_C) P(double, log_point_vel) P(double, log_farkas) P(double, log_self_points)

typedef struct {
    NA_RUN_FIELDS(NA_PTR, NA_INT, NA_DBL)
} na_run;

NA_EXPORT const char *na_run_fields(void) {
    return NA_RUN_FIELDS(NA_PTR_NAME, NA_INT_NAME, NA_DBL_NAME);
}
NA_EXPORT long long na_run_size(void) { return (long long)sizeof(na_run); }

static _Thread_local na_run *na_current;
NA_EXPORT void na_bind(na_run *r) { na_current = r; }

enum { NA_STOP_NONE = 0, NA_STOP_WARNING = 1, NA_STOP_ERROR = 2, NA_STOP_DONE = 3 };

/* Arm-obstacle contacts at the current state (physics step j), from distances (whatever the
 * collision filtering): penetrating (arm geom, obstacle geom) pairs.  Between two samples a
 * fast obstacle could pass through a geom unseen: an obstacle translated by D over a step has
 * distance >= (d_prev + d_now - |D|) / 2 to a geom all along (the distance is convex and
 * |D|-Lipschitz along the translation), so where d_prev + d_now < |D| a contact between the
 * samples cannot be excluded: *swept counts those pairs (obstacles moving more than
 * swept_min_step per step only; the arm's own motion over one step is neglected). */
static void contacts_now(na_run *r, const void *m, const void *d, long long j, long long *hits,
                         long long *first, long long *swept) {
    na_geom_distance_fn dist = (na_geom_distance_fn)r->fn_geom_distance;
    na_ctrl *c = r->ctrl;
    long long no = c->n_obst;
    *hits = 0, *first = -1, *swept = 0;
    for (long long o = 0; o < no; o++) {
        const double *now = r->frames + 3 * no * j + 3 * o;
        double din = 0.0, dout = 0.0;
        for (int i = 0; i < 3; i++) {
            double a = j > 0 ? now[i] - now[i - 3 * no] : 0.0, b = now[i + 3 * no] - now[i];
            din += a * a, dout += b * b;
        }
        din = sqrt(din), dout = sqrt(dout);
        double reach = fmax(din, dout);
        int fast = reach > r->swept_min_step;
        for (long long g = 0; g < r->n_arm_geoms; g++) {
            double dd = dist(m, d, (int)r->obst_geom[o], (int)r->arm_geom[g], fast ? reach : 0.0,
                             NULL);
            double *prev = r->swept_prev + no * g + o;
            if (dd < 0) {
                if (*first < 0) *first = r->arm_geom[g];
                (*hits)++;
            } else if (fast && j > 0 && din > r->swept_min_step && *prev + dd < din) {
                (*swept)++;
            }
            *prev = fast ? fmax(dd, 0.0) : INFINITY; /* not fast: far enough for the next step */
        }
    }
}

static void truth_and_log(na_run *r, const void *m, const void *d, long long k) {
    na_ctrl *c = r->ctrl;
    na_geom_distance_fn dist = (na_geom_distance_fn)r->fn_geom_distance;
    long long n = c->n, no = c->n_obst, P = c->n_pairs, nl = c->n_links, mt = c->m_task;
    const double *task = r->task + 18 * k;
    r->log_t[k] = (double)k * c->dt;
    double objective = 0.0;
    for (long long i = 0; i < n; i++) {
        r->log_q[n * k + i] = c->q_now[i];
        r->log_qdot_cmd[n * k + i] = c->qdot[i];
        r->log_qdot[n * k + i] = c->qd[i];
        objective += c->qdot[i] * c->qdot[i];
    }
    for (int j = 0; j < 3; j++) {
        r->log_r_des[3 * k + j] = task[j];
        r->log_rdot_des[3 * k + j] = task[3 + j];
        r->log_r[3 * k + j] = c->r[j];
        double s = 0.0;
        for (long long i = 0; i < n; i++) s += c->J[j * n + i] * c->qd[i];
        r->log_rdot[3 * k + j] = s;
    }
    const double *Rd = task + 6, *R = c->R;
    double M[9]; /* Rd^T R; the angle as atan2(sin, cos) */
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            M[3 * a + b] = Rd[a] * R[b] + Rd[3 + a] * R[3 + b] + Rd[6 + a] * R[6 + b];
    double s0 = M[7] - M[5], s1 = M[2] - M[6], s2 = M[3] - M[1];
    r->log_orientation_error[k] =
        atan2(sqrt(s0 * s0 + s1 * s1 + s2 * s2), M[0] + M[4] + M[8] - 1.0);
    memcpy(r->log_obstacle_pos + 3 * no * k, r->frames + 3 * no * (k * r->substeps),
           sizeof(double) * (size_t)(3 * no));
    for (long long p = 0; p < P; p++) { /* the network's |OC|; it acts on min(|OC|, bound) */
        const double *O = c->O + 3 * p, *C = c->C + 3 * p;
        double oc = sqrt((C[0] - O[0]) * (C[0] - O[0]) + (C[1] - O[1]) * (C[1] - O[1]) +
                         (C[2] - O[2]) * (C[2] - O[2]));
        r->log_gpnn_distance[P * k + p] = c->culled[p] ? NAN : oc; /* culled: not run */
        r->log_gpnn_residual[P * k + p] = c->gpnn_res[p];
        r->log_gpnn_bound[P * k + p] = c->gpnn_bound[p];
    }
    for (long long l = 0; l < nl; l++)
        for (long long j = 0; j < no; j++) {
            int og = (int)r->obst_geom[j], probe = (int)r->probe_geom[l];
            double dp = dist(m, d, og, probe, 10.0, NULL), clear = INFINITY;
            for (long long g = r->coll_start[l]; g < r->coll_start[l + 1]; g++) {
                int cg = (int)r->coll_geom[g];
                clear = fmin(clear, cg == probe ? dp : dist(m, d, og, cg, 10.0, NULL));
            }
            r->log_segment_distance[no * nl * k + no * l + j] = fmax(0.0, dp + r->probe_radius[l]);
            r->log_clearance[no * nl * k + no * l + j] = clear;
        }
    /* Self distances: per pair of links (self_truth: 2 link indices each), the smallest
     * signed distance between their collision geoms (negative: they overlap), capped at
     * self_truth_cap (farther pairs cost MuJoCo only a bounding-sphere test). */
    for (long long q = 0; q < r->n_self_truth; q++) {
        long long la = r->self_truth[2 * q], lb = r->self_truth[2 * q + 1];
        double best = INFINITY;
        for (long long ga = r->coll_start[la]; ga < r->coll_start[la + 1]; ga++)
            for (long long gb = r->coll_start[lb]; gb < r->coll_start[lb + 1]; gb++)
                best = fmin(best, dist(m, d, (int)r->coll_geom[ga], (int)r->coll_geom[gb],
                                       r->self_truth_cap, NULL));
        r->log_self_distance[r->n_self_truth * k + q] = best;
    }
    r->log_objective[k] = 0.5 * objective;
    r->log_idnn_residual[k] = c->idnn_residual;
    r->log_idnn_error[k] = c->idnn_error;
    r->log_infeasibility_margin[k] = c->infeasibility_margin;
    r->log_status[k] = c->status;
    r->log_blocked[k] = (unsigned char)c->blocked;
    r->log_active_rows[k] = c->rows;
    if (r->full) {
        memcpy(r->log_J + mt * n * k, c->J, sizeof(double) * (size_t)(mt * n));
        memcpy(r->log_rdot_cmd + mt * k, c->rdot_cmd, sizeof(double) * (size_t)mt);
        memcpy(r->log_lo + n * k, c->lo, sizeof(double) * (size_t)n);
        memcpy(r->log_hi + n * k, c->hi, sizeof(double) * (size_t)n);
        memcpy(r->log_O + 3 * P * k, c->O, sizeof(double) * (size_t)(3 * P));
        memcpy(r->log_C + 3 * P * k, c->C, sizeof(double) * (size_t)(3 * P));
        memcpy(r->log_point_vel + 3 * P * k, c->point_vel, sizeof(double) * (size_t)(3 * P));
        memcpy(r->log_self_points + 6 * c->n_self * k, c->self_points,
               sizeof(double) * (size_t)(6 * c->n_self));
        /* The Farkas vector of an infeasible tick over [J (mt), L (R, zero beyond the tick's
         * rows), v <= hi (n), -v <= -lo (n)]; NaN on other ticks.  R: the most rows a tick
         * can have (one per (link, obstacle) pair, then one per self pair). */
        long long R = P + c->n_self;
        double *fk = r->log_farkas + (mt + R + 2 * n) * k;
        int cert = isfinite(c->infeasibility_margin);
        long long rows = c->rows;
        for (long long i = 0; i < mt + R + 2 * n; i++) {
            long long src = i < mt + rows ? i : (i < mt + R ? -1 : i - R + rows);
            fk[i] = !cert ? NAN : (src < 0 ? 0.0 : c->farkas[src]);
        }
        for (long long i = 0; i < R; i++) {
            int here = i < c->rows;
            for (long long j = 0; j < n; j++)
                r->log_L[(R * k + i) * n + j] = here ? c->L[i * n + j] : 0.0;
            r->log_b[R * k + i] = here ? c->b[i] : NAN;
            r->log_row_pair[R * k + i] = here ? c->row_pair[i] : -1;
        }
    }
}

/* mjcb_control: called by mj_step after the kinematics of the current state. */
NA_EXPORT void na_control(const void *m, void *d) {
    na_run *r = na_current;
    if (!r || r->stop) return;
    double entry = now();
    long long S = r->substeps, j = r->step, k = j / S;
    if (j > 0) r->log_physics_s[(j - 1) / S] += entry - r->last_exit;
    for (int i = 0; i < 4; i++) {
        long long count = r->warn_number[r->warn_stride * r->fatal_warning[i]];
        if (count > r->warning_seen[i]) {
            r->error_time = (double)j * r->timestep;
            r->error = i;
            r->stop = NA_STOP_WARNING;
            return;
        }
    }
    if (k >= r->n_ticks) {
        r->stop = NA_STOP_DONE;
        return;
    }
    na_ctrl *c = r->ctrl;
    if (j % S == 0) {
        c->time = (double)k * c->dt;
        memcpy(c->target, r->task + 18 * k, 18 * sizeof(double));
        c->vel_in = r->vels + 3 * c->n_obst * k;
        double t0 = now();
        long long err = na_tick(c);
        if (err) {
            r->error = err;
            r->stop = NA_STOP_ERROR;
            return;
        }
        double t1 = now();
        truth_and_log(r, m, d, k);
        r->log_tick_s[k] = t1 - t0;
        r->log_truth_s[k] = now() - t1;
        r->touching = 0, r->touched = -1;
        r->done = k + 1;
    }
    long long hits, first, swept;
    double t2 = now();
    contacts_now(r, m, d, j, &hits, &first, &swept);
    r->log_truth_s[k] += now() - t2; /* the contact scan is ground truth too */
    if (hits > r->touching) r->touching = hits, r->touched = first;
    r->log_contact_steps[k] += hits > 0;
    r->log_swept_steps[k] += swept > 0 && hits == 0;
    r->log_contacts[k] = r->touching;
    r->log_contact_geom[k] = r->touched;
    /* The obstacles' poses for the next physics step. */
    const double *f = r->frames + 3 * c->n_obst * (j + 1);
    for (long long o = 0; o < c->n_obst; o++)
        if (r->mocap_id[o] >= 0) memcpy(r->mocap_pos + 3 * r->mocap_id[o], f + 3 * o, 24);
    r->step = j + 1;
    r->last_exit = now();
}

/* ======================================================================================
 * Kernels for the tests: each concept on its own, against its numpy reference.
 * ====================================================================================== */
/* P pairs in the shifted frame: w (P x 4), nu (P x q), A (P x q x 3), e (P x q), u (P x 3),
 * len (P), c (P); the first nf rows of each pair are real.  res, bound: (P) out. */
NA_EXPORT void na_k_gpnn_steps(double *w, double *nu, const double *A, const double *e,
                               const double *u, const double *len, const double *c, long long P,
                               long long q, long long nf, long long n_steps, double *res,
                               double *bound) {
    double *rn = (double *)malloc(sizeof(double) * (size_t)(q + 1));
    if (!rn) return;
    for (long long p = 0; p < P; p++) {
        const double *Ap = A + 3 * q * p, *ep = e + q * p, *up = u + 3 * p;
        gpnn_steps(w + 4 * p, nu + q * p, Ap, ep, up, len[p], c[p], nf, n_steps, rn);
        res[p] = gpnn_residual(w + 4 * p, nu + q * p, Ap, ep, up, len[p], nf, rn);
        bound[p] = gpnn_bound(nu + q * p, Ap, ep, up, len[p], nf);
    }
    free(rn);
}

/* P pairs against exact capsules (h = 0: spheres), shifted frame: w (P x 4), p (P x 3) the
 * capsule centre minus the segment start, v (P x 3), h, r, len, c (P); res (P) out.  bound (P)
 * out: the exact distance (world frame: segment start a (P x 3), centre p + a). */
NA_EXPORT void na_k_exact_steps(double *w, const double *a, const double *p, const double *v,
                                const double *h, const double *r, const double *u,
                                const double *len, const double *c, long long P,
                                long long n_steps, double *res, double *bound) {
    for (long long k = 0; k < P; k++) {
        const double *pk = p + 3 * k, *vk = v + 3 * k, *uk = u + 3 * k, *ak = a + 3 * k;
        exact_steps(w + 4 * k, pk, vk, h[k], r[k], uk, len[k], c[k], n_steps);
        res[k] = exact_residual(w + 4 * k, pk, vk, h[k], r[k], uk, len[k]);
        double pw[3] = {pk[0] + ak[0], pk[1] + ak[1], pk[2] + ak[2]};
        bound[k] = exact_bound(ak, uk, len[k], pw, vk, h[k], r[k]);
    }
}

NA_EXPORT double na_k_primal_bound(const double *O, const double *C, const double *a,
                                  const double *u, double len, const double *V, long long nv,
                                  const double *R, const double *pos) {
    return primal_bound(O, C, a, u, len, V, nv, R, pos);
}

NA_EXPORT long long na_k_segment_frame(const double *p1, const double *p2, double *u,
                                       double *len) {
    return segment_frame(p1, p2, u, len);
}

NA_EXPORT void na_k_smoothing(const double *d, long long count, double d1, double d2,
                              double *out) {
    for (long long i = 0; i < count; i++) out[i] = smooth_s(d[i], d1, d2);
}

NA_EXPORT long long na_k_escape_row(const double *O, const double *C, double dist,
                                    const double *Jc,
                                    long long n, long long method, long long reading,
                                    long long normalise, double d1, double d2, double hard_th,
                                    double hard_speed, double radius, const double *ref,
                                    const double *vo, double *row, double *b) {
    return escape_row(O, C, dist, Jc, n, (int)method, (int)reading, (int)normalise, d1, d2, hard_th,
                      hard_speed, radius, ref, vo, row, b);
}

/* Closest points of the segments [p1, q1] and [p2, q2]: ab (6) out (the point on each). */
NA_EXPORT void na_k_segment_closest(const double *p1, const double *q1, const double *p2,
                                    const double *q2, double *ab) {
    double d1[3], d2[3], s = 0.0, t = 0.0;
    for (int j = 0; j < 3; j++) d1[j] = q1[j] - p1[j], d2[j] = q2[j] - p2[j];
    segment_closest(p1, d1, p2, d2, &s, &t);
    for (int j = 0; j < 3; j++) ab[j] = p1[j] + s * d1[j], ab[3 + j] = p2[j] + t * d2[j];
}

NA_EXPORT void na_k_velocity_box(long long n, const double *q, const double *vel_limits,
                                 const double *q_range, const unsigned char *q_limited,
                                 long long joint_limits, double k, double a, double *lo,
                                 double *hi) {
    velocity_box(n, q, vel_limits, q_range, q_limited, (int)joint_limits, k, a, lo, hi);
}

NA_EXPORT void na_k_min_norm(const double *J, const double *y, long long m, long long n,
                             double *out) {
    min_norm(J, y, m, n, out);
}

NA_EXPORT void na_k_rotation_vector(const double *mat, double *out) { rotation_vector(mat, out); }

NA_EXPORT void na_k_idnn_steps(double *rho, double *sigma, const double *L, const double *b,
                               const double *J, const double *rdot, const double *lo,
                               const double *hi, double c, long long p, long long m, long long n,
                               long long n_steps, double *v) {
    double dr[256], ds[8];
    if (p > 256 || m > 6) return;
    idnn_steps(rho, sigma, L, b, J, rdot, lo, hi, c, p, m, n, n_steps, v, dr, ds);
    idnn_output(rho, sigma, L, J, lo, hi, p, m, n, v);
}

NA_EXPORT double na_k_kkt_residual(const double *L, const double *b, const double *J,
                                   const double *rdot, const double *lo, const double *hi,
                                   long long p, long long m, long long n, const double *rho,
                                   const double *v) {
    na_qp q = {L, b, J, rdot, lo, hi, p, m, n};
    return kkt_residual(&q, rho, v);
}

/* The exact QP (8) (J may be NULL with m = 0; v_ref NULL: 0) for the tests. */
NA_EXPORT long long na_k_qp_solve(long long n, long long m, long long p, const double *J,
                                  const double *r, const double *L, const double *b,
                                  const double *lo, const double *hi, const double *v_ref,
                                  double *v, double *y_eq, double *y_in, double *y_box,
                                  double *farkas, double *margin, long long *iterations) {
    double *work = (double *)malloc(sizeof(double) * (na_qp_work_size(n, m, p) + 1));
    if (!work) return -1;
    int it = 0;
    int st = na_qp_solve(n, m, p, J, r, L, b, lo, hi, v_ref, v, y_eq, y_in, y_box, farkas,
                         margin, work, &it);
    *iterations = it;
    free(work);
    return st;
}

/* Batched Euler steps of the IDNN (B problems of the same shape), for the numpy-facing
 * networks of neuroavoid.reference.idnn (verification and scripts). */
NA_EXPORT long long na_k_idnn_euler(double *rho, double *sig, const double *L, const double *bv,
                                    const double *J, const double *rd, const double *lo,
                                    const double *hi, const double *c, long long B, long long p,
                                    long long m, long long n, long long n_steps) {
    double *buf = (double *)malloc(sizeof(double) * (size_t)(n + p + m + 3));
    if (!buf) return -1;
    double *v = buf, *dr = v + n + 1, *ds = dr + p + 1;
    for (long long q = 0; q < B; q++)
        idnn_steps(rho + p * q, sig + m * q, L + p * n * q, bv + p * q, J + m * n * q, rd + m * q,
                   lo + n * q, hi + n * q, c[q], p, m, n, n_steps, v, dr, ds);
    free(buf);
    return 0;
}

/* One IDNN control period on a given problem (the tests hold problems for many ticks).
 * out: residual, |v - v*| error, margin, iterations (as doubles); farkas (m + p + 2n). */
NA_EXPORT long long na_k_qp_tick(const double *L, const double *b, const double *J,
                                 const double *rdot, const double *lo, const double *hi,
                                 long long p, long long m, long long n, double *rho,
                                 double *sigma, double dt, double eps, double tol, double *v,
                                 double *out, double *farkas) {
    double dr[256], ds[8];
    if (p > 256 || m > 6 || n > NA_MAX_JOINTS) return -2;
    size_t work = (size_t)na_exact_work_size(n, m, p);
    double *buf = (double *)malloc(sizeof(double) * (work + 2 * (size_t)(n + m + p) + 1));
    double *fk = (double *)malloc(sizeof(double) * (size_t)(2 * (m + p + 2 * n) + 1));
    if (!buf || !fk) {
        free(buf);
        free(fk);
        return -1;
    }
    double *vs = buf + work, *ye = vs + n, *yi = ye + m, *yb = yi + p;
    na_qp q = {L, b, J, rdot, lo, hi, p, m, n};
    na_exact x = {buf, vs, ye, yi, yb, fk, 0.0, 0.0, 0};
    int st = qp_tick(&q, rho, sigma, dt, eps, tol, v, dr, ds, out, &x);
    out[1] = x.error, out[2] = x.margin, out[3] = (double)x.iterations;
    memcpy(farkas, fk, sizeof(double) * (size_t)(m + p + 2 * n));
    free(buf);
    free(fk);
    return st;
}
