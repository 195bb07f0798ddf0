/* Smoothing (5), escape rows (6)-(7) and the velocity box of problem (8) (_rows.c). */
#ifndef NA_ROWS_H
#define NA_ROWS_H

#include "_ctrl.h"

static double smooth_s(double d, double d1, double d2);
static int escape_row(const double *O, const double *C, double dist_used, const double *Jc,
                      ptrdiff_t n, int method, int reading, int normalise, double d1, double d2,
                      double hard_threshold, double hard_speed, double radius,
                      const double *ref, const double *vo, double *row, double *b_out);
static void velocity_box(ptrdiff_t n, const double *q, const double *vel_limits,
                         const double *q_range, const unsigned char *q_limited, int joint_limits,
                         double k, double a, double *lo, double *hi);
/* The tick's rows (obstacle pairs, then self pairs) into c->L, c->b, c->row_pair; their number. */
static long long rows_tick(na_ctrl *c);
static void point_velocities(na_ctrl *c);

#endif /* NA_ROWS_H */
