/* Small dense linear algebra (_linalg.c). */
#ifndef NA_LINALG_H
#define NA_LINALG_H

#include "_base.h"

/* J^T (J J^T + 1e-12 I)^-1 y for an m x n J (m <= 6): the minimum-norm velocity. */
static void min_norm(const double *J, const double *y, ptrdiff_t m, ptrdiff_t n, double *out);
/* J^+ y with numpy.linalg.pinv's cut-off. */
static void na_pinv_apply(const double *J, const double *y, ptrdiff_t m, ptrdiff_t n,
                          double *out);
/* The largest eigenvalue of a symmetric 3 x 3 matrix (row-major), in closed form. */
static double sym3_max_eig(const double *G);
/* Rotation vector (axis times angle, [rad]) of a rotation matrix. */
static void rotation_vector(const double *mat, double *out);

#endif /* NA_LINALG_H */
