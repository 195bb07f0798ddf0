/* One hull network's flow for a tick, for the obstacle and the self hull pairs (_flow.c). */
#ifndef NA_FLOW_H
#define NA_FLOW_H

#include "_ctrl.h"
#include "_hull.h"

/* One hull network, whichever its two sides (an obstacle pair's or a self pair's): its state
 * (the points z, x, the full multipliers nu, mu of each side's facets, the carried direction),
 * the z side's facets in full (na of them, pruned above a_above to a_skel + a_local; na == 0:
 * its exact shape in the hull_problem) and vertices V (in the frame R, pos), the x side's
 * (a piece: nb facets in its own frame Rx, px, pruned as NA_HULL_*, and vertices W, in that
 * frame too),
 * and when the network rests (points within feas of their sets, the bound within gap of
 * |OC|).  The piece's facets are chosen and checked in its own frame (at the network's point
 * moved there), and only the kept ones are moved to the world for the network: the arm's
 * hundreds of facets per mesh are not transformed every tick. */
typedef struct {
    double *z, *x, *nu, *mu, *dir;
    const double *A, *e;
    long long na, a_above, a_skel, a_local;
    const double *B, *f, *Rx, *px;
    long long nb;
    const double *Bsoa; /* the piece's facets by coordinate (x, y, z rows bstride apart) */
    long long bstride;
    hull_verts W;
    const double *V, *R, *pos;
    long long nv;
    double feas, gap;
} hull_flow;

static double flow_run(na_ctrl *c, const hull_flow *fl, hull_problem *hp, int prime,
                       double carried, double *residual);

#endif /* NA_FLOW_H */
