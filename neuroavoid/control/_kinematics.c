/* ======================================================================================
 * Kinematics of a tick from the bound MjData views: body points, point Jacobians from joint
 * axes and anchors, the obstacles' world half-spaces and velocities.
 * ====================================================================================== */
#include "_kinematics.h"
#include "_linalg.h"

/* World point of a body-fixed offset. */
static void body_point(const na_ctrl *c, long long body, const double *off, double *out) {
    const double *x = c->xpos + 3 * body, *R = c->xmat + 9 * body;
    for (int i = 0; i < 3; i++)
        out[i] = x[i] + R[3 * i] * off[0] + R[3 * i + 1] * off[1] + R[3 * i + 2] * off[2];
}

/* One half-space a x <= e given in a frame (rotation R, origin pos) in the world: its row in
 * aw (3), its offset returned (world_halfspaces and the hull pieces' kept facets alike). */
NA_INLINE double world_halfspace(const double *R, const double *pos, const double *a,
                                 double e, double *aw) {
    for (int r = 0; r < 3; r++) {
        aw[r] = R[3 * r] * a[0] + R[3 * r + 1] * a[1] + R[3 * r + 2] * a[2];
        e += aw[r] * pos[r];
    }
    return e;
}

/* Half-spaces a x <= e given in a frame (rotation R, origin pos) moved to the world: n unit
 * rows A_local, offsets e_local into A_world, e_world.  Returns 1 when one is not finite. */
static int world_halfspaces(const double *R, const double *pos, const double *A_local,
                            const double *e_local, long long n, double *A_world,
                            double *e_world) {
    for (long long i = 0; i < n; i++) {
        double *aw = A_world + 3 * i;
        double e = world_halfspace(R, pos, A_local + 3 * i, e_local[i], aw);
        e_world[i] = e;
        if (!isfinite(e) || !isfinite(aw[0] + aw[1] + aw[2])) return 1;
    }
    return 0;
}

/* Translational (and rotational) Jacobian of a world point moved by the joints in mask, built
 * from joint axes and anchors (hinge: axis x (p - anchor), slide: axis): (3 or 6) x n. */
static void point_jacobian(const na_ctrl *c, const unsigned char *mask, const double *pt,
                           double *out, int rot) {
    long long n = c->n;
    for (long long i = 0; i < n; i++) {
        double col[6] = {0, 0, 0, 0, 0, 0};
        if (mask[i]) {
            const double *ax = c->xaxis + 3 * c->jnt_id[i];
            if (c->jnt_slide[i]) {
                col[0] = ax[0], col[1] = ax[1], col[2] = ax[2];
            } else {
                const double *an = c->xanchor + 3 * c->jnt_id[i];
                double r0 = pt[0] - an[0], r1 = pt[1] - an[1], r2 = pt[2] - an[2];
                col[0] = ax[1] * r2 - ax[2] * r1;
                col[1] = ax[2] * r0 - ax[0] * r2;
                col[2] = ax[0] * r1 - ax[1] * r0;
                col[3] = ax[0], col[4] = ax[1], col[5] = ax[2];
            }
        }
        for (int r = 0; r < (rot ? 6 : 3); r++) out[r * n + i] = col[r];
    }
}

/* Obstacles: world half-spaces from each frame's pose, and the frames' velocities (given, or
 * finite differences of the poses between ticks: linear, and angular from the rotation). */
static int obstacles_tick(na_ctrl *c) {
    long long q = c->q;
    double dt = c->has_prev ? c->time - c->prev_time : 0.0;
    for (long long j = 0; j < c->n_obst; j++) {
        long long id = c->obst_id[j];
        const double *pos = c->obst_kind[j] == NA_FRAME_GEOM ? c->geom_xpos + 3 * id
                                                             : c->xpos + 3 * id;
        const double *R = c->obst_kind[j] == NA_FRAME_GEOM ? c->geom_xmat + 9 * id
                                                           : c->xmat + 9 * id;
        double *fv = c->frame_vel + 6 * j;
        /* a frame that has not moved since the last tick (bit for bit), which that tick moved
         * to the world in full (its frame is the one it kept: not a tick that stopped at a
         * non-finite pose): its world facets and ball are those of then, and its velocity,
         * estimated, is exactly 0 (no translation; R R^T symmetric bit for bit, no rotation) */
        const double *pp = c->prev_pos + 3 * j, *pm = c->prev_mat + 9 * j;
        if (c->has_prev && !memcmp(pos, pp, 3 * sizeof(double)) &&
            !memcmp(R, pm, 9 * sizeof(double)) &&
            !memcmp(c->frame_pos + 3 * j, pp, 3 * sizeof(double)) &&
            !memcmp(c->frame_rot + 9 * j, pm, 9 * sizeof(double))) {
            for (int i = 0; i < 6; i++) fv[i] = c->vel_given && i < 3 ? c->vel_in[3 * j + i] : 0.0;
            continue;
        }
        for (int i = 0; i < 3; i++) c->frame_pos[3 * j + i] = pos[i];
        memcpy(c->frame_rot + 9 * j, R, 9 * sizeof(double));
        const double *b = c->ball_local + 4 * j; /* the bounding ball's centre in the world */
        for (int i = 0; i < 3; i++) {
            c->ball_world[3 * j + i] =
                pos[i] + R[3 * i] * b[0] + R[3 * i + 1] * b[1] + R[3 * i + 2] * b[2];
            c->ball_soa[c->n_obst * i + j] = c->ball_world[3 * j + i];
        }
        if (world_halfspaces(R, pos, c->A_local + 3 * q * j, c->e_local + q * j, c->n_facets[j],
                             c->A_world + 3 * q * j, c->e_world + q * j))
            return NA_ERR_NONFINITE;
        if (c->vel_given) {
            for (int i = 0; i < 3; i++) fv[i] = c->vel_in[3 * j + i], fv[3 + i] = 0.0;
        } else if (c->has_prev && dt > 0) {
            double D[9]; /* R prev^T: the rotation over the interval, in the world */
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++)
                    D[3 * a + b] = R[3 * a] * pm[3 * b] + R[3 * a + 1] * pm[3 * b + 1] +
                                   R[3 * a + 2] * pm[3 * b + 2];
            double w[3];
            rotation_vector(D, w);
            for (int i = 0; i < 3; i++) fv[i] = (pos[i] - pp[i]) / dt, fv[3 + i] = w[i] / dt;
        } else {
            for (int i = 0; i < 6; i++) fv[i] = 0.0;
        }
        memcpy(c->prev_pos + 3 * j, pos, 3 * sizeof(double));
        memcpy(c->prev_mat + 9 * j, R, 9 * sizeof(double));
    }
    c->prev_time = c->time;
    c->has_prev = 1;
    return NA_ERR_OK;
}
