/* The fused run loop: controller tick, ground truth, log and physics of many control ticks in
 * one call, with no Python in between.
 *
 * It is the same computation as runner._python_loop + AvoidanceController.tick (the tests compare
 * the two logs), arranged for speed:
 *  - kinematics: one mj_kinematics per tick; Jacobians are built from the joint axes and anchors
 *    (hinge: axis x (p - anchor), slide: axis), which is what mj_jac computes for 1-dof joints;
 *  - obstacles are rigid and their orientation is fixed, so each polytope's normals in the world
 *    are constant and only the offsets move: e = e_base + A p(t);
 *  - desired end-effector states and obstacle positions are tabulated in Python beforehand
 *    (they depend on time only);
 *  - the IDNN's slow path (residual above tol: the convergence re-check and the safe fallback,
 *    a few percent of the ticks) is the C version in _nets.h of velocity.py / idnn.py's.
 *
 * MuJoCo is reached through function pointers taken from the loaded libmujoco by ctypes, and its
 * structs through the headers of the same MuJoCo version (neuroavoid/fastloop.py checks the
 * version).  The loop is built only where the MuJoCo headers are found at install time.
 */
#include <math.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <mujoco/mujoco.h>

#include "_nets.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* The context, listed once: P(type, name) a pointer, I(name) an int64, D(name) a double.
 * neuroavoid/fastloop.py builds the matching ctypes structure from na_ctx_fields(). */
#define NA_FIELDS(P, I, D)                                                                     \
    P(const mjModel, m) P(mjData, d) P(void, fn_kinematics) P(void, fn_step)                   \
    P(void, fn_geom_distance) P(void, fn_mat2quat) P(void, fn_quat2vel) P(void, user_error)    \
    I(n) I(n_links) I(n_obst) I(n_pairs) I(q) I(m_task) I(n_ticks) I(substeps)                 \
    I(method) I(reading) I(normalise) I(obstacle_velocity) I(joint_limits) I(surface)          \
    I(orientation)                                                                             \
    D(d1) D(d2) D(eps_gpnn) D(eps_idnn) D(step_scale) D(dt) D(timestep) D(feedback_gain)       \
    D(hard_threshold) D(hard_escape_speed) D(idnn_tol) D(jl_gain) D(jl_margin)                 \
    D(blocked_tolerance) D(blocked_time)                                                       \
    P(long long, qpos_adr) P(long long, dof_adr) P(long long, actuator) P(long long, jnt_id)   \
    P(long long, jnt_slide) I(ee_site) P(unsigned char, ee_mask) P(long long, end_kind)        \
    P(long long, end_id) P(unsigned char, link_mask) P(double, radii) P(double, vel_limits)    \
    P(double, q_range) P(unsigned char, q_limited)                                             \
    P(long long, pair_link) P(long long, pair_obst) P(double, a_norms)                         \
    P(double, A_world) P(double, e_base) P(long long, n_facets) P(long long, mocap_id)       \
    P(long long, obst_geom)                                                                    \
    P(double, frames) P(double, vels) P(double, r_des) P(double, rdot_des) P(double, R_des)    \
    P(double, w_des)                                                                           \
    P(long long, probe_geom) P(double, probe_radius) P(long long, coll_start)                  \
    P(long long, coll_geom) P(unsigned char, geom_class) P(long long, fatal_warning)           \
    P(long long, warning_seen)                                                                 \
    P(double, gw) P(double, gnu) P(double, normal) P(double, rho_pair)                         \
    P(unsigned char, rho_present) P(double, sigma) P(double, last_v) P(long long, off_ticks)   \
    I(has_last_v)                                                                              \
    P(double, log_t) P(double, log_q) P(double, log_qdot_cmd) P(double, log_qdot)              \
    P(double, log_r_des) P(double, log_r) P(double, log_rdot_des) P(double, log_rdot)          \
    P(double, log_orientation_error) P(double, log_obstacle_pos)                               \
    P(double, log_gpnn_distance) P(double, log_gpnn_residual) P(double, log_segment_distance)  \
    P(double, log_clearance) P(long long, log_contacts) P(long long, log_contact_geom)         \
    P(double, log_objective) P(double, log_idnn_residual) P(unsigned char, log_infeasible)     \
    P(unsigned char, log_blocked) P(long long, log_active_rows) P(double, log_tick_s)          \
    P(double, log_physics_s) P(double, log_truth_s)                                            \
    D(stage_kinematics) D(stage_gpnn) D(stage_rows) D(stage_idnn) I(contact_steps) I(done)     \
    I(error) I(error_index) D(error_time) P(char, message) I(message_size)

#define NA_PTR(type, name) type *name;
#define NA_INT(name) long long name;
#define NA_DBL(name) double name;
typedef struct {
    NA_FIELDS(NA_PTR, NA_INT, NA_DBL)
} na_ctx;

#define NA_PTR_NAME(type, name) #name ":p "
#define NA_INT_NAME(name) #name ":i "
#define NA_DBL_NAME(name) #name ":d "

const char *na_ctx_fields(void) { return NA_FIELDS(NA_PTR_NAME, NA_INT_NAME, NA_DBL_NAME); }
long long na_ctx_size(void) { return (long long)sizeof(na_ctx); }
long long na_header_version(void) { return mjVERSION_HEADER; }

/* Error codes (fastloop.py turns them into exceptions or the physics-error stop). */
enum {
    NA_OK = 0,
    NA_PHYSICS = 1,     /* a fatal MuJoCo warning: stop, keep the ticks */
    NA_SEGMENT = 2,     /* a link segment of zero length (error_index: link) */
    NA_NONFINITE = 3,   /* NaN / Inf in the segments, obstacle offsets or the IDNN problem */
    NA_MUJOCO = 4,      /* mju_error inside MuJoCo (message) */
    NA_NOMEM = 5,
};

enum { METHOD_SMOOTH = 0, METHOD_HARD = 1, METHOD_NONE = 2 };
enum { READ_SELF = 0, READ_MEASURED = 1, READ_NOMINAL = 2 };

#define NA_CONTACT 1e-9     /* [m] constraints.py _CONTACT */
#define NA_MIN_SEGMENT 1e-9 /* [m] gpnn.py _MIN_SEGMENT */

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* mju_error inside the loop jumps back to na_run instead of ending the process.  The hook is
 * installed once and stays: outside a fused loop (na_jump unset in this thread) it hands the
 * error to the handler that was there before (the Python bindings'), so runs in several threads
 * and MuJoCo errors elsewhere behave as without it. */
static _Thread_local jmp_buf *na_jump;
static _Thread_local char na_error_text[512];
static void (*na_previous)(const char *);
static void na_on_error(const char *msg) {
    if (na_jump) {
        strncpy(na_error_text, msg, sizeof(na_error_text) - 1);
        na_error_text[sizeof(na_error_text) - 1] = 0;
        longjmp(*na_jump, 1);
    }
    if (na_previous) {
        na_previous(msg);
        return;
    }
    fprintf(stderr, "MuJoCo error: %s\n", msg); /* MuJoCo's own default: report and exit */
    exit(EXIT_FAILURE);
}

typedef struct {
    double *K, *wl, *wh, *pl, *ph, *rn, *e_world, *O, *C, *dist;
    double *L, *b, *Jc, *rho, *lo, *hi, *v, *dr, *ds, *seg, *J, *qd, *q;
    long long *row_pair;
} na_work;

static void *na_alloc_all(na_ctx *c, na_work *w) {
    long long P = c->n_pairs, k = c->q + 2, n = c->n, m = c->m_task;
    size_t nd = (size_t)(P * k * 6 + 2 * P * 6 + 2 * P * k + k + c->n_obst * c->q +
                         2 * P * 3 + P + P * n + P + 3 * n + P + 2 * n + n + P + m +
                         c->n_links * 6 + m * n + 2 * n + 8);
    double *buf = calloc(nd, sizeof(double));
    long long *ibuf = calloc((size_t)(P + 1), sizeof(long long));
    if (!buf || !ibuf) {
        free(buf);
        free(ibuf);
        return NULL;
    }
    double *x = buf;
#define TAKE(ptr, count) (ptr = x, x += (count))
    TAKE(w->K, P * k * 6); TAKE(w->wl, P * 6); TAKE(w->wh, P * 6); TAKE(w->pl, P * k);
    TAKE(w->ph, P * k); TAKE(w->rn, k); TAKE(w->e_world, c->n_obst * c->q);
    TAKE(w->O, P * 3); TAKE(w->C, P * 3); TAKE(w->dist, P); TAKE(w->L, P * n); TAKE(w->b, P);
    TAKE(w->Jc, 3 * n); TAKE(w->rho, P); TAKE(w->lo, n); TAKE(w->hi, n); TAKE(w->v, n);
    TAKE(w->dr, P); TAKE(w->ds, m); TAKE(w->seg, c->n_links * 6); TAKE(w->J, m * n);
    TAKE(w->qd, n); TAKE(w->q, n);
#undef TAKE
    w->row_pair = ibuf;
    /* What never changes: the facet rows of K (world normals; the rest of K is 0 but for the
     * segment planes), x unbounded, the facet rows one-sided. */
    for (long long p = 0; p < P; p++) {
        const double *A = c->A_world + 3 * c->q * c->pair_obst[p];
        for (long long i = 0; i < c->q; i++)
            for (int j = 0; j < 3; j++) w->K[6 * k * p + 6 * i + j] = A[3 * i + j];
        for (int j = 0; j < 3; j++) {
            w->wl[6 * p + j] = -INFINITY;
            w->wh[6 * p + j] = INFINITY;
        }
        for (long long i = 0; i < c->q; i++) w->pl[k * p + i] = -INFINITY;
    }
    return buf;
}

/* Columns of the translational (rows 0-2) and rotational (rows 3-5, when rot) Jacobians of a
 * world point moved by the joints in mask. out: (3 or 6) x n, row-major. */
static void point_jacobian(const na_ctx *c, const unsigned char *mask, const double *pt,
                           double *out, int rot) {
    long long n = c->n;
    for (long long i = 0; i < n; i++) {
        double col[6] = {0, 0, 0, 0, 0, 0};
        if (mask[i]) {
            const double *ax = c->d->xaxis + 3 * c->jnt_id[i];
            if (c->jnt_slide[i]) {
                col[0] = ax[0], col[1] = ax[1], col[2] = ax[2];
            } else {
                const double *an = c->d->xanchor + 3 * c->jnt_id[i];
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

/* J^T (J J^T + 1e-12 I)^-1 y for an m x n J (m <= 6): controller._min_norm. */
static void min_norm(const double *J, const double *y, long long m, long long n, double *out) {
    double A[36], x[6];
    for (long long a = 0; a < m; a++) {
        for (long long b = 0; b < m; b++) {
            double s = a == b ? 1e-12 : 0.0;
            for (long long j = 0; j < n; j++) s += J[a * n + j] * J[b * n + j];
            A[a * m + b] = s;
        }
        x[a] = y[a];
    }
    int solved = na_solve(A, x, m); /* singular only with NaN entries: NaN out, refused later */
    for (long long j = 0; j < n; j++) {
        double s = 0.0;
        for (long long a = 0; a < m; a++) s += J[a * n + j] * x[a];
        out[j] = solved ? s : NAN;
    }
}

/* GPNN problem (1) of every pair for this tick, then its Euler steps (gpnn.GPNN.set_problem and
 * advance). Returns an error code. */
static int gpnn_tick(na_ctx *c, na_work *w, const double *frame, long long tick) {
    long long P = c->n_pairs, q = c->q, k = q + 2;
    for (long long j = 0; j < c->n_obst; j++) {
        const double *A = c->A_world + 3 * q * j, *p = frame + 3 * j;
        for (long long i = 0; i < q; i++) {
            double e = c->e_base[q * j + i] + A[3 * i] * p[0] + A[3 * i + 1] * p[1] +
                       A[3 * i + 2] * p[2];
            if (!isfinite(e)) return NA_NONFINITE;
            w->e_world[q * j + i] = e;
        }
    }
    for (long long p = 0; p < P; p++) {
        long long link = c->pair_link[p], ob = c->pair_obst[p];
        const double *p1 = w->seg + 6 * link, *p2 = p1 + 3;
        double u[3] = {p2[0] - p1[0], p2[1] - p1[1], p2[2] - p1[2]};
        double len = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
        if (!isfinite(len)) return NA_NONFINITE;
        if (len < NA_MIN_SEGMENT) {
            c->error_index = link;
            return NA_SEGMENT;
        }
        for (int j = 0; j < 3; j++) u[j] /= len;
        /* segment_planes: carry the first normal, re-orthogonalised against the direction. */
        double *n1 = c->normal + 3 * p;
        for (int attempt = 0; attempt < 2; attempt++) {
            double dot = n1[0] * u[0] + n1[1] * u[1] + n1[2] * u[2];
            for (int j = 0; j < 3; j++) n1[j] -= dot * u[j];
            double nn = sqrt(n1[0] * n1[0] + n1[1] * n1[1] + n1[2] * n1[2]);
            if (nn >= 1e-6) {
                for (int j = 0; j < 3; j++) n1[j] /= nn;
                break;
            }
            int axis = 0; /* a fresh axis: the one least aligned with the link */
            for (int j = 1; j < 3; j++)
                if (fabs(u[j]) < fabs(u[axis])) axis = j;
            n1[0] = n1[1] = n1[2] = 0.0;
            n1[axis] = 1.0;
        }
        double n2[3] = {u[1] * n1[2] - u[2] * n1[1], u[2] * n1[0] - u[0] * n1[2],
                        u[0] * n1[1] - u[1] * n1[0]};
        double *K = w->K + 6 * k * p; /* facet rows: set once (na_alloc_all) */
        for (long long i = 0; i < q; i++) w->ph[k * p + i] = w->e_world[q * ob + i];
        for (int j = 0; j < 3; j++) {
            K[6 * q + 3 + j] = n1[j];
            K[6 * (q + 1) + 3 + j] = n2[j];
        }
        double d0 = n1[0] * p1[0] + n1[1] * p1[1] + n1[2] * p1[2];
        double d1 = n2[0] * p1[0] + n2[1] * p1[1] + n2[2] * p1[2];
        w->pl[k * p + q] = w->ph[k * p + q] = d0;
        w->pl[k * p + q + 1] = w->ph[k * p + q + 1] = d1;
        for (int j = 0; j < 3; j++) {
            w->wl[6 * p + 3 + j] = fmin(p1[j], p2[j]);
            w->wh[6 * p + 3 + j] = fmax(p1[j], p2[j]);
        }
        /* Each pair its own stable step (gpnn.GPNN.advance). */
        double bound = 3.0 + fmax(c->a_norms[p], 1.0);
        double h = 1.5 * c->step_scale / (bound * bound) * c->eps_gpnn;
        long long n_steps = (long long)ceil(c->dt / h - 1e-9);
        double cstep = n_steps ? c->dt / (double)n_steps / c->eps_gpnn : 0.0;
        double *gw = c->gw + 6 * p, *gnu = c->gnu + k * p;
        long long nf = c->n_facets[ob];
        gpnn_steps(gw, gnu, K, w->wl + 6 * p, w->wh + 6 * p, w->pl + k * p, w->ph + k * p, cstep,
                   k, nf, n_steps, w->rn);
        double res = gpnn_residual(gw, gnu, K, w->wl + 6 * p, w->wh + 6 * p, w->pl + k * p,
                                   w->ph + k * p, k, nf, w->rn);
        double dd = 0.0;
        for (int j = 0; j < 3; j++) {
            w->O[3 * p + j] = gw[j];
            w->C[3 * p + j] = gw[3 + j];
            dd += (gw[3 + j] - gw[j]) * (gw[3 + j] - gw[j]);
        }
        w->dist[p] = sqrt(dd);
        c->log_gpnn_distance[tick * P + p] = w->dist[p];
        c->log_gpnn_residual[tick * P + p] = res;
    }
    return NA_OK;
}

/* Escape rows (controller._rows with constraints.escape_rows / hard_threshold_rows). */
static long long escape_rows(na_ctx *c, na_work *w, const double *rdot_cmd, const double *vel) {
    long long n = c->n, rows = 0;
    if (c->method == METHOD_NONE || c->n_pairs == 0) return 0;
    double ref[16];
    if (c->reading == READ_MEASURED)
        memcpy(ref, w->qd, sizeof(double) * (size_t)n);
    else if (c->reading == READ_NOMINAL)
        min_norm(w->J, rdot_cmd, c->m_task, n, ref);
    for (long long p = 0; p < c->n_pairs; p++) {
        long long link = c->pair_link[p];
        double radius = c->surface ? c->radii[link] : 0.0, dist = w->dist[p];
        double gap = dist - radius;
        if (!(gap < (c->method == METHOD_SMOOTH ? c->d2 : c->hard_threshold))) continue;
        const double *O = w->O + 3 * p, *C = w->C + 3 * p;
        double oc[3] = {C[0] - O[0], C[1] - O[1], C[2] - O[2]};
        point_jacobian(c, c->link_mask + n * link, C, w->Jc, 0);
        double *row = w->L + n * rows, b;
        for (long long j = 0; j < n; j++)
            row[j] = -(oc[0] * w->Jc[j] + oc[1] * w->Jc[n + j] + oc[2] * w->Jc[2 * n + j]);
        if (dist < NA_CONTACT) continue;
        if (c->method == METHOD_HARD) {
            if (!(dist < c->hard_threshold + radius)) continue;
            b = -c->hard_escape_speed;
        } else {
            double g = fmax(dist - radius, 0.0);
            if (!(g < c->d2)) continue;
            double x = na_clip((g - c->d1) / (c->d2 - c->d1), 0.0, 1.0);
            double s = sin(0.5 * M_PI * x);
            s *= s;
            double obst = 0.0;
            if (c->obstacle_velocity) {
                const double *vo = vel + 3 * c->pair_obst[p];
                obst = oc[0] * vo[0] + oc[1] * vo[1] + oc[2] * vo[2];
            }
            if (c->reading == READ_SELF) {
                b = s < 1.0 ? 0.0 : INFINITY;
            } else {
                double approach = obst;
                for (long long j = 0; j < n; j++) approach += row[j] * ref[j];
                b = s * fmax(0.0, approach);
            }
            b -= obst;
            if (!isfinite(b)) continue;
        }
        double scale = c->normalise ? 1.0 / fmax(dist, NA_CONTACT) : 1.0;
        for (long long j = 0; j < n; j++) row[j] *= scale;
        w->b[rows] = b * scale;
        w->row_pair[rows] = p;
        rows++;
    }
    return rows;
}

/* controller.AvoidanceController.velocity_box */
static void velocity_box(const na_ctx *c, const double *q, double *lo, double *hi) {
    for (long long i = 0; i < c->n; i++) {
        double l = -c->vel_limits[i], h = c->vel_limits[i];
        if (c->joint_limits) {
            if (c->q_limited[i]) {
                double k = c->jl_gain, a = c->jl_margin;
                h = fmin(h, k * (a * c->q_range[2 * i + 1] - q[i]));
                l = fmax(l, k * (a * c->q_range[2 * i] - q[i]));
            }
            if (l > h) {
                h = fmax(h, 0.0);
                l = fmin(l, 0.0);
            }
            double a = fmin(l, h), b = fmax(l, h);
            l = a, h = b;
        }
        lo[i] = l, hi[i] = h;
    }
}

/* IDNN tick (velocity.JointVelocitySolver.step). Returns an error code; *status 0 ok,
 * 1 lagging, 2 infeasible, 3 unsafe; *residual the network's KKT residual after the steps. */
static int idnn_tick(na_ctx *c, na_work *w, long long rows, const double *rdot, int *status,
                     double *residual) {
    long long n = c->n, m = c->m_task;
    double norm2 = 0.0;
    for (long long i = 0; i < rows * n; i++) norm2 += w->L[i] * w->L[i];
    for (long long i = 0; i < m * n; i++) norm2 += w->J[i] * w->J[i];
    for (long long i = 0; i < rows; i++)
        if (!isfinite(w->b[i])) return NA_NONFINITE;
    if (!isfinite(norm2)) return NA_NONFINITE;
    for (long long i = 0; i < m; i++)
        if (!isfinite(rdot[i])) return NA_NONFINITE;
    for (long long i = 0; i < rows; i++) {
        long long p = w->row_pair[i];
        w->rho[i] = c->rho_present[p] ? c->rho_pair[p] : 0.0;
    }
    double h = 1.0 / fmax(1.0, norm2);
    long long n_steps = (long long)ceil(c->dt / (h * c->eps_idnn) - 1e-9);
    double cstep = n_steps ? c->dt / (double)n_steps / c->eps_idnn : 0.0;
    idnn_steps(w->rho, c->sigma, w->L, w->b, w->J, rdot, w->lo, w->hi, cstep, rows, m, n,
               n_steps, w->v, w->dr, w->ds);
    idnn_output(w->rho, c->sigma, w->L, w->J, w->lo, w->hi, rows, m, n, w->v);
    double worst = 0.0; /* KKTResiduals.max: equality, inequality, dual, complementarity, box */
    for (long long i = 0; i < m; i++) {
        double s = -rdot[i];
        for (long long j = 0; j < n; j++) s += w->J[i * n + j] * w->v[j];
        worst = fmax(worst, fabs(s));
    }
    for (long long i = 0; i < rows; i++) {
        double s = -w->b[i];
        for (long long j = 0; j < n; j++) s += w->L[i * n + j] * w->v[j];
        worst = fmax(worst, fmax(0.0, s));
        worst = fmax(worst, fmax(0.0, -w->rho[i]));
        worst = fmax(worst, fabs(w->rho[i] * s));
    }
    for (long long j = 0; j < n; j++)
        worst = fmax(worst, fmax(fmax(w->lo[j] - w->v[j], w->v[j] - w->hi[j]), 0.0));
    *residual = worst;
    *status = 0;
    if (worst > c->idnn_tol) {
        na_qp qp = {w->L, w->b, w->J, rdot, w->lo, w->hi, rows, m, n};
        int st = na_recover(&qp, w->rho, c->sigma, w->v);
        if (st < 0) return NA_NOMEM;
        *status = st;
    }
    for (long long p = 0; p < c->n_pairs; p++) c->rho_present[p] = 0;
    for (long long i = 0; i < rows; i++) {
        c->rho_pair[w->row_pair[i]] = w->rho[i];
        c->rho_present[w->row_pair[i]] = 1;
    }
    return NA_OK;
}

static int run_tick(na_ctx *c, na_work *w, long long k) {
    __typeof__(&mj_kinematics) kinematics = (__typeof__(&mj_kinematics))c->fn_kinematics;
    __typeof__(&mj_step) step = (__typeof__(&mj_step))c->fn_step;
    __typeof__(&mj_geomDistance) geom_distance =
        (__typeof__(&mj_geomDistance))c->fn_geom_distance;
    const mjModel *m = c->m;
    mjData *d = c->d;
    long long n = c->n, no = c->n_obst, S = c->substeps;
    double t = (double)k * c->dt;
    const double *frame = c->frames + 3 * no * (k * S);
    for (long long j = 0; j < no; j++)
        if (c->mocap_id[j] >= 0) memcpy(d->mocap_pos + 3 * c->mocap_id[j], frame + 3 * j, 24);

    double c0 = now();
    kinematics(m, d);
    for (long long i = 0; i < n; i++) {
        w->q[i] = d->qpos[c->qpos_adr[i]];
        w->qd[i] = d->qvel[c->dof_adr[i]];
    }
    const double *r = d->site_xpos + 3 * c->ee_site;
    point_jacobian(c, c->ee_mask, r, w->J, (int)c->orientation);
    for (long long l = 0; l < c->n_links; l++)
        for (int e = 0; e < 2; e++) {
            long long id = c->end_id[2 * l + e];
            const double *src = c->end_kind[2 * l + e] ? d->xpos + 3 * id : d->site_xpos + 3 * id;
            memcpy(w->seg + 6 * l + 3 * e, src, 24);
        }
    int blocked = 0;
    if (c->has_last_v) {
        for (long long i = 0; i < n; i++) {
            double lv = c->last_v[i];
            int off = fabs(w->qd[i] - lv) > c->blocked_tolerance + 0.2 * fabs(lv);
            c->off_ticks[i] = off ? c->off_ticks[i] + 1 : 0;
            if ((double)c->off_ticks[i] * c->dt >= c->blocked_time - 1e-12) blocked = 1;
        }
    }
    double c1 = now();
    if (c->n_pairs) {
        int err = gpnn_tick(c, w, frame, k);
        if (err) return err;
    }
    double c2 = now();
    double rdot_cmd[6];
    const double *rd = c->r_des + 3 * k, *vd = c->rdot_des + 3 * k;
    for (int j = 0; j < 3; j++) rdot_cmd[j] = vd[j] + c->feedback_gain * (rd[j] - r[j]);
    const double *Rd = c->R_des + 9 * k, *R = d->site_xmat + 9 * c->ee_site;
    if (c->orientation) {
        double E[9], quat[4], e_o[3];
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++)
                E[3 * a + b] = Rd[3 * a] * R[3 * b] + Rd[3 * a + 1] * R[3 * b + 1] +
                               Rd[3 * a + 2] * R[3 * b + 2];
        ((__typeof__(&mju_mat2Quat))c->fn_mat2quat)(quat, E);
        ((__typeof__(&mju_quat2Vel))c->fn_quat2vel)(e_o, quat, 1.0);
        for (int j = 0; j < 3; j++)
            rdot_cmd[3 + j] = c->w_des[3 * k + j] + c->feedback_gain * e_o[j];
    }
    long long rows = escape_rows(c, w, rdot_cmd, c->vels + 3 * no * k);
    velocity_box(c, w->q, w->lo, w->hi);
    double c3 = now();
    int status;
    double residual;
    int err = idnn_tick(c, w, rows, rdot_cmd, &status, &residual);
    if (err) return err;
    for (long long i = 0; i < n; i++) d->ctrl[c->actuator[i]] = w->v[i];
    memcpy(c->last_v, w->v, sizeof(double) * (size_t)n);
    c->has_last_v = 1;
    double c4 = now();
    c->stage_kinematics += c1 - c0;
    c->stage_gpnn += c2 - c1;
    c->stage_rows += c3 - c2;
    c->stage_idnn += c4 - c3;

    /* Log, and the ground truth at the state the controller saw. */
    c->log_t[k] = t;
    double objective = 0.0, trace = 0.0;
    for (long long i = 0; i < n; i++) {
        c->log_q[n * k + i] = w->q[i];
        c->log_qdot_cmd[n * k + i] = w->v[i];
        c->log_qdot[n * k + i] = w->qd[i];
        objective += w->v[i] * w->v[i];
    }
    for (int j = 0; j < 3; j++) {
        c->log_r_des[3 * k + j] = rd[j];
        c->log_rdot_des[3 * k + j] = vd[j];
        c->log_r[3 * k + j] = r[j];
        double s = 0.0;
        for (long long i = 0; i < n; i++) s += w->J[j * n + i] * w->qd[i];
        c->log_rdot[3 * k + j] = s;
    }
    double M[9]; /* Rd^T R; the angle as atan2(sin, cos), as runner._angle */
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            M[3 * a + b] = Rd[a] * R[b] + Rd[3 + a] * R[3 + b] + Rd[6 + a] * R[6 + b];
    trace = M[0] + M[4] + M[8];
    double s0 = M[7] - M[5], s1 = M[2] - M[6], s2 = M[3] - M[1];
    c->log_orientation_error[k] = atan2(sqrt(s0 * s0 + s1 * s1 + s2 * s2), trace - 1.0);
    memcpy(c->log_obstacle_pos + 3 * no * k, frame, sizeof(double) * (size_t)(3 * no));
    for (long long l = 0; l < c->n_links; l++) {
        for (long long j = 0; j < no; j++) {
            int og = (int)c->obst_geom[j], probe = (int)c->probe_geom[l];
            double dp = geom_distance(m, d, og, probe, 10.0, NULL), clear = INFINITY;
            for (long long g = c->coll_start[l]; g < c->coll_start[l + 1]; g++) {
                int cg = (int)c->coll_geom[g];
                clear = fmin(clear, cg == probe ? dp : geom_distance(m, d, og, cg, 10.0, NULL));
            }
            c->log_segment_distance[no * l + j + no * c->n_links * k] =
                fmax(0.0, dp + c->probe_radius[l]);
            c->log_clearance[no * l + j + no * c->n_links * k] = clear;
        }
    }
    c->log_objective[k] = 0.5 * objective;
    c->log_idnn_residual[k] = residual;
    c->log_infeasible[k] = status >= 2;
    c->log_blocked[k] = (unsigned char)blocked;
    c->log_active_rows[k] = rows;
    double c5 = now();

    long long touching = 0, touched = -1;
    int result = NA_OK;
    for (long long s = 0; s < S; s++) {
        if (s) {
            const double *f = c->frames + 3 * no * (k * S + s);
            for (long long j = 0; j < no; j++)
                if (c->mocap_id[j] >= 0) memcpy(d->mocap_pos + 3 * c->mocap_id[j], f + 3 * j, 24);
        }
        step(m, d);
        for (int i = 0; i < 4; i++) {
            if (d->warning[c->fatal_warning[i]].number > c->warning_seen[i]) {
                c->error_index = i;
                c->error_time = t + (double)(s + 1) * c->timestep;
                result = NA_PHYSICS;
                break;
            }
        }
        if (result) break;
        long long hits = 0, first = -1;
        for (int i = 0; i < d->ncon; i++) {
            const mjContact *con = d->contact + i;
            int g0 = con->geom[0], g1 = con->geom[1];
            if (g0 < 0 || g1 < 0 || !(con->dist < 0)) continue;
            unsigned char a = c->geom_class[g0], b = c->geom_class[g1];
            if ((a == 2 && b == 1) || (a == 1 && b == 2)) {
                if (first < 0) first = a == 2 ? g1 : g0;
                hits++;
            }
        }
        if (hits > touching) touching = hits, touched = first;
        c->contact_steps += hits > 0;
    }
    double c6 = now();
    c->log_contacts[k] = touching;
    c->log_contact_geom[k] = touched;
    c->log_tick_s[k] = c4 - c0;
    c->log_truth_s[k] = c5 - c4;
    c->log_physics_s[k] = c6 - c5;
    return result;
}

/* Run ticks [k0, k1).  c->done is the number of ticks logged; returns an error code. */
long long na_run(na_ctx *c, long long k0, long long k1) {
    na_work w;
    void *buf = na_alloc_all(c, &w);
    if (!buf) return c->error = NA_NOMEM;
    void (**hook)(const char *) = (void (**)(const char *))c->user_error;
    if (*hook != na_on_error) {
        na_previous = *hook;
        *hook = na_on_error;
    }
    jmp_buf here;
    int result = NA_OK;
    if (setjmp(here)) {
        result = NA_MUJOCO;
        strncpy(c->message, na_error_text, (size_t)c->message_size - 1);
        c->message[c->message_size - 1] = 0;
    } else {
        na_jump = &here;
        for (long long k = k0; k < k1; k++) {
            result = run_tick(c, &w, k);
            if (result == NA_OK || result == NA_PHYSICS) c->done = k + 1;
            if (result) break;
        }
    }
    na_jump = NULL;
    free(buf);
    free(w.row_pair);
    c->error = result;
    return result;
}
