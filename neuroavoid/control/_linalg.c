/* ======================================================================================
 * Small dense linear algebra
 * ====================================================================================== */
#include "_linalg.h"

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
    for (ptrdiff_t i = 0; i < m; i++) top = na_fmax(top, sqrt(na_fmax(eig[i], 0.0)));
    double cut = (double)(m > n ? m : n) * 2.220446049250313e-16 * top;
    for (ptrdiff_t i = 0; i < m; i++) {
        double sv = sqrt(na_fmax(eig[i], 0.0)), uy = 0.0;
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

/* The largest eigenvalue of a symmetric 3 x 3 matrix G (row-major): the trigonometric
 * solution of its characteristic cubic.  With q = tr G / 3 and p = |G - q I|_F / sqrt(6), the
 * eigenvalues are q + 2 p cos(phi + 2 pi k / 3), phi = acos(r) / 3 in [0, pi / 3], r =
 * det((G - q I) / p) / 2 in [-1, 1]; the largest is k = 0.  G = q I (p = 0): q. */
static double sym3_max_eig(const double *G) {
    double off = G[1] * G[1] + G[2] * G[2] + G[5] * G[5];
    double q = (G[0] + G[4] + G[8]) / 3.0;
    double a = G[0] - q, b = G[4] - q, d = G[8] - q;
    double p2 = (a * a + b * b + d * d + 2.0 * off) / 6.0;
    if (!(p2 > 0.0)) return q;
    double p = sqrt(p2);
    double b00 = a / p, b11 = b / p, b22 = d / p, b01 = G[1] / p, b02 = G[2] / p,
           b12 = G[5] / p;
    double r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) +
                      b02 * (b01 * b12 - b11 * b02));
    double phi = r <= -1.0 ? acos(-1.0) / 3.0 : (r >= 1.0 ? 0.0 : acos(r) / 3.0);
    return q + 2.0 * p * cos(phi);
}
