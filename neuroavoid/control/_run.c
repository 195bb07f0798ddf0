/* ======================================================================================
 * run()'s loop: MuJoCo's control callback runs the tick, the ground truth and the log at every
 * physics step (the tick at every substeps-th).  The run context is bound per thread.
 * ====================================================================================== */
#include "_ctrl.h"
#include "_rows.h"

typedef double (*na_geom_distance_fn)(const void *m, const void *d, int g1, int g2,
                                      double distmax, double *fromto);

#define NA_RUN_FIELDS(P, I, D)                                                                 \
    P(na_ctrl, ctrl) P(void, fn_geom_distance) I(substeps) I(n_ticks) I(step) I(done)          \
    I(stop) I(error) D(error_time) D(timestep) P(double, mocap_pos) P(long long, mocap_id)     \
    P(double, frames) P(double, vels) P(double, task) P(int, warn_number)                \
    I(warn_stride) P(long long, fatal_warning) P(long long, warning_seen)                      \
    P(long long, probe_geom) P(double, probe_radius) P(long long, coll_start)                  \
    P(double, swept_prev) D(swept_min_step) P(long long, log_swept_steps)                      \
    P(long long, coll_geom) P(long long, arm_geom) I(n_arm_geoms) P(long long, obst_geom)      \
    I(touching) I(touched) D(last_exit) I(full)                                                \
    I(n_self_truth) P(long long, self_truth) D(self_truth_cap) P(double, log_self_distance)    \
    P(double, geom_rbound) P(double, geom_aabb) P(double, geom_box_gain)                       \
    P(long long, geom_type) I(truth_full)                                                      \
    I(truth_boxes) D(truth_near) P(double, truth_scratch)                                      \
    P(double, log_t) P(double, log_q) P(double, log_qdot_cmd) P(double, log_qdot)              \
    P(double, log_r_des) P(double, log_r) P(double, log_rdot_des) P(double, log_rdot)          \
    P(double, log_orientation_error) P(double, log_obstacle_pos)                               \
    P(double, log_gpnn_distance) P(double, log_gpnn_residual) P(double, log_gpnn_bound)       \
    P(double, log_segment_distance)                                                            \
    P(double, log_clearance) P(long long, log_contacts) P(long long, log_contact_geom)         \
    P(long long, log_contact_steps) P(double, log_objective) P(double, log_idnn_residual) P(double, log_idnn_error)            \
    P(double, log_infeasibility_margin) P(long long, log_status)             \
    P(unsigned char, log_blocked) P(long long, log_active_rows) P(double, log_tick_s)          \
    P(double, log_physics_s) P(double, log_truth_s)                                            \
    P(double, log_J) P(double, log_rdot_cmd) P(double, log_L) P(double, log_b)                 \
    P(long long, log_row_pair) P(double, log_lo) P(double, log_hi) P(double, log_O)            \
    P(double, log_C) P(double, log_point_vel) P(double, log_farkas) P(double, log_self_points) \
    P(double, log_self_surface)

typedef struct {
    NA_RUN_FIELDS(NA_PTR, NA_INT, NA_DBL)
} na_run;

NA_EXPORT const char *na_run_fields(void) {
    return NA_RUN_FIELDS(NA_PTR_NAME, NA_INT_NAME, NA_DBL_NAME);
}
NA_EXPORT long long na_run_size(void) { return (long long)sizeof(na_run); }
NA_EXPORT const char *na_run_pointer_types(void) {
    return NA_RUN_FIELDS(NA_PTR_TYPE, NA_NO_TYPE, NA_NO_TYPE);
}

static _Thread_local na_run *na_current;
NA_EXPORT void na_bind(na_run *r) { na_current = r; }

/* The ground truth's broad phase.  Every distance of the ground truth is MuJoCo's
 * mj_geomDistance capped at a distmax (0 for the contact scan, the swept reach, 10 m, the self
 * cap), and MuJoCo returns distmax itself for a pair farther apart than that.  A lower bound
 * on a pair's distance above distmax proves it such a pair, so the call is skipped and distmax
 * is the answer: the same value the call would return, at the cost of the bound.  Two bounds,
 * the cheap one first: the gap between the geoms' bounding spheres (geom_rbound about
 * geom_xpos: MuJoCo's own broad-phase bound, sphere_gap), and where that is not enough the
 * gap between their bounding boxes (box_gap; truth_boxes = 0: the spheres alone).
 * truth_full = 1 makes every call (the full scan the tests compare with).  A geom without a
 * bound (rbound 0: a plane) is always called. */
static double sphere_gap(const na_run *r, int g1, int g2) {
    const double *rb = r->geom_rbound, *x = r->ctrl->geom_xpos;
    if (r->truth_full || rb[g1] <= 0.0 || rb[g2] <= 0.0) return -INFINITY;
    double dx = x[3 * g1] - x[3 * g2], dy = x[3 * g1 + 1] - x[3 * g2 + 1],
           dz = x[3 * g1 + 2] - x[3 * g2 + 2];
    return sqrt(dx * dx + dy * dy + dz * dz) - rb[g1] - rb[g2];
}

/* What a box gap gives up: MuJoCo's geom_aabb of a mesh comes from its vertices in double,
 * its collision shape from the same vertices stored as float, up to half a float ulp (2^-24
 * relative) off per coordinate: NA_BOX_SLACK [m] and NA_BOX_FLOAT times the box's farthest
 * coordinate (measured: a vertex 1e-8 m outside on the bundled arms, 3.8e-6 m outside on a
 * 60 m mesh). */
#define NA_BOX_SLACK 1e-6
#define NA_BOX_FLOAT 2e-7

/* A mesh box's farthest coordinate from its geom's frame (0 for other types: their boxes are
 * exact). */
static double box_reach(long long type, const double *a) {
    if (type != 7) return 0.0; /* mjGEOM_MESH */
    double far = 0.0;
    for (int k = 0; k < 3; k++) far = na_fmax(far, fabs(a[k]) + a[3 + k]);
    return far;
}

/* A lower bound on the distance between two geoms of types t1, t2 (mjtGeom) at x1, R1 and x2,
 * R2 (world position and row-major rotation) from their bounding boxes a1, a2 (geom_aabb:
 * centre and half sizes in the geom's own frame), or -INFINITY for a type without one
 * (plane, height field, SDF).  For any unit axis u the two boxes' projections on u are
 * intervals, and the gap between them never exceeds the boxes' distance (a separating
 * slab); the axes tried are the six box axes and the line between the centres (the bound is
 * exact for two boxes apart along a face normal, and never worse than the centres' distance
 * less the half diagonals).  With C = R1^T R2 and the centres' offset d in either frame, a
 * box's extent along its own axis is its half size. */
static double box_gap_of(long long t1, long long t2, const double *x1, const double *R1,
                         const double *a1, const double *x2, const double *R2,
                         const double *a2) {
    if (t1 < 2 || t1 > 7 || t2 < 2 || t2 > 7) return -INFINITY; /* SPHERE .. MESH */
    const double *h1 = a1 + 3, *h2 = a2 + 3;
    double d[3], d1[3], d2[3], C[9], best = -INFINITY;
    for (int i = 0; i < 3; i++) {
        double c1 = x1[i], c2 = x2[i];
        for (int k = 0; k < 3; k++) c1 += R1[3 * i + k] * a1[k], c2 += R2[3 * i + k] * a2[k];
        d[i] = c2 - c1;
    }
    for (int i = 0; i < 3; i++) {
        d1[i] = R1[i] * d[0] + R1[3 + i] * d[1] + R1[6 + i] * d[2];
        d2[i] = R2[i] * d[0] + R2[3 + i] * d[1] + R2[6 + i] * d[2];
        for (int k = 0; k < 3; k++)
            C[3 * i + k] = fabs(R1[i] * R2[k] + R1[3 + i] * R2[3 + k] + R1[6 + i] * R2[6 + k]);
    }
    for (int i = 0; i < 3; i++) { /* box 1's axis i, then box 2's axis i */
        double g = fabs(d1[i]) - h1[i] - h2[0] * C[3 * i] - h2[1] * C[3 * i + 1] -
                   h2[2] * C[3 * i + 2];
        best = na_fmax(best, g);
        g = fabs(d2[i]) - h2[i] - h1[0] * C[i] - h1[1] * C[3 + i] - h1[2] * C[6 + i];
        best = na_fmax(best, g);
    }
    double dn = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (dn > 0.0) /* the line between the centres */
        best = na_fmax(best, dn - (h1[0] * fabs(d1[0]) + h1[1] * fabs(d1[1]) +
                                   h1[2] * fabs(d1[2]) + h2[0] * fabs(d2[0]) +
                                   h2[1] * fabs(d2[1]) + h2[2] * fabs(d2[2])) / dn);
    return best - NA_BOX_SLACK - NA_BOX_FLOAT * (box_reach(t1, a1) + box_reach(t2, a2));
}

static double box_gap(const na_run *r, int g1, int g2) {
    const double *x = r->ctrl->geom_xpos, *R = r->ctrl->geom_xmat, *a = r->geom_aabb;
    return box_gap_of(r->geom_type[g1], r->geom_type[g2], x + 3 * g1, R + 9 * g1, a + 6 * g1,
                      x + 3 * g2, R + 9 * g2, a + 6 * g2);
}

/* The tighter of the two bounds where the sphere gap alone is not above `above` (the value
 * the caller compares it with: computing the box gap changes nothing beyond that) and the
 * box gap could be: it never exceeds the sphere gap by more than the two geoms'
 * geom_box_gain (rbound + |box centre| - smallest half size: 0 for a sphere, whose box
 * never beats its ball), so below that the box is not computed.  The spheres alone with
 * truth_boxes = 0 (truth "spheres" and "full": there the sphere gap is -INFINITY). */
static double geom_gap(const na_run *r, int g1, int g2, double above) {
    double gap = sphere_gap(r, g1, g2);
    if (!r->truth_boxes || gap > above ||
        gap + r->geom_box_gain[g1] + r->geom_box_gain[g2] <= above)
        return gap;
    return na_fmax(gap, box_gap(r, g1, g2));
}

static double capped_distance(const na_run *r, const void *m, const void *d, int g1, int g2,
                              double distmax) {
    if (geom_gap(r, g1, g2, distmax) > distmax) return distmax;
    return ((na_geom_distance_fn)r->fn_geom_distance)(m, d, g1, g2, distmax, NULL);
}

enum { NA_STOP_NONE = 0, NA_STOP_WARNING = 1, NA_STOP_ERROR = 2, NA_STOP_DONE = 3 };

/* Arm-obstacle contacts at the current state (physics step j), from distances (whatever the
 * collision filtering): penetrating (arm geom, obstacle geom) pairs.  Between two samples a
 * fast obstacle could pass through a geom unseen: an obstacle translated by D over a step has
 * distance >= (d_prev + d_now - |D|) / 2 to a geom all along (the distance is convex and
 * |D|-Lipschitz along the translation), so where d_prev + d_now < |D| a contact between the
 * samples cannot be excluded: *swept counts those pairs (obstacles moving more than
 * swept_min_step per step only; the arm's own motion over one step is neglected). */
static void contacts_now(na_run *r, const void *m, const void *d, long long j, long long *hits,
                         long long *first, long long *swept) {
    na_ctrl *c = r->ctrl;
    long long no = c->n_obst;
    *hits = 0, *first = -1, *swept = 0;
    for (long long o = 0; o < no; o++) {
        const double *now = r->frames + 3 * no * j + 3 * o;
        double din = 0.0, dout = 0.0;
        for (int i = 0; i < 3; i++) {
            double a = j > 0 ? now[i] - now[i - 3 * no] : 0.0, b = now[i + 3 * no] - now[i];
            din += a * a, dout += b * b;
        }
        din = sqrt(din), dout = sqrt(dout);
        double reach = na_fmax(din, dout);
        int fast = reach > r->swept_min_step;
        for (long long g = 0; g < r->n_arm_geoms; g++) {
            double dd = capped_distance(r, m, d, (int)r->obst_geom[o], (int)r->arm_geom[g],
                                        fast ? reach : 0.0);
            double *prev = r->swept_prev + no * g + o;
            if (dd < 0) {
                if (*first < 0) *first = r->arm_geom[g];
                (*hits)++;
            } else if (fast && j > 0 && din > r->swept_min_step && *prev + dd < din) {
                (*swept)++;
            }
            *prev = fast ? na_fmax(dd, 0.0) : INFINITY; /* not fast: far enough for the next step */
        }
    }
}

/* The smallest distance from obstacle og to link l's collision geoms (each capped at 10 m):
 * the geom nearest by its bounding sphere first, then only the geoms whose lower bound
 * (geom_gap: bounding sphere, then box) comes nearer than the smallest distance so far (the
 * others cannot be nearer), the same minimum the full scan gives.  dp: the distance to the
 * link's probe when have_dp. */
static double link_clearance(const na_run *r, const void *m, const void *d, long long l, int og,
                             double dp, int have_dp) {
    na_geom_distance_fn dist = (na_geom_distance_fn)r->fn_geom_distance;
    int probe = (int)r->probe_geom[l];
    long long g0 = r->coll_start[l], g1 = r->coll_start[l + 1], near = g0;
    double best_gap = INFINITY, clear = INFINITY;
    if (g1 == g0) return INFINITY; /* no collision geom */
    for (long long g = g0; g < g1; g++) {
        double gap = sphere_gap(r, og, (int)r->coll_geom[g]);
        if (gap < best_gap) best_gap = gap, near = g;
    }
    clear = NA_TRUTH_RANGE_M; /* what MuJoCo returns beyond its range */
    for (long long i = g0 - 1; i < g1; i++) {
        long long g = i < g0 ? near : i;
        if (i >= g0 && g == near) continue;
        int cg = (int)r->coll_geom[g];
        if (geom_gap(r, og, cg, clear) >= clear) continue;
        clear = na_fmin(clear, cg == probe && have_dp
                                   ? dp
                                   : dist(m, d, og, cg, NA_TRUTH_RANGE_M, NULL));
    }
    return clear;
}

/* Link l's ground truth at tick k: per obstacle, the distance to its probe (the segment
 * distance) and the clearance to its collision geoms.  Both are exact (MuJoCo's, up to its
 * 10 m range) for every pair nearer than truth_near, for every pair whose network ran this
 * tick (not paused by the broad phase), and for the obstacle nearest to the link; any other
 * pair (its lower bound, geom_gap, truth_near or more, and no nearer than the link's nearest
 * obstacle, its network paused) is not queried and logs max(truth_near, the link's nearest
 * distance): a lower bound on its distance (never above it), so that the link's minimum over
 * obstacles is still exact.  truth_full = 1 queries every pair (every value exact). */
static void link_truth(na_run *r, const void *m, const void *d, long long k, long long l) {
    na_geom_distance_fn dist = (na_geom_distance_fn)r->fn_geom_distance;
    long long no = r->ctrl->n_obst, nl = r->ctrl->n_links;
    long long g0 = r->coll_start[l], g1 = r->coll_start[l + 1];
    int probe = (int)r->probe_geom[l];
    double near = r->truth_near, *gp = r->truth_scratch, *gc = gp + no, *dp = gc + no;
    double *asked_p = dp + no, *asked_c = asked_p + no; /* 1: queried, 0: not */
    const unsigned char *culled = r->ctrl->culled + no * l; /* pairs: link-major */
    long long jp = 0, jc = 0;
    if (no == 0) return;
    for (long long j = 0; j < no; j++) {
        int og = (int)r->obst_geom[j];
        gp[j] = NAN, gc[j] = INFINITY;
        for (long long g = g0; g < g1; g++) {
            double gap = geom_gap(r, og, (int)r->coll_geom[g], near);
            if (r->coll_geom[g] == probe) gp[j] = gap; /* the probe is a collision geom */
            gc[j] = na_fmin(gc[j], gap);
        }
        if (isnan(gp[j])) gp[j] = geom_gap(r, og, probe, near);
        if (gp[j] < gp[jp]) jp = j;
        if (gc[j] < gc[jc]) jc = j;
    }
    double best_p = INFINITY, best_c = INFINITY;
    for (long long i = -1; i < no; i++) { /* the nearest by its lower bound first */
        long long j = i < 0 ? jp : i;
        if (i >= 0 && j == jp) continue;
        asked_p[j] = !(gp[j] >= near && gp[j] >= best_p && culled[j]);
        if (!asked_p[j]) continue;
        dp[j] = dist(m, d, (int)r->obst_geom[j], probe, NA_TRUTH_RANGE_M, NULL);
        best_p = na_fmin(best_p, dp[j]);
    }
    double *seg = r->log_segment_distance + no * nl * k + no * l;
    double *clear = r->log_clearance + no * nl * k + no * l;
    for (long long i = -1; i < no; i++) {
        long long j = i < 0 ? jc : i;
        if (i >= 0 && j == jc) continue;
        asked_c[j] = !(gc[j] >= near && gc[j] >= best_c && culled[j] && g1 > g0);
        if (!asked_c[j]) continue;
        clear[j] = link_clearance(r, m, d, l, (int)r->obst_geom[j], dp[j], asked_p[j] != 0.0);
        best_c = na_fmin(best_c, clear[j]);
    }
    for (long long j = 0; j < no; j++) {
        double p = asked_p[j] != 0.0 ? dp[j] : na_fmax(near, best_p);
        seg[j] = na_fmax(0.0, p + r->probe_radius[l]);
        if (asked_c[j] == 0.0) clear[j] = na_fmax(near, best_c);
    }
}

static void truth_and_log(na_run *r, const void *m, const void *d, long long k) {
    na_ctrl *c = r->ctrl;
    long long n = c->n, no = c->n_obst, P = c->n_pairs, nl = c->n_links, mt = c->m_task;
    const double *task = r->task + 18 * k;
    r->log_t[k] = (double)k * c->dt;
    double objective = 0.0;
    for (long long i = 0; i < n; i++) {
        r->log_q[n * k + i] = c->q_now[i];
        r->log_qdot_cmd[n * k + i] = c->qdot[i];
        r->log_qdot[n * k + i] = c->qd[i];
        objective += c->qdot[i] * c->qdot[i];
    }
    for (int j = 0; j < 3; j++) {
        r->log_r_des[3 * k + j] = task[j];
        r->log_rdot_des[3 * k + j] = task[3 + j];
        r->log_r[3 * k + j] = c->r[j];
        double s = 0.0;
        for (long long i = 0; i < n; i++) s += c->J[j * n + i] * c->qd[i];
        r->log_rdot[3 * k + j] = s;
    }
    const double *Rd = task + 6, *R = c->R;
    double M[9]; /* Rd^T R; the angle as atan2(sin, cos) */
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            M[3 * a + b] = Rd[a] * R[b] + Rd[3 + a] * R[3 + b] + Rd[6 + a] * R[6 + b];
    double s0 = M[7] - M[5], s1 = M[2] - M[6], s2 = M[3] - M[1];
    r->log_orientation_error[k] =
        atan2(sqrt(s0 * s0 + s1 * s1 + s2 * s2), M[0] + M[4] + M[8] - 1.0);
    memcpy(r->log_obstacle_pos + 3 * no * k, r->frames + 3 * no * (k * r->substeps),
           sizeof(double) * (size_t)(3 * no));
    for (long long p = 0; p < P; p++) { /* the network's |OC|; it acts on min(|OC|, bound) */
        const double *O = c->O + 3 * p, *C = c->C + 3 * p;
        double oc = sqrt((C[0] - O[0]) * (C[0] - O[0]) + (C[1] - O[1]) * (C[1] - O[1]) +
                         (C[2] - O[2]) * (C[2] - O[2]));
        r->log_gpnn_distance[P * k + p] = c->culled[p] ? NAN : oc; /* culled: not run */
        r->log_gpnn_residual[P * k + p] = c->gpnn_res[p];
        r->log_gpnn_bound[P * k + p] = c->gpnn_bound[p];
    }
    for (long long l = 0; l < nl; l++) link_truth(r, m, d, k, l);
    /* Self distances: per pair of links (self_truth: 2 link indices each), the smallest
     * signed distance between their collision geoms (negative: they overlap), capped at
     * self_truth_cap (farther pairs cost MuJoCo only a bounding-sphere test). */
    for (long long q = 0; q < r->n_self_truth; q++) {
        long long la = r->self_truth[2 * q], lb = r->self_truth[2 * q + 1];
        double best = INFINITY;
        for (long long ga = r->coll_start[la]; ga < r->coll_start[la + 1]; ga++)
            for (long long gb = r->coll_start[lb]; gb < r->coll_start[lb + 1]; gb++)
                best = na_fmin(best, capped_distance(r, m, d, (int)r->coll_geom[ga],
                                                     (int)r->coll_geom[gb], r->self_truth_cap));
        r->log_self_distance[r->n_self_truth * k + q] = best;
    }
    r->log_objective[k] = 0.5 * objective;
    r->log_idnn_residual[k] = c->idnn_residual;
    r->log_idnn_error[k] = c->idnn_error;
    r->log_infeasibility_margin[k] = c->infeasibility_margin;
    r->log_status[k] = c->status;
    r->log_blocked[k] = (unsigned char)c->blocked;
    r->log_active_rows[k] = c->rows;
    if (r->full) {
        memcpy(r->log_J + mt * n * k, c->J, sizeof(double) * (size_t)(mt * n));
        memcpy(r->log_rdot_cmd + mt * k, c->rdot_cmd, sizeof(double) * (size_t)mt);
        memcpy(r->log_lo + n * k, c->lo, sizeof(double) * (size_t)n);
        memcpy(r->log_hi + n * k, c->hi, sizeof(double) * (size_t)n);
        memcpy(r->log_O + 3 * P * k, c->O, sizeof(double) * (size_t)(3 * P));
        memcpy(r->log_C + 3 * P * k, c->C, sizeof(double) * (size_t)(3 * P));
        point_velocities(c); /* every pair's, not only the rows' */
        memcpy(r->log_point_vel + 3 * P * k, c->point_vel, sizeof(double) * (size_t)(3 * P));
        memcpy(r->log_self_points + 6 * c->n_self * k, c->self_points,
               sizeof(double) * (size_t)(6 * c->n_self));
        for (long long q = 0; q < c->n_self; q++)
            r->log_self_surface[c->n_self * k + q] = c->self_dist[q] - c->self_offset[q];
        /* The Farkas vector of an infeasible tick over [J (mt), L (R, zero beyond the tick's
         * rows), v <= hi (n), -v <= -lo (n)]; NaN on other ticks.  R: the most rows a tick
         * can have (one per (link, obstacle) pair, then one per self pair). */
        long long R = P + c->n_self;
        double *fk = r->log_farkas + (mt + R + 2 * n) * k;
        int cert = isfinite(c->infeasibility_margin);
        long long rows = c->rows;
        for (long long i = 0; i < mt + R + 2 * n; i++) {
            long long src = i < mt + rows ? i : (i < mt + R ? -1 : i - R + rows);
            fk[i] = !cert ? NAN : (src < 0 ? 0.0 : c->farkas[src]);
        }
        for (long long i = 0; i < R; i++) {
            int here = i < c->rows;
            for (long long j = 0; j < n; j++)
                r->log_L[(R * k + i) * n + j] = here ? c->L[i * n + j] : 0.0;
            r->log_b[R * k + i] = here ? c->b[i] : NAN;
            r->log_row_pair[R * k + i] = here ? c->row_pair[i] : -1;
        }
    }
}

/* mjcb_control: called by mj_step after the kinematics of the current state. */
NA_EXPORT void na_control(const void *m, void *d) {
    na_run *r = na_current;
    if (!r || r->stop) return;
    double entry = now();
    long long S = r->substeps, j = r->step, k = j / S;
    if (j > 0) r->log_physics_s[(j - 1) / S] += entry - r->last_exit;
    for (int i = 0; i < 4; i++) {
        long long count = r->warn_number[r->warn_stride * r->fatal_warning[i]];
        if (count > r->warning_seen[i]) {
            r->error_time = (double)j * r->timestep;
            r->error = i;
            r->stop = NA_STOP_WARNING;
            return;
        }
    }
    if (k >= r->n_ticks) {
        r->stop = NA_STOP_DONE;
        return;
    }
    na_ctrl *c = r->ctrl;
    if (j % S == 0) {
        c->time = (double)k * c->dt;
        memcpy(c->target, r->task + 18 * k, 18 * sizeof(double));
        c->vel_in = r->vels + 3 * c->n_obst * k;
        double t0 = now();
        long long err = na_tick(c);
        if (err) {
            r->error = err;
            r->stop = NA_STOP_ERROR;
            return;
        }
        double t1 = now();
        truth_and_log(r, m, d, k);
        r->log_tick_s[k] = t1 - t0;
        r->log_truth_s[k] = now() - t1;
        r->touching = 0, r->touched = -1;
        r->done = k + 1;
    }
    long long hits, first, swept;
    double t2 = now();
    contacts_now(r, m, d, j, &hits, &first, &swept);
    r->log_truth_s[k] += now() - t2; /* the contact scan is ground truth too */
    if (hits > r->touching) r->touching = hits, r->touched = first;
    r->log_contact_steps[k] += hits > 0;
    r->log_swept_steps[k] += swept > 0 && hits == 0;
    r->log_contacts[k] = r->touching;
    r->log_contact_geom[k] = r->touched;
    /* The obstacles' poses for the next physics step. */
    const double *f = r->frames + 3 * c->n_obst * (j + 1);
    for (long long o = 0; o < c->n_obst; o++)
        if (r->mocap_id[o] >= 0) memcpy(r->mocap_pos + 3 * r->mocap_id[o], f + 3 * o, 24);
    r->step = j + 1;
    r->last_exit = now();
}
