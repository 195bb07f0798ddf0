/* Explicit Euler steps and residuals of the two networks for one instance, shared by the
 * kernels (_kernels.c, called per network from Python) and the fused loop (_loop.c).
 *
 * GPNN (10) for one (link, obstacle) pair: state w (6), nu (k); K (k x 6) row-major, box
 * [wl, wh] (6), [pl, ph] (k); c = h / eps.  Scratch kw, rn: k doubles each.  Rows nf .. k-3
 * are padding (K row 0, bound 1: inert, their nu stays 0) and are skipped: the obstacle's nf
 * facets are rows 0 .. nf-1, the segment's two planes rows k-2 and k-1.
 * IDNN (11) for one problem: rho (p), sigma (m); L (p x n), b (p), J (m x n), rdot (m), box
 * [lo, hi] (n); c = h / eps.  Scratch v (n), dr (p), ds (m).
 * These are the same arithmetic as the numpy reference loops in gpnn.py and idnn.py.
 */
#ifndef NEUROAVOID_NETS_H
#define NEUROAVOID_NETS_H

#include <math.h>
#include <stddef.h>

/* Rows of K that act: 0 .. nf-1, then k-2, k-1. */
#define NA_ROWS(i, k, nf) for (ptrdiff_t i = 0; i < (k); i = (i + 1 == (nf) ? (k) - 2 : i + 1))

static inline double na_clip(double x, double lo, double hi) {
    return x < lo ? lo : (x > hi ? hi : x);
}

static void gpnn_steps(double *w, double *nu, const double *K, const double *wl,
                       const double *wh, const double *pl, const double *ph, double c,
                       ptrdiff_t k, ptrdiff_t nf, ptrdiff_t n_steps, double *kw, double *rn) {
    for (ptrdiff_t s = 0; s < n_steps; s++) {
        double ktn[6] = {0, 0, 0, 0, 0, 0}, rw[6], du[6];
        NA_ROWS(i, k, nf) {
            const double *row = K + 6 * i;
            double acc = 0.0;
            for (int j = 0; j < 6; j++) {
                acc += row[j] * w[j];
                ktn[j] += row[j] * nu[i];
            }
            kw[i] = acc;
        }
        for (int j = 0; j < 3; j++) {
            double d = w[j] - w[j + 3]; /* (Q w)_j = x - x~, (Q w)_{j+3} = x~ - x */
            rw[j] = na_clip(w[j] - d + ktn[j], wl[j], wh[j]) - w[j];
            rw[j + 3] = na_clip(w[j + 3] + d + ktn[j + 3], wl[j + 3], wh[j + 3]) - w[j + 3];
        }
        NA_ROWS(i, k, nf) rn[i] = na_clip(kw[i] - nu[i], pl[i], ph[i]) - kw[i];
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

/* KKT residual of (1), inf-norm of P_{W x Pi}((N - M) u) - N u. */
static double gpnn_residual(const double *w, const double *nu, const double *K, const double *wl,
                            const double *wh, const double *pl, const double *ph, ptrdiff_t k,
                            ptrdiff_t nf) {
    double ktn[6] = {0, 0, 0, 0, 0, 0}, worst = 0.0;
    NA_ROWS(i, k, nf) {
        const double *row = K + 6 * i;
        double kw = 0.0;
        for (int j = 0; j < 6; j++) {
            kw += row[j] * w[j];
            ktn[j] += row[j] * nu[i];
        }
        worst = fmax(worst, fabs(na_clip(kw - nu[i], pl[i], ph[i]) - kw));
    }
    for (int j = 0; j < 3; j++) {
        double d = w[j] - w[j + 3];
        worst = fmax(worst, fabs(na_clip(w[j] - d + ktn[j], wl[j], wh[j]) - w[j]));
        worst = fmax(worst, fabs(na_clip(w[j + 3] + d + ktn[j + 3], wl[j + 3], wh[j + 3]) -
                                 w[j + 3]));
    }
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

#endif
