/* The IDNN (11) on problem (8), its exact check, and the tick's IDNN stage (_idnn.c). */
#ifndef NA_IDNN_H
#define NA_IDNN_H

#include "_ctrl.h"

#include "_qp.h" /* the exact dense QP (Goldfarb-Idnani): the check of every tick */

/* Problem (8): L (p x n), b (p), J (m x n), rdot (m), box [lo, hi] (n). */
typedef struct {
    const double *L, *b, *J, *rdot, *lo, *hi;
    ptrdiff_t p, m, n;
} na_qp;

/* The exact solution of (8) that checks every tick, and what the check found. */
typedef struct {
    double *work;                            /* na_exact_work_size(n, m, p) doubles */
    double *v_star, *y_eq, *y_in, *y_box;    /* (8)'s solution and multipliers: n, m, p, n */
    double *farkas;                          /* m + p + 2n: the certificate when infeasible */
    double error;  /* |v_network - v*|_inf [rad/s] (NAN: (8) has no solution) */
    double margin; /* the certificate's margin (NAN unless certified infeasible) */
    int iterations;
    double fallback_kkt; /* infeasible ticks: the KKT residual of the fallback's task stage */
} na_exact;

NA_EXPORT long long na_exact_work_size(long long n, long long m, long long p);
static void idnn_output(const double *r, const double *s, const double *L, const double *J,
                        const double *lo, const double *hi, ptrdiff_t p, ptrdiff_t m, ptrdiff_t n,
                        double *v);
static void idnn_steps(double *r, double *s, const double *L, const double *b, const double *J,
                       const double *rd, const double *lo, const double *hi, double c,
                       ptrdiff_t p, ptrdiff_t m, ptrdiff_t n, ptrdiff_t n_steps, double *v,
                       double *dr, double *ds);
static double kkt_residual(const na_qp *q, const double *rho, const double *v);
/* The network's rounds past its period (qp_tick's max_steps): scratch, the step, the round's
 * steps, the most in all, those done, and the KKT residual to update. */
typedef struct {
    double *dr, *ds, cstep;
    long long chunk, max_steps, done;
    double *residual;
} na_more;
static int qp_tick(const na_qp *q, double *rho, double *sigma, double dt, double eps, double tol,
                   long long max_steps, double *v, double *dr, double *ds, double *residual,
                   na_exact *x, long long *steps);
/* The tick's IDNN stage on the context's rows: c->v, c->status; returns an error code. */
static int idnn_tick(na_ctrl *c);

#endif /* NA_IDNN_H */
