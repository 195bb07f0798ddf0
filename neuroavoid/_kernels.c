/* Inner loops of the two networks: explicit Euler steps of GPNN (10) and IDNN (11).
 *
 * These are the same arithmetic as the numpy reference loops in gpnn.py and idnn.py, written
 * out for small dense problems so that one control tick (100-200 Euler steps) costs
 * microseconds instead of milliseconds.  Arrays arrive as C-contiguous float64 buffers; the
 * Python wrappers check shapes and dtypes.  The tests compare both implementations.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>

static double clip(double x, double lo, double hi) {
    return x < lo ? lo : (x > hi ? hi : x);
}

/* gpnn_euler(w, nu, K, w_lo, w_hi, pi_lo, pi_hi, c, P, k, n_steps)
 * w (P,6), nu (P,k), K (P,k,6), w_lo/w_hi (P,6), pi_lo/pi_hi (P,k), c (P,) = h/eps. */
static PyObject *gpnn_euler(PyObject *self, PyObject *args) {
    Py_buffer bw, bnu, bK, bwl, bwh, bpl, bph, bc;
    Py_ssize_t P, k, n_steps;
    if (!PyArg_ParseTuple(args, "w*w*y*y*y*y*y*y*nnn", &bw, &bnu, &bK, &bwl, &bwh, &bpl, &bph,
                          &bc, &P, &k, &n_steps))
        return NULL;
    double *w = bw.buf, *nu = bnu.buf;
    const double *K = bK.buf, *wl = bwl.buf, *wh = bwh.buf, *pl = bpl.buf, *ph = bph.buf;
    const double *c = bc.buf;
    double *kw = malloc(sizeof(double) * (size_t)k), *rn = malloc(sizeof(double) * (size_t)k);
    if (!kw || !rn) {
        free(kw);
        free(rn);
        PyBuffer_Release(&bw); PyBuffer_Release(&bnu); PyBuffer_Release(&bK);
        PyBuffer_Release(&bwl); PyBuffer_Release(&bwh); PyBuffer_Release(&bpl);
        PyBuffer_Release(&bph); PyBuffer_Release(&bc);
        return PyErr_NoMemory();
    }
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t p = 0; p < P; p++) {
        double *wp = w + 6 * p, *np_ = nu + k * p;
        const double *Kp = K + 6 * k * p;
        const double *wlp = wl + 6 * p, *whp = wh + 6 * p, *plp = pl + k * p, *php = ph + k * p;
        double cp = c[p];
        for (Py_ssize_t s = 0; s < n_steps; s++) {
            double ktn[6] = {0, 0, 0, 0, 0, 0}, rw[6], du[6];
            for (Py_ssize_t i = 0; i < k; i++) {
                const double *row = Kp + 6 * i;
                double acc = 0.0;
                for (int j = 0; j < 6; j++) {
                    acc += row[j] * wp[j];
                    ktn[j] += row[j] * np_[i];
                }
                kw[i] = acc;
            }
            for (int j = 0; j < 3; j++) {
                double d = wp[j] - wp[j + 3]; /* (Q w)_j = x - x~, (Q w)_{j+3} = x~ - x */
                rw[j] = clip(wp[j] - d + ktn[j], wlp[j], whp[j]) - wp[j];
                rw[j + 3] = clip(wp[j + 3] + d + ktn[j + 3], wlp[j + 3], whp[j + 3]) - wp[j + 3];
            }
            for (Py_ssize_t i = 0; i < k; i++) rn[i] = clip(kw[i] - np_[i], plp[i], php[i]) - kw[i];
            /* (M + N)^T = [[Q + I, K^T], [-K, I]] */
            for (int j = 0; j < 3; j++) {
                double d = rw[j] - rw[j + 3];
                du[j] = d + rw[j];
                du[j + 3] = -d + rw[j + 3];
            }
            for (Py_ssize_t i = 0; i < k; i++) {
                const double *row = Kp + 6 * i;
                double kr = 0.0;
                for (int j = 0; j < 6; j++) {
                    du[j] += row[j] * rn[i];
                    kr += row[j] * rw[j];
                }
                np_[i] += cp * (rn[i] - kr);
            }
            for (int j = 0; j < 6; j++) wp[j] += cp * du[j];
        }
    }
    Py_END_ALLOW_THREADS
    free(kw);
    free(rn);
    PyBuffer_Release(&bw); PyBuffer_Release(&bnu); PyBuffer_Release(&bK);
    PyBuffer_Release(&bwl); PyBuffer_Release(&bwh); PyBuffer_Release(&bpl);
    PyBuffer_Release(&bph); PyBuffer_Release(&bc);
    Py_RETURN_NONE;
}

/* idnn_euler(rho, sigma, L, b, J, rdot, lower, upper, c, B, p, m, n, n_steps)
 * rho (B,p), sigma (B,m), L (B,p,n), b (B,p), J (B,m,n), rdot (B,m), lower/upper (B,n), c (B,). */
static PyObject *idnn_euler(PyObject *self, PyObject *args) {
    Py_buffer brho, bsig, bL, bb, bJ, brd, blo, bhi, bc;
    Py_ssize_t B, p, m, n, n_steps;
    if (!PyArg_ParseTuple(args, "w*w*y*y*y*y*y*y*y*nnnnn", &brho, &bsig, &bL, &bb, &bJ, &brd,
                          &blo, &bhi, &bc, &B, &p, &m, &n, &n_steps))
        return NULL;
    double *rho = brho.buf, *sig = bsig.buf;
    const double *L = bL.buf, *bv = bb.buf, *J = bJ.buf, *rd = brd.buf;
    const double *lo = blo.buf, *hi = bhi.buf, *c = bc.buf;
    double *v = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
    double *dr = malloc(sizeof(double) * (size_t)(p > 0 ? p : 1));
    double *ds = malloc(sizeof(double) * (size_t)(m > 0 ? m : 1));
    if (!v || !dr || !ds) {
        free(v); free(dr); free(ds);
        PyBuffer_Release(&brho); PyBuffer_Release(&bsig); PyBuffer_Release(&bL);
        PyBuffer_Release(&bb); PyBuffer_Release(&bJ); PyBuffer_Release(&brd);
        PyBuffer_Release(&blo); PyBuffer_Release(&bhi); PyBuffer_Release(&bc);
        return PyErr_NoMemory();
    }
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t q = 0; q < B; q++) {
        double *r = rho + p * q, *s = sig + m * q;
        const double *Lq = L + p * n * q, *bq = bv + p * q, *Jq = J + m * n * q, *rq = rd + m * q;
        const double *loq = lo + n * q, *hiq = hi + n * q;
        double cq = c[q];
        for (Py_ssize_t it = 0; it < n_steps; it++) {
            for (Py_ssize_t j = 0; j < n; j++) {
                double u = 0.0;
                for (Py_ssize_t i = 0; i < p; i++) u -= Lq[i * n + j] * r[i];
                for (Py_ssize_t i = 0; i < m; i++) u += Jq[i * n + j] * s[i];
                v[j] = clip(u, loq[j], hiq[j]);
            }
            for (Py_ssize_t i = 0; i < p; i++) {
                double lv = 0.0;
                for (Py_ssize_t j = 0; j < n; j++) lv += Lq[i * n + j] * v[j];
                double a = r[i] + lv - bq[i];
                dr[i] = r[i] - (a > 0.0 ? a : 0.0);
            }
            for (Py_ssize_t i = 0; i < m; i++) {
                double jv = 0.0;
                for (Py_ssize_t j = 0; j < n; j++) jv += Jq[i * n + j] * v[j];
                ds[i] = jv - rq[i];
            }
            for (Py_ssize_t i = 0; i < p; i++) r[i] -= cq * dr[i];
            for (Py_ssize_t i = 0; i < m; i++) s[i] -= cq * ds[i];
        }
    }
    Py_END_ALLOW_THREADS
    free(v); free(dr); free(ds);
    PyBuffer_Release(&brho); PyBuffer_Release(&bsig); PyBuffer_Release(&bL);
    PyBuffer_Release(&bb); PyBuffer_Release(&bJ); PyBuffer_Release(&brd);
    PyBuffer_Release(&blo); PyBuffer_Release(&bhi); PyBuffer_Release(&bc);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"gpnn_euler", gpnn_euler, METH_VARARGS, "Explicit Euler steps of the GPNN, in place."},
    {"idnn_euler", idnn_euler, METH_VARARGS, "Explicit Euler steps of the IDNN, in place."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels", NULL, -1, methods};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
