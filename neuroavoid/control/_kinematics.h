/* The arm's points and Jacobians, the obstacles' frames (_kinematics.c). */
#ifndef NA_KINEMATICS_H
#define NA_KINEMATICS_H

#include "_ctrl.h"

static int world_halfspaces(const double *R, const double *pos, const double *A_local,
                            const double *e_local, long long n, double *A_world,
                            double *e_world);
NA_INLINE double world_halfspace(const double *R, const double *pos, const double *a,
                                 double e, double *aw);
static void body_point(const na_ctrl *c, long long body, const double *off, double *out);
static void point_jacobian(const na_ctrl *c, const unsigned char *mask, const double *pt,
                           double *out, int rot);
static int obstacles_tick(na_ctrl *c);

#endif /* NA_KINEMATICS_H */
