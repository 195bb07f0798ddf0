/* Closed-form geometry of link segments (_segments.c). */
#ifndef NA_SEGMENTS_H
#define NA_SEGMENTS_H

#include "_base.h"

/* The segment's start, unit direction and length; returns ERR_OK, ERR_NONFINITE, ERR_SEGMENT. */
static int segment_frame(const double *p1, const double *p2, double *u, double *len);
/* A point piece (sphere link): u = z, length 0. */
static int point_frame(const double *p, double *u, double *len);
/* Distance between the segments p1 + s d1 and p2 + t d2 (s, t in [0, 1]; either may be zero). */
static double segment_segment(const double *p1, const double *d1, const double *p2,
                              const double *d2);
/* Closest points of two segments (either may be a point): *s, *t out; the squared distance. */
static double segment_closest(const double *p1, const double *d1, const double *p2,
                              const double *d2, double *s_out, double *t_out);

#endif /* NA_SEGMENTS_H */
