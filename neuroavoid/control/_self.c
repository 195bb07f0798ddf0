/* ======================================================================================
 * The self pairs' closest points, every tick, whether or not a row is built.
 *
 * Two segment or point pieces (capsules, spheres): the closest points of their segments in
 * closed form; the surface distance is their distance less both radii (self_offset).
 *
 * A pair with a hull piece: the covering capsules' closest points first (the hull lies inside
 * its covering capsule, so their surface distance is a lower bound on the pieces' distance);
 * a pair whose bound is beyond self_d2 by NA_HULL_PAUSE keeps it.  Nearer pairs run the hull
 * network of _hull.c between the two pieces themselves: the hull piece is the network's
 * x side, the other piece its z side (the other hull's facets and vertices in the world, or
 * the exact capsule or sphere of a segment piece), from its carried state (cold: the vertices
 * nearest the capsules' closest points, primed on the first tick), and the pair's distance is
 * its certified bound (self_offset 0).  A live pair whose bound along its carried direction is
 * beyond its outer threshold by NA_HULL_PAUSE pauses with that bound, as a paused obstacle hull
 * pair does.  The network is the obstacle pairs' (flow_run in _flow.c); as for them, the
 * bound is never above the distance of the two convex pieces, whatever the network's lag.
 * ====================================================================================== */
#include "_flow.h"
#include "_hull.h"
#include "_pairs.h"
#include "_segments.h"

/* [m] a self pair's network rests once its points are within NA_SELF_FEAS of their pieces
 * and its bound within NA_SELF_GAP of their distance (the obstacle pairs ask 1e-8 and 1e-6:
 * held to those, a self pair at a static pose ran its steps every tick, then 60, with its
 * points 1e-7 m outside).  The bound is certified either way; this only decides when the
 * network rests.  Measured on panda-crossing with self rows, with the hull network's first
 * step and 60 steps a tick (now 36 longer ones, NA_HULL_MAX_STEPS): 1e-4 / 1e-4 rested more
 * but gave 150 unsafe ticks (0 with these); 20 steps a tick at most missed 1 mm. */
#define NA_SELF_FEAS 1e-6
#define NA_SELF_GAP 1e-5

static const double NA_EYE3[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, NA_ORIGIN[3] = {0, 0, 0};

/* The z side of a self hull pair: link lz's world vertices (a hull piece; its world facets,
 * which the bound does not read, self_hull_pair adds where the network runs) or its exact
 * capsule (a segment or point piece: centre, unit axis v (3), half length, radius). */
static hull_problem self_side(na_ctrl *c, long long lz, double *centre, double *v,
                              const double **V, long long *nv) {
    hull_problem hp = {NULL, NULL, 0, centre, v, 0.0, c->radii[lz], NULL, NULL, 0};
    if (c->link_hull[lz]) {
        hull_points(c, lz);
        hp.nf = c->n_lfacets[lz];
        *V = c->W_world + 3 * c->nvb * lz, *nv = c->n_lverts[lz];
        return hp;
    }
    const double *s = c->seg + 6 * lz;
    double dd = 0.0;
    for (int j = 0; j < 3; j++) {
        centre[j] = 0.5 * (s[j] + s[3 + j]);
        v[j] = s[3 + j] - s[j];
        dd += v[j] * v[j];
    }
    double len = sqrt(dd);
    if (len > 0.0)
        for (int j = 0; j < 3; j++) v[j] /= len;
    else
        v[0] = 0.0, v[1] = 0.0, v[2] = 1.0;
    hp.h = 0.5 * len;
    *V = NULL, *nv = 0;
    return hp;
}

/* Self pair k with a hull piece lx (the other piece lz); cap_z: the covering capsules'
 * closest point on lz.  Writes the pair's points on lx and lz and returns its certified
 * distance. */
static double self_hull_pair(na_ctrl *c, long long k, long long lx, long long lz, int first,
                             const double *cap_z, double *px, double *pz) {
    long long qb = c->qb, nv = 0, above = NA_HULL_SKELETON + NA_HULL_LOCAL;
    long long body = c->link_body[lx];
    double centre[3], v[3], *z = c->self_z + 3 * k, *x = c->self_x + 3 * k;
    double *gd = c->self_dir + 3 * k;
    const double *V = NULL;
    hull_verts W = piece_verts(c, lx);
    hull_problem hp = self_side(c, lz, centre, v, &V, &nv);
    int cold = first || !c->self_warm[k];
    double carried = 0.0; /* the bound along the carried direction, for flow_run */
    if (!cold) { /* certainly beyond its outer threshold by NA_HULL_PAUSE along the carried
                  * direction (a narrowed pair's: its band's, from the last tick) */
        double lb = hull_bound(NA_ORIGIN, gd, &W, V, nv, NA_EYE3, NA_ORIGIN, &hp);
        double outer = (c->self_hold[k] & 1) ? c->self_band[2 * k + 1] : c->self_d2;
        carried = lb;
        if (lb > outer + NA_HULL_PAUSE) {
            memcpy(px, x, 3 * sizeof(double));
            memcpy(pz, z, 3 * sizeof(double));
            return lb;
        }
    }
    if (c->link_hull[lz]) { /* the network runs: lz's world facets */
        hull_world(c, lz);
        hp.A = c->B_world + 3 * qb * lz, hp.e = c->f_world + qb * lz;
    }
    hull_flow fl = {z, x, c->self_nu + qb * k, c->self_mu + qb * k, gd, hp.A, hp.e, hp.nf,
                    above, NA_HULL_SKELETON, NA_HULL_LOCAL, c->B_local + 3 * qb * lx,
                    c->f_local + qb * lx, c->xmat + 9 * body, c->xpos + 3 * body,
                    c->n_lfacets[lx], c->B_soa + 3 * qb * lx, qb, W, V, NA_EYE3, NA_ORIGIN, nv,
                    NA_SELF_FEAS, NA_SELF_GAP};
    if (cold) {
        hull_points(c, lx);
        nearest_point(c->W_world + 3 * c->nvb * lx, W.n, NULL, NULL, cap_z, x);
        if (c->link_hull[lz])
            nearest_point(V, nv, NULL, NULL, x, z);
        else
            capsule_project(x, hp.p, hp.v, hp.h, hp.r, z);
        memset(c->self_nu + qb * k, 0, (size_t)qb * sizeof(double));
        memset(c->self_mu + qb * k, 0, (size_t)qb * sizeof(double));
        for (int j = 0; j < 3; j++) gd[j] = x[j] - z[j];
        c->self_warm[k] = 1;
    }
    /* the first tick runs to the equilibrium, as the obstacle pairs do */
    double bound = flow_run(c, &fl, &hp, first, carried, NULL);
    memcpy(px, x, 3 * sizeof(double));
    memcpy(pz, z, 3 * sizeof(double));
    return bound;
}

/* Closest points of the self pairs (self_points: a, b per pair; self_dist less self_offset:
 * the surface distance), every tick.  first: the controller's first tick. */
static void self_points_tick(na_ctrl *c, int first) {
    for (long long k = 0; k < c->n_self; k++) {
        long long la = c->self_pair[2 * k], lb = c->self_pair[2 * k + 1];
        const double *sa = c->seg + 6 * la, *sb = c->seg + 6 * lb;
        double da[3], db[3], s = 0.0, t = 0.0, *pa = c->self_points + 6 * k, *pb = pa + 3;
        for (int j = 0; j < 3; j++) da[j] = sa[3 + j] - sa[j], db[j] = sb[3 + j] - sb[j];
        segment_closest(sa, da, sb, db, &s, &t);
        double dd = 0.0;
        for (int j = 0; j < 3; j++) {
            pa[j] = sa[j] + s * da[j], pb[j] = sb[j] + t * db[j];
            dd += (pa[j] - pb[j]) * (pa[j] - pb[j]);
        }
        double radius = c->radii[la] + c->radii[lb];
        c->self_dist[k] = sqrt(dd);
        c->self_offset[k] = radius;
        int hull_a = c->link_hull[la], hull_b = c->link_hull[lb];
        if ((hull_a || hull_b) && !(c->self_dist[k] - radius > c->self_d2 + NA_HULL_PAUSE)) {
            double cap_a[3], cap_b[3];
            memcpy(cap_a, pa, sizeof cap_a);
            memcpy(cap_b, pb, sizeof cap_b);
            c->self_dist[k] = hull_a ? self_hull_pair(c, k, la, lb, first, cap_b, pa, pb)
                                     : self_hull_pair(c, k, lb, la, first, cap_a, pb, pa);
            c->self_offset[k] = 0.0;
        } else if (hull_a || hull_b) { /* far: the covering capsules' bound */
            c->self_warm[k] = 0;
        }
        /* A pair inside self_d2 at the first tick (close by construction) has its band
         * narrowed until it has been outside self_d2: outer threshold min(s, cap), s the
         * largest distance it has had since the first tick (a first tick's bound may be far
         * below the distance: the priming need not have converged), cap = max(self_d1,
         * self_d2 / 3), inner threshold that times self_d1 / self_d2; so that its row neither
         * holds it where it starts nor lets it close in to contact.  No rows (method none):
         * nothing is narrowed. */
        double gap = c->self_dist[k] - c->self_offset[k], *band = c->self_band + 2 * k;
        double cap = na_fmax(c->self_d1, c->self_d2 / 3.0);
        if (first) { /* bit 0: narrowed now; bit 1: narrowed at the first tick */
            int narrow = c->self_narrow && c->method != NA_METHOD_NONE && gap < c->self_d2;
            c->self_hold[k] = (unsigned char)(narrow ? 3 : 0);
            band[1] = 0.0;
        }
        if (c->self_hold[k] & 1) band[1] = na_fmin(na_fmax(band[1], gap), cap);
        if ((c->self_hold[k] & 1) && gap >= c->self_d2) c->self_hold[k] &= (unsigned char)~1u;
        if (c->self_hold[k] & 1)
            band[0] = band[1] * (c->self_d1 / c->self_d2);
        else
            band[0] = c->self_d1, band[1] = c->self_d2;
    }
}
