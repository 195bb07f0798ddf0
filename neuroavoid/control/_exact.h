/* Problem (1) on an exact sphere or capsule: the projection network and the exact distance
 * (_exact.c). */
#ifndef NA_EXACT_H
#define NA_EXACT_H

#include "_base.h"

static void exact_steps(double *w, const double *p, const double *v, double h, double r,
                        const double *u, double len, double c, ptrdiff_t n_steps);
static double exact_residual(const double *w, const double *p, const double *v, double h,
                             double r, const double *u, double len);
static double exact_bound(const double *a, const double *u, double len, const double *p,
                          const double *v, double h, double r);

#endif /* NA_EXACT_H */
