/* Fuzz target: the pose estimators rssr_estimate_solve and rssr_moments_* (streaming).
 * Input: flags, geometry, transform, a sweep choice, noise, options, then angles
 * (fuzz_input.h).
 *   physical mode: the samples are a true sweep of the linkage at the pose (up to 256
 *     samples, optional noise, and with flag bit 3 a few samples replaced by input angles as
 *     outliers); raw mode: the samples are the input's raw doubles, options fields raw too.
 * Checked: a known status; no write past n in rejected[]; a too-small workspace is refused; on
 * RSSR_OK the pose and its mirror are rigid, the parameters match the pose, the figures are
 * finite and n_used + n_rejected = n; physical mode without noise or outliers: the estimate
 * closes the linkage at every sample (residual RMS at rounding level) whenever it succeeds, and
 * LINEAR lands in the basin of the true pose or its mirror; the moment form runs on the same
 * samples. */
#include "fuzz_input.h"

#define MAX_SAMPLES 256

static double pose_distance(const rssr_transform *a, const rssr_transform *b) {
    double error[6];
    if (rssr_pose_error_body(a, b, error) != RSSR_OK) return INFINITY;
    double worst = 0.0;
    for (int k = 0; k < 6; ++k) worst = fmax(worst, fabs(error[k]));
    return worst;
}

static void check_report(const rssr_estimate_report *r, size_t n) {
    FUZZ_REQUIRE(rssr_transform_check(&r->pose) == RSSR_OK);
    FUZZ_REQUIRE(rssr_transform_check(&r->mirror) == RSSR_OK);
    rssr_transform from_params;
    FUZZ_REQUIRE(rssr_pose_to_transform(&r->params, &from_params) == RSSR_OK);
    FUZZ_REQUIRE(pose_distance(&from_params, &r->pose) <= 1e-9);
    FUZZ_REQUIRE(r->n_used + r->n_rejected == n);
    FUZZ_REQUIRE(isfinite(r->cost) && r->cost >= 0.0);
    FUZZ_REQUIRE(isfinite(r->residual_rms) && isfinite(r->residual_rms_angle));
    FUZZ_REQUIRE(r->uncertainty.rank >= 0 && r->uncertainty.rank <= 6);
    FUZZ_REQUIRE(!(r->uncertainty.sigma_tra < 0.0) && !(r->uncertainty.sigma_rot < 0.0));
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    fuzz_input in = fuzz_begin(data, size);
    rssr_geometry g;
    rssr_transform t;
    fuzz_linkage(&in, &g, &t);

    rssr_estimate_options options;
    FUZZ_REQUIRE(rssr_estimate_options_default(&options) == RSSR_OK);
    options.method = (rssr_method)fuzz_choice(&in, in.raw ? 6 : 4);
    options.solver = (rssr_solver)fuzz_choice(&in, 2);
    options.start = (rssr_start)fuzz_choice(&in, 2);
    options.robust = (int)fuzz_choice(&in, 2);
    options.guess = t;
    const double sigma_noise = fuzz_double(&in, 0.0, 1e-3) * (double)fuzz_choice(&in, 2);
    options.sigma_theta = fuzz_double(&in, 0.0, 1e-3);
    if (in.raw) {
        /* -16..1007: negative and zero limits are errors to report, large ones only slow */
        options.max_iterations = (int)(fuzz_bits(&in) % 1024) - 16;
        options.cost_tolerance = fuzz_double(&in, 0.0, 0.0);
        options.condition_limit = fuzz_double(&in, 0.0, 0.0);
        options.reject_threshold = fuzz_double(&in, 0.0, 0.0);
    }

    static double theta1[MAX_SAMPLES], theta2[MAX_SAMPLES];
    size_t n = 0;
    int exact = 0;
    if (in.raw) {
        while (fuzz_more(&in) && n < MAX_SAMPLES) {
            theta1[n] = fuzz_double(&in, 0.0, 0.0);
            theta2[n] = fuzz_double(&in, 0.0, 0.0);
            ++n;
        }
    } else {
        rssr_sweep sweep = {1 + (int)fuzz_choice(&in, 2), (int)fuzz_choice(&in, 2),
                            (rssr_branch_choice)fuzz_choice(&in, 3), 0.01, 1.0, 1.0};
        const size_t wanted = 9 + fuzz_choice(&in, 248);
        size_t count = 0;
        if (rssr_sweep_count(&g, &t, &sweep, &count) != RSSR_OK) return 0;
        /* the sample rate that gives about `wanted` samples over the sweep */
        sweep.sample_rate = (double)wanted / (double)count;
        if (rssr_sweep_count(&g, &t, &sweep, &count) != RSSR_OK || count > MAX_SAMPLES) return 0;
        FUZZ_REQUIRE(rssr_sweep_generate(&g, &t, &sweep, MAX_SAMPLES, theta1, theta2, &n) ==
                     RSSR_OK);
        rssr_rng rng;
        FUZZ_REQUIRE(rssr_rng_seed(fuzz_bits(&in), &rng) == RSSR_OK);
        FUZZ_REQUIRE(rssr_sensor_add_noise(sigma_noise, n, theta1, &rng, theta1) == RSSR_OK);
        FUZZ_REQUIRE(rssr_sensor_add_noise(sigma_noise, n, theta2, &rng, theta2) == RSSR_OK);
        exact = sigma_noise == 0.0;
        if (in.flags & 8u) { /* outliers at input-chosen places */
            for (int k = 0; k < 3 && n > 0; ++k) {
                const size_t at = fuzz_choice(&in, 256) % n;
                theta1[at] = fuzz_double(&in, -FUZZ_PI, FUZZ_PI);
                theta2[at] = fuzz_double(&in, -FUZZ_PI, FUZZ_PI);
            }
            exact = 0;
        }
    }

    size_t workspace_size = 0;
    FUZZ_REQUIRE(rssr_estimate_workspace_size(n, &workspace_size) == RSSR_OK);
    static double workspace[4 * MAX_SAMPLES + 16];
    FUZZ_REQUIRE(workspace_size <= sizeof workspace / sizeof workspace[0]);
    static uint8_t rejected[MAX_SAMPLES + 1];
    rejected[n] = 0xA5;
    rssr_estimate_report report;
    if (n > 0) {
        rssr_status small = rssr_estimate_solve(&g, n, theta1, theta2, &options, workspace,
                                                workspace_size - 1, rejected, &report);
        FUZZ_REQUIRE(fuzz_status_known(small));
        /* what the arguments themselves are refused for comes first (raw mode: a guess that
         * is not a rigid transform is RSSR_ERR_NOT_ORTHONORMAL) */
        if (small != RSSR_ERR_NULL_POINTER && small != RSSR_ERR_INVALID_GEOMETRY &&
            small != RSSR_ERR_INVALID_ARGUMENT && small != RSSR_ERR_NOT_FINITE &&
            small != RSSR_ERR_NOT_ORTHONORMAL && small != RSSR_ERR_INSUFFICIENT_DATA)
            FUZZ_REQUIRE(small == RSSR_ERR_BUFFER_TOO_SMALL);
    }
    const int use_workspace = (in.flags >> 4) & 1u;
    rssr_status status = rssr_estimate_solve(&g, n, theta1, theta2, &options,
                                             use_workspace ? workspace : NULL,
                                             use_workspace ? workspace_size : 0, rejected, &report);
    FUZZ_REQUIRE(fuzz_status_known(status));
    FUZZ_REQUIRE(rejected[n] == 0xA5);
    /* valid physical input: only the data-dependent outcomes */
    if (!in.raw)
        FUZZ_REQUIRE(status == RSSR_OK || status == RSSR_ERR_SINGULAR ||
                     status == RSSR_ERR_NO_CONVERGENCE || status == RSSR_ERR_INSUFFICIENT_DATA ||
                     status == RSSR_ERR_MIXED_BRANCHES);
    if (status == RSSR_OK) {
        check_report(&report, n);
        if (exact && !options.robust) {
            /* TAUBIN works from the moments, whose objective u^T M u cancels to the extended
             * precision of the sums: exact data stop at ~1e-9 of the scale (with 9 samples at
             * condition 5e4, a pose 1e-5 m off), the raw-sample methods at rounding. LINEAR,
             * the guess-free start returned without iteration, is as precise as the moments'
             * eigenvectors (9 samples at condition 3e4: 2e-5 off) but must lie in the basin of
             * the true pose or its mirror (wrong basins lie 0.2-1 m or rad away). */
            const double scale = fuzz_joint_scale(&g, &t);
            if (options.method == RSSR_METHOD_LINEAR) {
                const double off = fmin(pose_distance(&report.pose, &t),
                                        pose_distance(&report.mirror, &t));
                FUZZ_REQUIRE(off <= 1e-2 * (1.0 + g.l1 + g.l2 + g.l3));
            } else {
                const double floor_ = options.method == RSSR_METHOD_TAUBIN ? 1e-7 : 1e-9;
                FUZZ_REQUIRE(report.residual_rms <= floor_ * scale);
            }
        }
    }

    /* The streaming form: the same samples through the moments. */
    rssr_moments moments, half;
    FUZZ_REQUIRE(fuzz_status_known(rssr_moments_init(&g, &moments)));
    if (rssr_moments_init(&g, &moments) != RSSR_OK) return 0;
    half = moments;
    rssr_status added = rssr_moments_add(n, theta1, theta2, &moments);
    FUZZ_REQUIRE(fuzz_status_known(added));
    if (added != RSSR_OK) return 0;
    FUZZ_REQUIRE(rssr_moments_add(n / 2, theta1, theta2, &half) == RSSR_OK);
    rssr_moments rest;
    FUZZ_REQUIRE(rssr_moments_init(&g, &rest) == RSSR_OK);
    FUZZ_REQUIRE(rssr_moments_add(n - n / 2, theta1 + n / 2, theta2 + n / 2, &rest) == RSSR_OK);
    FUZZ_REQUIRE(rssr_moments_merge(&rest, &half) == RSSR_OK);
    FUZZ_REQUIRE(half.count == moments.count);

    rssr_estimate_options moment_options = options;
    if (moment_options.method == RSSR_METHOD_SAMPSON) moment_options.method = RSSR_METHOD_ALGEBRAIC;
    rssr_estimate_report streamed;
    rssr_status moment_status = rssr_moments_estimate(&moments, &moment_options, &streamed);
    FUZZ_REQUIRE(fuzz_status_known(moment_status));
    if (moment_status == RSSR_OK) {
        FUZZ_REQUIRE(rssr_transform_check(&streamed.pose) == RSSR_OK);
        FUZZ_REQUIRE(isfinite(streamed.cost));
    }
    return 0;
}
