/* Log categories of the project's binaries, shared by the native builds (fmu2.c, fmu3.c)
 * and the PythonFMU builds' front (pyshim.c), so that all filter messages alike:
 * one category per non-OK status, and "logAll". A status is FMI 2.0's or FMI 3.0's
 * number (Warning 1, Discard 2, Error 3, Fatal 4: the same in both). */
#ifndef FLEXPM_FMU_LOG_H
#define FLEXPM_FMU_LOG_H

#include <stddef.h>
#include <string.h>

static const char *const LOG_CATEGORIES[] = {
    "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"};
#define N_LOG_CATEGORIES 5
#define LOG_ALL_BIT (1u << 4)
#define LOG_EVERY_CATEGORY ((1u << N_LOG_CATEGORIES) - 1u)

/* the category index of a status, -1 for OK (and FMI 2.0's Pending) */
static int category_of(int status) {
    switch (status) {
    case 1: return 0;  /* Warning */
    case 2: return 1;  /* Discard */
    case 3: return 2;  /* Error */
    case 4: return 3;  /* Fatal */
    default: return -1;
    }
}

/* is a message of `status` wanted under the category mask? */
static int log_wanted(unsigned mask, int status) {
    int cat = category_of(status);
    return (mask & LOG_ALL_BIT) || (cat >= 0 && (mask & (1u << cat)));
}

/* the category name a message of `status` is logged under */
static const char *category_name(int status) {
    int cat = category_of(status);
    return cat >= 0 ? LOG_CATEGORIES[cat] : "logAll";
}

/* fmi2SetDebugLogging's (fmi3SetDebugLogging's) categories as a mask (none given: all); the index of the first
 * unknown category, or -1 */
static int log_mask(size_t n, const char *const categories[], unsigned *mask) {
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
