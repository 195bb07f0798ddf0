/* ======================================================================================
 * The tick: kinematics, obstacles, the pairs' distances, the task's command, the rows, the
 * velocity box and the IDNN with its check, in that order (na_tick); and the context's
 * layout for Python.
 * ====================================================================================== */
#include "_ctrl.h"
#include "_idnn.h"
#include "_kinematics.h"
#include "_linalg.h"
#include "_pairs.h"
#include "_rows.h"

NA_EXPORT const char *na_ctrl_fields(void) {
    return NA_CTRL_FIELDS(NA_PTR_NAME, NA_INT_NAME, NA_DBL_NAME);
}
NA_EXPORT long long na_ctrl_size(void) { return (long long)sizeof(na_ctrl); }

/* One control tick on the bound views (kinematics must be current).  Returns an error code. */
NA_EXPORT long long na_tick(na_ctrl *c) {
    long long n = c->n;
    double c0 = now();
    for (long long i = 0; i < n; i++) {
        c->q_now[i] = c->qpos[c->qpos_adr[i]];
        c->qd[i] = c->qvel[c->dof_adr[i]];
    }
    body_point(c, c->ee_body, c->ee_off, c->r);
    const double *Rb = c->xmat + 9 * c->ee_body;
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            c->R[3 * a + b] = Rb[3 * a] * c->ee_rot[b] + Rb[3 * a + 1] * c->ee_rot[3 + b] +
                              Rb[3 * a + 2] * c->ee_rot[6 + b];
    point_jacobian(c, c->ee_mask, c->r, c->J, (int)c->orientation);
    for (long long l = 0; l < c->n_links; l++)
        for (int e = 0; e < 2; e++)
            body_point(c, c->end_body[2 * l + e], c->end_off + 6 * l + 3 * e,
                       c->seg + 6 * l + 3 * e);
    c->blocked = 0;
    if (c->has_last_v) {
        for (long long i = 0; i < n; i++) {
            double lv = c->last_v[i];
            int off = fabs(c->qd[i] - lv) > c->blocked_tolerance + 0.2 * fabs(lv);
            c->off_ticks[i] = off ? c->off_ticks[i] + 1 : 0;
            if ((double)c->off_ticks[i] * c->dt >= c->blocked_time - 1e-12) c->blocked = 1;
        }
    }
    int err = obstacles_tick(c);
    if (err) return err;
    double c1 = now();
    int first = !c->started;
    memset(c->hull_fresh, 0, (size_t)c->n_links);
    if (c->n_pairs) {
        err = gpnn_tick(c); /* (it refuses a non-finite link segment) */
        if (err) return err;
    }
    self_points_tick(c, first);
    c->started = 1;
    double c2 = now();
    const double *t = c->target; /* r (3), rdot (3), R (9), omega (3) */
    for (int j = 0; j < 3; j++) c->rdot_cmd[j] = t[3 + j] + c->feedback_gain * (t[j] - c->r[j]);
    if (c->orientation) {
        double E[9], e_o[3]; /* R_des R^T */
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++)
                E[3 * a + b] = t[6 + 3 * a] * c->R[3 * b] + t[6 + 3 * a + 1] * c->R[3 * b + 1] +
                               t[6 + 3 * a + 2] * c->R[3 * b + 2];
        rotation_vector(E, e_o);
        for (int j = 0; j < 3; j++) c->rdot_cmd[3 + j] = t[15 + j] + c->feedback_gain * e_o[j];
    }
    c->rows = rows_tick(c);
    velocity_box(n, c->q_now, c->vel_limits, c->q_range, c->q_limited, (int)c->joint_limits,
                 c->jl_gain, c->jl_margin, c->lo, c->hi);
    /* around the last command (the first tick: the measured one, within the joints' speed
     * limits: a measured 1e300 rad/s was once the first command); inf: that joint unlimited */
    double start[NA_MAX_JOINTS];
    for (long long i = 0; i < n; i++) {
        double v = c->qd[i];
        start[i] = isnan(v) ? v : na_clip(v, -c->vel_limits[i], c->vel_limits[i]);
    }
    accel_window(n, c->has_last_v ? c->last_v : start, c->max_accel, c->dt, c->lo, c->hi);
    double c3 = now();
    err = idnn_tick(c);
    if (err) return err;
    memcpy(c->qdot, c->v, sizeof(double) * (size_t)n);
    if (c->ctrl)
        for (long long i = 0; i < n; i++) c->ctrl[c->actuator[i]] = c->v[i];
    memcpy(c->last_v, c->v, sizeof(double) * (size_t)n);
    c->has_last_v = 1;
    double c4 = now();
    c->stage_kinematics += c1 - c0;
    c->stage_gpnn += c2 - c1;
    c->stage_rows += c3 - c2;
    c->stage_idnn += c4 - c3;
    return NA_ERR_OK;
}
