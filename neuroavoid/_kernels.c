/* Inner loops of the two networks: explicit Euler steps of GPNN (10) and IDNN (11).
 *
 * The steps themselves live in _nets.h (shared with the fused loop); this module loops them over
 * the pairs or batch entries of one call.  Written out for small dense problems, one control
 * tick (100-200 Euler steps) costs microseconds instead of milliseconds.  Arrays arrive as
 * C-contiguous float64 buffers; the Python wrappers check shapes and dtypes.  The tests compare
 * both implementations.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>

#include "_nets.h"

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
    double *rn = malloc(sizeof(double) * (size_t)k);
    if (!rn) {
        PyBuffer_Release(&bw); PyBuffer_Release(&bnu); PyBuffer_Release(&bK);
        PyBuffer_Release(&bwl); PyBuffer_Release(&bwh); PyBuffer_Release(&bpl);
        PyBuffer_Release(&bph); PyBuffer_Release(&bc);
        return PyErr_NoMemory();
    }
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t p = 0; p < P; p++)
        gpnn_steps(w + 6 * p, nu + k * p, K + 6 * k * p, wl + 6 * p, wh + 6 * p, pl + k * p,
                   ph + k * p, c[p], k, k - 2, n_steps, rn);
    Py_END_ALLOW_THREADS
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
    for (Py_ssize_t q = 0; q < B; q++)
        idnn_steps(rho + p * q, sig + m * q, L + p * n * q, bv + p * q, J + m * n * q, rd + m * q,
                   lo + n * q, hi + n * q, c[q], p, m, n, n_steps, v, dr, ds);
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
