/* ======================================================================================
 * Smoothing (5), escape rows (6)-(7) and the velocity box of problem (8); the tick's rows
 * (the obstacle pairs', then the self pairs').
 * ====================================================================================== */
#include "_kinematics.h"
#include "_linalg.h"
#include "_rows.h"

static double smooth_s(double d, double d1, double d2) {
    double x = na_clip((d - d1) / (d2 - d1), 0.0, 1.0);
    double s = sin(0.5 * M_PI * x);
    return s * s;
}

/* One escape row for a pair: row (n) = (O - C)^T Jc (Jc: 3 x n), bound *b.  dist_used: the
 * certified pair distance the thresholds apply to (never above |OC|; minus the radius for
 * surface distances); the row's direction and normalisation use O - C itself.  ref: the
 * reference velocity (reading measured / nominal; unused for self); vo: the obstacle point's
 * velocity (NULL: not used).  Returns 1 when the pair gives a row, 0 when it gives none. */
static int escape_row(const double *O, const double *C, double dist_used, const double *Jc,
                      ptrdiff_t n, int method, int reading, int normalise, double d1, double d2,
                      double hard_threshold, double hard_speed, double radius,
                      const double *ref, const double *vo, double *row, double *b_out) {
    double oc[3] = {C[0] - O[0], C[1] - O[1], C[2] - O[2]};
    double dist = sqrt(oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2]), b;
    if (dist < NA_CONTACT) return 0;
    for (ptrdiff_t j = 0; j < n; j++)
        row[j] = -(oc[0] * Jc[j] + oc[1] * Jc[n + j] + oc[2] * Jc[2 * n + j]);
    if (method == NA_METHOD_HARD) {
        if (!(dist_used < hard_threshold + radius)) return 0;
        b = -hard_speed;
    } else {
        double g = na_fmax(dist_used - radius, 0.0);
        if (!(g < d2)) return 0;
        double s = smooth_s(g, d1, d2), obst = 0.0;
        if (vo) obst = oc[0] * vo[0] + oc[1] * vo[1] + oc[2] * vo[2];
        if (reading == NA_READ_SELF) {
            b = s < 1.0 ? 0.0 : INFINITY;
        } else {
            double approach = obst;
            for (ptrdiff_t j = 0; j < n; j++) approach += row[j] * ref[j];
            b = s * na_fmax(0.0, approach);
        }
        b -= obst;
        if (!isfinite(b)) return 0;
    }
    double scale = normalise ? 1.0 / na_fmax(dist, NA_CONTACT) : 1.0;
    for (ptrdiff_t j = 0; j < n; j++) row[j] *= scale;
    /* The hard threshold's c is a speed of the row as it stands: [m/s] when normalised,
     * [m^2/s] when not; the smooth bound scales with its row. */
    *b_out = method == NA_METHOD_HARD ? b : b * scale;
    return 1;
}

/* Joint velocity box with the joint limits folded in. */
static void velocity_box(ptrdiff_t n, const double *q, const double *vel_limits,
                         const double *q_range, const unsigned char *q_limited, int joint_limits,
                         double k, double a, double *lo, double *hi) {
    for (ptrdiff_t i = 0; i < n; i++) {
        double l = -vel_limits[i], h = vel_limits[i];
        if (joint_limits) {
            if (q_limited[i]) {
                h = na_fmin(h, k * (a * q_range[2 * i + 1] - q[i]));
                l = na_fmax(l, k * (a * q_range[2 * i] - q[i]));
            }
            if (l > h) { /* outside a * range: motion back inside only */
                h = na_fmax(h, 0.0);
                l = na_fmin(l, 0.0);
            }
            double x = na_fmin(l, h), y = na_fmax(l, h);
            l = x, h = y;
        }
        lo[i] = l, hi[i] = h;
    }
}

/* The velocity box narrowed to within a[i] dt of the last command v0 (acceleration limits, one
 * per joint; inf leaves that joint's box as it is): so no command differs from the last by more
 * than a dt.  Where the two intervals do not meet (the joint-limit box moved away faster than a
 * dt allows), the end of the window nearer to the box. */
static void accel_window(ptrdiff_t n, const double *v0, const double *a, double dt, double *lo,
                         double *hi) {
    for (ptrdiff_t i = 0; i < n; i++) {
        if (!isfinite(a[i])) continue;
        double l = v0[i] - a[i] * dt, h = v0[i] + a[i] * dt;
        if (hi[i] < l) {
            lo[i] = hi[i] = l;
        } else if (lo[i] > h) {
            lo[i] = hi[i] = h;
        } else {
            lo[i] = na_fmax(lo[i], l), hi[i] = na_fmin(hi[i], h);
        }
    }
}

/* Self rows after the obstacle rows (ids n_pairs + k): the escape row with C = a, O = b and
 * the relative Jacobian J_a - J_b, the smooth bound on the surface distance (self_dist less
 * self_offset: both radii, or 0 where a hull pair's bound is the distance), no obstacle
 * velocity. */
static long long self_rows_tick(na_ctrl *c, const double *ref, long long rows) {
    long long n = c->n;
    for (long long k = 0; k < c->n_self; k++) {
        long long la = c->self_pair[2 * k], lb = c->self_pair[2 * k + 1];
        double radius = c->self_offset[k]; /* both radii, or 0 for a hull pair's bound */
        const double *pa = c->self_points + 6 * k, *pb = pa + 3;
        const double *band = c->self_band + 2 * k; /* (self_d1, self_d2), or narrowed */
        if (!(c->self_dist[k] - radius < band[1])) continue;
        point_jacobian(c, c->link_mask + n * la, pa, c->Jc, 0);
        point_jacobian(c, c->link_mask + n * lb, pb, c->Jc2, 0);
        for (long long i = 0; i < 3 * n; i++) c->Jc[i] -= c->Jc2[i];
        /* A pair whose distance no joint changes (rigidly linked points) gives no row. */
        double nn = 0.0, un[3], ab = 0.0;
        for (int j = 0; j < 3; j++) ab += (pa[j] - pb[j]) * (pa[j] - pb[j]);
        for (int j = 0; j < 3; j++) un[j] = (pa[j] - pb[j]) / na_fmax(sqrt(ab), NA_CONTACT);
        for (long long j = 0; j < n; j++) {
            double g = un[0] * c->Jc[j] + un[1] * c->Jc[n + j] + un[2] * c->Jc[2 * n + j];
            nn += g * g;
        }
        if (!(sqrt(nn) >= NA_SELF_MIN_ROW)) continue;
        if (escape_row(pb, pa, c->self_dist[k], c->Jc, n, NA_METHOD_SMOOTH, (int)c->reading,
                       (int)c->normalise, band[0], band[1], 0.0, 0.0, radius, ref, NULL,
                       c->L + n * rows, c->b + rows)) {
            c->row_pair[rows] = c->n_pairs + k;
            rows++;
        }
    }
    return rows;
}

/* Pair p's obstacle point velocity (point_vel): its frame's v + w x (O - frame). */
NA_INLINE double *point_velocity(na_ctrl *c, long long p) {
    long long ob = c->pair_obst[p];
    const double *O = c->O + 3 * p, *fv = c->frame_vel + 6 * ob, *fp = c->frame_pos + 3 * ob;
    double *pv = c->point_vel + 3 * p, rel[3] = {O[0] - fp[0], O[1] - fp[1], O[2] - fp[2]};
    pv[0] = fv[0] + fv[4] * rel[2] - fv[5] * rel[1];
    pv[1] = fv[1] + fv[5] * rel[0] - fv[3] * rel[2];
    pv[2] = fv[2] + fv[3] * rel[1] - fv[4] * rel[0];
    return pv;
}

/* Every pair's obstacle point velocity, for run()'s full log (rows_tick computes the pairs'
 * whose row it builds), where rows_tick runs. */
static void point_velocities(na_ctrl *c) {
    if (c->method == NA_METHOD_NONE || c->n_pairs + c->n_self == 0) return;
    for (long long p = 0; p < c->n_pairs; p++) (void)point_velocity(c, p);
}

static long long rows_tick(na_ctrl *c) {
    long long n = c->n, rows = 0;
    if (c->method == NA_METHOD_NONE || c->n_pairs + c->n_self == 0) return 0;
    double ref[NA_MAX_JOINTS];
    if (c->reading == NA_READ_MEASURED)
        memcpy(ref, c->qd, sizeof(double) * (size_t)n);
    else if (c->reading == NA_READ_NOMINAL)
        min_norm(c->J, c->rdot_cmd, c->m_task, n, ref);
    for (long long p = 0; p < c->n_pairs; p++) {
        long long link = c->pair_link[p];
        double radius = c->surface && !c->link_hull[link] ? c->radii[link] : 0.0;
        double gap = c->dist[p] - radius;
        if (!(gap < (c->method == NA_METHOD_SMOOTH ? c->d2 : c->hard_threshold))) continue;
        const double *O = c->O + 3 * p, *pv = point_velocity(c, p);
        point_jacobian(c, c->link_mask + n * link, c->C + 3 * p, c->Jc, 0);
        if (escape_row(O, c->C + 3 * p, c->dist[p], c->Jc, n, (int)c->method, (int)c->reading,
                       (int)c->normalise, c->d1, c->d2, c->hard_threshold, c->hard_escape_speed,
                       radius, ref, c->obstacle_velocity ? pv : NULL, c->L + n * rows,
                       c->b + rows)) {
            c->row_pair[rows] = p;
            rows++;
        }
    }
    return self_rows_tick(c, ref, rows);
}
