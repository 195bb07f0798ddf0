/* Hull pieces: problem (1) between a link piece that is a convex polytope (the convex hull of
 * one of the arm's own collision geoms) and an obstacle, both points free (_hull.c). */
#ifndef NA_HULL_H
#define NA_HULL_H

#include "_base.h"

/* One pair's problem: the obstacle as facets A z <= e (nf > 0) or as an exact capsule S
 * (nf == 0: centre p, unit axis v, half length h, radius r; a sphere has h = 0); the link
 * piece as facets B x <= f (nb); world frame, unit rows. */
/* [m] a hull pair's tick stops once its certified bound is this close to |OC|; checked every
 * NA_HULL_CHECK steps. */
#define NA_HULL_GAP 1e-6
#define NA_HULL_FEAS 1e-8 /* [m] a point this far outside a facet counts as inside */
#define NA_HULL_CHECK 20
/* the most facets of one side a hull network steps on: a polytope obstacle's up to
 * NA_PRUNE_ABOVE in full, else its kept NA_PRUNE_KEEP; a piece's kept NA_HULL_SKELETON +
 * NA_HULL_LOCAL (flow_gather) */
#define NA_HULL_ROWS NA_PRUNE_ABOVE
_Static_assert(NA_PRUNE_SKELETON + NA_PRUNE_LOCAL <= NA_HULL_ROWS &&
                   NA_HULL_SKELETON + NA_HULL_LOCAL <= NA_HULL_ROWS,
               "a hull network's kept facets fit its step buffers");
/* Euler steps per tick at most (the bound holds whatever the lag): about the network time of
 * 60 steps of the triangle-bound step (0.92-1.03 of it), hull_h_over_eps's being 1.5-1.7
 * times longer */
#define NA_HULL_MAX_STEPS 36
/* [m] a hull pair whose certified bound is this far beyond its threshold pauses (_pairs.c) */
#define NA_HULL_PAUSE 0.01
/* [m] where |OC| exceeds the certified bound by more than this after a tick's flow, the
 * bound looks for a better direction (hull_refine, NA_HULL_REFINE_ROUNDS rounds) */
#define NA_HULL_REFINE_GAP 1e-4
#define NA_HULL_REFINE_ROUNDS 64

typedef struct {
    const double *A, *e;
    ptrdiff_t nf;
    const double *p, *v;
    double h, r;
    const double *B, *f;
    ptrdiff_t nb;
} hull_problem;

/* One side's facets by coordinate (the steps' loops then run over facets in vector lanes),
 * and their Gram matrix G = A^T A (3 x 3).  n <= NA_HULL_ROWS (flow_gather's kept facets). */
typedef struct {
    double x[NA_HULL_ROWS], y[NA_HULL_ROWS], z[NA_HULL_ROWS], G[9];
} hull_cols;

static void hull_columns(const double *restrict A, ptrdiff_t n, hull_cols *restrict hc);
static void hull_steps(const hull_problem *hp, const hull_cols *ca, const hull_cols *cb,
                       double *restrict z, double *restrict x, double *restrict nu,
                       double *restrict mu, double c, ptrdiff_t n_steps);
static double hull_residual(const hull_problem *hp, const double *z, const double *x,
                            const double *nu, const double *mu, double *rn, double *rm);
/* A link piece's vertices in its own frame by coordinate (x, y, z: n each) and that frame
 * (rotation R, origin pos): the bounds take the minimum over them of g . w in that frame. */
typedef struct {
    const double *x, *y, *z;
    ptrdiff_t n;
    const double *R, *pos;
} hull_verts;

static double hull_bound(const double *z, const double *x, const hull_verts *W,
                         const double *V, ptrdiff_t nv, const double *R, const double *pos,
                         const hull_problem *hp);
static double hull_bound_along(const double *g, const hull_verts *W, const double *V,
                               ptrdiff_t nv, const double *R, const double *pos,
                               const hull_problem *hp, double *s);
static double hull_refine(const double *g0, int rounds, const hull_verts *W, const double *V,
                          ptrdiff_t nv, const double *R, const double *pos,
                          const hull_problem *hp, double *best);

#endif /* NA_HULL_H */
