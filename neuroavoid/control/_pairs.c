/* ======================================================================================
 * The distance stage of a tick: per (link, obstacle) pair its problem (1), the broad phase,
 * the network (polytope, pruned polytope or exact shape) from its carried state, its points
 * and certified distance; then the self pairs' closest points.
 * ====================================================================================== */
#include "_exact.h"
#include "_gpnn.h"
#include "_pairs.h"
#include "_segments.h"

/* GPNN problem (1) of pair p for this tick: the segment frame (u, len) and the facet offsets
 * shifted to the segment start. */
static int gpnn_problem(na_ctrl *c, long long p) {
    long long q = c->q, link = c->pair_link[p], ob = c->pair_obst[p];
    const double *p1 = c->seg + 6 * link, *A = c->A_world + 3 * q * ob;
    double *g = c->gseg + 4 * p;
    int err = c->link_point[link] ? point_frame(p1, g, g + 3)
                                  : segment_frame(p1, p1 + 3, g, g + 3);
    if (err) {
        c->error_index = link;
        return err;
    }
    for (long long i = 0; i < c->n_facets[ob]; i++)
        c->ge[q * p + i] = c->e_world[q * ob + i] -
                           (A[3 * i] * p1[0] + A[3 * i + 1] * p1[1] + A[3 * i + 2] * p1[2]);
    return NA_ERR_OK;
}

/* Broad phase: a lower bound on pair p's distance from the obstacle's bounding ball (centre
 * and radius in its frame, ball_local: 4 per obstacle) and the segment a + s u. */
static double ball_bound(const na_ctrl *c, long long p, const double *a, const double *u,
                         double len) {
    long long ob = c->pair_obst[p];
    const double *b = c->ball_local + 4 * ob, *R = c->frame_rot + 9 * ob;
    const double *pos = c->frame_pos + 3 * ob;
    double x[3], t = 0.0, dd = 0.0;
    for (int i = 0; i < 3; i++)
        x[i] = pos[i] + R[3 * i] * b[0] + R[3 * i + 1] * b[1] + R[3 * i + 2] * b[2] - a[i];
    t = na_clip(x[0] * u[0] + x[1] * u[1] + x[2] * u[2], 0.0, len);
    for (int i = 0; i < 3; i++) dd += (x[i] - t * u[i]) * (x[i] - t * u[i]);
    return fmax(0.0, sqrt(dd) - b[3]);
}

/* Carry pair p's network state w (the obstacle point relative to the segment start a, and s)
 * to the next tick and write its O and C; returns |OC|. */
static double store_pair(na_ctrl *c, long long p, const double *a, const double *u,
                         const double *w) {
    double *gw = c->gw + 4 * p, dd = 0.0;
    for (int j = 0; j < 3; j++) {
        gw[j] = w[j] + a[j];
        c->O[3 * p + j] = gw[j];
        c->C[3 * p + j] = a[j] + w[3] * u[j];
        dd += (c->C[3 * p + j] - gw[j]) * (c->C[3 * p + j] - gw[j]);
    }
    gw[3] = w[3];
    return sqrt(dd);
}

/* Pair p against an exact sphere or capsule: the projection network from the carried state
 * (cold start: mid-segment, run to the equilibrium), its points, residual and the exact
 * distance as the certified bound.  The capsule's axis is the frame's z axis. */
static void exact_pair(na_ctrl *c, long long p, const double *a, const double *u, double len) {
    long long ob = c->pair_obst[p];
    const double *R = c->frame_rot + 9 * ob, *pos = c->frame_pos + 3 * ob;
    double r = c->obst_size[2 * ob];
    double h = c->obst_shape[ob] == NA_SHAPE_CAPSULE ? c->obst_size[2 * ob + 1] : 0.0;
    double v[3] = {R[2], R[5], R[8]}, pc[3], w[4], *gw = c->gw + 4 * p;
    for (int j = 0; j < 3; j++) pc[j] = pos[j] - a[j];
    if (!c->started) {
        for (int j = 0; j < 3; j++) w[j] = 0.5 * len * u[j];
        w[3] = 0.5 * len;
        for (long long steps = 0; steps < c->prime_steps; steps += 500) {
            if (!(exact_residual(w, pc, v, h, r, u, len) > c->prime_tol)) break;
            exact_steps(w, pc, v, h, r, u, len, c->step_scale, 500);
        }
    } else {
        for (int j = 0; j < 3; j++) w[j] = gw[j] - a[j];
        w[3] = gw[3];
    }
    double hs = c->step_scale * c->eps_gpnn; /* the stable step (see exact_parts) */
    long long n_steps = (long long)ceil(c->dt / hs - 1e-9);
    double cstep = n_steps ? c->dt / (double)n_steps / c->eps_gpnn : 0.0;
    exact_steps(w, pc, v, h, r, u, len, cstep, n_steps);
    c->gpnn_res[p] = exact_residual(w, pc, v, h, r, u, len);
    double oc = store_pair(c, p, a, u, w);
    double bound = exact_bound(a, u, len, pos, v, h, r);
    c->gpnn_bound[p] = bound;
    c->dist[p] = fmin(oc, bound);
}

static int gpnn_tick(na_ctrl *c) {
    long long P = c->n_pairs, q = c->q;
    for (long long p = 0; p < P; p++) {
        int err = gpnn_problem(c, p);
        if (err) return err;
    }
    for (long long p = 0; p < P; p++) {
        long long ob = c->pair_obst[p], nf = c->n_facets[ob];
        const double *a = c->seg + 6 * c->pair_link[p], *A = c->A_world + 3 * q * ob;
        const double *u = c->gseg + 4 * p, *e = c->ge + q * p;
        double len = u[3], *gw = c->gw + 4 * p, *gnu = c->gnu + q * p, w[4];
        c->culled[p] = 0;
        if (c->started) { /* far beyond the thresholds: the network pauses, the ball bound */
            double lb = ball_bound(c, p, a, u, len);
            if (lb - (c->surface ? c->radii[c->pair_link[p]] : 0.0) > c->cull_distance) {
                c->culled[p] = 1;
                c->dist[p] = c->gpnn_bound[p] = lb;
                c->gpnn_res[p] = NAN;
                for (int j = 0; j < 3; j++) { /* the paused state's points */
                    c->O[3 * p + j] = gw[j];
                    c->C[3 * p + j] = a[j] + gw[3] * u[j];
                }
                continue;
            }
        }
        if (c->obst_shape[ob] != NA_SHAPE_POLYTOPE) {
            exact_pair(c, p, a, u, len);
            continue;
        }
        if (!c->started) { /* cold start at mid-segment */
            for (int j = 0; j < 3; j++) w[j] = 0.5 * len * u[j];
            w[3] = 0.5 * len;
            for (long long i = 0; i < nf; i++) gnu[i] = 0.0;
            if (nf > NA_PRUNE_ABOVE) { /* pruned: start where the link passes the obstacle */
                const double *b = c->ball_local + 4 * ob, *R = c->frame_rot + 9 * ob;
                const double *fp = c->frame_pos + 3 * ob;
                double x[3];
                for (int j = 0; j < 3; j++)
                    x[j] = fp[j] + R[3 * j] * b[0] + R[3 * j + 1] * b[1] + R[3 * j + 2] * b[2] - a[j];
                w[3] = na_clip(x[0] * u[0] + x[1] * u[1] + x[2] * u[2], 0.0, len);
                for (int j = 0; j < 3; j++) w[j] = x[j];
            }
        } else { /* the carried state: obstacle point in the world, s along the link */
            for (int j = 0; j < 3; j++) w[j] = gw[j] - a[j];
            w[3] = gw[3];
        }
        /* Many facets: the network runs on the kept subset (gathered), see na_prune_select. */
        const double *Au = A, *eu = e;
        double *nuu = gnu, a_norm = c->a_norms[p];
        double As[3 * NA_PRUNE_KEEP], es[NA_PRUNE_KEEP], nus[NA_PRUNE_KEEP];
        long long idx[NA_PRUNE_KEEP], nfu = nf;
        if (nf > NA_PRUNE_ABOVE) {
            nfu = na_prune_select(A, e, gnu, u, w[3], nf, idx);
            for (long long i = 0; i < nfu; i++) {
                memcpy(As + 3 * i, A + 3 * idx[i], 3 * sizeof(double));
                es[i] = e[idx[i]], nus[i] = gnu[idx[i]];
            }
            Au = As, eu = es, nuu = nus, a_norm = fmin(a_norm, sqrt((double)nfu));
        }
        if (!c->started) { /* run to the equilibrium */
            double h = gpnn_h_over_eps(a_norm, c->step_scale);
            for (long long steps = 0; steps < c->prime_steps; steps += 500) {
                if (!(gpnn_residual(w, nuu, Au, eu, u, len, nfu, c->rn) > c->prime_tol)) break;
                gpnn_steps(w, nuu, Au, eu, u, len, h, nfu, 500, c->rn);
            }
        }
        double h = gpnn_h_over_eps(a_norm, c->step_scale) * c->eps_gpnn;
        long long n_steps = (long long)ceil(c->dt / h - 1e-9);
        double cstep = n_steps ? c->dt / (double)n_steps / c->eps_gpnn : 0.0;
        gpnn_steps(w, nuu, Au, eu, u, len, cstep, nfu, n_steps, c->rn);
        c->gpnn_res[p] = gpnn_residual(w, nuu, Au, eu, u, len, nfu, c->rn);
        double oc = store_pair(c, p, a, u, w);
        double bound = fmax(gpnn_bound(nuu, Au, eu, u, len, nfu),
                            primal_bound(c->O + 3 * p, c->C + 3 * p, a, u, len,
                                         c->V_local + 3 * c->nv * ob, c->n_verts[ob],
                                         c->frame_rot + 9 * ob, c->frame_pos + 3 * ob));
        if (nfu < nf) { /* only the kept facets carry multipliers to the next tick */
            memset(gnu, 0, (size_t)nf * sizeof(double));
            for (long long i = 0; i < nfu; i++) gnu[idx[i]] = nus[i];
        }
        c->gpnn_bound[p] = bound;
        c->dist[p] = fmin(oc, bound); /* never more than the certified bound */
    }
    c->started = 1;
    return NA_ERR_OK;
}

/* Closest points of the self pairs' segments (self_points: a, b per pair; self_dist: the
 * segment distance), every tick, whether or not a row is built. */
static void self_points_tick(na_ctrl *c) {
    for (long long k = 0; k < c->n_self; k++) {
        const double *sa = c->seg + 6 * c->self_pair[2 * k], *sb = c->seg + 6 * c->self_pair[2 * k + 1];
        double da[3], db[3], s = 0.0, t = 0.0, *pa = c->self_points + 6 * k, *pb = pa + 3;
        for (int j = 0; j < 3; j++) da[j] = sa[3 + j] - sa[j], db[j] = sb[3 + j] - sb[j];
        segment_closest(sa, da, sb, db, &s, &t);
        double dd = 0.0;
        for (int j = 0; j < 3; j++) {
            pa[j] = sa[j] + s * da[j], pb[j] = sb[j] + t * db[j];
            dd += (pa[j] - pb[j]) * (pa[j] - pb[j]);
        }
        c->self_dist[k] = sqrt(dd);
    }
}
