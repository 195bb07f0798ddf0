/* Common to every part of the compiled core (_core.c lists them): the C library headers,
 * the export and inline markers, the constants Python reads (na_constants), the smallest
 * lengths, the clock and a clip, and the macros that turn a field table (P pointer, I int64,
 * D double) into a C structure and the text Python builds its ctypes structure from. */
#ifndef NA_BASE_H
#define NA_BASE_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#if defined(_WIN32)
#define NA_EXPORT __declspec(dllexport)
#else
#define NA_EXPORT __attribute__((visibility("default")))
#endif

#if defined(__GNUC__) || defined(__clang__)
#define NA_INLINE static inline __attribute__((always_inline))
#else
#define NA_INLINE static inline
#endif

/* ---- constants and enums: the single source (neuroavoid.control.core reads them) ---- */
#define NA_CONSTANTS(X)                                                                        \
    X(METHOD_SMOOTH, 0) X(METHOD_HARD, 1) X(METHOD_NONE, 2)                                  \
    X(READ_SELF, 0) X(READ_MEASURED, 1) X(READ_NOMINAL, 2)                                   \
    X(STATUS_OK, 0) X(STATUS_LAGGING, 1) X(STATUS_INFEASIBLE, 2) X(STATUS_UNSAFE, 3)          \
    X(ERR_OK, 0) X(ERR_SEGMENT, 2) X(ERR_NONFINITE, 3) X(ERR_NOMEM, 5)                        \
    X(FRAME_BODY, 0) X(FRAME_GEOM, 1) X(MAX_JOINTS, 16) X(MAX_TASK, 6)                       \
    X(SHAPE_POLYTOPE, 0) X(SHAPE_SPHERE, 1) X(SHAPE_CAPSULE, 2)                              \
    X(PRUNE_ABOVE, 64) X(PRUNE_SKELETON, 26) X(PRUNE_LOCAL, 16)                            \
    X(HULL_SKELETON, 6) X(HULL_LOCAL, 8)                                                \
    X(MAX_IDNN_STEPS, 2000) X(MAX_IDNN_EXTRA, 100000) X(TRUTH_RANGE_M, 10)                \
    X(IDNN_RATE_MIN, 16) X(IDNN_RATE_ROUNDS, 4) X(IDNN_RATE_MARGIN, 3)                      \
    X(MAX_GPNN_STEPS, 2000)
#define NA_ENUM(name, value) NA_##name = value,
enum { NA_CONSTANTS(NA_ENUM) NA_CONSTANTS_END };
#define NA_ENUM_TEXT(name, value) #name "=" #value " "

#define NA_CONTACT 1e-9     /* [m] below this |OC| a pair has no direction */
#define NA_MIN_SEGMENT 1e-9 /* [m] shortest link segment */
#define NA_SELF_MIN_ROW 1e-9 /* [m/s per rad/s] smallest |n^T (J_a - J_b)| of a self row */

/* [s] a monotonic clock (the per-stage timings). */
static double now(void);

/* fmax and fmin inline, with C's rule for NaN (a NaN argument gives the other one; equal
 * arguments give the second, as glibc's do for +0 and -0): the compiler calls libm's for them
 * (the processor's max and min differ on NaN), a call each in the hottest loops. */
static inline double na_fmax(double a, double b) { return a > b || b != b ? a : b; }
static inline double na_fmin(double a, double b) { return a < b || b != b ? a : b; }

static inline double na_clip(double x, double lo, double hi) {
    return x < lo ? lo : (x > hi ? hi : x);
}

/* The control period dt's Euler steps of a network (GPNN or IDNN) whose stable step is
 * h_over_eps in units of its time scale eps: ceil(dt / (h_over_eps eps)), each of dt / steps /
 * eps (*cstep); at most cap, each then the stable step, covering less network time than the
 * period (a time scale that small is the caller's).  The count is compared before its cast,
 * so never cast from infinity. */
static inline long long na_period_steps(double dt, double h_over_eps, double eps, long long cap,
                                        double *cstep) {
    double want = ceil(dt / (h_over_eps * eps) - 1e-9);
    if (!(want <= (double)cap)) {
        *cstep = h_over_eps;
        return cap;
    }
    long long n = (long long)want;
    *cstep = n ? dt / (double)n / eps : 0.0;
    return n;
}

/* A field table's structure members, and its text for Python (name:kind, kind p, i or d). */
#define NA_PTR(type, name) type *name;
#define NA_INT(name) long long name;
#define NA_DBL(name) double name;
#define NA_PTR_NAME(type, name) #name ":p "
#define NA_INT_NAME(name) #name ":i "
#define NA_DBL_NAME(name) #name ":d "
/* Its pointers' element types (name=type;), for the checks of what Python points them at. */
#define NA_PTR_TYPE(type, name) #name "=" #type ";"
#define NA_NO_TYPE(name)

#endif /* NA_BASE_H */
