/* Explicit Euler steps and residuals of the two networks for one instance, shared by the
 * kernels (_kernels.c, called per network from Python) and the fused loop (_loop.c).
 *
 * GPNN (10) for one (link, obstacle) pair: state w (6), nu (k); K (k x 6) row-major, box
 * [wl, wh] (6), [pl, ph] (k); c = h / eps.  Rows nf .. k-3 are padding (K row 0, bound 1:
 * inert, their nu stays 0) and are skipped: the obstacle's nf facets are rows 0 .. nf-1, the
 * segment's two planes rows k-2 and k-1.
 * IDNN (11) for one problem: rho (p), sigma (m); L (p x n), b (p), J (m x n), rdot (m), box
 * [lo, hi] (n); c = h / eps.  Scratch v (n), dr (p), ds (m).
 * These are the same arithmetic as the numpy reference loops in gpnn.py and idnn.py.
 */
#ifndef NEUROAVOID_NETS_H
#define NEUROAVOID_NETS_H

#include <math.h>
#include <stddef.h>

/* gpnn_parts is called inside the Euler loop: inlined there it is as fast as written out (a
 * call per step cost the GPNN 35 %, measured with scripts/bench.py). */
#if defined(__GNUC__) || defined(__clang__)
#define NA_ALWAYS_INLINE static inline __attribute__((always_inline))
#else
#define NA_ALWAYS_INLINE static inline
#endif

/* Rows of K that act: 0 .. nf-1, then k-2, k-1. */
#define NA_ROWS(i, k, nf) for (ptrdiff_t i = 0; i < (k); i = (i + 1 == (nf) ? (k) - 2 : i + 1))

static inline double na_clip(double x, double lo, double hi) {
    return x < lo ? lo : (x > hi ? hi : x);
}

/* The bracket of (10), P_{W x Pi}((N - M) u) - N u (the KKT residual of (1)): its w part rw (6)
 * and its nu part rn (k; only the acting rows are written). */
NA_ALWAYS_INLINE void gpnn_parts(const double *w, const double *nu, const double *K,
                                  const double *wl, const double *wh, const double *pl,
                                  const double *ph, ptrdiff_t k, ptrdiff_t nf, double *rw,
                                  double *rn) {
    double ktn[6] = {0, 0, 0, 0, 0, 0};
    NA_ROWS(i, k, nf) {
        const double *row = K + 6 * i;
        double kw = 0.0;
        for (int j = 0; j < 6; j++) {
            kw += row[j] * w[j];
            ktn[j] += row[j] * nu[i];
        }
        rn[i] = na_clip(kw - nu[i], pl[i], ph[i]) - kw;
    }
    for (int j = 0; j < 3; j++) {
        double d = w[j] - w[j + 3]; /* (Q w)_j = x - x~, (Q w)_{j+3} = x~ - x */
        rw[j] = na_clip(w[j] - d + ktn[j], wl[j], wh[j]) - w[j];
        rw[j + 3] = na_clip(w[j + 3] + d + ktn[j + 3], wl[j + 3], wh[j + 3]) - w[j + 3];
    }
}

/* Scratch rn: k doubles. */
static void gpnn_steps(double *w, double *nu, const double *K, const double *wl,
                       const double *wh, const double *pl, const double *ph, double c,
                       ptrdiff_t k, ptrdiff_t nf, ptrdiff_t n_steps, double *rn) {
    for (ptrdiff_t s = 0; s < n_steps; s++) {
        double rw[6], du[6];
        gpnn_parts(w, nu, K, wl, wh, pl, ph, k, nf, rw, rn);
        /* (M + N)^T = [[Q + I, K^T], [-K, I]] */
        for (int j = 0; j < 3; j++) {
            double d = rw[j] - rw[j + 3];
            du[j] = d + rw[j];
            du[j + 3] = -d + rw[j + 3];
        }
        NA_ROWS(i, k, nf) {
            const double *row = K + 6 * i;
            double kr = 0.0;
            for (int j = 0; j < 6; j++) {
                du[j] += row[j] * rn[i];
                kr += row[j] * rw[j];
            }
            nu[i] += c * (rn[i] - kr);
        }
        for (int j = 0; j < 6; j++) w[j] += c * du[j];
    }
}

/* KKT residual of (1): inf-norm of gpnn_parts.  Scratch rn: k doubles. */
static double gpnn_residual(const double *w, const double *nu, const double *K, const double *wl,
                            const double *wh, const double *pl, const double *ph, ptrdiff_t k,
                            ptrdiff_t nf, double *rn) {
    double rw[6], worst = 0.0;
    gpnn_parts(w, nu, K, wl, wh, pl, ph, k, nf, rw, rn);
    for (int j = 0; j < 6; j++) worst = fmax(worst, fabs(rw[j]));
    NA_ROWS(i, k, nf) worst = fmax(worst, fabs(rn[i]));
    return worst;
}

/* v = P_[lo, hi](-L^T rho + J^T sigma) */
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

/* ---- The IDNN's slow path (idnn.IDNN.converge "implicit", idnn.safe_fallback and
 * velocity.JointVelocitySolver._recover), for the fused loop.  Work arrays are allocated per
 * call: this runs on a few percent of the ticks. ---- */

/* Eigenvalues of the symmetric s x s matrix A (overwritten) by cyclic Jacobi; eigenvectors in
 * the columns of V (s x s). */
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
                for (ptrdiff_t k = 0; k < s; k++) { /* A <- A G */
                    double x = A[k * s + a], y = A[k * s + b];
                    A[k * s + a] = cs * x - sn * y;
                    A[k * s + b] = sn * x + cs * y;
                }
                for (ptrdiff_t k = 0; k < s; k++) { /* A <- G^T A */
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

/* Solve M x = r in place for an s x s M (overwritten), partial pivoting; x replaces r.
 * Returns 0 if M is singular. */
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

/* ||[L; J]||_2^2: the largest eigenvalue of L^T L + J^T J (n x n). */
static double na_spectral_sq(const double *L, const double *J, ptrdiff_t p, ptrdiff_t m,
                             ptrdiff_t n) {
    double A[16 * 16], V[16 * 16], eig[16], top = 0.0;
    for (ptrdiff_t a = 0; a < n; a++)
        for (ptrdiff_t b = 0; b < n; b++) {
            double s = 0.0;
            for (ptrdiff_t i = 0; i < p; i++) s += L[i * n + a] * L[i * n + b];
            for (ptrdiff_t i = 0; i < m; i++) s += J[i * n + a] * J[i * n + b];
            A[a * n + b] = s;
        }
    na_jacobi(A, V, n, eig);
    for (ptrdiff_t i = 0; i < n; i++) top = fmax(top, eig[i]);
    return top;
}

/* J^+ y (numpy.linalg.pinv cut-off: singular values below max(m, n) * eps * s_max are 0). */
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

typedef struct {
    const double *L, *b, *J, *rdot, *lo, *hi;
    ptrdiff_t p, m, n;
} na_qp;

/* The network residual of (11) at (rho, sigma): 2-norm (inf_norm = 0) or inf-norm. */
static double na_net_residual(const na_qp *q, const double *rho, const double *sigma, double *v,
                              int inf_norm) {
    idnn_output(rho, sigma, q->L, q->J, q->lo, q->hi, q->p, q->m, q->n, v);
    double acc = 0.0;
    for (ptrdiff_t i = 0; i < q->p; i++) {
        double lv = 0.0;
        for (ptrdiff_t j = 0; j < q->n; j++) lv += q->L[i * q->n + j] * v[j];
        double r = rho[i] - fmax(0.0, rho[i] + lv - q->b[i]);
        acc = inf_norm ? fmax(acc, fabs(r)) : acc + r * r;
    }
    for (ptrdiff_t i = 0; i < q->m; i++) {
        double jv = -q->rdot[i];
        for (ptrdiff_t j = 0; j < q->n; j++) jv += q->J[i * q->n + j] * v[j];
        acc = inf_norm ? fmax(acc, fabs(jv)) : acc + jv * jv;
    }
    return inf_norm ? acc : sqrt(acc);
}

/* idnn.IDNN.converge(method="implicit") for one problem; rho (p), sigma (m) in place.
 * Returns 1 converged, 0 not, -1 out of memory. */
static int na_converge(const na_qp *q, double *rho, double *sigma, double tol, ptrdiff_t chunk,
                       int iterations) {
    ptrdiff_t p = q->p, m = q->m, n = q->n, s = p + m;
    size_t need = (size_t)(3 * n + 2 * p + 4 * s + 2 * s * s + 4);
    double *buf = (double *)calloc(need, sizeof(double));
    if (!buf) return -1;
    double *v = buf, *u = v + n, *fr = u + n, *act = fr + n, *dr = act + p, *f = dr + p;
    double *old = f + s, *step = old + s, *ds = step + s, *jac = ds + s, *M = jac + s * s;
    double spec = na_spectral_sq(q->L, q->J, p, m, n);
    double h_spec = 1.0 / fmax(1.0, spec), h = 1e2;
    double res = na_net_residual(q, rho, sigma, v, 0);
    for (int it = 0; it < iterations; it++) {
        if (!(res > tol)) break;
        if (h < 1e-3) { /* a kink the linear piece cannot see past: explicit steps */
            idnn_steps(rho, sigma, q->L, q->b, q->J, q->rdot, q->lo, q->hi, h_spec, p, m, n,
                       chunk, v, dr, ds);
            res = na_net_residual(q, rho, sigma, v, 0);
            h = 1.0;
        }
        /* The current linear piece: flow f and its Jacobian (IDNN._piece). */
        for (ptrdiff_t j = 0; j < n; j++) {
            double x = 0.0;
            for (ptrdiff_t i = 0; i < p; i++) x -= q->L[i * n + j] * rho[i];
            for (ptrdiff_t i = 0; i < m; i++) x += q->J[i * n + j] * sigma[i];
            u[j] = x;
            v[j] = na_clip(x, q->lo[j], q->hi[j]);
            fr[j] = (x > q->lo[j]) && (x < q->hi[j]);
        }
        for (ptrdiff_t i = 0; i < p; i++) {
            double a = rho[i] - q->b[i];
            for (ptrdiff_t j = 0; j < n; j++) a += q->L[i * n + j] * v[j];
            act[i] = a > 0.0;
            f[i] = -rho[i] + act[i] * a;
        }
        for (ptrdiff_t i = 0; i < m; i++) {
            double jv = -q->rdot[i];
            for (ptrdiff_t j = 0; j < n; j++) jv += q->J[i * n + j] * v[j];
            f[p + i] = -jv;
        }
        for (ptrdiff_t a = 0; a < s; a++) {
            const double *ra = a < p ? q->L + a * n : q->J + (a - p) * n;
            for (ptrdiff_t b = 0; b < s; b++) {
                const double *rb = b < p ? q->L + b * n : q->J + (b - p) * n;
                double dot = 0.0; /* sum over free joints of row_a * row_b */
                for (ptrdiff_t j = 0; j < n; j++) dot += ra[j] * fr[j] * rb[j];
                double val;
                if (a < p && b < p)
                    val = -(a == b) + act[a] * ((a == b) - dot);
                else if (a < p)
                    val = act[a] * dot;
                else if (b < p)
                    val = dot;
                else
                    val = -dot;
                jac[a * s + b] = val;
            }
        }
        for (ptrdiff_t a = 0; a < s; a++) {
            for (ptrdiff_t b = 0; b < s; b++) M[a * s + b] = (a == b) - h * jac[a * s + b];
            step[a] = h * f[a];
        }
        for (ptrdiff_t i = 0; i < p; i++) old[i] = rho[i];
        for (ptrdiff_t i = 0; i < m; i++) old[p + i] = sigma[i];
        if (!na_solve(M, step, s)) {
            h *= 0.5;
            continue;
        }
        for (ptrdiff_t i = 0; i < p; i++) rho[i] += step[i];
        for (ptrdiff_t i = 0; i < m; i++) sigma[i] += step[p + i];
        double fresh = na_net_residual(q, rho, sigma, v, 0);
        if (fresh < res) {
            res = fresh;
            h *= 4.0;
        } else {
            for (ptrdiff_t i = 0; i < p; i++) rho[i] = old[i];
            for (ptrdiff_t i = 0; i < m; i++) sigma[i] = old[p + i];
            h *= 0.5;
        }
    }
    int ok = na_net_residual(q, rho, sigma, v, 1) <= tol;
    free(buf);
    return ok;
}

/* idnn.safe_fallback: the velocity of {L v <= b, lo <= v <= hi} closest to v_ref.  v (n) out.
 * Returns 0, or -1 out of memory. */
static int na_safe_fallback(const double *v_ref, const double *L, const double *b,
                            const double *lo, const double *hi, ptrdiff_t p, ptrdiff_t n,
                            double *v) {
    double *buf = (double *)calloc((size_t)(2 * p + 2 * n + 1), sizeof(double));
    if (!buf) return -1;
    double *bs = buf, *rho = bs + p, *los = rho + p, *his = los + n;
    for (ptrdiff_t i = 0; i < p; i++) {
        double lv = 0.0;
        for (ptrdiff_t j = 0; j < n; j++) lv += L[i * n + j] * v_ref[j];
        bs[i] = b[i] - lv;
    }
    for (ptrdiff_t j = 0; j < n; j++) los[j] = lo[j] - v_ref[j], his[j] = hi[j] - v_ref[j];
    na_qp q = {L, bs, NULL, NULL, los, his, p, 0, n};
    int st = na_converge(&q, rho, NULL, 1e-10, 200, 200);
    if (st >= 0) {
        idnn_output(rho, NULL, L, NULL, los, his, p, 0, n, v);
        for (ptrdiff_t j = 0; j < n; j++) v[j] = na_clip(v_ref[j] + v[j], lo[j], hi[j]);
    }
    free(buf);
    return st < 0 ? -1 : 0;
}

/* velocity.JointVelocitySolver._recover: returns 1 lagging, 2 infeasible, 3 unsafe, -1 out of
 * memory; rho, sigma, v updated as the Python solver leaves them. */
static int na_recover(const na_qp *q, double *rho, double *sigma, double *v) {
    ptrdiff_t p = q->p, m = q->m, n = q->n;
    double saved[64 + 6];
    double *keep = p + m <= 70 ? saved : (double *)malloc(sizeof(double) * (size_t)(p + m));
    if (!keep) return -1;
    for (ptrdiff_t i = 0; i < p; i++) keep[i] = rho[i];
    for (ptrdiff_t i = 0; i < m; i++) keep[p + i] = sigma[i];
    int conv = na_converge(q, rho, sigma, 1e-10, 100, 40), status;
    if (conv < 0) status = -1;
    else if (conv) {
        idnn_output(rho, sigma, q->L, q->J, q->lo, q->hi, p, m, n, v);
        status = 1;
    } else {
        for (ptrdiff_t i = 0; i < p; i++) rho[i] = keep[i];
        for (ptrdiff_t i = 0; i < m; i++) sigma[i] = 0.0;
        double v_ref[16];
        na_pinv_apply(q->J, q->rdot, m, n, v_ref);
        for (ptrdiff_t j = 0; j < n; j++) v_ref[j] = na_clip(v_ref[j], q->lo[j], q->hi[j]);
        status = na_safe_fallback(v_ref, q->L, q->b, q->lo, q->hi, p, n, v) < 0 ? -1 : 2;
        if (status == 2) {
            double worst = -INFINITY;
            for (ptrdiff_t i = 0; i < p; i++) {
                double lv = -q->b[i];
                for (ptrdiff_t j = 0; j < n; j++) lv += q->L[i * n + j] * v[j];
                worst = fmax(worst, lv);
            }
            if (p && worst > 1e-6) status = 3;
        }
    }
    if (keep != saved) free(keep);
    return status;
}

#endif
