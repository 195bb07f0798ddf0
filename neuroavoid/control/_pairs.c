/* ======================================================================================
 * The distance stage of a tick: per (link, obstacle) pair its problem (1), the broad phase,
 * the network (polytope, pruned polytope or exact shape) from its carried state, its points
 * and certified distance; then the self pairs' closest points.
 * ====================================================================================== */
#include "_exact.h"
#include "_flow.h"
#include "_gpnn.h"
#include "_hull.h"
#include "_kinematics.h"
#include "_linalg.h"
#include "_pairs.h"
#include "_segments.h"

/* Every link's segment frame (u, len) for this tick, once (link_frame). */
static int link_frames(na_ctrl *c) {
    for (long long link = 0; link < c->n_links; link++) {
        const double *p1 = c->seg + 6 * link;
        double *g = c->link_frame + 4 * link;
        int err = c->link_point[link] ? point_frame(p1, g, g + 3)
                                      : segment_frame(p1, p1 + 3, g, g + 3);
        if (err) {
            c->error_index = link;
            return err;
        }
    }
    return NA_ERR_OK;
}

/* GPNN problem (1) of pair p for this tick (its link's segment frame is link_frame's): the
 * facet offsets shifted to the segment start. */
static void gpnn_problem(na_ctrl *c, long long p) {
    long long q = c->q, link = c->pair_link[p], ob = c->pair_obst[p];
    const double *p1 = c->seg + 6 * link, *A = c->A_world + 3 * q * ob;
    if (c->link_hull[link]) return; /* its network works on the world facets */
    for (long long i = 0; i < c->n_facets[ob]; i++)
        c->ge[q * p + i] = c->e_world[q * ob + i] -
                           (A[3 * i] * p1[0] + A[3 * i + 1] * p1[1] + A[3 * i + 2] * p1[2]);
}

/* Broad phase of one link's pairs (link-major: pair p0 + j is obstacle j's).  Each pair's
 * lower bound on its distance from the obstacle's bounding ball (ball_soa: its centre in the
 * world by coordinate, and its radius) and the link's segment a + s u, less the covering
 * capsule's radius for a hull piece (which lies inside it), all of them first (into dist, one
 * loop the compiler runs in vector lanes).  Then a pair beyond cull_distance (a capsule
 * piece's surface: less its radius) pauses: culled, with that bound as its distance, and as
 * points its held state's (rewritten only where they change: a capsule piece's link point
 * moves with its link); the others are left to the pair loop (culled 0), their indices
 * appended to live (their number returned). */
static void hull_cold(na_ctrl *c, long long p);

static long long cull_link(na_ctrl *c, long long link, long long *live) {
    long long no = c->n_obst, p0 = link * no;
    const double *a = c->seg + 6 * link, *u = c->link_frame + 4 * link;
    const double *bx = c->ball_soa, *by = bx + no, *bz = by + no, *br = bz + no;
    double len = u[3], *lbs = c->dist + p0, *gx = c->gx + 3 * p0;
    int hull = (int)c->link_hull[link];
    double rad = hull ? c->radii[link] : 0.0;
    double extra = c->surface && !hull ? c->radii[link] : 0.0;
    long long *first = live;
    for (long long j = 0; j < no; j++) { /* na_clip and na_fmax(0, .) without branches */
        double x[3] = {bx[j] - a[0], by[j] - a[1], bz[j] - a[2]}, t, dd = 0.0;
        t = x[0] * u[0] + x[1] * u[1] + x[2] * u[2];
        t = t < 0.0 ? 0.0 : t;
        t = t > len ? len : t;
        for (int i = 0; i < 3; i++) dd += (x[i] - t * u[i]) * (x[i] - t * u[i]);
        double lb = sqrt(dd) - br[j];
        lb = (lb < 0.0) | (lb != lb) ? 0.0 : lb;
        double lh = lb - rad;
        lh = (lh < 0.0) | (lh != lh) ? 0.0 : lh;
        lbs[j] = hull ? lh : lb;
    }
    for (long long j = 0; j < no; j++) {
        long long p = p0 + j;
        int was_culled = c->started && c->culled[p];
        double lb = lbs[j];
        if (!(lb - extra > c->cull_distance)) {
            c->culled[p] = 0;
            *live++ = p;
            continue;
        }
        c->culled[p] = 1;
        c->gpnn_bound[p] = lb; /* dist[p]: lb */
        if (was_culled && hull) continue; /* culled at the last tick too: its points held */
        double *gw = c->gw + 4 * p;
        if (!was_culled) {
            c->gpnn_res[p] = NAN;
            if (!c->started) hull_cold(c, p);
            for (int i = 0; i < 3; i++) c->O[3 * p + i] = gw[i];
        }
        for (int i = 0; i < 3; i++)
            c->C[3 * p + i] = hull ? gx[3 * j + i] : a[i] + gw[3] * u[i];
    }
    return live - first;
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
    double cstep; /* the stable step is step_scale eps (see exact_parts) */
    long long n_steps =
        na_period_steps(c->dt, c->step_scale, c->eps_gpnn, NA_MAX_GPNN_STEPS, &cstep);
    exact_steps(w, pc, v, h, r, u, len, cstep, n_steps);
    c->gpnn_res[p] = exact_residual(w, pc, v, h, r, u, len);
    double oc = store_pair(c, p, a, u, w);
    double bound = exact_bound(a, u, len, pos, v, h, r);
    c->gpnn_bound[p] = bound;
    c->dist[p] = na_fmin(oc, bound);
}

/* Hull piece `link`'s vertices in the world this tick (once per tick: hull_fresh bit 1). */
static void hull_points(na_ctrl *c, long long link) {
    if (c->hull_fresh[link] & 1) return;
    long long nvb = c->nvb, body = c->link_body[link];
    for (long long k = 0; k < c->n_lverts[link]; k++)
        body_point(c, body, c->W_local + 3 * (nvb * link + k), c->W_world + 3 * (nvb * link + k));
    c->hull_fresh[link] |= 1;
}

/* Hull piece `link`'s vertices for the bounds: in its body's frame, by coordinate, with that
 * frame (no transform of every vertex each tick). */
static hull_verts piece_verts(const na_ctrl *c, long long link) {
    long long nvb = c->nvb, body = c->link_body[link];
    const double *w = c->W_soa + 3 * nvb * link;
    hull_verts W = {w, w + nvb, w + 2 * nvb, (ptrdiff_t)c->n_lverts[link], c->xmat + 9 * body,
                    c->xpos + 3 * body};
    return W;
}

/* Hull piece `link` in the world this tick (once per tick): its facets (bit 2) and vertices;
 * a pair whose network pauses or starts cold needs only the vertices (hull_points). */
static void hull_world(na_ctrl *c, long long link) {
    hull_points(c, link);
    if (c->hull_fresh[link] & 2) return;
    long long qb = c->qb, body = c->link_body[link];
    /* finite: link_frames refused a non-finite segment of this link's body first */
    (void)world_halfspaces(c->xmat + 9 * body, c->xpos + 3 * body, c->B_local + 3 * qb * link,
                           c->f_local + qb * link, c->n_lfacets[link], c->B_world + 3 * qb * link,
                           c->f_world + qb * link);
    c->hull_fresh[link] |= 2;
}

/* The obstacle side of a hull pair's problem: its facets (a polytope: all of them; the network
 * gathers the kept ones) or its exact shape, its frame's z axis in v (3). */
static hull_problem hull_obstacle(const na_ctrl *c, long long ob, double *v) {
    const double *R = c->frame_rot + 9 * ob, *pos = c->frame_pos + 3 * ob;
    v[0] = R[2], v[1] = R[5], v[2] = R[8];
    hull_problem hp = {NULL, NULL, 0, pos, v, 0.0, c->obst_size[2 * ob], NULL, NULL, 0};
    if (c->obst_shape[ob] == NA_SHAPE_CAPSULE) hp.h = c->obst_size[2 * ob + 1];
    if (c->obst_shape[ob] == NA_SHAPE_POLYTOPE) hp.nf = c->n_facets[ob];
    return hp;
}

/* A hull pair certainly beyond its threshold by NA_HULL_PAUSE (or beyond the broad phase's
 * reach) along its carried separating direction pauses like a culled pair, with that bound as
 * its distance: checked every tick, the bound (exact for a pair that moved little since it
 * last ran) resumes the network before the pair is within its threshold.  Returns 1 when
 * paused; the bound along the carried direction in *lb (0 before the first tick). */
static int hull_paused(na_ctrl *c, long long p, double *lb_out) {
    *lb_out = 0.0;
    if (!c->started) return 0;
    long long link = c->pair_link[p], ob = c->pair_obst[p];
    double v[3], zero[3] = {0.0, 0.0, 0.0};
    hull_problem hp = hull_obstacle(c, ob, v);
    hull_verts W = piece_verts(c, link); /* its bound reads the vertices alone */
    double lb = hull_bound(zero, c->gdir + 3 * p, &W, c->V_local + 3 * c->nv * ob,
                           c->n_verts[ob], c->frame_rot + 9 * ob, hp.p, &hp);
    double thr = c->method == NA_METHOD_SMOOTH ? c->d2 : c->hard_threshold;
    *lb_out = lb;
    if (!(lb > na_fmin(c->cull_distance, thr + NA_HULL_PAUSE))) return 0;
    c->culled[p] = 1;
    c->dist[p] = c->gpnn_bound[p] = lb;
    c->gpnn_res[p] = NAN;
    for (int j = 0; j < 3; j++)
        c->O[3 * p + j] = c->gw[4 * p + j], c->C[3 * p + j] = c->gx[3 * p + j];
    return 1;
}

static void nearest_point(const double *V, long long nv, const double *R, const double *pos,
                          const double *y, double *out);

/* A hull pair's cold state: the piece's vertex nearest the obstacle's ball centre, and the
 * obstacle's vertex nearest that (an exact shape: its projection), no multipliers; the carried
 * direction between them. */
static void hull_cold(na_ctrl *c, long long p) {
    long long link = c->pair_link[p], ob = c->pair_obst[p], q = c->q, qb = c->qb;
    hull_points(c, link);
    const double *R = c->frame_rot + 9 * ob, *pos = c->frame_pos + 3 * ob;
    const double *centre = c->ball_world + 3 * ob;
    double *z = c->gw + 4 * p, *x = c->gx + 3 * p, v[3];
    hull_problem hp = hull_obstacle(c, ob, v);
    nearest_point(c->W_world + 3 * c->nvb * link, c->n_lverts[link], NULL, NULL, centre, x);
    if (hp.nf > 0)
        nearest_point(c->V_local + 3 * c->nv * ob, c->n_verts[ob], R, pos, x, z);
    else
        capsule_project(x, hp.p, hp.v, hp.h, hp.r, z);
    memset(c->gnu + q * p, 0, (size_t)q * sizeof(double));
    memset(c->gmu + qb * p, 0, (size_t)qb * sizeof(double));
    for (int j = 0; j < 3; j++) c->gdir[3 * p + j] = x[j] - z[j];
}

/* Pair p of a hull piece: the network (_hull.c) on the obstacle's facets (or exact shape) and
 * the piece's facets, from the carried state, its points and certified bound.  Cold start:
 * the piece's vertex nearest the obstacle's ball centre, and the obstacle's vertex nearest
 * that (an exact shape: its projection), run to the equilibrium in rounds of 500 steps, the
 * kept facets chosen anew each round (as each tick chooses them). */
static void hull_pair(na_ctrl *c, long long p, double carried) {
    long long link = c->pair_link[p], ob = c->pair_obst[p], q = c->q, qb = c->qb;
    long long body = c->link_body[link];
    double v[3], *z = c->gw + 4 * p, *x = c->gx + 3 * p;
    hull_problem hp = hull_obstacle(c, ob, v); /* the kept facets: flow_gather */
    hull_flow fl = {z, x, c->gnu + q * p, c->gmu + qb * p, c->gdir + 3 * p,
                    c->A_world + 3 * q * ob, c->e_world + q * ob,
                    c->obst_shape[ob] == NA_SHAPE_POLYTOPE ? c->n_facets[ob] : 0,
                    NA_PRUNE_ABOVE, NA_PRUNE_SKELETON, NA_PRUNE_LOCAL,
                    c->B_local + 3 * qb * link, c->f_local + qb * link, c->xmat + 9 * body,
                    c->xpos + 3 * body, c->n_lfacets[link], c->B_soa + 3 * qb * link, qb,
                    piece_verts(c, link),
                    c->V_local + 3 * c->nv * ob, c->frame_rot + 9 * ob, c->frame_pos + 3 * ob,
                    c->n_verts[ob], NA_HULL_FEAS, NA_HULL_GAP};
    if (!c->started) hull_cold(c, p);
    double bound = flow_run(c, &fl, &hp, !c->started, carried, c->gpnn_res + p);
    for (int j = 0; j < 3; j++) c->O[3 * p + j] = z[j], c->C[3 * p + j] = x[j];
    c->gpnn_bound[p] = bound;
    /* The certified bound itself: with pruned facets the network's points may lie outside
     * their sets and |OC| below the true distance (never above the bound when both are in). */
    c->dist[p] = bound;
}

/* The point of a vertex set (nv x 3; in the frame R, pos, or the world when R is NULL)
 * nearest to y. */
static void nearest_point(const double *V, long long nv, const double *R, const double *pos,
                          const double *y, double *out) {
    double best = INFINITY;
    for (long long k = 0; k < nv; k++) {
        double w[3], dd = 0.0;
        for (int j = 0; j < 3; j++)
            w[j] = R ? pos[j] + R[3 * j] * V[3 * k] + R[3 * j + 1] * V[3 * k + 1] +
                           R[3 * j + 2] * V[3 * k + 2]
                     : V[3 * k + j];
        for (int j = 0; j < 3; j++) dd += (w[j] - y[j]) * (w[j] - y[j]);
        if (dd < best) best = dd, out[0] = w[0], out[1] = w[1], out[2] = w[2];
    }
}

static int gpnn_tick(na_ctrl *c) {
    long long q = c->q;
    int err = link_frames(c);
    if (err) return err;
    /* far beyond the thresholds: the network pauses, the ball bound (a hull pair from its
     * first tick on: its priming is costly; it starts unprimed where it resumes) */
    long long n_live = 0, *live = c->live; /* the pairs left, in order */
    for (long long link = 0; link < c->n_links; link++)
        if (c->started || c->link_hull[link]) {
            n_live += cull_link(c, link, live + n_live);
        } else {
            memset(c->culled + link * c->n_obst, 0, (size_t)c->n_obst);
            for (long long j = 0; j < c->n_obst; j++) live[n_live++] = link * c->n_obst + j;
        }
    for (long long k = 0; k < n_live; k++) {
        long long p = live[k];
        gpnn_problem(c, p); /* a segment piece's problem (a culled pair needs none) */
        long long ob = c->pair_obst[p], nf = c->n_facets[ob];
        const double *a = c->seg + 6 * c->pair_link[p], *A = c->A_world + 3 * q * ob;
        const double *u = c->link_frame + 4 * c->pair_link[p], *e = c->ge + q * p;
        double len = u[3], *gw = c->gw + 4 * p, *gnu = c->gnu + q * p, w[4];
        long long link = c->pair_link[p];
        if (c->link_hull[link]) {
            double carried; /* the bound along the carried direction (hull_paused's) */
            if (!hull_paused(c, p, &carried)) hull_pair(c, p, carried);
            continue;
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
                const double *centre = c->ball_world + 3 * ob;
                double x[3];
                for (int j = 0; j < 3; j++) x[j] = centre[j] - a[j];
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
            Au = As, eu = es, nuu = nus, a_norm = na_fmin(a_norm, sqrt((double)nfu));
        }
        if (!c->started) { /* run to the equilibrium */
            double h = gpnn_h_over_eps(a_norm, c->step_scale);
            for (long long steps = 0; steps < c->prime_steps; steps += 500) {
                if (!(gpnn_residual(w, nuu, Au, eu, u, len, nfu, c->rn) > c->prime_tol)) break;
                gpnn_steps(w, nuu, Au, eu, u, len, h, nfu, 500, c->rn);
            }
        }
        double cstep;
        long long n_steps =
            na_period_steps(c->dt, gpnn_h_over_eps(a_norm, c->step_scale), c->eps_gpnn,
                            NA_MAX_GPNN_STEPS, &cstep);
        gpnn_steps(w, nuu, Au, eu, u, len, cstep, nfu, n_steps, c->rn);
        c->gpnn_res[p] = gpnn_residual(w, nuu, Au, eu, u, len, nfu, c->rn);
        double oc = store_pair(c, p, a, u, w);
        double bound = na_fmax(gpnn_bound(nuu, Au, eu, u, len, nfu),
                            primal_bound(c->O + 3 * p, c->C + 3 * p, a, u, len,
                                         c->V_local + 3 * c->nv * ob, c->n_verts[ob],
                                         c->frame_rot + 9 * ob, c->frame_pos + 3 * ob));
        if (nfu < nf) { /* only the kept facets carry multipliers to the next tick */
            memset(gnu, 0, (size_t)nf * sizeof(double));
            for (long long i = 0; i < nfu; i++) gnu[idx[i]] = nus[i];
        }
        c->gpnn_bound[p] = bound;
        c->dist[p] = na_fmin(oc, bound); /* never more than the certified bound */
    }
    return NA_ERR_OK;
}
