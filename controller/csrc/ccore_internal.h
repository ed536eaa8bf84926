/*
 * ccore_internal.h -- helpers shared by the translation units of libccore; not exported
 * (hidden visibility), not part of the interface.
 */
#ifndef CCORE_INTERNAL_H
#define CCORE_INTERNAL_H

#include "ccore.h"

/* A compile-time check of the layout: a negative array size if `cond` is false. */
#define CC_CHECK(name, cond) typedef char cc_check_##name[(cond) ? 1 : -1]

/* Exact step of tau x' + x = u over one step with u held: k = exp(-h / tau) (eq. 19-21). */
static inline double cc_lowpass(double x, double u, double k) { return k * x + (1.0 - k) * u; }

#endif /* CCORE_INTERNAL_H */
