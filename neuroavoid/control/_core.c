/* The controller's one implementation: every piece of a control tick, in C.
 *
 * A tick (na_tick) reads the arm's and the obstacles' state from arrays that Python binds once:
 * views of MjData fields (qpos, qvel, xpos, xmat, xanchor, xaxis, geom_xpos, geom_xmat, ctrl).
 * It reads no MuJoCo struct and calls no MuJoCo function, so it does not depend on the MuJoCo
 * version.  Controller.step (a user's own loop) and run() (neuroavoid.sim.loop, through MuJoCo's
 * control callback na_control) both call it.
 *
 * The only MuJoCo symbols used anywhere in the core are, in na_control (run()'s ground truth):
 * mj_geomDistance(const mjModel*, const mjData*, int, int, mjtNum, mjtNum*), through a function
 * pointer that Python looks up in the library the bindings loaded, and the signature of
 * mjcb_control, void (*)(const mjModel*, mjData*); mjModel and mjData are opaque here.
 *
 * Per concept (segment frame, GPNN steps, residual and certified bounds, the exact-shape
 * network and its closed-form distance, smoothing, escape rows, velocity box, minimum-norm
 * velocity, IDNN steps, the exact check of a tick with its fallback, rotation vector) there is
 * one function; the exact dense QP is _qp.h.  The na_k_* wrappers export them for the tests,
 * which compare each with its numpy reference (neuroavoid/reference/gpnn.py, idnn.py,
 * constraints.py, smoothing.py, velocity.py, tests/reference_tick.py) or, for the QP, with
 * quadprog.  Parameter checks live in Python (ControllerConfig): this code trusts its
 * configuration.
 *
 * The parts, one file per concept, each with a small header for what the others use:
 *     _base.h/.c         C headers, export and inline markers, the constants Python reads, clock
 *     _segments.h/.c     link segments: frame, segment-segment distance and closest points
 *     _gpnn.h/.c         the GPNN on a polytope: steps, residual, dual and primal bounds, pruning
 *     _exact.h/.c        the projection network on an exact sphere or capsule, exact distance
 *     _hull.h/.c         the GPNN between a hull piece (an arm geom's convex hull) and an obstacle
 *     _linalg.h/.c       small dense linear algebra: minimum-norm velocity, pinv, rotation vector
 *     _qp.h              the exact dense QP (Goldfarb-Idnani), also compiled alone by the tests
 *     _idnn.h/.c         the IDNN, its KKT residual, the exact check and fallback, its stage
 *     _ctrl.h            the controller context (one field table, read by Python)
 *     _kinematics.h/.c   body points, point Jacobians, the obstacles' half-spaces and velocities
 *     _flow.h/.c         one hull network's flow for a tick: kept facets, rest test, bound
 *     _pairs.h/.c        the distance stage: every pair's network and bound, self pairs' points
 *     _rows.h/.c         smoothing, escape rows (obstacle and self pairs), the velocity box
 *     _tick.c            na_tick: the stages in order; the context's layout for Python
 *     _run.c             run()'s loop: MuJoCo's control callback, ground truth, the log
 *     _kernels.c         the na_k_* exports for the tests
 *
 * They are built as one translation unit (this file, the extension's one source): the parts'
 * functions stay static, the compiler sees the same code as when they were one file (the same
 * inlining across concepts, so the same machine code and results), and nothing but the NA_EXPORT
 * functions is visible outside the library.
 */
#include "_base.c"
#include "_segments.c"
#include "_gpnn.c"
#include "_exact.c"
#include "_hull.c"
#include "_linalg.c"
#include "_idnn.c"
#include "_kinematics.c"
#include "_flow.c"
#include "_pairs.c"
#include "_self.c"
#include "_rows.c"
#include "_tick.c"
#include "_run.c"
#include "_kernels.c"
