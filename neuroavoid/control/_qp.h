/* Exact dense QP by the dual active-set method of Goldfarb & Idnani (1983):
 *
 *     minimize 1/2 |v - v_ref|^2   subject to   J v = r,   L v <= b,   lo <= v <= hi.
 *
 * Every row is written in the form n_i^T v >= c_i with |n_i| = 1, indexed i = [J rows (m),
 * L rows (p), upper bounds (n), lower bounds (n)]:  J: n = J_k / |J_k|, c = r_k / |J_k|
 * (equality);  L: n = -L_i / |L_i|, c = -b_i / |L_i|;  upper: n = -e_j, c = -hi_j;  lower:
 * n = e_j, c = lo_j.  Unit normals make every test scale-free and keep R free of the row
 * scaling; multipliers are scaled back at the end.  With Hessian I every iterate obeys
 * v = v_ref + N u (N = active normals, u their multipliers, u >= 0 for inequalities), which is
 * v = v_ref - L^T y_in + J^T y_eq - y_box with y_in = u_L, y_eq = u_J, y_box = u_hi - u_lo.
 * The active normals are kept as N = Q1 R, Q = [Q1 Q2] orthogonal (it starts as I, the inverse
 * Cholesky factor of the Hessian) and R upper triangular, updated by Givens rotations.
 * C99, no allocation: the caller passes na_qp_work_size(n, m, p) doubles of scratch.
 */
#ifndef NA_QP_H
#define NA_QP_H

#include <math.h>
#include <stddef.h>
#include <string.h>

enum { NA_QP_SOLVED = 0, NA_QP_INFEASIBLE = 1, NA_QP_MAXITER = 2 };

/* Relative tolerances: a row counts as violated when its slack is below -NA_QP_TOL_FEAS times
 * (|v| + |c_i|); a new normal counts as dependent on the active ones when its component
 * outside their span is below NA_QP_TOL_DEP times 1 + sum_k |r_k| (n_p = N r + z), the size
 * of the rounding in that component. */
#ifndef NA_QP_TOL_FEAS
#define NA_QP_TOL_FEAS 1e-12
#endif
#ifndef NA_QP_TOL_DEP
#define NA_QP_TOL_DEP 1e-14
#endif
#ifndef NA_QP_TOL_RAY
#define NA_QP_TOL_RAY 1e-11
#endif

typedef struct {
    ptrdiff_t n, m, p, q; /* sizes; q = number of active rows */
    const double *J, *r, *L, *b, *lo, *hi, *v_ref;
    double *Q, *R;        /* n x n, column-major; R(i, j) = R[j * n + i] */
    double *d, *rr, *u;   /* Q^T n_p; r = R^{-1} d_1; multipliers of the active rows */
    double *act;          /* active row indices */
    double *w, *flag;     /* 1 / |J_k|, 1 / |L_i|; per row 0 free 1 active 2 off 3 skipped */
} na_qpx;

static size_t na_qp_work_size(ptrdiff_t n, ptrdiff_t m, ptrdiff_t p) {
    return (size_t)(2 * n * n + 6 * n + 2 * (m + p));
}

static double na_qpx_dot(const double *x, const double *y, ptrdiff_t n) {
    double s = 0.0;
    for (ptrdiff_t j = 0; j < n; j++) s += x[j] * y[j];
    return s;
}

/* Scale of row i: n_i = w_i (+-row of J, L, I). */
static double na_qpx_w(const na_qpx *S, ptrdiff_t i) { return i < S->m + S->p ? S->w[i] : 1.0; }

/* c_i of row i (infinite for a missing bound). */
static double na_qpx_rhs(const na_qpx *S, ptrdiff_t i) {
    ptrdiff_t n = S->n, m = S->m, p = S->p;
    if (i < m) return S->r[i] * S->w[i];
    if (i < m + p) return -S->b[i - m] * S->w[i];
    if (i < m + p + n) return S->hi ? -S->hi[i - m - p] : -INFINITY;
    return S->lo ? S->lo[i - m - p - n] : -INFINITY;
}

/* Slack s_i = n_i^T v - c_i, without forming n_i. */
static double na_qpx_slack(const na_qpx *S, ptrdiff_t i, const double *v) {
    ptrdiff_t n = S->n, m = S->m, p = S->p;
    if (i < m) return (na_qpx_dot(S->J + i * n, v, n) - S->r[i]) * S->w[i];
    if (i < m + p) return (S->b[i - m] - na_qpx_dot(S->L + (i - m) * n, v, n)) * S->w[i];
    if (i < m + p + n) return S->hi[i - m - p] - v[i - m - p];
    return v[i - m - p - n] - S->lo[i - m - p - n];
}

/* Rotate columns j, j+1 of Q: (Q_j, Q_j+1) <- (c Q_j + s Q_j+1, -s Q_j + c Q_j+1). */
static void na_qpx_rotq(na_qpx *S, ptrdiff_t j, double c, double s) {
    double *x = S->Q + j * S->n, *y = x + S->n;
    for (ptrdiff_t k = 0; k < S->n; k++) {
        double t = x[k];
        x[k] = c * t + s * y[k];
        y[k] = c * y[k] - s * t;
    }
}

/* Step directions for row i: d = Q^T n_i, then rotations inside Q2 (which leave span Q1
 * alone) fold d_2 into d[q], so the primal direction is z = d[q] Q[:, q] and |z| = |d[q]|; the
 * dual direction solves R r = d_1 (n_i = N r + z).  Returns the scale 1 + sum_k |r_k| of the
 * rounding in d[q]. */
static double na_qpx_dir(na_qpx *S, ptrdiff_t i) {
    ptrdiff_t n = S->n, m = S->m, p = S->p, q = S->q;
    double *d = S->d, *R = S->R, sc = 1.0;
    if (i < m + p) {
        const double *row = i < m ? S->J + i * n : S->L + (i - m) * n;
        double w = i < m ? S->w[i] : -S->w[i];
        for (ptrdiff_t c = 0; c < n; c++) d[c] = w * na_qpx_dot(S->Q + c * n, row, n);
    } else {
        ptrdiff_t j = i < m + p + n ? i - m - p : i - m - p - n;
        for (ptrdiff_t c = 0; c < n; c++) d[c] = (i < m + p + n ? -1 : 1) * S->Q[c * n + j];
    }
    for (ptrdiff_t j = n - 1; j > q; j--) {
        if (d[j] == 0.0) continue;
        double h = sqrt(d[j - 1] * d[j - 1] + d[j] * d[j]);
        na_qpx_rotq(S, j - 1, d[j - 1] / h, d[j] / h);
        d[j - 1] = h;
        d[j] = 0.0;
    }
    for (ptrdiff_t k = q - 1; k >= 0; k--) {
        double t = d[k];
        for (ptrdiff_t j = k + 1; j < q; j++) t -= R[j * n + k] * S->rr[j];
        S->rr[k] = t / R[k * n + k];
        sc += fabs(S->rr[k]);
    }
    return sc;
}

/* Append row i (its d from na_qpx_dir) as column q of R: N_new = Q [R d_1; 0 d[q]]. */
static void na_qpx_add(na_qpx *S, ptrdiff_t i) {
    ptrdiff_t n = S->n, q = S->q;
    memcpy(S->R + q * n, S->d, (size_t)(q + 1) * sizeof(double));
    S->act[q] = (double)i;
    S->flag[i] = 1.0;
    S->q = q + 1;
}

/* Remove active row l: delete column l of R, then rotations on rows (j, j+1) of R, and the
 * same on columns (j, j+1) of Q, clear the subdiagonal so that Q R is unchanged. */
static void na_qpx_drop(na_qpx *S, ptrdiff_t l) {
    ptrdiff_t n = S->n, q = S->q;
    double *R = S->R;
    S->flag[(ptrdiff_t)S->act[l]] = 0.0;
    for (ptrdiff_t c = l; c < q - 1; c++) {
        memcpy(R + c * n, R + (c + 1) * n, (size_t)(c + 2) * sizeof(double));
        S->act[c] = S->act[c + 1];
        S->u[c] = S->u[c + 1];
    }
    for (ptrdiff_t j = l; j < q - 1; j++) {
        double x = R[j * n + j], y = R[j * n + j + 1], h = sqrt(x * x + y * y);
        if (h == 0.0) continue;
        double c = x / h, s = y / h;
        for (ptrdiff_t k = j; k < q - 1; k++) {
            double t = R[k * n + j];
            R[k * n + j] = c * t + s * R[k * n + j + 1];
            R[k * n + j + 1] = c * R[k * n + j + 1] - s * t;
        }
        R[j * n + j + 1] = 0.0;
        na_qpx_rotq(S, j, c, s);
    }
    S->q = q - 1;
}

/* Move (v, u) by t along (z, -r) (z = d[q] Q[:, q] from na_qpx_dir; z = 0 if dep). */
static void na_qpx_move(na_qpx *S, double *v, double t, int dep) {
    ptrdiff_t n = S->n, q = S->q;
    for (ptrdiff_t j = 0; j < q; j++) {
        S->u[j] -= t * S->rr[j];
        if (S->act[j] >= (double)S->m && S->u[j] < 0.0) S->u[j] = 0.0; /* rounding */
    }
    if (!dep)
        for (ptrdiff_t j = 0; j < n; j++) v[j] += t * S->d[q] * S->Q[q * n + j];
}

/* After a full step (v, u) is the minimiser with the active rows as equalities.  Rather than
 * updating it (v += t z, u += t (-r, 1)), compute it from the factors, so rounding does not
 * build up: with N = Q1 R, solve R^T g = c_A, set w = g - Q1^T v_ref, v = v_ref + Q1 w and
 * R u = w (then N u = v - v_ref and N^T v = c_A). */
static void na_qpx_refine(na_qpx *S, double *v) {
    ptrdiff_t n = S->n, q = S->q;
    double *R = S->R, *w = S->d;
    for (ptrdiff_t i = 0; i < q; i++) {
        double t = na_qpx_rhs(S, (ptrdiff_t)S->act[i]);
        for (ptrdiff_t k = 0; k < i; k++) t -= R[i * n + k] * w[k];
        w[i] = t / R[i * n + i];
    }
    for (ptrdiff_t j = 0; j < n; j++) v[j] = S->v_ref ? S->v_ref[j] : 0.0;
    for (ptrdiff_t i = 0; i < q; i++) {
        const double *qi = S->Q + i * n;
        if (S->v_ref) w[i] -= na_qpx_dot(qi, S->v_ref, n);
        for (ptrdiff_t j = 0; j < n; j++) v[j] += w[i] * qi[j];
    }
    for (ptrdiff_t i = q - 1; i >= 0; i--) {
        double t = w[i];
        for (ptrdiff_t j = i + 1; j < q; j++) t -= R[j * n + i] * S->u[j];
        S->u[i] = t / R[i * n + i];
        if (S->act[i] >= (double)S->m && S->u[i] < 0.0) S->u[i] = 0.0;
    }
}

/* Farkas ray for row i (sign sg) that is a combination n_i = N r of the active rows and cannot
 * be reached: lambda_i = sg, lambda_k = -sg r_k gives sum lambda n = 0 and sum lambda c =
 * -sg s_i = |s_i| > 0.  The ray is kept only if its value from the data agrees with that and
 * exceeds its own rounding, NA_QP_TOL_RAY sum |lambda_k| (|v| + |c_k|), so that a near
 * dependence of an ill-conditioned active set is not taken for a proof.  It is written for the
 * unscaled rows in the <= form (f = -w lambda on J rows, w lambda elsewhere) with sum |f| = 1,
 * and the margin -(r.f_J + b.f_L + hi.f_hi - lo.f_lo) is returned; otherwise f = 0 and NAN. */
static double na_qpx_farkas(const na_qpx *S, ptrdiff_t i, double sg, double viol, double xn,
                            double *f) {
    ptrdiff_t tot = S->m + S->p + 2 * S->n;
    double sum = 0.0, mg = sg * na_qpx_rhs(S, i), err = xn + fabs(na_qpx_rhs(S, i));
    memset(f, 0, (size_t)tot * sizeof(double));
    f[i] = sg;
    for (ptrdiff_t j = 0; j < S->q; j++) {
        ptrdiff_t k = (ptrdiff_t)S->act[j];
        double lam = -sg * S->rr[j], c = na_qpx_rhs(S, k);
        if (k >= S->m && lam < 0.0) lam = 0.0; /* rounding: inequality rays are >= 0 */
        f[k] = lam;
        mg += lam * c;
        err += fabs(lam) * (xn + fabs(c));
    }
    if (!(mg >= 0.5 * viol && mg > NA_QP_TOL_RAY * err)) {
        memset(f, 0, (size_t)tot * sizeof(double));
        return NAN;
    }
    for (ptrdiff_t k = 0; k < tot; k++) {
        f[k] *= k < S->m ? -na_qpx_w(S, k) : na_qpx_w(S, k);
        sum += fabs(f[k]);
    }
    for (ptrdiff_t k = 0; k < tot; k++) f[k] /= sum;
    return mg / sum;
}

/* Solves the QP above; J is m x n and L is p x n, row-major; v_ref may be NULL (0), lo / hi
 * may be NULL or hold -INFINITY / INFINITY (no bound).  work: na_qp_work_size doubles.
 * SOLVED: v, y_eq (m), y_in (p) >= 0, y_box (n; > 0 at hi, < 0 at lo) with
 *   v = v_ref - L^T y_in + J^T y_eq - y_box, *margin = NAN, farkas untouched or 0.
 * INFEASIBLE: farkas (m + p + 2n, order [J, L, v <= hi, -v <= -lo], sum |f| = 1, >= 0 but on
 *   J) with J^T f_J + L^T f_L + f_hi - f_lo = 0 and *margin = -(r.f_J + b.f_L + hi.f_hi -
 *   lo.f_lo) > 0; v is the last iterate.  MAXITER: the iteration cap (or a numerical
 *   breakdown); v is the last iterate.  *iterations: active-set changes. */
static int na_qp_solve(ptrdiff_t n, ptrdiff_t m, ptrdiff_t p, const double *J, const double *r,
                       const double *L, const double *b, const double *lo, const double *hi,
                       const double *v_ref, double *v, double *y_eq, double *y_in,
                       double *y_box, double *farkas, double *margin, double *work,
                       int *iterations) {
    na_qpx S = {n, m, p, 0, J, r, L, b, lo, hi, v_ref, 0, 0, 0, 0, 0, 0, 0, 0};
    ptrdiff_t tot = m + p + 2 * n, cap = 4 * tot + 50, it = 0, ip = -1;
    int st = NA_QP_SOLVED;
    S.Q = work, S.R = S.Q + n * n, S.d = S.R + n * n, S.rr = S.d + n, S.u = S.rr + n;
    S.act = S.u + n, S.w = S.act + n, S.flag = S.w + m + p;
    memset(work, 0, na_qp_work_size(n, m, p) * sizeof(double));
    for (ptrdiff_t j = 0; j < n; j++) S.Q[j * n + j] = 1.0;
    for (ptrdiff_t i = 0; i < m + p; i++) {
        const double *row = i < m ? J + i * n : L + (i - m) * n;
        double nu = sqrt(na_qpx_dot(row, row, n));
        S.w[i] = nu > 0.0 ? 1.0 / nu : 1.0; /* a zero row keeps scale 1 */
    }
    for (ptrdiff_t j = 0; j < n; j++) {
        v[j] = v_ref ? v_ref[j] : 0.0;
        if (!lo || lo[j] == -INFINITY) S.flag[m + p + n + j] = 2.0; /* absent bounds */
        if (!hi || hi[j] == INFINITY) S.flag[m + p + j] = 2.0;
    }
    *margin = NAN;

    /* Equalities first (multipliers free, nothing to drop): full steps t = -s / |z|^2 of either
     * sign.  A row dependent on the earlier ones is redundant if its slack vanishes and
     * otherwise proves the equalities inconsistent. */
    for (ptrdiff_t k = 0; k < m && st == NA_QP_SOLVED; k++) {
        double s = na_qpx_slack(&S, k, v), xn = sqrt(na_qpx_dot(v, v, n));
        double sc = na_qpx_dir(&S, k);
        if (S.q == n || fabs(S.d[S.q]) <= NA_QP_TOL_DEP * sc) {
            S.flag[k] = 2.0;
            if (fabs(s) > NA_QP_TOL_FEAS * (xn + fabs(na_qpx_rhs(&S, k)))) {
                *margin = na_qpx_farkas(&S, k, s < 0.0 ? 1.0 : -1.0, fabs(s), xn, farkas);
                if (*margin > 0.0) st = NA_QP_INFEASIBLE;
            }
            continue;
        }
        na_qpx_add(&S, k);
        na_qpx_refine(&S, v);
        it++;
    }

    /* Inequalities: add the most violated row p.  Moving along (z, -r, +1) in (v, u, u_p)
     * raises s_p; a full step t2 = -s_p / |z|^2 makes p active, a partial step t1 =
     * min u_k / r_k (r_k > 0) first zeroes an active multiplier, which is dropped.  With z = 0
     * and no such k, e_p - sum r_k e_k is a Farkas ray. */
    while (st == NA_QP_SOLVED) {
        double best = 0.0, xn = sqrt(na_qpx_dot(v, v, n)), up = 0.0; /* up: u_p so far */
        ip = -1;
        for (ptrdiff_t i = m; i < tot; i++) {
            if (S.flag[i] != 0.0) continue;
            double s = na_qpx_slack(&S, i, v);
            if (s < -NA_QP_TOL_FEAS * (xn + fabs(na_qpx_rhs(&S, i))) && s < best) best = s, ip = i;
        }
        if (ip < 0) break;
        for (;;) {
            if (it >= cap) {
                st = NA_QP_MAXITER;
                break;
            }
            double s = na_qpx_slack(&S, ip, v), sc = na_qpx_dir(&S, ip), t1 = INFINITY;
            ptrdiff_t q = S.q, l = -1;
            int dep = q == n || fabs(S.d[q]) <= NA_QP_TOL_DEP * sc;
            for (ptrdiff_t j = 0; j < q; j++) {
                ptrdiff_t k = (ptrdiff_t)S.act[j];
                double rj = S.rr[j];
                if (k >= m && rj > NA_QP_TOL_DEP * sc && S.u[j] < t1 * rj)
                    t1 = S.u[j] / rj, l = j;
            }
            if (dep && l < 0) {
                *margin = na_qpx_farkas(&S, ip, 1.0, -s, xn, farkas);
                if (*margin > 0.0) {
                    st = NA_QP_INFEASIBLE;
                    break;
                }
                /* A ray without margin: p is implied by the active rows up to rounding; skip
                 * it until the next full step.  (In exact arithmetic this can only happen
                 * before any partial step; after one, give up.) */
                if (up != 0.0) st = NA_QP_MAXITER;
                S.flag[ip] = 3.0;
                break;
            }
            double t2 = dep ? INFINITY : -s / (S.d[q] * S.d[q]);
            if (t2 <= t1) { /* full step: p joins; (v, u) from the new factors */
                na_qpx_add(&S, ip);
                na_qpx_refine(&S, v);
                for (ptrdiff_t i = m; i < tot; i++)
                    if (S.flag[i] == 3.0) S.flag[i] = 0.0;
                it++;
                break;
            }
            na_qpx_move(&S, v, t1, dep); /* partial step: u_l reaches 0, l leaves */
            S.u[l] = 0.0;
            up += t1;
            na_qpx_drop(&S, l);
            it++;
        }
    }

    /* The answer is checked against every row before it is called solved: a row skipped as
     * implied, or a full step along a nearly dependent direction (an escape row almost in the
     * span of J's rows: huge steps), must not let a violated row through.  The tolerance
     * (1e-6, relative) is far above the residuals of ill-conditioned but correct answers. */
    if (st == NA_QP_SOLVED) {
        double xn = 0.0; /* max |v_j|: |v|^2 itself can overflow on a runaway answer */
        for (ptrdiff_t j = 0; j < n; j++) xn = fmax(xn, fabs(v[j]));
        if (!isfinite(xn)) st = NA_QP_MAXITER;
        for (ptrdiff_t i = 0; i < tot && st == NA_QP_SOLVED; i++) {
            if (i >= m + p && i < m + p + n && (!hi || !isfinite(hi[i - m - p]))) continue;
            if (i >= m + p + n && (!lo || !isfinite(lo[i - m - p - n]))) continue;
            double sl = na_qpx_slack(&S, i, v), tol = 1e-6 * (xn + fabs(na_qpx_rhs(&S, i)) + 1.0);
            if (!isfinite(sl) || (i < m ? fabs(sl) > tol : sl < -tol)) st = NA_QP_MAXITER;
        }
    }
    *iterations = (int)it;
    if (m) memset(y_eq, 0, (size_t)m * sizeof(double));
    if (p) memset(y_in, 0, (size_t)p * sizeof(double));
    memset(y_box, 0, (size_t)n * sizeof(double));
    if (st != NA_QP_SOLVED) return st;
    for (ptrdiff_t j = 0; j < S.q; j++) {
        ptrdiff_t k = (ptrdiff_t)S.act[j];
        if (k < m) y_eq[k] = S.u[j] * S.w[k];
        else if (k < m + p) y_in[k - m] = S.u[j] * S.w[k];
        else if (k < m + p + n) y_box[k - m - p] += S.u[j];
        else y_box[k - m - p - n] -= S.u[j];
    }
    return st;
}

#endif /* NA_QP_H */
