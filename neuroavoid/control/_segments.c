/* ======================================================================================
 * Link segments: their frame (start, unit direction, length), segment-segment distances and
 * closest points in closed form (exact pairs' bounds, self pairs).
 * ====================================================================================== */
#include "_segments.h"

/* The segment's start, unit direction and length; returns ERR_OK, ERR_NONFINITE, ERR_SEGMENT. */
static int segment_frame(const double *p1, const double *p2, double *u, double *len) {
    for (int j = 0; j < 3; j++) u[j] = p2[j] - p1[j];
    *len = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    if (!isfinite(*len) || !isfinite(p1[0] + p1[1] + p1[2])) return NA_ERR_NONFINITE;
    if (*len < NA_MIN_SEGMENT) return NA_ERR_SEGMENT;
    for (int j = 0; j < 3; j++) u[j] /= *len;
    return NA_ERR_OK;
}

/* A point piece (a sphere link): its frame is the point, any unit direction (z) and length 0,
 * so that s in [0, 0] and the link point is the point itself. */
static int point_frame(const double *p, double *u, double *len) {
    if (!isfinite(p[0] + p[1] + p[2])) return NA_ERR_NONFINITE;
    u[0] = 0.0, u[1] = 0.0, u[2] = 1.0, *len = 0.0;
    return NA_ERR_OK;
}

/* Squared distance from x to the segment q + t d, t in [0, 1] (d may be zero). */
static double point_segment_sq(const double *x, const double *q, const double *d) {
    double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2], e[3];
    double xq[3] = {x[0] - q[0], x[1] - q[1], x[2] - q[2]};
    double t = dd > 0.0 ? na_clip((xq[0] * d[0] + xq[1] * d[1] + xq[2] * d[2]) / dd, 0.0, 1.0)
                        : 0.0;
    for (int j = 0; j < 3; j++) e[j] = xq[j] - t * d[j];
    return e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
}

/* Distance between the segments p1 + s d1 and p2 + t d2 (s, t in [0, 1]; either may be zero), in
 * closed form: the stationary pair of the two lines clamped to the segments (Ericson, Real-Time
 * Collision Detection 5.1.9), and the four end-to-segment distances; the smallest.  Each
 * candidate is the distance of a pair of points of the two segments, and the true closest pair
 * is among them (it is either interior to both, the lines' stationary pair, or has an end of
 * one segment), so the minimum is the segment distance up to rounding. */
static double segment_segment(const double *p1, const double *d1, const double *p2,
                              const double *d2) {
    double r[3] = {p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]};
    double a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2];
    double e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2];
    double f = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2];
    double c = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2];
    double b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2];
    double s = 0.0, t = 0.0, best, q1[3], q2[3];
    if (e <= 0.0) {
        s = a > 0.0 ? na_clip(-c / a, 0.0, 1.0) : 0.0;
    } else {
        double denom = a * e - b * b;
        s = denom > 0.0 ? na_clip((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
        t = (b * s + f) / e;
        if (t < 0.0) t = 0.0, s = a > 0.0 ? na_clip(-c / a, 0.0, 1.0) : 0.0;
        else if (t > 1.0) t = 1.0, s = a > 0.0 ? na_clip((b - c) / a, 0.0, 1.0) : 0.0;
    }
    double g[3];
    for (int j = 0; j < 3; j++) g[j] = r[j] + s * d1[j] - t * d2[j];
    best = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
    for (int j = 0; j < 3; j++) q1[j] = p1[j] + d1[j], q2[j] = p2[j] + d2[j];
    best = na_fmin(best, point_segment_sq(p1, p2, d2));
    best = na_fmin(best, point_segment_sq(q1, p2, d2));
    best = na_fmin(best, point_segment_sq(p2, p1, d1));
    best = na_fmin(best, point_segment_sq(q2, p1, d1));
    return sqrt(best);
}

/* Closest points of the segments p1 + s d1 and p2 + t d2 (s, t in [0, 1]; either may be a
 * point): the candidates of segment_segment (the lines' stationary pair clamped, the four
 * end-to-segment pairs), the closest of them; *s, *t out.  Returns the squared distance. */
static double segment_closest(const double *p1, const double *d1, const double *p2,
                              const double *d2, double *s_out, double *t_out) {
    double r[3] = {p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]};
    double a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2];
    double e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2];
    double f = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2];
    double cs[5], ct[5];
    int k = 0;
    if (a > 0.0 && e > 0.0) {
        double c = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2];
        double b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2];
        double denom = a * e - b * b;
        double s = denom > 0.0 ? na_clip((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
        double t = (b * s + f) / e;
        if (t < 0.0) t = 0.0, s = na_clip(-c / a, 0.0, 1.0);
        else if (t > 1.0) t = 1.0, s = na_clip((b - c) / a, 0.0, 1.0);
        cs[k] = s, ct[k++] = t;
    }
    double q1[3] = {p1[0] + d1[0], p1[1] + d1[1], p1[2] + d1[2]};
    double q2[3] = {p2[0] + d2[0], p2[1] + d2[1], p2[2] + d2[2]};
    const double *ends[4] = {p1, q1, p2, q2};
    for (int i = 0; i < 4; i++) { /* an end of one segment against the other */
        const double *x = ends[i], *q = i < 2 ? p2 : p1, *d = i < 2 ? d2 : d1;
        double dd = i < 2 ? e : a, u = 0.0;
        if (dd > 0.0)
            u = na_clip(((x[0] - q[0]) * d[0] + (x[1] - q[1]) * d[1] + (x[2] - q[2]) * d[2]) / dd,
                        0.0, 1.0);
        cs[k] = i < 2 ? (double)i : u, ct[k++] = i < 2 ? u : (double)(i - 2);
    }
    double best = INFINITY;
    for (int i = 0; i < k; i++) {
        double g = 0.0;
        for (int j = 0; j < 3; j++) {
            double x = r[j] + cs[i] * d1[j] - ct[i] * d2[j];
            g += x * x;
        }
        if (g < best) best = g, *s_out = cs[i], *t_out = ct[i];
    }
    return best;
}
