/* The GPNN (10) on a polytope, one (link, obstacle) pair at a time, and its facet pruning
 * (_gpnn.c). */
#ifndef NA_GPNN_H
#define NA_GPNN_H

#include "_base.h"
#include "_hull.h"

static void gpnn_steps(double *restrict w, double *restrict nu, const double *restrict A,
                       const double *restrict e, const double *restrict u, double len,
                       double c, ptrdiff_t nf, ptrdiff_t n_steps, double *restrict rn);
static double gpnn_residual(const double *w, const double *nu, const double *A, const double *e,
                            const double *u, double len, ptrdiff_t nf, double *rn);
static double gpnn_bound(const double *nu, const double *A, const double *e, const double *u,
                         double len, ptrdiff_t nf);
static double primal_bound(const double *O, const double *C, const double *a, const double *u,
                           double len, const double *V, ptrdiff_t nv, const double *R,
                           const double *pos);
static double gpnn_h_over_eps(double a_norm, double step_scale);
static double hull_h_over_eps(double k_norm, double step_scale);

/* Facet pruning: the most facets a pruned polytope's network runs on. */
#define NA_PRUNE_KEEP (NA_PRUNE_SKELETON + NA_PRUNE_LOCAL)
NA_EXPORT long long na_prune_select(const double *A, const double *e, const double *nu,
                                    const double *u, double s, long long nf, long long *idx);
static long long prune_at(const double *A, const double *soa, long long stride, const double *e,
                          const double *nu, const double *C, long long nf, long long n_skel,
                          long long n_local, int violated_first, long long *idx);

#endif /* NA_GPNN_H */
