/* The lifted linear form of the closure equation, its harmonic moments, and the guess-free
 * start (the notes' "lifted linear form"). */
#include <string.h>

#include "estimate_internal.h"
#include "linalg.h"

/* Coefficients in the harmonic basis F = (1, cos, sin, cos 2x, sin 2x) of the products x_i x_k
 * of a = (1, cos, sin) (VALUE) and of a' = (0, -sin, cos) (SLOPE). */
static const double value_products[3][3][RSSR_HARMONICS] = {
    {{1, 0, 0, 0, 0}, {0, 1, 0, 0, 0}, {0, 0, 1, 0, 0}},
    {{0, 1, 0, 0, 0}, {0.5, 0, 0, 0.5, 0}, {0, 0, 0, 0, 0.5}},
    {{0, 0, 1, 0, 0}, {0, 0, 0, 0, 0.5}, {0.5, 0, 0, -0.5, 0}},
};
static const double slope_products[3][3][RSSR_HARMONICS] = {
    {{0, 0, 0, 0, 0}, {0, 0, 0, 0, 0}, {0, 0, 0, 0, 0}},
    {{0, 0, 0, 0, 0}, {0.5, 0, 0, -0.5, 0}, {0, 0, 0, 0, -0.5}},
    {{0, 0, 0, 0, 0}, {0, 0, 0, 0, -0.5}, {0.5, 0, 0, 0.5, 0}},
};

/* phi (unscaled) = a(t1)_i b(t2)_j for these (i, j): 1, c2, s2, c1c2, c1s2, s1c2, s1s2, c1, s1 */
static const int factor1[RSSR_LIFTED] = {0, 0, 0, 1, 1, 2, 2, 1, 2};
static const int factor2[RSSR_LIFTED] = {0, 1, 2, 1, 2, 1, 2, 0, 0};

void rssr_lifted_scale(const rssr_geometry *g, double scale[RSSR_LIFTED]) {
    const double l12 = -2.0 * g->l1 * g->l2;
    const double values[RSSR_LIFTED] = {1.0, 2.0 * g->l2, 2.0 * g->l2, l12, l12, l12, l12,
                                        -2.0 * g->l1, -2.0 * g->l1};
    memcpy(scale, values, sizeof values);
}

/* sum over samples of (x_i x_k)(t1) (y_j y_l)(t2) from the harmonic sums. */
static double harmonic_product(const double table1[RSSR_HARMONICS],
                               const double table2[RSSR_HARMONICS], const double harmonics[25]) {
    double sum = 0.0;
    for (int p = 0; p < RSSR_HARMONICS; ++p) {
        if (table1[p] == 0.0) continue;
        for (int q = 0; q < RSSR_HARMONICS; ++q)
            if (table2[q] != 0.0) sum += table1[p] * table2[q] * harmonics[5 * p + q];
    }
    return sum;
}

/* The moments of the unit-magnitude regressors phi / scale. */
static void unit_moments(const double harmonics[25], double moment[81], double gradient[81]) {
    for (int r = 0; r < RSSR_LIFTED; ++r) {
        for (int c = r; c < RSSR_LIFTED; ++c) {
            const int i = factor1[r], k = factor1[c], j = factor2[r], l = factor2[c];
            moment[9 * r + c] = moment[9 * c + r] =
                harmonic_product(value_products[i][k], value_products[j][l], harmonics);
            if (gradient) {
                gradient[9 * r + c] = gradient[9 * c + r] =
                    harmonic_product(slope_products[i][k], value_products[j][l], harmonics) +
                    harmonic_product(value_products[i][k], slope_products[j][l], harmonics);
            }
        }
    }
}

void rssr_lifted_moments(const rssr_geometry *g, const double harmonics[25], double moment[81],
                         double gradient[81]) {
    double scale[RSSR_LIFTED];
    rssr_lifted_scale(g, scale);
    unit_moments(harmonics, moment, gradient);
    for (int r = 0; r < RSSR_LIFTED; ++r) {
        for (int c = 0; c < RSSR_LIFTED; ++c) {
            moment[9 * r + c] *= scale[r] * scale[c];
            if (gradient) gradient[9 * r + c] *= scale[r] * scale[c];
        }
    }
}

/* Column j of R, and w = t + offset2 r3 - offset1 e3. */
static void reduced_pose(const rssr_geometry *g, const rssr_transform *pose, double w[3]) {
    for (int i = 0; i < 3; ++i)
        w[i] = rssr_t(pose, i) + g->offset2 * rssr_r(pose, i, 2) - (i == 2 ? g->offset1 : 0.0);
}

void rssr_lifted_params(const rssr_geometry *g, const rssr_transform *pose,
                        double u[RSSR_LIFTED], double du[RSSR_LIFTED * 6]) {
    double w[3], r1[3], r2[3], r3[3];
    reduced_pose(g, pose, w);
    for (int i = 0; i < 3; ++i) {
        r1[i] = rssr_r(pose, i, 0);
        r2[i] = rssr_r(pose, i, 1);
        r3[i] = rssr_r(pose, i, 2);
    }
    const double base = g->l1 * g->l1 + g->l2 * g->l2 - g->l3 * g->l3;
    u[0] = base + w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    u[1] = w[0] * r1[0] + w[1] * r1[1] + w[2] * r1[2];
    u[2] = w[0] * r2[0] + w[1] * r2[1] + w[2] * r2[2];
    u[3] = r1[0];
    u[4] = r2[0];
    u[5] = r1[1];
    u[6] = r2[1];
    u[7] = w[0];
    u[8] = w[1];
    if (!du) return;
    /* Body increment (v, omega): dR = R [omega]x, so dr1 = wz r2 - wy r3,
     * dr2 = -wz r1 + wx r3, and dw = R v + offset2 (wy r1 - wx r2). */
    for (int k = 0; k < 6; ++k) {
        double dw[3] = {0, 0, 0}, dr1[3] = {0, 0, 0}, dr2[3] = {0, 0, 0};
        for (int i = 0; i < 3; ++i) {
            switch (k) {
            case 0: dw[i] = r1[i]; break;
            case 1: dw[i] = r2[i]; break;
            case 2: dw[i] = r3[i]; break;
            case 3:
                dr2[i] = r3[i];
                dw[i] = -g->offset2 * r2[i];
                break;
            case 4:
                dr1[i] = -r3[i];
                dw[i] = g->offset2 * r1[i];
                break;
            default:
                dr1[i] = r2[i];
                dr2[i] = -r1[i];
                break;
            }
        }
        du[6 * 0 + k] = 2.0 * (w[0] * dw[0] + w[1] * dw[1] + w[2] * dw[2]);
        du[6 * 1 + k] = dw[0] * r1[0] + dw[1] * r1[1] + dw[2] * r1[2] + w[0] * dr1[0] +
                        w[1] * dr1[1] + w[2] * dr1[2];
        du[6 * 2 + k] = dw[0] * r2[0] + dw[1] * r2[1] + dw[2] * r2[2] + w[0] * dr2[0] +
                        w[1] * dr2[1] + w[2] * dr2[2];
        du[6 * 3 + k] = dr1[0];
        du[6 * 4 + k] = dr2[0];
        du[6 * 5 + k] = dr1[1];
        du[6 * 6 + k] = dr2[1];
        du[6 * 7 + k] = dw[0];
        du[6 * 8 + k] = dw[1];
    }
}

void rssr_pose_from_reduced(const rssr_geometry *g, const double rotation[9], const double w[3],
                            rssr_transform *pose) {
    memset(pose->m, 0, sizeof pose->m);
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) pose->m[4 * i + j] = rotation[3 * i + j];
        pose->m[4 * i + 3] = w[i] - g->offset2 * rotation[3 * i + 2] + (i == 2 ? g->offset1 : 0.0);
    }
    pose->m[15] = 1.0;
}

void rssr_mirror_pose(const rssr_geometry *g, const rssr_transform *pose, rssr_transform *mirror) {
    /* Reduced: R' = P R P, w' = P w with P = diag(1, 1, -1). */
    double rotation[9], w[3];
    reduced_pose(g, pose, w);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            rotation[3 * i + j] = ((i == 2) != (j == 2) ? -1.0 : 1.0) * rssr_r(pose, i, j);
    w[2] = -w[2];
    rssr_pose_from_reduced(g, rotation, w, mirror);
}

double rssr_mirror_side(const rssr_geometry *g, const rssr_transform *pose) {
    double w[3];
    reduced_pose(g, pose, w);
    return w[2];
}

static double quadratic_form(const double m[81], const double u[RSSR_LIFTED]) {
    double sum = 0.0;
    for (int i = 0; i < RSSR_LIFTED; ++i) {
        double row = 0.0;
        for (int j = 0; j < RSSR_LIFTED; ++j) row += m[9 * i + j] * u[j];
        sum += u[i] * row;
    }
    return sum;
}

/* The rotation with the given 2x2 block (projected onto the blocks of rotations: largest
 * singular value 1) whose third row has the sign choice "upper"; the other choice is its
 * mirror P R P. */
static void complete_rotation(const double block[4], double rotation[9]) {
    double u[4], s[2], v[4];
    rssr_svd2(block, u, s, v);
    const double sine = fmin(1.0, s[1] / (s[0] > 0.0 ? s[0] : 1.0));
    const double cosine = sqrt(fmax(0.0, 1.0 - sine * sine));
    const double det_uv = (u[0] * u[3] - u[1] * u[2]) * (v[0] * v[3] - v[1] * v[2]);
    /* R' = [1 0 0; 0 s -c; 0 c s] when det(u) det(v) = +1, [1 0 0; 0 s c; 0 c -s] else. */
    double inner[9] = {1, 0, 0, 0, sine, 0, 0, cosine, 0};
    inner[5] = det_uv > 0.0 ? -cosine : cosine;
    inner[8] = det_uv > 0.0 ? sine : -sine;
    const double u3[9] = {u[0], u[1], 0, u[2], u[3], 0, 0, 0, 1};
    const double v3t[9] = {v[0], v[2], 0, v[1], v[3], 0, 0, 0, 1};
    double tmp[9];
    rssr_mat_mul(3, 3, 3, u3, inner, tmp);
    rssr_mat_mul(3, 3, 3, tmp, v3t, rotation);
}

/* The best pose whose lifted parameters are a multiple of direction (both signs, the wz
 * candidates of the completion); returns its algebraic cost, INFINITY when none exists. */
static double complete_direction(const rssr_geometry *g, const double moment[81],
                                 const double direction[9], rssr_transform *pose) {
    const double block[4] = {direction[3], direction[4], direction[5], direction[6]};
    double u2[4], s[2], v2[4];
    rssr_svd2(block, u2, s, v2);
    if (!(s[0] > 0.0)) return INFINITY;
    const double base = g->l1 * g->l1 + g->l2 * g->l2 - g->l3 * g->l3;
    double best_cost = INFINITY;
    for (int sign = -1; sign <= 1; sign += 2) {
        double u[9];
        for (int i = 0; i < 9; ++i) u[i] = sign * direction[i] / s[0];
        const double scaled_block[4] = {u[3], u[4], u[5], u[6]};
        double rotation[9];
        complete_rotation(scaled_block, rotation);
        /* wz from u1 = w.r1, u2 = w.r2 (least squares), and |wz| from u0 = base + |w|^2. */
        const double e1 = u[1] - u[7] * rotation[0] - u[8] * rotation[3];
        const double e2 = u[2] - u[7] * rotation[1] - u[8] * rotation[4];
        const double weight = rotation[6] * rotation[6] + rotation[7] * rotation[7];
        const double radicand = u[0] - base - u[7] * u[7] - u[8] * u[8];
        /* On the mirror plane (wz = 0) the radicand is zero and rounding can take it below:
         * its root is then 0, not "no candidate" (which lost the true pose of a double rocker
         * whose joint-2 axis lies in the plane, leaving only a wrong basin). */
        double candidates[3];
        int count = 0;
        if (weight > 1e-12) candidates[count++] = (rotation[6] * e1 + rotation[7] * e2) / weight;
        const double root = sqrt(fmax(0.0, radicand));
        candidates[count++] = root;
        candidates[count++] = -root;
        for (int k = 0; k < count; ++k) {
            const double w[3] = {u[7], u[8], candidates[k]};
            rssr_transform trial;
            double lifted[9];
            rssr_pose_from_reduced(g, rotation, w, &trial);
            rssr_lifted_params(g, &trial, lifted, NULL);
            const double cost = quadratic_form(moment, lifted);
            if (cost < best_cost) {
                best_cost = cost;
                *pose = trial;
            }
        }
    }
    return best_cost;
}

/* Eigenvalues within this factor of the smallest span the directions the data barely fix
 * (a part of a rocker loop): the lifted parameters are searched in their span. */
#define AMBIGUITY_RATIO 1e3
/* A second eigenvalue within this factor of the smallest (a short arc of a rocker loop) lets
 * another basin of the angle residual, not the mirror, fit the samples within noise: 0.18 m and
 * 2.3 rad away at the FMU example's geometry 0.1/0.1/0.2 m, where wrong starts were seen up to
 * a factor of 1.7e3 (a few hundred samples); a guess-free estimate is then not to be trusted. */
#define AMBIGUOUS_RATIO 1e4
/* The wrong basins were seen on arcs up to 1.9 rad (mean resultant length 0.85). */
#define SHORT_ARC 0.5
#define SEARCH_POINTS_2D 90
#define SEARCH_POINTS_3D 400
#define SEARCH_KEPT 4
/* A refined candidate within this factor of the unconstrained bound is the global minimum. */
#define GLOBAL_FACTOR 1.5

/* Keeps the SEARCH_KEPT lowest-cost poses of distinct directions c (within about 10 degrees
 * only the better one stays), so that one basin cannot crowd out the others. */
typedef struct search_kept {
    double cost[SEARCH_KEPT];
    double c[SEARCH_KEPT][3];
    rssr_transform pose[SEARCH_KEPT];
} search_kept;

static void keep_best(double cost, const double c[3], const rssr_transform *pose,
                      search_kept *kept) {
    int slot = -1;
    for (int i = 0; i < SEARCH_KEPT; ++i) {
        const double dot = c[0] * kept->c[i][0] + c[1] * kept->c[i][1] + c[2] * kept->c[i][2];
        if (kept->cost[i] < INFINITY && fabs(dot) > 0.985) {
            if (kept->cost[i] <= cost) return;
            slot = i;
            break;
        }
    }
    if (slot < 0) {
        slot = 0;
        for (int i = 1; i < SEARCH_KEPT; ++i)
            if (kept->cost[i] > kept->cost[slot]) slot = i;
        if (kept->cost[slot] <= cost) return;
    }
    kept->cost[slot] = cost;
    memcpy(kept->c[slot], c, sizeof kept->c[slot]);
    kept->pose[slot] = *pose;
}

int rssr_linear_ambiguous(const double harmonics[25]) {
    /* A short arc: both joints' angles bunched (mean resultant length above SHORT_ARC, an arc
     * below about 3.8 rad); a whole turn of either joint is not one, however ill-conditioned
     * the pose (Table 3 pose 1 has its second eigenvalue within 1e4 on a whole turn). */
    const double count = harmonics[0];
    const double resultant1 = hypot(harmonics[5], harmonics[10]) / count;
    const double resultant2 = hypot(harmonics[1], harmonics[2]) / count;
    if (!(fmin(resultant1, resultant2) > SHORT_ARC)) return 0;
    double unit_moment[81], values[9], vectors[81];
    unit_moments(harmonics, unit_moment, NULL);
    rssr_sym_eigen(9, unit_moment, values, vectors);
    return values[1] <= AMBIGUOUS_RATIO * fmax(values[0], 1e-15 * values[8]);
}

int rssr_lifted_above_bound(const rssr_geometry *g, const double harmonics[25],
                            const double moment[81], const rssr_transform *pose, double factor) {
    double unit_moment[81], scale[9], lifted[9];
    unit_moments(harmonics, unit_moment, NULL);
    rssr_lifted_scale(g, scale);
    rssr_lifted_params(g, pose, lifted, NULL);
    double norm = 0.0, trace = 0.0;
    for (int i = 0; i < 9; ++i) {
        norm += scale[i] * lifted[i] * scale[i] * lifted[i];
        trace += unit_moment[10 * i];
    }
    /* cost > factor lambda_1 norm  <=>  M - mu I is not positive definite, mu = cost / (factor
     * norm): a Cholesky factorisation instead of the eigenvalues (a tenth of the cost). The
     * bound is floored at 1e-15 of the largest eigenvalue (its rounding level). */
    const double mu = quadratic_form(moment, lifted) / (factor * norm);
    if (!(mu > 1e-15 * trace)) return 0;
    for (int i = 0; i < 9; ++i) unit_moment[10 * i] -= mu;
    const double zero[9] = {0};
    double ignored[9];
    return !rssr_cholesky_solve(9, unit_moment, zero, ignored);
}

rssr_status rssr_linear_start(const rssr_geometry *g, const double harmonics[25], int min_span,
                              rssr_transform *pose, rssr_data_problem *problem) {
    /* The eigenproblem of the unit-magnitude regressors is well scaled for any geometry:
     * phi . u = (phi / scale) . (scale u). */
    double unit_moment[81], values[9], vectors[81], moment[81], scale[9];
    unit_moments(harmonics, unit_moment, NULL);
    rssr_sym_eigen(9, unit_moment, values, vectors);
    /* Noise leaves the smallest eigenvalue at about n sigma^2 of the largest; a second one at
     * rounding level means a direction the samples do not see at all. */
    *problem = RSSR_DATA_SHORT_SWEEP;
    if (!(values[1] > 1e-13 * values[8])) return RSSR_ERR_INSUFFICIENT_DATA;
    rssr_lifted_scale(g, scale);
    rssr_lifted_moments(g, harmonics, moment, NULL);
    const double floor_value = fmax(values[0], 1e-15 * values[8]);
    int span = min_span < 1 ? 1 : min_span > 3 ? 3 : min_span;
    while (span < 3 && values[span] <= AMBIGUITY_RATIO * floor_value) ++span;
    double direction[9];
    for (int i = 0; i < 9; ++i) direction[i] = vectors[9 * i] / scale[i];
    const int completed = complete_direction(g, moment, direction, pose) < INFINITY;
    if (span == 1) {
        if (!completed) return RSSR_ERR_INSUFFICIENT_DATA;
        *problem = RSSR_DATA_OK;
        return RSSR_OK;
    }
    rssr_moment_objective objective;
    objective.geometry = *g;
    memcpy(objective.moment, moment, sizeof moment);
    memset(objective.gradient, 0, sizeof objective.gradient);
    objective.count = harmonics[0];
    objective.method = RSSR_METHOD_ALGEBRAIC;
    rssr_estimate_options options;
    rssr_estimate_options_default(&options);
    const double length = rssr_characteristic_length(g);
    double best = INFINITY;
    if (completed) {
        /* The smallest eigenvector, refined: its minimum is the global one when its cost is
         * at the unconstrained bound lambda_1 |scale u|^2 (noise adds only the three
         * constraint directions, a fraction of a percent); a wrong basin costs several times
         * more. */
        rssr_normal normal;
        rssr_iteration iteration;
        const rssr_status status = rssr_least_squares(rssr_moment_evaluate, &objective, &options,
                                                      length, 0.0, pose, &normal, &iteration);
        double lifted[9], norm = 0.0;
        rssr_lifted_params(g, pose, lifted, NULL);
        for (int i = 0; i < 9; ++i) norm += scale[i] * lifted[i] * scale[i] * lifted[i];
        if ((status == RSSR_OK || status == RSSR_ERR_NO_CONVERGENCE) &&
            normal.cost <= GLOBAL_FACTOR * floor_value * norm) {
            *problem = RSSR_DATA_OK;
            return RSSR_OK;
        }
        if (status == RSSR_OK || status == RSSR_ERR_NO_CONVERGENCE) best = normal.cost;
    }
    /* Search the span of the nearly-null eigenvectors (a half circle or a hemisphere: the
     * completion tries both signs), then refine the best candidates on the moment objective
     * and keep the lowest. */
    search_kept kept;
    memset(&kept, 0, sizeof kept);
    for (int i = 0; i < SEARCH_KEPT; ++i) kept.cost[i] = INFINITY;
    const int points = span == 2 ? SEARCH_POINTS_2D : SEARCH_POINTS_3D;
    for (int p = 0; p < points; ++p) {
        double c[3];
        if (span == 2) {
            const double angle = RSSR_PI * p / points;
            c[0] = cos(angle);
            c[1] = sin(angle);
            c[2] = 0.0;
        } else {
            /* Fibonacci lattice on the upper hemisphere. */
            const double z = (p + 0.5) / points;
            const double radius = sqrt(1.0 - z * z);
            const double angle = p * 2.39996322972865332;
            c[0] = radius * cos(angle);
            c[1] = radius * sin(angle);
            c[2] = z;
        }
        for (int i = 0; i < 9; ++i) {
            double sum = 0.0;
            for (int k = 0; k < span; ++k) sum += c[k] * vectors[9 * i + k];
            direction[i] = sum / scale[i];
        }
        rssr_transform candidate;
        const double cost = complete_direction(g, moment, direction, &candidate);
        if (cost < INFINITY) keep_best(cost, c, &candidate, &kept);
    }
    for (int i = 0; i < SEARCH_KEPT; ++i) {
        if (!(kept.cost[i] < INFINITY)) continue;
        rssr_normal normal;
        rssr_iteration iteration;
        rssr_transform refined = kept.pose[i];
        const rssr_status status =
            rssr_least_squares(rssr_moment_evaluate, &objective, &options, length, 0.0,
                               &refined, &normal, &iteration);
        if ((status == RSSR_OK || status == RSSR_ERR_NO_CONVERGENCE) && normal.cost < best) {
            best = normal.cost;
            *pose = refined;
        }
    }
    if (!(best < INFINITY)) return RSSR_ERR_INSUFFICIENT_DATA;
    *problem = RSSR_DATA_OK;
    return RSSR_OK;
}
