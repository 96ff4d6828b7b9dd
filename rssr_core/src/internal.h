/* Helpers shared by the core's translation units; not part of the public interface. */
#ifndef RSSR_INTERNAL_H
#define RSSR_INTERNAL_H

#include <float.h>
#include <math.h>
#include <stddef.h>

#include "rssr.h"

#define RSSR_PI 3.14159265358979323846
#define RSSR_TWO_PI 6.28318530717958647692

/* Orthonormality tolerance of rssr_transform_check (max element of R^T R - I). */
#define RSSR_ORTHONORMAL_TOLERANCE 1e-9

/* Not isfinite(): mingw-w64's macro converts to float, which -Wconversion rejects (the FMUs'
 * Windows binaries are built from these sources). */
static inline int rssr_is_finite(double value) { return fabs(value) <= DBL_MAX; }

/* Not isnan(), for the same reason. */
static inline int rssr_is_nan(double value) { return value != value; }

static inline int rssr_all_finite(size_t n, const double values[]) {
    for (size_t i = 0; i < n; ++i) {
        if (!rssr_is_finite(values[i])) return 0;
    }
    return 1;
}

/* angle wrapped to (-pi, pi]. */
static inline double rssr_wrap_angle(double angle) {
    double wrapped = remainder(angle, RSSR_TWO_PI);
    return wrapped <= -RSSR_PI ? wrapped + RSSR_TWO_PI : wrapped;
}

/* The next 64 random bits of a generator (xoshiro256**, sensor.c). */
uint64_t rssr_rng_next(rssr_rng *rng);

/* Element (i, j) of the rotation and the translation of a transform. */
static inline double rssr_r(const rssr_transform *t, int i, int j) { return t->m[4 * i + j]; }
static inline double rssr_t(const rssr_transform *t, int i) { return t->m[4 * i + 3]; }

/* The geometry's sphere centres in their joint frames, and S1 in {1} for theta1. */
static inline void rssr_sphere1(const rssr_geometry *g, double c1, double s1, double s[3]) {
    s[0] = g->l1 * c1;
    s[1] = g->l1 * s1;
    s[2] = g->offset1;
}

/* S2 in {1} for theta2 = atan2(s2, c2). */
static inline void rssr_sphere2(const rssr_geometry *g, const rssr_transform *t, double c2,
                                double s2, double s[3]) {
    const double p[3] = {g->l2 * c2, g->l2 * s2, g->offset2};
    for (int i = 0; i < 3; ++i) {
        s[i] = rssr_t(t, i) + rssr_r(t, i, 0) * p[0] + rssr_r(t, i, 1) * p[1] +
               rssr_r(t, i, 2) * p[2];
    }
}

#endif
