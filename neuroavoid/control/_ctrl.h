/* The controller context every stage of a tick reads and writes, and the tick (_tick.c). */
#ifndef NA_CTRL_H
#define NA_CTRL_H

#include "_base.h"

/* ======================================================================================
 * The controller context: configuration, the arm, the obstacles, bound MjData views, state,
 * inputs and outputs.  Listed once: P(type, name) a pointer, I(name) an int64, D(name) a
 * double.  neuroavoid.control.core builds the matching ctypes structure from na_ctrl_fields().
 * ====================================================================================== */
#define NA_CTRL_FIELDS(P, I, D)                                                                \
    /* configuration */                                                                        \
    I(n) I(n_links) I(n_obst) I(n_pairs) I(q) I(m_task) I(method) I(reading) I(normalise)      \
    I(obstacle_velocity) I(joint_limits) I(surface) I(orientation)                             \
    D(d1) D(d2) D(eps_gpnn) D(eps_idnn) D(step_scale) D(dt) D(feedback_gain)                   \
    D(hard_threshold) D(hard_escape_speed) D(idnn_tol) D(jl_gain) D(jl_margin)                 \
    D(blocked_tolerance) D(blocked_time) D(prime_tol) I(prime_steps)                           \
    /* [rad/s^2] per joint (inf: none): the box is kept within max_accel dt of the last command */ \
    P(double, max_accel)                                                                       \
    /* the arm */                                                                              \
    P(long long, qpos_adr) P(long long, dof_adr) P(long long, jnt_id) P(long long, jnt_slide)  \
    I(ee_body) P(double, ee_off) P(double, ee_rot) P(unsigned char, ee_mask)                   \
    P(long long, end_body) P(double, end_off) P(unsigned char, link_mask) P(double, radii)     \
    /* per link: 1 for a sphere (a point piece: both ends at one point, length 0) */          \
    P(unsigned char, link_point)                                                               \
    /* per link: 1 for a hull piece (its obstacle pairs measure to the convex hull of its geom:  \
     * facets B_local, f_local (n_lfacets, padded to qb) and vertices W_local (n_lverts, padded  \
     * to nvb) in the frame of link_body; its segment and radius are then a                      \
     * capsule that covers the hull, for the broad phases) */                                                    \
    P(unsigned char, link_hull) P(long long, link_body) P(double, B_local) P(double, f_local)  \
    P(long long, n_lfacets) I(qb) P(double, W_local) P(long long, n_lverts) I(nvb)             \
    /* the same vertices and facets by coordinate (per link 3 x nvb and 3 x qb: x, y, z rows),  \
     * for vector lanes */                                                                     \
    P(double, W_soa) P(double, B_soa)                                                          \
    P(double, vel_limits) P(double, q_range) P(unsigned char, q_limited)                       \
    P(long long, pair_link) P(long long, pair_obst) P(double, a_norms) P(long long, actuator)  \
    /* the obstacles: polytopes in their frames (body or geom) */                              \
    P(long long, obst_kind) P(long long, obst_id) P(double, A_local) P(double, e_local)        \
    P(long long, n_facets) P(double, V_local) P(long long, n_verts) I(nv)                      \
    P(double, ball_local) D(cull_distance)                                                     \
    /* exact shapes in their geom frames (obst_shape: SHAPE_*; obst_size: radius, half length  \
     * along the frame's z axis, 2 per obstacle); a polytope's entries are unused */           \
    P(long long, obst_shape) P(double, obst_size)                                              \
    /* self pairs: link indices (2 per pair), thresholds on the surface distance */            \
    I(n_self) P(long long, self_pair) D(self_d1) D(self_d2)                                    \
    /* 1: a pair within self_d2 at the first tick has its band narrowed (self_band) until it \
     * has been outside self_d2 */                                                             \
    I(self_narrow)                                                                             \
    /* 1: each tick's network starts from the linear prediction 2 x_k - x_{k-1} of its state */ \
    I(idnn_predict)                                                                            \
    /* the most Euler steps of a tick's network: past the period's, while farther than        \
     * idnn_tol from v* (qp_tick) */                                                           \
    I(idnn_max_steps)                                                                          \
    /* views of MjData fields (bound per MjData) */                                            \
    P(double, qpos) P(double, qvel) P(double, xpos) P(double, xmat) P(double, xanchor)         \
    P(double, xaxis) P(double, geom_xpos) P(double, geom_xmat) P(double, ctrl)                 \
    /* inputs of a tick */                                                                     \
    D(time) P(double, target) I(vel_given) P(double, vel_in)                                   \
    /* state */                                                                                \
    I(started) P(double, gw) P(double, gnu) P(double, rho_pair)                                \
    /* hull pairs: the link point, the link facets' multipliers, the best separating direction */ \
    P(double, gx) P(double, gmu) P(double, gdir)                                               \
    /* self pairs with a hull piece: the points on the other piece (z) and on the hull piece (x), \
     * the facets' multipliers (qb each side), the carried direction, whether the state is live */ \
    P(double, self_z) P(double, self_x) P(double, self_nu) P(double, self_mu) P(double, self_dir) \
    P(unsigned char, self_warm)                                                                \
    /* per self pair (self_narrow): bit 0 while its band is narrowed, bit 1 when it was     \
     * narrowed at the first tick; its band (d1, d2) [m] */                                    \
    P(unsigned char, self_hold) P(double, self_band)                                           \
    P(unsigned char, rho_present) P(double, sigma) P(double, last_v) P(long long, off_ticks)   \
    I(has_last_v) I(has_prev) D(prev_time) P(double, prev_pos) P(double, prev_mat)             \
    /* the IDNN's state at the end of the tick before the last (idnn_predict), and how many \
     * ticks in a row (8) was solved (ok or lagging; counted up to 2) */                    \
    P(double, rho_prev) P(unsigned char, rho_prev_present) P(double, sigma_prev)              \
    I(solved_ticks)                                                                            \
    /* outputs */                                                                              \
    P(double, qdot) I(status) D(idnn_residual) D(fallback_kkt) P(double, O) P(double, C)       \
    P(double, dist)                                                                            \
    P(double, gpnn_res) P(double, gpnn_bound) P(unsigned char, culled) I(rows) P(double, L) P(double, b) P(long long, row_pair) P(double, lo) \
    P(double, hi) P(double, J) P(double, rdot_cmd) P(double, r) P(double, R) P(double, qd)     \
    P(double, q_now) P(double, seg) P(double, frame_pos) P(double, frame_vel)                  \
    P(double, point_vel) I(blocked) I(error_index)                                             \
    /* per self pair: its points (a, b), distance, and what to subtract for the surface one */ \
    P(double, self_points) P(double, self_dist) P(double, self_offset)                         \
    D(stage_kinematics) D(stage_gpnn) D(stage_rows) D(stage_idnn)                              \
    /* work */                                                                                 \
    P(double, ge) P(double, rn)                                                                \
    /* per link its segment frame (u, len); per obstacle its bounding ball's centre, and by   \
     * coordinate (4 x n_obst: x, y, z and radius rows, for the broad phase's vector lanes) */ \
    P(double, link_frame) P(double, ball_world) P(double, ball_soa)                            \
    /* the pairs the broad phase leaves to the pair loop (P at most) */                        \
    P(long long, live)                                                                         \
    P(double, A_world) P(double, e_world) P(double, frame_rot) P(double, Jc) P(double, rho)    \
    P(double, Jc2)                                                                             \
    P(double, B_world) P(double, f_world) P(double, W_world) P(unsigned char, hull_fresh)      \
    P(double, rm) I(hull_steps_done)                                                           \
    P(double, dr) P(double, ds) P(double, v) P(double, qp_work) P(double, v_star)             \
    P(double, y_eq) P(double, y_in) P(double, y_box) P(double, farkas) D(idnn_error)           \
    D(infeasibility_margin) I(qp_iterations)

typedef struct {
    NA_CTRL_FIELDS(NA_PTR, NA_INT, NA_DBL)
} na_ctrl;

/* One control tick on the bound views (kinematics must be current).  Returns an error code. */
NA_EXPORT long long na_tick(na_ctrl *c);

#endif /* NA_CTRL_H */
