/* ======================================================================================
 * Kernels for the tests: each concept on its own, against its numpy reference.
 * ====================================================================================== */
#include "_exact.h"
#include "_gpnn.h"
#include "_hull.h"
#include "_idnn.h"
#include "_linalg.h"
#include "_rows.h"
#include "_segments.h"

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
                                 double *sigma, double dt, double eps, double tol,
                                 long long max_steps, double *v, double *out, double *farkas) {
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
    long long steps = 0;
    int st = qp_tick(&q, rho, sigma, dt, eps, tol, max_steps, v, dr, ds, out, &x, &steps);
    out[1] = x.error, out[2] = x.margin, out[3] = (double)x.iterations, out[4] = (double)steps;
    out[5] = x.fallback_kkt;
    memcpy(farkas, fk, sizeof(double) * (size_t)(m + p + 2 * n));
    free(buf);
    free(fk);
    return st;
}

/* run()'s ground truth: the bounding-box lower bound on two geoms' distance (_run.c). */
NA_EXPORT double na_k_box_gap(long long t1, long long t2, const double *x1, const double *R1,
                              const double *a1, const double *x2, const double *R2,
                              const double *a2) {
    return box_gap_of(t1, t2, x1, R1, a1, x2, R2, a2);
}

/* One hull pair's Euler steps in place (world frame, unit rows): z, x (3); nu (nf), mu (nb);
 * the obstacle as facets A (nf x 3), e (nf) or, nf == 0, the exact capsule p, v (3), h, r (h
 * = 0: a sphere); the piece's facets B (nb x 3), f (nb); nf, nb <= NA_HULL_ROWS.  Returns
 * the KKT residual after the steps (hull_residual), or -1 for too many facets. */
NA_EXPORT double na_k_hull_steps(double *z, double *x, double *nu, double *mu, const double *A,
                                 const double *e, long long nf, const double *p,
                                 const double *v, double h, double r, const double *B,
                                 const double *f, long long nb, double c, long long n_steps) {
    if (nf < 0 || nb < 0 || nf > NA_HULL_ROWS || nb > NA_HULL_ROWS) return -1.0;
    hull_problem hp = {A, e, (ptrdiff_t)nf, p, v, h, r, B, f, (ptrdiff_t)nb};
    double rn[NA_HULL_ROWS + 1], rm[NA_HULL_ROWS + 1];
    hull_cols ca, cb;
    hull_columns(A, (ptrdiff_t)nf, &ca);
    hull_columns(B, (ptrdiff_t)nb, &cb);
    hull_steps(&hp, &ca, &cb, z, x, nu, mu, c, (ptrdiff_t)n_steps);
    return hull_residual(&hp, z, x, nu, mu, rn, rm);
}

/* A hull network's Euler step h / eps for ||K||_2 <= k_norm (hull_h_over_eps). */
NA_EXPORT double na_k_hull_step(double k_norm) { return hull_h_over_eps(k_norm, 1.0); }

/* ||A||_2 of k unit rows A (k x 3), rounded up, as a hull flow takes it (hull_columns' Gram
 * matrix, gram_norm); k <= NA_HULL_ROWS, else -1. */
NA_EXPORT double na_k_rows_norm(const double *A, long long k) {
    if (k < 0 || k > NA_HULL_ROWS) return -1.0;
    hull_cols hc;
    hull_columns(A, (ptrdiff_t)k, &hc);
    return gram_norm(hc.G);
}
