/* Regression tests for the defects the fuzzers of tests/fuzz/ found, one function each, with
 * the input of the crash that found it (matrices printed with 17 digits, so exact). */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "check.h"
#include "rssr.h"

#define PI 3.14159265358979323846

static void transform_from_rows(const double rows[12], rssr_transform *t) {
    memcpy(t->m, rows, 12 * sizeof(double));
    t->m[12] = t->m[13] = t->m[14] = 0.0;
    t->m[15] = 1.0;
}

/* fuzz_joint: lengths and translations near 1e77 m and 1e252 m made c = inf - inf = NaN, and
 * the NaN angle was reported as RSSR_SOLUTION_REAL. Now a clear status everywhere. */
static void test_overflowing_scale(void) {
    rssr_geometry g;
    CHECK_STATUS(rssr_geometry_init(2.3158417933735068e+77, 1e-300, 1e-300, &g), RSSR_OK);
    const rssr_pose far = {9.3728955506674432e+252, 9.3728955506676321e+252,
                           9.3728955506676321e+252, 0.3, 0.2, 0.1};
    rssr_transform t;
    CHECK_STATUS(rssr_pose_to_transform(&far, &t), RSSR_OK);
    double theta1[2] = {0.0, 1.0}, theta2[2];
    uint8_t valid[2];
    CHECK_STATUS(rssr_joint_solve_theta2(&g, &t, 2, theta1, 0, theta2, valid, NULL),
                 RSSR_ERR_INVALID_ARGUMENT);
    CHECK_STATUS(rssr_joint_solve_theta1(&g, &t, 2, theta1, 1, theta2, valid, NULL),
                 RSSR_ERR_INVALID_ARGUMENT);
    rssr_mobility m;
    CHECK_STATUS(rssr_mobility_analyze(&g, &t, &m), RSSR_ERR_INVALID_ARGUMENT);
    const rssr_sweep sweep = {1, 0, RSSR_BRANCH_0, 0.0, 1.0, 100.0};
    size_t count;
    CHECK_STATUS(rssr_sweep_count(&g, &t, &sweep, &count), RSSR_ERR_INVALID_ARGUMENT);
    /* the largest accepted scale still gives finite, closing solutions */
    CHECK_STATUS(rssr_geometry_init(1e70, 1e70, 1e70, &g), RSSR_OK);
    const rssr_pose near = {1e70, 0.0, 0.0, 0.3, 0.2, 0.1};
    CHECK_STATUS(rssr_pose_to_transform(&near, &t), RSSR_OK);
    size_t n_valid = 0;
    CHECK_STATUS(rssr_joint_solve_theta2(&g, &t, 2, theta1, 0, theta2, valid, &n_valid), RSSR_OK);
    for (int i = 0; i < 2; ++i) {
        const int solved = valid[i] == RSSR_SOLUTION_REAL || valid[i] == RSSR_SOLUTION_TANGENT;
        CHECK(solved ? isfinite(theta2[i]) : isnan(theta2[i]));
    }
    CHECK_STATUS(rssr_mobility_analyze(&g, &t, &m), RSSR_OK);
}

/* fuzz_mobility: a radicand of period pi whose two touching zeros lie pi apart gave one root,
 * and the sign of its arc was read at the other touching zero (noise): joint 2, admissible at
 * every angle of this degenerate pose, was reported with no interval, the pose as not
 * assemblable. */
static void test_touching_zeros_pi_apart(void) {
    rssr_geometry g;
    CHECK_STATUS(rssr_geometry_init(2.0, 1.0, 1.0, &g), RSSR_OK);
    const double rows[12] = {
        0.96135264457082159,  -0.24547363123563762, 0.12467473338522769, 0.0,
        0.24740395925452294,  0.96891242171064473,  0.0,                 2.0,
        -0.12079889785040993, 0.030845022658507384, 0.99219766722932901, 0.0};
    rssr_transform t;
    transform_from_rows(rows, &t);
    CHECK_STATUS(rssr_transform_check(&t), RSSR_OK);
    rssr_mobility m;
    CHECK_STATUS(rssr_mobility_analyze(&g, &t, &m), RSSR_OK);
    CHECK(m.kind == RSSR_MOBILITY_DEGENERATE);
    CHECK(m.full2 == 1 && m.n_intervals2 == 1);
    /* every theta2 has a theta1 (the joint solution agrees) */
    for (int k = 0; k < 16; ++k) {
        double theta2 = -PI + 2.0 * PI * k / 16.0, theta1;
        uint8_t valid;
        CHECK_STATUS(rssr_joint_solve_theta1(&g, &t, 1, &theta2, 0, &theta1, &valid, NULL),
                     RSSR_OK);
        CHECK(valid == RSSR_SOLUTION_REAL || valid == RSSR_SOLUTION_TANGENT);
    }
}

/* fuzz_mobility: at a pose that cannot be assembled, one joint was still reported with an
 * interval (here a full turn, from the same pi-periodic radicand; elsewhere a rounding sliver
 * 4e-5 rad wide), although rssr.h promises no intervals for NOT_ASSEMBLABLE. */
static void test_not_assemblable_has_no_intervals(void) {
    rssr_geometry g;
    CHECK_STATUS(rssr_geometry_init(2.0, 1.0, 1.0, &g), RSSR_OK);
    const double rows[12] = {
        -0.0082950896067718865, 0.00013765018101276618, -0.99996558567824889,  0.0,
        -0.81576157634232827,   -0.57834965960811258,   0.0066874355817471698, 0.0,
        -0.57832883557012382,   0.81578897533835804,    0.0049097519791420933, 0.0};
    rssr_transform t;
    transform_from_rows(rows, &t);
    rssr_mobility m;
    CHECK_STATUS(rssr_mobility_analyze(&g, &t, &m), RSSR_OK);
    CHECK(m.kind == RSSR_MOBILITY_NOT_ASSEMBLABLE);
    CHECK(m.n_intervals1 == 0 && m.n_intervals2 == 0 && !m.full1 && !m.full2 && m.n_loops == 0);

    CHECK_STATUS(rssr_geometry_init(2.0, 0.001, 2.0, &g), RSSR_OK);
    const rssr_pose pose = {0.0, 2.0, 2.0, 0.0, 0.0, 0.0};
    CHECK_STATUS(rssr_pose_to_transform(&pose, &t), RSSR_OK);
    CHECK_STATUS(rssr_mobility_analyze(&g, &t, &m), RSSR_OK);
    CHECK(m.kind == RSSR_MOBILITY_NOT_ASSEMBLABLE);
    CHECK(m.n_intervals1 == 0 && m.n_intervals2 == 0 && m.theta1[0].lo == 0.0 &&
          m.theta1[0].hi == 0.0);
}

/* fuzz_mobility: degenerate angles were looked for only at critical points of the radicand
 * whose value passed a rounding bound, which missed some; these poses (theta2 = 0, resp.
 * theta2 = pi/2, admits every theta1) were classified DOUBLE_CRANK, resp. NOT_ASSEMBLABLE. */
static void test_missed_degeneracy(void) {
    rssr_geometry g;
    rssr_transform t;
    rssr_mobility m;
    CHECK_STATUS(rssr_geometry_init(2.0, 1.0, 2.0, &g), RSSR_OK);
    const double rows_crank[12] = {1.0, 0.0, 0.0, -1.0,
                                   0.0, -0.99986234508168659, -0.016591892229347906, 0.0,
                                   0.0, 0.016591892229347906, -0.99986234508168659, 0.0};
    transform_from_rows(rows_crank, &t);
    CHECK_STATUS(rssr_mobility_analyze(&g, &t, &m), RSSR_OK);
    CHECK(m.kind == RSSR_MOBILITY_DEGENERATE);
    CHECK_STATUS(rssr_geometry_init(0.001, 2.0, 0.001, &g), RSSR_OK);
    const double rows_isolated[12] = {0.070737201667702906, 0.0, -0.99749498660405445, 0.0,
                                      0.0, 1.0, 0.0, -2.0,
                                      0.99749498660405445, 0.0, 0.070737201667702906, 0.0};
    transform_from_rows(rows_isolated, &t);
    CHECK_STATUS(rssr_mobility_analyze(&g, &t, &m), RSSR_OK);
    CHECK(m.kind == RSSR_MOBILITY_DEGENERATE);
    double theta2 = PI / 2, theta1;
    uint8_t valid;
    CHECK_STATUS(rssr_joint_solve_theta1(&g, &t, 1, &theta2, 0, &theta1, &valid, NULL), RSSR_OK);
    CHECK(valid == RSSR_SOLUTION_DEGENERATE);
}

/* fuzz_pose: 1 - cos q lost half its digits at q ~ 1e-4, and rssr_transform_log's
 * d = (1 - A / 2B) / q^2 all of them: exp(log(T)) missed T by 1.2e-8 m on a 2 m translation. */
static void test_log_small_rotation(void) {
    const double rows[12] = {
        0.99999999885102697,     5.4796167540439909e-12,  -4.7936896751713891e-05,
        -0.196950343011844,      4.5904125183532428e-09,  0.99999999540410789,
        9.5873793283114973e-05,  1.9844057559939894,      4.7936896531926432e-05,
        -9.5873793393008703e-05, 0.99999999425513486,     -1.9999999999994031};
    rssr_transform t, again;
    transform_from_rows(rows, &t);
    double twist[6];
    CHECK_STATUS(rssr_transform_log(&t, twist), RSSR_OK);
    CHECK_STATUS(rssr_transform_exp(twist, &again), RSSR_OK);
    for (int i = 0; i < 12; ++i) CHECK_CLOSE(again.m[i], t.m[i], 2e-15);
    /* the same across the series switch at q = 1e-4 */
    for (int k = 0; k < 40; ++k) {
        const double q = 1e-6 * pow(10.0, k / 10.0);
        const double spin[6] = {2.0, -1.0, 1.5, 0.6 * q, -0.8 * q, 0.0};
        CHECK_STATUS(rssr_transform_exp(spin, &t), RSSR_OK);
        CHECK_STATUS(rssr_transform_log(&t, twist), RSSR_OK);
        for (int j = 0; j < 6; ++j)
            CHECK_CLOSE(twist[j], spin[j], j < 3 ? 1e-14 : 1e-18 + 1e-15 * q);
    }
}

/* fuzz_estimate: near gimbal lock (cos beta = 2e-12) alpha and gamma were both taken from
 * elements of size cos(beta), and the parameters of an estimate missed its matrix by 7e-9. */
static void test_params_near_gimbal_lock(void) {
    const double rows[12] = {
        -1.3261158430262879e-12, -1.3112129361756896e-12, 0.99999999999999989,
        -0.99999999999606826,    2.4827067615467262e-12,  1.0,
        1.3112129450190775e-12,  -2.0000000000035327,     -1.0,
        2.4827067620696421e-12,  -1.3261158338756024e-12, 1.0703005315656853};
    rssr_transform t, back;
    transform_from_rows(rows, &t);
    rssr_pose pose;
    CHECK_STATUS(rssr_pose_from_transform(&t, &pose), RSSR_OK);
    CHECK_STATUS(rssr_pose_to_transform(&pose, &back), RSSR_OK);
    for (int i = 0; i < 12; ++i) CHECK_CLOSE(back.m[i], t.m[i], 1e-15);
    /* and over a range of distances from the lock, both signs of beta */
    for (int k = 0; k < 60; ++k) {
        const double off = pow(10.0, -k / 5.0);
        const rssr_pose p = {0.1, 0.2, 0.3, 2.0, (k % 2 ? 1.0 : -1.0) * (PI / 2 - off), -1.0};
        CHECK_STATUS(rssr_pose_to_transform(&p, &t), RSSR_OK);
        CHECK_STATUS(rssr_pose_from_transform(&t, &pose), RSSR_OK);
        CHECK_STATUS(rssr_pose_to_transform(&pose, &back), RSSR_OK);
        for (int i = 0; i < 12; ++i) CHECK_CLOSE(back.m[i], t.m[i], 1e-15);
    }
}

/* fuzz_estimate: a double rocker whose joint-2 circle centre lies on the mirror plane (wz = 0,
 * alpha = pi). The completion of the lifted direction computed wz^2 = u0 - base - wx^2 - wy^2
 * as -1e-17 and dropped both roots, so only the other sign of the direction was completed: a
 * pose 1 m away that the default SAMPSON iterations took to a wrong minimum (residual 0.018
 * rad) and returned with RSSR_OK; LINEAR gave it as RSSR_ERR_MIXED_BRANCHES. Now every method
 * lands on the pose; and since the pose and its mirror coincide there, the samples do not fix
 * the mirror direction to first order (the dz column of the Jacobian is 1e-13 of the others):
 * RSSR_ERR_SINGULAR, which the condition of unit columns hid (it read 100). */
static void test_mirror_plane_completion(void) {
    rssr_geometry g;
    CHECK_STATUS(rssr_geometry_init(0.75696948249126217, 0.099999999999997202,
                                    0.99609570312499995, &g),
                 RSSR_OK);
    const double rows[12] = {
        0.9999247018391445,     -0.012271538285719884,  1.7852386235972517e-13,
        3.5524368286132812e-05, -0.012271538285719884,  -0.9999247018391445,
        1.2246467991473532e-16, 0.29999999999999982,    1.7850891701121245e-13,
        -2.3132178704115224e-15, -1.0,                  0.0};
    rssr_transform truth;
    transform_from_rows(rows, &truth);
    const rssr_sweep sweep = {1, 0, RSSR_BRANCH_LOOP, 0.01, 1.0, 34.0};
    double theta1[256], theta2[256];
    size_t n = 0;
    CHECK_STATUS(rssr_sweep_generate(&g, &truth, &sweep, 256, theta1, theta2, &n), RSSR_OK);
    CHECK(n > 100);
    const rssr_method methods[] = {RSSR_METHOD_SAMPSON, RSSR_METHOD_ALGEBRAIC,
                                   RSSR_METHOD_TAUBIN, RSSR_METHOD_LINEAR};
    for (size_t k = 0; k < sizeof methods / sizeof methods[0]; ++k) {
        rssr_estimate_options options;
        rssr_estimate_options_default(&options);
        options.method = methods[k];
        rssr_estimate_report report;
        CHECK_STATUS(rssr_estimate_solve(&g, n, theta1, theta2, &options, NULL, 0, NULL, &report),
                     RSSR_ERR_SINGULAR);
        CHECK(report.uncertainty.singularity == RSSR_SINGULARITY_RANK ||
              report.uncertainty.singularity == RSSR_SINGULARITY_CONDITION);
        double error[6], worst = 0.0;
        CHECK_STATUS(rssr_pose_error_body(&truth, &report.pose, error), RSSR_OK);
        for (int i = 0; i < 6; ++i) worst = fmax(worst, fabs(error[i]));
        /* along the unseen direction the cost grows with the fourth power of the error */
        CHECK(worst < 1e-5);
    }
}

/* fuzz_mobility (hour-long run): two links 1000 times shorter than the third. The zeros of
 * the radicand gave two intervals of theta1 touching at a double root; a sliver recovered
 * around a critical point spanned both, was merged into the first only, and left the second
 * inside it: overlapping intervals, which the header rules out. */
static void test_sliver_spanning_both_intervals(void) {
    rssr_geometry g;
    CHECK_STATUS(rssr_geometry_init(1.0, 0.0010000000290892785, 0.001, &g), RSSR_OK);
    g.offset1 = 9.0949470177292824e-13;
    g.offset2 = 5.8673322200775146e-08;
    const double rows[12] = {
        -0.092346485170822418, -2.0618130643447482e-15, -0.99572693379088384, 0.0,
        -0.013129493167156468, 0.99991306307067851,     0.0012176657122682604, 1.0,
        0.99564036834881731,   0.013185837122202069,    -0.092338456850968059, 0.0};
    rssr_transform t;
    transform_from_rows(rows, &t);
    rssr_mobility m;
    CHECK_STATUS(rssr_mobility_analyze(&g, &t, &m), RSSR_OK);
    CHECK(m.n_intervals1 >= 1 && m.n_intervals1 <= 2);
    if (m.n_intervals1 == 2) {
        CHECK(m.theta1[0].hi <= m.theta1[1].lo);
        CHECK(m.theta1[1].hi <= m.theta1[0].lo + 2.0 * PI);
    }
    for (int i = 0; i < m.n_intervals1; ++i) CHECK(m.theta1[i].lo < m.theta1[i].hi);
}

/* fuzz_mobility (a run of 300 000 executions here, after CI's deterministic run had failed the
 * same invariant on an input not kept): crank 1 of 1 m, rod and
 * crank 2 of 1.0005 m, circle 2 passing 5e-4 m from axis 1's circle centre line, within 1e-9 m
 * of a sphere on the other joint's axis. Joint 1 closes at every angle (two distinct theta2
 * each); joint 2's equation is tangent almost everywhere and its radicand is at rounding level
 * over the whole turn, with no zero: joint 2 got no interval and the linkage was reported
 * NOT_ASSEMBLABLE. Every angle solved from joint 1's must lie in joint 2's range. */
static void test_rounding_level_radicand_of_one_joint(void) {
    rssr_geometry g;
    CHECK_STATUS(rssr_geometry_init(1.0, 1.0005000000000353, 1.0004999999999999, &g), RSSR_OK);
    g.offset1 = 3.4416913763379853e-15;
    g.offset2 = -9.3132257461547852e-10;
    const double rows[12] = {
        -2.8304638113161557e-12, -4.2401143628464568e-18, -1.0, 1.7763568394002505e-15,
        0.70054410660057742,     -0.7136091049777874,     -1.982861716179526e-12,
        -1.0000000000000284,     -0.7136091049777874,     -0.70054410660057742,
        2.0198477174524669e-12,  1.3766765505351941e-14};
    rssr_transform t;
    transform_from_rows(rows, &t);
    rssr_mobility m;
    CHECK_STATUS(rssr_mobility_analyze(&g, &t, &m), RSSR_OK);
    CHECK(m.kind == RSSR_MOBILITY_CRANK_ROCKER && m.full1 && m.n_intervals2 >= 1);
    for (int k = 0; k < 8; ++k) {
        const double theta1 = -PI + PI * k / 4.0 + 0.1;
        for (int branch = 0; branch < 2; ++branch) {
            double theta2;
            uint8_t valid;
            rssr_joint_solve_theta2(&g, &t, 1, &theta1, branch, &theta2, &valid, NULL);
            CHECK(valid == RSSR_SOLUTION_REAL);
            int inside = 0;
            for (int i = 0; i < m.n_intervals2; ++i) {
                const double offset = theta2 - m.theta2[i].lo;
                inside |= offset - 2.0 * PI * floor(offset / (2.0 * PI)) <=
                          m.theta2[i].hi - m.theta2[i].lo;
            }
            CHECK(inside);
        }
    }
}

/* fuzz_mobility, on the first fix of the previous case: an angle solved from a quarter point of
 * one joint's range fell on an end of the other joint's interval, a rounding step outside it,
 * and the stretch searched from there stepped over the gap between that joint's two intervals
 * and merged them. Every quarter point of an interval must close, and none of a gap. */
static void check_quarter_points(const rssr_geometry *g, const rssr_transform *t,
                                 const rssr_interval intervals[2], int n) {
    for (int i = 0; i < n; ++i) {
        const double gap_hi = i + 1 < n ? intervals[i + 1].lo : intervals[0].lo + 2.0 * PI;
        for (int q = 1; q <= 3; ++q) {
            const double inside = intervals[i].lo + 0.25 * q * (intervals[i].hi - intervals[i].lo);
            const double outside = intervals[i].hi + 0.25 * q * (gap_hi - intervals[i].hi);
            double theta2;
            uint8_t valid;
            rssr_joint_solve_theta2(g, t, 1, &inside, 0, &theta2, &valid, NULL);
            CHECK(valid == RSSR_SOLUTION_REAL);
            rssr_joint_solve_theta2(g, t, 1, &outside, 0, &theta2, &valid, NULL);
            CHECK(valid == RSSR_SOLUTION_NONE);
        }
    }
}

static void test_image_at_an_interval_end(void) {
    rssr_geometry g;
    CHECK_STATUS(rssr_geometry_init(1.0, 0.099999999999999867, 1.0, &g), RSSR_OK);
    const double rows[12] = {1.0, -0.0, 0.0, -1.875, 0.0, 6.123233995736766e-17, -1.0,
                             0.29999999999999982, 0.0, 1.0, 6.123233995736766e-17, 0.0};
    rssr_transform t;
    transform_from_rows(rows, &t);
    rssr_mobility m;
    CHECK_STATUS(rssr_mobility_analyze(&g, &t, &m), RSSR_OK);
    CHECK(m.kind == RSSR_MOBILITY_ROCKER_CRANK && m.n_intervals1 == 2);
    check_quarter_points(&g, &t, m.theta1, m.n_intervals1);

    CHECK_STATUS(rssr_geometry_init(1.9279124600840334, 1.0000004784604535, 0.96876562499999996,
                                    &g), RSSR_OK);
    g.offset1 = 8.6147338151931763e-09;
    const double rows2[12] = {
        -0.011503735835042184, 0.00014117916529289879, -0.999933819875236, -1.9999998807907104,
        0.99985853864442353,   -0.012269752651083935,  -0.011504602110417423,
        1.0523945093154907e-07, -0.012270564847445637, -0.99992471378515513,
        -1.120063741919997e-08, 0.0};
    transform_from_rows(rows2, &t);
    CHECK_STATUS(rssr_mobility_analyze(&g, &t, &m), RSSR_OK);
    CHECK(m.kind == RSSR_MOBILITY_DOUBLE_ROCKER && m.n_intervals1 == 2 && m.n_intervals2 == 2);
    check_quarter_points(&g, &t, m.theta1, m.n_intervals1);
}

int main(void) {
    test_overflowing_scale();
    test_touching_zeros_pi_apart();
    test_not_assemblable_has_no_intervals();
    test_missed_degeneracy();
    test_log_small_rotation();
    test_params_near_gimbal_lock();
    test_mirror_plane_completion();
    test_sliver_spanning_both_intervals();
    test_rounding_level_radicand_of_one_joint();
    test_image_at_an_interval_end();
    return check_summary("test_fuzz_regressions");
}
