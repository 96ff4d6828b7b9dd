"""Closed-form joint solutions through the Python binding: closure on both branches over
random geometries and poses, consistency of the two solvers, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import rssr_core as rc

# Special values (equal lengths, zero offsets and coordinates, right angles) give parallel,
# perpendicular and coaxial axes, where the coefficients of the equations vanish or coincide.
length = st.one_of(st.floats(0.05, 2.0), st.just(0.5))
coordinate = st.one_of(st.floats(-1.5, 1.5), st.just(0.0), st.just(0.5))
angle = st.one_of(st.floats(-math.pi, math.pi), st.sampled_from([0.0, math.pi / 2, -math.pi / 2, math.pi]))
offset = st.one_of(st.floats(-0.3, 0.3), st.just(0.0))

PAPER_GEOMETRY = rc.Geometry(0.25, 0.25, 0.25)
PAPER_POSE_1 = rc.Pose.from_params(0.044, 0.108, 0.147, -2.984, 0.029, 0.250)


@st.composite
def linkages(draw: st.DrawFn) -> tuple[rc.Geometry, rc.Pose]:
    geometry = rc.Geometry(draw(length), draw(length), draw(length), offset1=draw(offset),
                           offset2=draw(offset))
    pose = rc.Pose.from_params(draw(coordinate), draw(coordinate), draw(coordinate), draw(angle),
                               draw(st.one_of(st.floats(-1.5, 1.5), st.just(0.0))), draw(angle))
    return geometry, pose


# A tangent solution (the double root at a joint limit) is reported while |c| exceeds
# hypot(a, b) by at most 64 ulps of the scale (RSSR_JOINT_TOLERANCE_ULPS, joint_equation.h):
# the residual can reach that, plus the rounding of the closure itself.
CLOSURE_BOUND = (64 + 8) * np.finfo(float).eps


@settings(max_examples=200, deadline=None)
@given(linkages(), st.integers(0, 1))
# Found by hypothesis: l1 = l2 + l3 with the circles' centres 1.6e-14 m apart, every theta1 a
# joint limit; the tangent solutions left residuals of 47 ulps of the scale, above the test's
# former bound of 45 ulps (1e-14).
@example((rc.Geometry(1.0, 0.5, 0.5), rc.Pose.from_params(1.58423412e-14, 0, 0, 0, 0, 0)), 0)
def test_solutions_close_the_linkage(linkage: tuple[rc.Geometry, rc.Pose], branch: int) -> None:
    geometry, pose = linkage
    scale = geometry.l1**2 + geometry.l2**2 + geometry.l3**2 + float(pose.translation @ pose.translation)
    driven = np.linspace(-math.pi, math.pi, 97)
    for solve, first in ((rc.solve_theta2, True), (rc.solve_theta1, False)):
        result = solve(geometry, pose, driven, branch)
        assert result.theta.shape == driven.shape
        assert np.array_equal(np.isnan(result.theta), ~result.valid)
        if not result.valid.any():
            continue
        ok = result.valid
        t1, t2 = (driven[ok], result.theta[ok]) if first else (result.theta[ok], driven[ok])
        assert np.all(np.abs(rc.closure(geometry, pose, t1, t2)) <= CLOSURE_BOUND * scale)
        assert np.all((result.theta[ok] > -math.pi) & (result.theta[ok] <= math.pi))


@settings(max_examples=100, deadline=None)
@given(linkages())
def test_invalid_angles_have_no_solution(linkage: tuple[rc.Geometry, rc.Pose]) -> None:
    """Where no solution is reported, f(theta1, .) keeps one sign over a fine scan."""
    geometry, pose = linkage
    theta1 = np.linspace(-math.pi, math.pi, 41)
    result = rc.solve_theta2(geometry, pose, theta1)
    scan = np.linspace(-math.pi, math.pi, 721)
    for value in theta1[result.kind == rc.SolutionKind.NONE]:
        f = rc.closure(geometry, pose, np.full(scan.size, value), scan)
        assert f.min() > 0 or f.max() < 0


def test_branches_are_the_two_roots() -> None:
    theta1 = np.linspace(-3, 3, 50)
    zero = rc.solve_theta2(PAPER_GEOMETRY, PAPER_POSE_1, theta1, 0)
    one = rc.solve_theta2(PAPER_GEOMETRY, PAPER_POSE_1, theta1, 1)
    assert zero.valid.all() and one.valid.all()
    assert np.all(np.abs(np.angle(np.exp(1j * (zero.theta - one.theta)))) > 1e-3)
    theta, valid = zero  # unpacks as (theta, valid)
    assert theta is zero.theta and valid is zero.valid


def test_round_trip_theta1_theta2() -> None:
    theta1 = np.linspace(-3, 3, 50)
    theta2, valid = rc.solve_theta2(PAPER_GEOMETRY, PAPER_POSE_1, theta1, 0)
    back = np.stack([rc.solve_theta1(PAPER_GEOMETRY, PAPER_POSE_1, theta2, b).theta for b in (0, 1)])
    error = np.abs(np.angle(np.exp(1j * (back - theta1)))).min(axis=0)
    assert error.max() < 1e-10


def test_tangent_and_degenerate_are_reported() -> None:
    coaxial = rc.Pose.from_params(0, 0, 0.5, 0, 0, 0)
    result = rc.solve_theta2(rc.Geometry(1.0, 1.0, 0.5), coaxial, [-1.0, 2.0])
    assert list(result.kind) == [rc.SolutionKind.TANGENT] * 2
    assert result.valid.all()
    assert np.allclose(result.theta, [-1.0, 2.0], atol=1e-7)
    on_axis = rc.Pose.from_params(1.0, 0.8, 0.0, math.pi / 2, 0, 0)
    result = rc.solve_theta2(rc.Geometry(1.0, 0.6, 1.0), on_axis, [0.0, 1.0])
    assert list(result.kind) == [rc.SolutionKind.DEGENERATE, rc.SolutionKind.REAL]
    assert list(result.valid) == [False, True]
    assert math.isnan(result.theta[0])


def test_empty_and_scalar_input() -> None:
    empty = rc.solve_theta2(PAPER_GEOMETRY, PAPER_POSE_1, np.array([]))
    assert empty.theta.shape == (0,) and empty.valid.shape == (0,)
    single = rc.solve_theta1(PAPER_GEOMETRY, PAPER_POSE_1, 0.5)
    assert single.theta.shape == (1,)
    ints = rc.solve_theta2(PAPER_GEOMETRY, PAPER_POSE_1, np.array([0, 1], dtype=np.int32))
    assert ints.valid.all()


def test_very_large_array() -> None:
    theta1 = np.linspace(-math.pi, math.pi, 10_000_000)
    result = rc.solve_theta2(PAPER_GEOMETRY, PAPER_POSE_1, theta1, 1)
    assert result.theta.shape == theta1.shape
    assert result.valid.all()
    picks = slice(None, None, 100_003)
    f = rc.closure(PAPER_GEOMETRY, PAPER_POSE_1, theta1[picks], result.theta[picks])
    assert np.abs(f).max() < 1e-15


@pytest.mark.parametrize(
    "theta1, message",
    [
        ([0.0, float("nan")], "NaN"),
        ([float("inf")], "NaN or infinite"),
        (np.zeros((2, 2)), "one-dimensional"),
        (np.array([1 + 2j]), "real numbers"),
        (np.array([True, False]), "real numbers"),
        (["a", "b"], "real numbers"),
    ],
)
def test_bad_angles(theta1: object, message: str) -> None:
    with pytest.raises(rc.InvalidArgumentError, match=message):
        rc.solve_theta2(PAPER_GEOMETRY, PAPER_POSE_1, theta1)


@pytest.mark.parametrize("branch", [2, -1, True, "0", 0.5])
def test_bad_branch(branch: object) -> None:
    with pytest.raises(ValueError, match="branch"):
        rc.solve_theta1(PAPER_GEOMETRY, PAPER_POSE_1, [0.1], branch)  # type: ignore[arg-type]


def test_bad_objects() -> None:
    with pytest.raises(rc.InvalidArgumentError, match="Geometry"):
        rc.solve_theta2((0.25, 0.25, 0.25), PAPER_POSE_1, [0.1])  # type: ignore[arg-type]
    with pytest.raises(rc.InvalidArgumentError, match="Pose"):
        rc.solve_theta2(PAPER_GEOMETRY, np.eye(4), [0.1])  # type: ignore[arg-type]
    with pytest.raises(rc.InvalidArgumentError):
        rc.Geometry(0.25, -0.25, 0.25)


@settings(max_examples=100, deadline=None)
@given(linkages(), st.integers(0, 1))
def test_slope_of_the_solution_matches_the_closure_gradient(
        linkage: tuple[rc.Geometry, rc.Pose], branch: int) -> None:
    """d theta2 / d theta1 along a branch, by central differences of solve_theta2, equals the
    implicit -f_theta1 / f_theta2 of the closure's analytic gradient."""
    geometry, pose = linkage
    theta1 = np.linspace(-math.pi, math.pi, 61)
    h = 1e-6
    centre = rc.solve_theta2(geometry, pose, theta1, branch)
    ahead = rc.solve_theta2(geometry, pose, theta1 + h, branch)
    behind = rc.solve_theta2(geometry, pose, theta1 - h, branch)
    ok = centre.valid & ahead.valid & behind.valid
    if not ok.any():
        return
    _, grad, _ = rc.closure(geometry, pose, theta1[ok], centre.theta[ok], gradients=True)
    # away from the limits, where the slope and its derivatives grow without bound and the
    # differences' truncation error with them
    scale = geometry.l1 * geometry.l2
    regular = (np.abs(grad[:, 1]) > 1e-2 * scale) & (np.abs(grad[:, 0]) < 10 * np.abs(grad[:, 1]))
    implicit = -grad[regular, 0] / grad[regular, 1]
    numeric = np.angle(np.exp(1j * (ahead.theta[ok] - behind.theta[ok])))[regular] / (2 * h)
    assert np.all(np.abs(numeric - implicit) <= 1e-5 * (1 + np.abs(implicit)))
