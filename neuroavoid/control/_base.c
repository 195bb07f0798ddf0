/* The constants and the clock of _base.h. */
#include "_base.h"

NA_EXPORT const char *na_constants(void) { return NA_CONSTANTS(NA_ENUM_TEXT); }

NA_EXPORT double na_contact_distance(void) { return NA_CONTACT; }

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
