/* The tick's distance stage: every (link, obstacle) pair's network, and the self pairs'
 * closest points (_pairs.c). */
#ifndef NA_PAIRS_H
#define NA_PAIRS_H

#include "_ctrl.h"

static int gpnn_tick(na_ctrl *c);
static void self_points_tick(na_ctrl *c, int first); /* _self.c */

#endif /* NA_PAIRS_H */
