/* Log categories of the project's FMI 2.0 binaries, shared by the native builds (fmu2.c)
 * and the PythonFMU builds' front (pyshim.c), so that both filter messages alike:
 * one category per non-OK status, and "logAll". */
#ifndef FLEXPM_FMU_LOG_H
#define FLEXPM_FMU_LOG_H

#include <stddef.h>
#include <string.h>

#include "fmi2Functions.h"

static const char *const LOG_CATEGORIES[] = {
    "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"};
#define N_LOG_CATEGORIES 5
#define LOG_ALL_BIT (1u << 4)
#define LOG_EVERY_CATEGORY ((1u << N_LOG_CATEGORIES) - 1u)

/* the category index of a status, -1 for fmi2OK / fmi2Pending */
static int category_of(fmi2Status status) {
    switch (status) {
    case fmi2Warning: return 0;
    case fmi2Discard: return 1;
    case fmi2Error: return 2;
    case fmi2Fatal: return 3;
    default: return -1;
    }
}

/* is a message of `status` wanted under the category mask? */
static int log_wanted(unsigned mask, fmi2Status status) {
    int cat = category_of(status);
    return (mask & LOG_ALL_BIT) || (cat >= 0 && (mask & (1u << cat)));
}

/* the category name a message of `status` is logged under */
static const char *category_name(fmi2Status status) {
    int cat = category_of(status);
    return cat >= 0 ? LOG_CATEGORIES[cat] : "logAll";
}

/* fmi2SetDebugLogging's categories as a mask (none given: all); the index of the first
 * unknown category, or -1 */
static int log_mask(size_t n, const fmi2String categories[], unsigned *mask) {
    size_t i;
    int k;
    *mask = n == 0 ? LOG_EVERY_CATEGORY : 0u;
    for (i = 0; i < n; i++) {
        for (k = 0; k < N_LOG_CATEGORIES; k++)
            if (categories[i] && strcmp(categories[i], LOG_CATEGORIES[k]) == 0) break;
        if (k == N_LOG_CATEGORIES) return (int)i;
        *mask |= 1u << k;
    }
    return -1;
}

#endif
