/* Sensor model: sweeps over the admissible ranges, encoder quantization with step-centre
 * reconstruction, and Gaussian noise from a caller-owned xoshiro256** generator. */
#include "joint_equation.h"

/* Largest sample count of a sweep and largest encoder resolution (both keep every index and
 * count exact in a double). */
#define RSSR_SWEEP_MAX_COUNT 281474976710656.0 /* 2^48 */
#define RSSR_MAX_STEPS ((int64_t)1 << 48)

/* The validated layout of a sweep: driven angles start + k * step for k < per_pass. */
typedef struct sweep_plan {
    double start;
    double step;
    size_t per_pass;
    int passes;
} sweep_plan;

static rssr_status plan_sweep(const rssr_geometry *geometry, const rssr_transform *pose,
                              const rssr_sweep *sweep, sweep_plan *plan) {
    if (!geometry || !pose || !sweep) return RSSR_ERR_NULL_POINTER;
    rssr_status status = rssr_geometry_check(geometry);
    if (status == RSSR_OK) status = rssr_transform_check(pose);
    if (status != RSSR_OK) return status;
    if (!rssr_is_finite(sweep->margin) || !rssr_is_finite(sweep->speed) ||
        !rssr_is_finite(sweep->sample_rate))
        return RSSR_ERR_NOT_FINITE;
    if ((sweep->joint != 1 && sweep->joint != 2) || sweep->interval < 0 ||
        (sweep->branch != RSSR_BRANCH_0 && sweep->branch != RSSR_BRANCH_1 &&
         sweep->branch != RSSR_BRANCH_LOOP) ||
        !(sweep->margin >= 0.0) || !(sweep->speed > 0.0) || !(sweep->sample_rate > 0.0))
        return RSSR_ERR_INVALID_ARGUMENT;

    rssr_mobility mobility;
    status = rssr_mobility_analyze(geometry, pose, &mobility);
    if (status != RSSR_OK) return status;
    if (mobility.kind == RSSR_MOBILITY_DEGENERATE) return RSSR_ERR_DEGENERATE;
    const int full = sweep->joint == 1 ? mobility.full1 : mobility.full2;
    const int n_intervals = sweep->joint == 1 ? mobility.n_intervals1 : mobility.n_intervals2;
    if (mobility.kind == RSSR_MOBILITY_NOT_ASSEMBLABLE || sweep->interval >= n_intervals)
        return RSSR_ERR_NOT_ASSEMBLABLE;
    const rssr_interval interval =
        sweep->joint == 1 ? mobility.theta1[sweep->interval] : mobility.theta2[sweep->interval];

    plan->step = sweep->speed / sweep->sample_rate;
    plan->passes = sweep->branch == RSSR_BRANCH_LOOP ? 2 : 1;
    double per_pass;
    if (full) {
        plan->start = interval.lo;
        per_pass = ceil(RSSR_TWO_PI / plan->step);
        if (per_pass >= 1.0 && (per_pass - 1.0) * plan->step >= RSSR_TWO_PI) per_pass -= 1.0;
    } else {
        const double width = interval.hi - interval.lo - 2.0 * sweep->margin;
        if (width < 0.0) return RSSR_ERR_INVALID_ARGUMENT;
        plan->start = interval.lo + sweep->margin;
        per_pass = floor(width / plan->step) + 1.0;
    }
    if (!(per_pass >= 1.0) || per_pass * plan->passes > RSSR_SWEEP_MAX_COUNT)
        return RSSR_ERR_INVALID_ARGUMENT;
    plan->per_pass = (size_t)per_pass;
    return RSSR_OK;
}

rssr_status rssr_sweep_count(const rssr_geometry *geometry, const rssr_transform *pose,
                             const rssr_sweep *sweep, size_t *count) {
    if (!count) return RSSR_ERR_NULL_POINTER;
    sweep_plan plan;
    const rssr_status status = plan_sweep(geometry, pose, sweep, &plan);
    if (status != RSSR_OK) return status;
    *count = plan.per_pass * (size_t)plan.passes;
    return RSSR_OK;
}

rssr_status rssr_sweep_generate(const rssr_geometry *geometry, const rssr_transform *pose,
                                const rssr_sweep *sweep, size_t capacity, double theta1[],
                                double theta2[], size_t *count) {
    if (!count || !theta1 || !theta2) return RSSR_ERR_NULL_POINTER;
    sweep_plan plan;
    const rssr_status status = plan_sweep(geometry, pose, sweep, &plan);
    if (status != RSSR_OK) return status;
    const size_t total = plan.per_pass * (size_t)plan.passes;
    if (capacity < total) return RSSR_ERR_BUFFER_TOO_SMALL;

    rssr_joint_equation equation;
    rssr_joint_equation_build(geometry, pose, sweep->joint, &equation);
    const double tolerance = rssr_joint_equation_tolerance(&equation);
    double *driven = sweep->joint == 1 ? theta1 : theta2;
    double *other = sweep->joint == 1 ? theta2 : theta1;
    for (size_t i = 0; i < total; ++i) {
        const int pass = i < plan.per_pass ? 0 : 1;
        const size_t k = pass == 0 ? i : 2 * plan.per_pass - 1 - i; /* back down on pass 1 */
        const double u = plan.start + (double)k * plan.step;
        const int branch = sweep->branch == RSSR_BRANCH_LOOP ? pass : (int)sweep->branch;
        double abc[3], plus, minus;
        rssr_joint_equation_at(&equation, cos(u), sin(u), abc);
        /* u lies in the admissible interval by construction: a radicand below zero there is
         * rounding at a limit, so the double root is the answer (clamp) */
        const rssr_solution_kind kind =
            rssr_trig_solve(abc[0], abc[1], abc[2], tolerance, 1, &plus, &minus);
        if (kind == RSSR_SOLUTION_DEGENERATE) return RSSR_ERR_DEGENERATE;
        driven[i] = rssr_wrap_angle(u);
        other[i] = branch == 0 ? plus : minus;
    }
    *count = total;
    return RSSR_OK;
}

static rssr_status check_encoder(const rssr_geometry *geometry, int joint, int64_t n_step,
                                 size_t n, const void *in, const void *out) {
    if (!geometry) return RSSR_ERR_NULL_POINTER;
    if (n > 0 && (!in || !out)) return RSSR_ERR_NULL_POINTER;
    const rssr_status status = rssr_geometry_check(geometry);
    if (status != RSSR_OK) return status;
    if ((joint != 1 && joint != 2) || n_step < 2 || n_step > RSSR_MAX_STEPS)
        return RSSR_ERR_INVALID_ARGUMENT;
    return RSSR_OK;
}

rssr_status rssr_sensor_encode(const rssr_geometry *geometry, int joint, int64_t n_step,
                               size_t n, const double theta[], int64_t counts[]) {
    const rssr_status status = check_encoder(geometry, joint, n_step, n, theta, counts);
    if (status != RSSR_OK) return status;
    if (!rssr_all_finite(n, theta)) return RSSR_ERR_NOT_FINITE;
    const double direction = joint == 1 ? geometry->direction1 : geometry->direction2;
    const double zero = joint == 1 ? geometry->zero1 : geometry->zero2;
    const double steps = (double)n_step;
    for (size_t i = 0; i < n; ++i) {
        /* each term reduced exactly by fmod first (identical below 2 pi): a huge finite angle
         * or zero would otherwise overflow the product below to inf and fmod to NaN */
        const double reading = fmod(direction * theta[i], RSSR_TWO_PI) + fmod(zero, RSSR_TWO_PI);
        /* position in steps, reduced exactly to (-n_step, n_step) and then to [0, n_step) */
        double position = fmod(reading / RSSR_TWO_PI * steps, steps);
        if (position < 0.0) position += steps;
        double step = floor(position);
        /* a tiny negative position rounds to n_step when shifted: it is in the last step */
        if (step >= steps) step = steps - 1.0;
        counts[i] = (int64_t)step;
    }
    return RSSR_OK;
}

rssr_status rssr_sensor_decode(const rssr_geometry *geometry, int joint, int64_t n_step,
                               size_t n, const int64_t counts[], double theta[]) {
    const rssr_status status = check_encoder(geometry, joint, n_step, n, counts, theta);
    if (status != RSSR_OK) return status;
    for (size_t i = 0; i < n; ++i)
        if (counts[i] < 0 || counts[i] >= n_step) return RSSR_ERR_INVALID_ARGUMENT;
    const double direction = joint == 1 ? geometry->direction1 : geometry->direction2;
    const double zero = joint == 1 ? geometry->zero1 : geometry->zero2;
    for (size_t i = 0; i < n; ++i) {
        const double reading = ((double)counts[i] + 0.5) / (double)n_step * RSSR_TWO_PI;
        theta[i] = rssr_wrap_angle(direction * (reading - zero));
    }
    return RSSR_OK;
}

rssr_status rssr_sensor_sigma(int64_t n_step, double *sigma) {
    if (!sigma) return RSSR_ERR_NULL_POINTER;
    if (n_step < 2 || n_step > RSSR_MAX_STEPS) return RSSR_ERR_INVALID_ARGUMENT;
    *sigma = RSSR_TWO_PI / ((double)n_step * sqrt(12.0));
    return RSSR_OK;
}

static uint64_t splitmix64(uint64_t *state) {
    uint64_t z = (*state += 0x9e3779b97f4a7c15u);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
    return z ^ (z >> 31);
}

rssr_status rssr_rng_seed(uint64_t seed, rssr_rng *rng) {
    if (!rng) return RSSR_ERR_NULL_POINTER;
    /* SplitMix64 never yields four zero words in a row, the one invalid xoshiro state */
    for (int i = 0; i < 4; ++i) rng->s[i] = splitmix64(&seed);
    return RSSR_OK;
}

static uint64_t rotate_left(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

/* xoshiro256** (Blackman and Vigna, 2018). */
uint64_t rssr_rng_next(rssr_rng *rng) {
    uint64_t *s = rng->s;
    const uint64_t result = rotate_left(s[1] * 5u, 7) * 9u;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotate_left(s[3], 45);
    return result;
}

rssr_status rssr_sensor_add_noise(double sigma, size_t n, const double in[], rssr_rng *rng,
                                  double out[]) {
    if (!rng) return RSSR_ERR_NULL_POINTER;
    if (n > 0 && (!in || !out)) return RSSR_ERR_NULL_POINTER;
    if (!rssr_is_finite(sigma)) return RSSR_ERR_NOT_FINITE;
    if (!(sigma >= 0.0)) return RSSR_ERR_INVALID_ARGUMENT;
    if (!rssr_all_finite(n, in)) return RSSR_ERR_NOT_FINITE;
    for (size_t i = 0; i < n; i += 2) {
        /* u1 in (0, 1] keeps the logarithm finite; u2 in [0, 1) */
        const double u1 = ((double)(rssr_rng_next(rng) >> 11) + 1.0) * 0x1.0p-53;
        const double u2 = (double)(rssr_rng_next(rng) >> 11) * 0x1.0p-53;
        const double radius = sqrt(-2.0 * log(u1));
        out[i] = in[i] + sigma * radius * cos(RSSR_TWO_PI * u2);
        if (i + 1 < n) out[i + 1] = in[i + 1] + sigma * radius * sin(RSSR_TWO_PI * u2);
    }
    return RSSR_OK;
}
