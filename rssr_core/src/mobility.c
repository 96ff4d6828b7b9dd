/* Mobility (Section 2.2.4): the admissible ranges of both joints from the zeros of the
 * radicands of their equations, found in closed form (see rssr.h). */
#include <float.h>
#include <string.h>

#include "joint_equation.h"

/* D(u) = d0 + c1 cos u + s1 sin u + c2 cos 2u + s2 sin 2u. */
typedef struct trig2 {
    double d0, c1, s1, c2, s2;
} trig2;

static double trig2_eval(const trig2 *p, double u) {
    return p->d0 + p->c1 * cos(u) + p->s1 * sin(u) + p->c2 * cos(2.0 * u) + p->s2 * sin(2.0 * u);
}

static double trig2_derivative(const trig2 *p, double u) {
    return -p->c1 * sin(u) + p->s1 * cos(u) - 2.0 * p->c2 * sin(2.0 * u) +
           2.0 * p->s2 * cos(2.0 * u);
}

/* The radicand a^2 + b^2 - c^2 of an equation, w^T Q w with w = (cos u, sin u, 1). */
static trig2 radicand(const rssr_joint_equation *eq) {
    double q[3][3];
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            q[i][j] = eq->coef[0][i] * eq->coef[0][j] + eq->coef[1][i] * eq->coef[1][j] -
                      eq->coef[2][i] * eq->coef[2][j];
    const trig2 p = {0.5 * (q[0][0] + q[1][1]) + q[2][2], 2.0 * q[0][2], 2.0 * q[1][2],
                     0.5 * (q[0][0] - q[1][1]), q[0][1]};
    return p;
}

/* g(u) = |a|^2 + |b|^2 + |c|^2 of the equation at u and its first two derivatives: g has a
 * double zero at a degenerate angle. */
static void coefficient_norm(const rssr_joint_equation *eq, double u, double g[3]) {
    double abc[3], first[3];
    rssr_joint_equation_at(eq, cos(u), sin(u), abc);
    g[0] = g[1] = g[2] = 0.0;
    for (int i = 0; i < 3; ++i) {
        first[i] = -eq->coef[i][0] * sin(u) + eq->coef[i][1] * cos(u);
        const double second = eq->coef[i][2] - abc[i];
        g[0] += abc[i] * abc[i];
        g[1] += 2.0 * abc[i] * first[i];
        g[2] += 2.0 * (first[i] * first[i] + abc[i] * second);
    }
}

/* Whether a = b = c = 0 at an angle near u: Newton for the minimum of g from u, which locates a
 * degenerate angle to rounding (the zeros of D found there are double, so only to sqrt(eps)). */
static int degenerate_near(const rssr_joint_equation *eq, double u) {
    double g[3];
    for (int iteration = 0; iteration < 30; ++iteration) {
        coefficient_norm(eq, u, g);
        if (!(g[2] > 0.0)) break;
        const double step = -g[1] / g[2];
        u += fmax(-0.1, fmin(0.1, step));
        if (fabs(step) < 1e-15) break;
    }
    coefficient_norm(eq, u, g);
    return sqrt(g[0]) <= rssr_joint_equation_tolerance(eq);
}

/* p(x) = sum c[i] x^i of degree `degree`, with a bound on its rounding error. */
static double poly_eval(const double c[], int degree, double x, double *error) {
    double value = c[degree], bound = fabs(c[degree]);
    for (int i = degree - 1; i >= 0; --i) {
        value = value * x + c[i];
        bound = bound * fabs(x) + fabs(c[i]);
    }
    if (error) *error = 4.0 * (double)(degree + 1) * DBL_EPSILON * bound;
    return value;
}

static double poly_derivative(const double c[], int degree, double x) {
    double value = (double)degree * c[degree];
    for (int i = degree - 1; i >= 1; --i) value = value * x + (double)i * c[i];
    return value;
}

/* Real roots of the monic cubic x^3 + a x^2 + b x + c (closed form, then two Newton steps);
 * returns their number (1 or 3), sorted. */
static int cubic_real_roots(double a, double b, double c, double roots[3]) {
    const double shift = a / 3.0;
    const double p = b - a * shift;
    const double q = 2.0 * shift * shift * shift - b * shift + c;
    const double discriminant = 0.25 * q * q + p * p * p / 27.0;
    int n;
    if (discriminant > 0.0) {
        const double root = sqrt(discriminant);
        const double u = cbrt(-0.5 * q - (q >= 0.0 ? root : -root));
        roots[0] = (u != 0.0 ? u - p / (3.0 * u) : 0.0) - shift;
        n = 1;
    } else {
        const double r = sqrt(fmax(-p / 3.0, 0.0));
        const double cosine = r > 0.0 ? fmax(-1.0, fmin(1.0, -0.5 * q / (r * r * r))) : 0.0;
        const double angle = acos(cosine) / 3.0;
        for (int k = 0; k < 3; ++k)
            roots[k] = 2.0 * r * cos(angle - RSSR_TWO_PI * k / 3.0) - shift;
        n = 3;
    }
    const double coefficients[4] = {c, b, a, 1.0};
    for (int k = 0; k < n; ++k) {
        for (int iteration = 0; iteration < 2; ++iteration) {
            const double slope = poly_derivative(coefficients, 3, roots[k]);
            if (slope == 0.0) break;
            const double next = roots[k] - poly_eval(coefficients, 3, roots[k], NULL) / slope;
            if (rssr_is_finite(next)) roots[k] = next;
        }
    }
    for (int i = 1; i < n; ++i)
        for (int j = i; j > 0 && roots[j] < roots[j - 1]; --j) {
            const double swap = roots[j];
            roots[j] = roots[j - 1];
            roots[j - 1] = swap;
        }
    return n;
}

/* The root of p in [lo, hi] where p(lo) and p(hi) differ in sign: Newton steps kept inside a
 * shrinking bracket, bisection when a step would leave it. */
static double bracketed_root(const double c[], int degree, double lo, double hi) {
    double p_lo = poly_eval(c, degree, lo, NULL);
    double x = 0.5 * (lo + hi);
    for (int iteration = 0; iteration < 200; ++iteration) {
        const double value = poly_eval(c, degree, x, NULL);
        if (value == 0.0) return x;
        if ((value < 0.0) == (p_lo < 0.0)) {
            lo = x;
            p_lo = value;
        } else {
            hi = x;
        }
        if (hi - lo <= 4.0 * DBL_EPSILON * fmax(fabs(lo), fabs(hi))) break;
        const double slope = poly_derivative(c, degree, x);
        const double newton = slope != 0.0 ? x - value / slope : NAN;
        x = (newton > lo && newton < hi) ? newton : 0.5 * (lo + hi);
    }
    return x;
}

/* The zeros of D and the angles where it has a double zero (a touching minimum or maximum at
 * D = 0, a candidate for degeneracy), in (-pi, pi]. */
typedef struct radicand_zeros {
    int n_roots;
    double roots[8];
    int n_touch;
    double touch[3];         /* also listed in roots */
    int n_critical;
    double critical[3];      /* every critical point of D: the candidates for degeneracy */
    double sample_angle;   /* an angle where |D| is largest among 8 equally spaced ones */
    double sample_value;
} radicand_zeros;

static void polish_root(const trig2 *d, double *u) {
    double value = trig2_eval(d, *u);
    for (int iteration = 0; iteration < 4; ++iteration) {
        const double slope = trig2_derivative(d, *u);
        if (slope == 0.0) break;
        const double next = *u - value / slope;
        const double next_value = trig2_eval(d, next);
        if (!(fabs(next_value) < fabs(value))) break;
        *u = next;
        value = next_value;
    }
    *u = rssr_wrap_angle(*u);
}

static void find_zeros(const trig2 *d, radicand_zeros *z) {
    memset(z, 0, sizeof *z);
    /* Put the point at infinity of t = tan((u - u0) / 2) where |D| is largest among 8 equally
     * spaced angles: these determine the 5 coefficients of D, so |D| there is comparable to
     * the size of D and the quartic's leading coefficient D(u0 + pi) is far from zero. */
    for (int k = 0; k < 8; ++k) {
        const double u = -RSSR_PI + RSSR_PI * k / 4.0;
        const double value = trig2_eval(d, u);
        if (k == 0 || fabs(value) > fabs(z->sample_value)) {
            z->sample_value = value;
            z->sample_angle = u;
        }
    }
    const double u0 = z->sample_angle - RSSR_PI;
    const double cu = cos(u0), su = sin(u0), c2u = cos(2.0 * u0), s2u = sin(2.0 * u0);
    /* D(u0 + phi) in phi */
    const double C1 = d->c1 * cu + d->s1 * su, S1 = -d->c1 * su + d->s1 * cu;
    const double C2 = d->c2 * c2u + d->s2 * s2u, S2 = -d->c2 * s2u + d->s2 * c2u;
    /* (1 + t^2)^2 D with cos phi = (1 - t^2) / (1 + t^2), sin phi = 2t / (1 + t^2) */
    double p[5] = {d->d0 + C1 + C2, 2.0 * S1 + 4.0 * S2, 2.0 * d->d0 - 6.0 * C2,
                   2.0 * S1 - 4.0 * S2, d->d0 - C1 + C2};
    const double lead = p[4];
    for (int i = 0; i < 5; ++i) p[i] /= lead;
    double bound = 0.0;
    for (int i = 0; i < 4; ++i) bound = fmax(bound, fabs(p[i]));
    bound += 1.0; /* Cauchy: every root has |t| < bound */

    /* P is monotone between consecutive roots of P' = 4 t^3 + 3 p3 t^2 + 2 p2 t + p1. */
    double breaks[5];
    breaks[0] = -bound;
    const int n_critical = cubic_real_roots(0.75 * p[3], 0.5 * p[2], 0.25 * p[1], breaks + 1);
    int n_breaks = 1;
    for (int k = 0; k < n_critical; ++k)
        if (breaks[1 + k] > -bound && breaks[1 + k] < bound) breaks[n_breaks++] = breaks[1 + k];
    breaks[n_breaks++] = bound;

    double t_roots[8];
    int n_t = 0;
    for (int k = 1; k + 1 < n_breaks; ++k) {
        double error;
        const double value = poly_eval(p, 4, breaks[k], &error);
        const double angle = rssr_wrap_angle(u0 + 2.0 * atan(breaks[k]));
        if (fabs(value) <= error && z->n_touch < 3) z->touch[z->n_touch++] = angle;
        /* At a degenerate angle D has a double zero, but its value at the quartic's critical
         * point can exceed the rounding bound above (the rotation to u0 and the normalisation
         * add their own), so degeneracy is looked for at every critical point. */
        z->critical[z->n_critical++] = angle;
    }
    for (int k = 0; k + 1 < n_breaks; ++k) {
        const double a = poly_eval(p, 4, breaks[k], NULL);
        const double b = poly_eval(p, 4, breaks[k + 1], NULL);
        if ((a < 0.0 && b > 0.0) || (a > 0.0 && b < 0.0))
            t_roots[n_t++] = bracketed_root(p, 4, breaks[k], breaks[k + 1]);
    }
    for (int k = 0; k < n_t; ++k) {
        double u = u0 + 2.0 * atan(t_roots[k]);
        polish_root(d, &u);
        z->roots[z->n_roots++] = u;
    }
    /* a double zero is a zero too: it splits the circle into arcs judged by their sign */
    for (int k = 0; k < z->n_touch; ++k) z->roots[z->n_roots++] = z->touch[k];
    /* sorted, without duplicates (Newton may join two roots closer than rounding) */
    for (int i = 1; i < z->n_roots; ++i)
        for (int j = i; j > 0 && z->roots[j] < z->roots[j - 1]; --j) {
            const double swap = z->roots[j];
            z->roots[j] = z->roots[j - 1];
            z->roots[j - 1] = swap;
        }
    int kept = 0;
    for (int i = 0; i < z->n_roots; ++i)
        if (kept == 0 || z->roots[i] - z->roots[kept - 1] > 1e-13) z->roots[kept++] = z->roots[i];
    if (kept > 1 && z->roots[0] + RSSR_TWO_PI - z->roots[kept - 1] <= 1e-13) --kept;
    z->n_roots = kept;
}

/* Whether the joint solver finds the other joint's angle at driven angle u (REAL, TANGENT or
 * DEGENERATE): the one admissibility test, so that mobility and the solver never disagree
 * (near a degenerate angle D is tiny where |c| - rho is not, and a tolerance on D would be
 * looser than the solver's). */
static rssr_solution_kind solution_at(const rssr_joint_equation *eq, double u) {
    double abc[3], plus, minus;
    rssr_joint_equation_at(eq, cos(u), sin(u), abc);
    return rssr_trig_solve(abc[0], abc[1], abc[2], rssr_joint_equation_tolerance(eq), 0, &plus,
                           &minus);
}

static int closes_at(const rssr_joint_equation *eq, double u) {
    return solution_at(eq, u) != RSSR_SOLUTION_NONE;
}

/* Whether the arc (lo, hi) between consecutive zeros is admissible, judged at the quarter point
 * where |D| is largest. The midpoint alone may be another double zero that rounding did not
 * report (a D of period pi with its two touching zeros pi apart gives one root, whose arc's
 * midpoint is the other touching zero, where the sign of D is noise). */
static int arc_positive(const trig2 *d, const rssr_joint_equation *eq, double lo, double hi) {
    double value = 0.0, at = lo;
    for (int q = 1; q <= 3; ++q) {
        const double u = lo + 0.25 * q * (hi - lo);
        const double candidate = trig2_eval(d, u);
        if (fabs(candidate) > fabs(value)) value = candidate, at = u;
    }
    return closes_at(eq, at);
}

/* The admissible intervals of one joint (the driven joint of eq) and whether it is degenerate. */
typedef struct joint_range {
    int full;
    int coincident;
    int degenerate;
    int n_intervals;
    rssr_interval intervals[2];
} joint_range;

/* The admissible intervals from the zeros of D (see analyze_joint); sets full for a full turn.
 * Interval ends may lie outside [-pi, pi] (normalized by the caller). */
static void arcs_to_intervals(const trig2 *dp, const rssr_joint_equation *eq,
                              const radicand_zeros *zp, joint_range *range) {
    const trig2 d = *dp;
    const radicand_zeros z = *zp;
    if (z.n_roots == 0) {
        if (z.sample_value > 0.0) {
            range->full = 1;
            range->n_intervals = 1;
            range->intervals[0].lo = -RSSR_PI;
            range->intervals[0].hi = RSSR_PI;
        }
        return;
    }
    /* The arc from root k to root k + 1 (cyclically) is admissible where the solver closes the
     * linkage inside it. Arc k continues the interval of arc k - 1 through root k when both
     * are admissible and so is root k (a touching zero); a root where the solver finds no
     * solution between two admissible arcs is a gap narrower than rounding lets D show (next
     * to a degenerate angle) and ends the interval there. */
    int positive[8], joins[8];
    double end[8];
    for (int k = 0; k < z.n_roots; ++k) {
        const double lo = z.roots[k];
        double hi = k + 1 < z.n_roots ? z.roots[k + 1] : z.roots[0] + RSSR_TWO_PI;
        if (z.n_roots == 1) hi = lo + RSSR_TWO_PI;
        end[k] = hi;
        positive[k] = arc_positive(&d, eq, lo, hi);
    }
    int all_join = 1;
    for (int k = 0; k < z.n_roots; ++k) {
        const int previous = (k + z.n_roots - 1) % z.n_roots;
        joins[k] = positive[previous] && positive[k] && closes_at(eq, z.roots[k]);
        all_join &= joins[k];
    }
    if (all_join) {
        range->full = 1;
        range->n_intervals = 1;
        range->intervals[0].lo = -RSSR_PI;
        range->intervals[0].hi = RSSR_PI;
        return;
    }
    /* Walk the arcs once round from one that starts an interval or is inadmissible, so that
     * no interval is split at the wrap; angles past the wrap get 2 pi added. */
    int start = 0;
    while (joins[start]) ++start;
    for (int step = 0; step < z.n_roots; ++step) {
        const int index = start + step;
        const int k = index % z.n_roots;
        const double shift = index >= z.n_roots ? RSSR_TWO_PI : 0.0;
        if (!positive[k]) continue;
        if (joins[k] && step > 0 && range->n_intervals > 0) {
            range->intervals[range->n_intervals - 1].hi = end[k] + shift;
        } else if (range->n_intervals < 2) {
            rssr_interval *interval = &range->intervals[range->n_intervals++];
            interval->lo = z.roots[k] + shift;
            interval->hi = end[k] + shift;
        }
    }
}

/* The end of the admissible (want = 1) or inadmissible (want = 0) stretch of driven angles
 * that contains u, going in `direction` (+1 or -1) at most pi: the first of u + h, h = 1e-9,
 * 2e-9, ..., where closes_at differs from want brackets it, and bisection on closes_at locates
 * it to rounding. The angle returned is the admissible side of the boundary (the last angle of
 * an admissible stretch, the first after an inadmissible one). NAN when the stretch extends
 * beyond pi. */
static double stretch_end(const rssr_joint_equation *eq, double u, double direction, int want) {
    double inside = 0.0, outside = 1e-9;
    while (closes_at(eq, u + direction * outside) == want) {
        inside = outside;
        outside *= 2.0;
        if (outside > RSSR_PI) return NAN;
    }
    for (int iteration = 0; iteration < 80 && outside - inside > 4.0 * DBL_EPSILON; ++iteration) {
        const double middle = 0.5 * (inside + outside);
        if (closes_at(eq, u + direction * middle) == want) inside = middle;
        else outside = middle;
    }
    return u + direction * (want ? inside : outside);
}

/* How far u lies past the start of an interval, in [0, 2 pi). */
static double past_lo(double u, const rssr_interval *interval) {
    const double offset = u - interval->lo;
    return offset - RSSR_TWO_PI * floor(offset / RSSR_TWO_PI);
}

static int in_interval(double u, const rssr_interval *interval) {
    return past_lo(u, interval) <= interval->hi - interval->lo;
}

/* An end that the solver rejects (NONE) moved inward to the first angle it accepts. A zero of
 * D is accurate to D's rounding over its slope, which is poor where D is flat (a narrow
 * interval in a linkage whose small parts D cannot resolve); the solver's verdict is sharp.
 * Ends the solver accepts (every end found to rounding: a double root there) stay. */
static void reject_outer_ends(const rssr_joint_equation *eq, rssr_interval *interval) {
    const double width = interval->hi - interval->lo;
    double lo = interval->lo, hi = interval->hi;
    if (!closes_at(eq, lo)) lo = stretch_end(eq, lo, 1.0, 0);
    if (!closes_at(eq, hi)) hi = stretch_end(eq, hi, -1.0, 0);
    if (!rssr_is_nan(lo) && !rssr_is_nan(hi) && lo < hi && hi - lo <= width) {
        interval->lo = lo;
        interval->hi = hi;
    }
}

/* Merges the two intervals when they overlap by more than a point (touching at a double
 * root is two intervals): a sliver recovered around a critical point can span both intervals
 * of D's zeros (found by fuzz_mobility with two links 1000 times shorter than the third: the
 * sliver [1.57061, 1.57098] over [1.57076, 1.57080] and [1.57080, 1.57099]), and merging it
 * into the first left the second inside it. A union of a whole turn or more is left alone. */
static void merge_overlapping(joint_range *range) {
    if (range->n_intervals != 2) return;
    rssr_interval *a = &range->intervals[0];
    const rssr_interval *b = &range->intervals[1];
    const double width_a = a->hi - a->lo, width_b = b->hi - b->lo;
    const int b_in_a = past_lo(b->lo, a) < width_a, a_in_b = past_lo(a->lo, b) < width_b;
    if (!b_in_a && !a_in_b) return;
    const double start = a->lo + remainder(b->lo - a->lo, RSSR_TWO_PI);
    const double union_lo = fmin(a->lo, start), union_hi = fmax(a->hi, start + width_b);
    if (union_hi - union_lo >= RSSR_TWO_PI) return;
    a->lo = union_lo;
    a->hi = union_hi;
    range->intervals[1].lo = range->intervals[1].hi = 0.0;
    range->n_intervals = 1;
}

/* An admissible stretch [lo, hi] located by the solver: a new interval, or the union with one
 * it overlaps. */
static void add_sliver(joint_range *range, double lo, double hi) {
    const rssr_interval sliver = {lo, hi};
    for (int i = 0; i < range->n_intervals; ++i) {
        rssr_interval *interval = &range->intervals[i];
        if (!in_interval(lo, interval) && !in_interval(interval->lo, &sliver)) continue;
        const double start = interval->lo + remainder(lo - interval->lo, RSSR_TWO_PI);
        const double union_lo = fmin(interval->lo, start);
        const double union_hi = fmax(interval->hi, start + (hi - lo));
        if (union_hi - union_lo <= RSSR_TWO_PI) {
            interval->lo = union_lo;
            interval->hi = union_hi;
        }
        merge_overlapping(range);
        return;
    }
    if (range->n_intervals == 2) return;
    range->intervals[range->n_intervals++] = sliver;
}

/* Stretches too narrow for D's rounding. D is formed from products of the equation's
 * coefficients, so its rounding is eps times the square of the problem's scale, while the
 * solver resolves |c| - rho to eps times the scale: when crank 2 and the rod are tiny against
 * the distance of the axes, an admissible sliver (a bump of D) or a gap (a dip) may not show
 * as zeros of D at all. Each one contains a critical point of D, so at every critical point
 * the solver's verdict is compared with the intervals, and a disagreement is resolved by
 * locating the stretch's ends with the solver itself. */
static void recover_stretches(const rssr_joint_equation *eq, const radicand_zeros *z,
                              joint_range *range) {
    for (int k = 0; k < z->n_critical; ++k) {
        const double u = z->critical[k];
        int inside = -1;
        for (int i = 0; i < range->n_intervals; ++i)
            if (in_interval(u, &range->intervals[i])) inside = i;
        /* a sliver needs two distinct solutions at its centre: a double root there (TANGENT)
         * is an isolated configuration, which counts as not assemblable */
        const rssr_solution_kind kind = solution_at(eq, u);
        const int closes = kind != RSSR_SOLUTION_NONE;
        if (inside >= 0 ? closes : kind != RSSR_SOLUTION_REAL) continue;
        const double lo = stretch_end(eq, u, -1.0, closes);
        const double hi = stretch_end(eq, u, 1.0, closes);
        if (rssr_is_nan(lo) || rssr_is_nan(hi)) continue;
        if (closes) {
            add_sliver(range, lo, hi);
        } else {
            /* a gap: split its interval in two, in the interval's own angle range */
            if (range->n_intervals == 2) continue;
            rssr_interval *interval = &range->intervals[inside];
            const double gap_lo = interval->lo + past_lo(lo, interval);
            const double gap_hi = gap_lo + (hi - lo);
            if (gap_hi >= interval->hi) continue;
            range->intervals[range->n_intervals].lo = gap_hi;
            range->intervals[range->n_intervals++].hi = interval->hi;
            interval->hi = gap_lo;
        }
    }
}

/* Interval starts wrapped into [-pi, pi], the intervals sorted by start. */
static void normalize_intervals(joint_range *range) {
    for (int i = 0; i < range->n_intervals; ++i) {
        rssr_interval *interval = &range->intervals[i];
        const double lo = rssr_wrap_angle(interval->lo);
        interval->hi += lo - interval->lo;
        interval->lo = lo;
    }
    if (range->n_intervals == 2 && range->intervals[1].lo < range->intervals[0].lo) {
        const rssr_interval swap = range->intervals[0];
        range->intervals[0] = range->intervals[1];
        range->intervals[1] = swap;
    }
}

static void analyze_joint(const rssr_joint_equation *eq, joint_range *range) {
    memset(range, 0, sizeof *range);
    const trig2 d = radicand(eq);
    const double size = fmax(fmax(fabs(d.d0), fmax(fabs(d.c1), fabs(d.s1))),
                             fmax(fabs(d.c2), fabs(d.s2)));
    const double tolerance = rssr_joint_equation_tolerance(eq) * eq->scale;
    if (size <= tolerance) {
        /* D = 0 for every angle: one double root everywhere (the coaxial singular case) */
        range->full = 1;
        range->coincident = 1;
        range->n_intervals = 1;
        range->intervals[0].lo = -RSSR_PI;
        range->intervals[0].hi = RSSR_PI;
        range->degenerate = degenerate_near(eq, 0.0);
        return;
    }
    radicand_zeros z;
    find_zeros(&d, &z);
    for (int k = 0; k < z.n_roots && !range->degenerate; ++k)
        range->degenerate = degenerate_near(eq, z.roots[k]);
    for (int k = 0; k < z.n_critical && !range->degenerate; ++k)
        range->degenerate = degenerate_near(eq, z.critical[k]);

    arcs_to_intervals(&d, eq, &z, range);
    if (range->full) return;
    recover_stretches(eq, &z, range);
    for (int i = 0; i < range->n_intervals; ++i) reject_outer_ends(eq, &range->intervals[i]);
    normalize_intervals(range);
}

/* Stretches of joint b that the intervals of joint a reach. Every closing pair has both of its
 * angles admissible, so the angles of b solved at points of a's intervals must lie in b's.
 * Where b's radicand is no larger than its rounding over the whole turn (a linkage within
 * 1e-9 m of a sphere on the other joint's axis: b's equation is tangent to rounding over much
 * of the turn), its zeros and critical points show nothing, while every angle of a's full turn
 * has two distinct solutions for b: found by fuzz_mobility, which saw that linkage reported
 * NOT_ASSEMBLABLE. (The stretch found there is as wide as the solver's tolerance for tangency
 * lets it be: the rounding-level limit of docs/guarantees.md, section 7.) So at the quarter
 * points of a's intervals where a's solution is REAL, an image that lies outside b's
 * intervals but where the solver closes b starts a stretch located with the solver. Images
 * within IMAGE_MARGIN of an interval belong to it: a quarter point of a can map onto an end of
 * b (found by fuzz_mobility), which D's zeros give only to about sqrt(epsilon) near a double
 * root, and a stretch searched from there can step over a narrow gap into the next interval. */
#define IMAGE_MARGIN 1e-6
static void recover_images(const rssr_joint_equation *eq_a, const joint_range *a,
                           const rssr_joint_equation *eq_b, joint_range *b) {
    if (b->full) return;
    const double tolerance = rssr_joint_equation_tolerance(eq_a);
    for (int i = 0; i < a->n_intervals; ++i) {
        const rssr_interval interval = a->intervals[i];
        for (int q = 1; q <= 3; ++q) {
            const double u = interval.lo + 0.25 * q * (interval.hi - interval.lo);
            double abc[3], images[2];
            rssr_joint_equation_at(eq_a, cos(u), sin(u), abc);
            if (rssr_trig_solve(abc[0], abc[1], abc[2], tolerance, 0, &images[0], &images[1]) !=
                RSSR_SOLUTION_REAL)
                continue;
            for (int k = 0; k < 2; ++k) {
                int inside = 0;
                for (int j = 0; j < b->n_intervals; ++j) {
                    const rssr_interval widened = {b->intervals[j].lo - IMAGE_MARGIN,
                                                   b->intervals[j].hi + IMAGE_MARGIN};
                    inside |= in_interval(images[k], &widened);
                }
                if (inside || !closes_at(eq_b, images[k])) continue;
                const double lo = stretch_end(eq_b, images[k], -1.0, 1);
                const double hi = stretch_end(eq_b, images[k], 1.0, 1);
                if (rssr_is_nan(lo) || rssr_is_nan(hi)) continue;
                add_sliver(b, lo, hi);
                normalize_intervals(b);
            }
        }
    }
}

rssr_status rssr_mobility_analyze(const rssr_geometry *geometry, const rssr_transform *pose,
                                  rssr_mobility *mobility) {
    if (!geometry || !pose || !mobility) return RSSR_ERR_NULL_POINTER;
    rssr_status status = rssr_geometry_check(geometry);
    if (status == RSSR_OK) status = rssr_transform_check(pose);
    if (status != RSSR_OK) return status;

    joint_range range[2];
    rssr_joint_equation eq[2];
    for (int joint = 1; joint <= 2; ++joint) {
        rssr_joint_equation_build(geometry, pose, joint, &eq[joint - 1]);
        status = rssr_joint_equation_check(&eq[joint - 1]);
        if (status != RSSR_OK) return status;
        analyze_joint(&eq[joint - 1], &range[joint - 1]);
    }
    recover_images(&eq[0], &range[0], &eq[1], &range[1]);
    recover_images(&eq[1], &range[1], &eq[0], &range[0]);
    memset(mobility, 0, sizeof *mobility);
    const int degenerate = range[0].degenerate || range[1].degenerate;
    if (!degenerate && (range[0].n_intervals == 0 || range[1].n_intervals == 0)) {
        /* No angle pair closes the linkage: the header promises no intervals, so a rounding
         * sliver found for one joint alone is not reported either. (A degenerate angle closes
         * it for a continuum of the other joint even where it is the only admissible value.) */
        mobility->kind = RSSR_MOBILITY_NOT_ASSEMBLABLE;
        return RSSR_OK;
    }
    mobility->full1 = range[0].full;
    mobility->full2 = range[1].full;
    mobility->coincident1 = range[0].coincident;
    mobility->coincident2 = range[1].coincident;
    mobility->n_intervals1 = range[0].n_intervals;
    mobility->n_intervals2 = range[1].n_intervals;
    memcpy(mobility->theta1, range[0].intervals, sizeof mobility->theta1);
    memcpy(mobility->theta2, range[1].intervals, sizeof mobility->theta2);
    mobility->n_loops = range[0].full ? (range[0].coincident ? 1 : 2) : range[0].n_intervals;
    if (degenerate)
        mobility->kind = RSSR_MOBILITY_DEGENERATE;
    else if (range[0].full && range[1].full)
        mobility->kind = RSSR_MOBILITY_DOUBLE_CRANK;
    else if (range[0].full)
        mobility->kind = RSSR_MOBILITY_CRANK_ROCKER;
    else if (range[1].full)
        mobility->kind = RSSR_MOBILITY_ROCKER_CRANK;
    else
        mobility->kind = RSSR_MOBILITY_DOUBLE_ROCKER;
    return RSSR_OK;
}
