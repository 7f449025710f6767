"""Degenerate and malformed grasp input (MATH.md 2): which error, or which number, each gives."""

import math

import numpy as np
import pytest

from controlbasis.errors import GraspError
from controlbasis_plugins.grasp.mu0 import COINCIDENT_DISTANCE, MU0_CAP, mu0, mu0_batch
from controlbasis_plugins.grasp.mu0_bench import linprog_mu0_baseline
from controlbasis_plugins.grasp.wrench import DegenerateGraspError, wrench_residual

from exact_planar import exact_planar_mu0

OPPOSED = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])


def both(points, normals, beta=0.75):
    """mu0 of one grasp, by mu0 and by mu0_batch (which must agree)."""
    single = mu0(np.asarray(points, float), np.asarray(normals, float), beta)
    batch = mu0_batch(np.asarray(points, float)[None], np.asarray(normals, float)[None], beta)
    assert batch.shape == (1,) and (batch[0] == single or (math.isnan(batch[0]) and math.isnan(single)))
    return single


def test_degenerate_error_is_a_grasp_error():
    assert issubclass(DegenerateGraspError, GraspError)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("gap", [0.0, 1e-15, 1e-10, COINCIDENT_DISTANCE])
def test_coincident_contacts_raise_whatever_the_direction(axis, gap):
    # Formerly 1e-15 m along x gave mu0 = 0 and along y inf: the direction was rounding noise.
    offset = np.zeros(3)
    offset[axis] = gap
    points = np.stack([np.zeros(3), offset])
    with pytest.raises(DegenerateGraspError, match="coincide"):
        mu0(points, OPPOSED)
    with pytest.raises(DegenerateGraspError, match="coincide"):
        mu0_batch(points[None], OPPOSED[None])
    others = np.array([[0.0, 0.05, 0.0], [0.03, 0.03, 0.01]]), np.array([[0.0, -1.0, 0.0], [-1.0, -1.0, 0.0]])
    for k in (3, 4):  # the exact three-contact path, then CasADi
        p, n = np.vstack([points, others[0][: k - 2]]), np.vstack([OPPOSED, others[1][: k - 2]])
        with pytest.raises(DegenerateGraspError, match="coincide"):
            mu0(p, n)
        with pytest.raises(DegenerateGraspError, match="coincide"):
            mu0_batch(p[None], n[None])


def test_contacts_just_apart_are_a_grasp():
    points = np.array([[0.0, 0.0, 0.0], [1e-8, 0.0, 0.0]])
    assert both(points, OPPOSED) == 0.0


@pytest.mark.parametrize("length, match", [(1e-11, "is zero"), (0.0, "is zero"), (1e200, "not a direction")])
def test_tiny_or_huge_normals_are_malformed_not_degenerate(length, match):
    # A 1e-11 normal used to be normalised (mu0 0); a 1e200 one overflowed to a zero normal.
    points = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]])
    normals = OPPOSED * [[length], [1.0]]
    calls = [lambda: mu0(points, normals), lambda: mu0_batch(points[None], normals[None]),
             lambda: wrench_residual(points, normals)]
    for call in calls:
        with pytest.raises(GraspError, match=match) as caught, np.errstate(over="ignore"):
            call()
        assert not isinstance(caught.value, DegenerateGraspError)


def test_normals_of_other_lengths_are_normalised():
    points = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]])
    unit = np.array([[0.6, 0.8, 0.0], [-1.0, 0.0, 0.0]])
    for scale in (1e-5, 0.3, 7.0, 1e5):
        assert both(points, unit * [[scale], [1.0]]) == both(points, unit)


@pytest.mark.parametrize(
    "points, normals",
    [
        ([[0, 0, 0], [0.01, 0, 0]], [[np.nan, 0, 0], [-1, 0, 0]]),
        ([[0, 0, 0], [0.01, 0, 0]], [[0, 0, 0], [-1, 0, 0]]),
        ([[0, 0], [0.01, 0]], [[1, 0], [-1, 0]]),
        (np.eye(7, 3), np.eye(7, 3) + 1),
    ],
)
def test_malformed_input_raises_plain_grasp_error(points, normals):
    with pytest.raises(GraspError) as caught:
        mu0(np.array(points, dtype=float), np.array(normals, dtype=float))
    assert not isinstance(caught.value, DegenerateGraspError)


def test_two_contacts_apply_the_cap():
    points = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]])
    for cos, expected in [(1e-11, math.inf), (5e-11, math.inf), (1e-10, 1e10), (2e-10, 5e9)]:
        normals = np.array([[cos, math.sqrt(1.0 - cos * cos), 0.0], [-1.0, 0.0, 0.0]])
        value = both(points, normals, 0.0)
        assert value == expected or abs(value / expected - 1.0) < 1e-6
        assert value == math.inf or value <= MU0_CAP


def test_perpendicular_normals_give_inf():
    points = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0]])
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    for beta in (0.0, 0.5, 0.75, 1.0):
        assert both(points, normals, beta) == math.inf
        assert both(points[:2], normals[:2], beta) == math.inf


@pytest.mark.parametrize("beta, expected", [(0.0, 0.0), (0.5, 0.0), (0.75, math.inf), (1.0, math.inf)])
def test_three_point_bending_is_solved_not_refused(beta, expected):
    # Loads (1, 2, 1) by the lever rule: feasible without friction iff beta <= 1/2.
    points = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.1, 0.0, 0.0]])
    normals = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    assert both(points, normals, beta) == pytest.approx(expected, abs=1e-12)


def test_collinear_triples_agree_with_linprog():
    rng = np.random.default_rng(7)
    for _ in range(8):  # on a line in the plane z = 0, normals in that plane, then turned in 3-D
        x = np.sort(rng.uniform(-0.05, 0.05, 3))
        points = np.stack([x, np.zeros(3), np.zeros(3)], 1)
        heading = rng.choice([np.pi / 2, -np.pi / 2], 3) + rng.normal(0.0, 0.6, 3)
        normals = np.stack([np.cos(heading), np.sin(heading), np.zeros(3)], 1)
        turn = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        for beta in (0.0, 0.5, 0.75):
            ours = mu0(points @ turn.T + [0.1, -0.2, 0.3], normals @ turn.T, beta)
            reference = linprog_mu0_baseline(points, normals, beta)
            assert math.isinf(ours) == math.isinf(reference)
            if math.isfinite(ours) and reference < 100.0:
                assert abs(math.atan(ours) - math.atan(reference)) <= 1e-6


def _collinear_triples(rng, count):
    """Random collinear triples on the x axis with normals in the plane z = 0."""
    for _ in range(count):
        x = np.sort(rng.uniform(-0.05, 0.05, 3))
        points = np.stack([x, np.zeros(3), np.zeros(3)], 1)
        heading = rng.choice([np.pi / 2, -np.pi / 2], 3) + rng.normal(0.0, 0.6, 3)
        yield points, np.stack([np.cos(heading), np.sin(heading), np.zeros(3)], 1)


@pytest.mark.parametrize("beta", [0.0, 0.5, 0.75])
def test_collinear_triples_agree_with_the_exact_rational_reference(beta):
    # Two of these (seed 11) were off by 1.2e-6 and 1.5e-6 rad: daqp points that broke a
    # load row by 5e-7 passed a 1e-7 * |f| check, and at beta = 0 the bracketing stalled
    # high where the infimum leaves a contact unloaded. Measured since: 1.5e-8 at worst.
    rng = np.random.default_rng(11)
    for points, normals in _collinear_triples(rng, 10):
        turn = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        ours = mu0(points @ turn.T + [0.1, -0.2, 0.3], normals @ turn.T, beta)
        exact = exact_planar_mu0(points[:, :2], normals[:, :2], beta)
        assert math.isinf(ours) == math.isinf(exact)
        if math.isfinite(exact):
            assert abs(math.atan(ours) - math.atan(exact)) <= 1e-6


def test_the_exact_reference_knows_textbook_grasps():
    # Two opposed contacts need no friction; tilted by 30 degrees each they need tan 30.
    opposed = exact_planar_mu0([[0.0, 0.0], [0.1, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], 0.75)
    tilt = math.radians(30.0)
    tilted = exact_planar_mu0([[0.0, 0.0], [0.1, 0.0]],
                              [[math.cos(tilt), math.sin(tilt)], [-math.cos(tilt), math.sin(tilt)]], 0.75)
    parallel = exact_planar_mu0([[0.0, 0.0], [0.1, 0.0]], [[0.0, 1.0], [0.0, 1.0]], 0.75)
    assert opposed == 0.0 and tilted == pytest.approx(math.tan(tilt), rel=1e-12)
    assert math.isinf(parallel)  # both push the same way: no internal force


def test_a_collinear_grasp_in_a_batch_is_answered_as_alone():
    points = np.array([[[0, 0, 0], [0.05, 0, 0], [0.1, 0, 0]], [[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0]]], float)
    normals = np.array([[[0, 1, 0], [0, -1, 0], [0, 1, 0]], [[1, 1, 0], [-1, 0, 0], [0, -1, 0]]], float)
    for beta in (0.0, 0.5, 0.75):
        batch = mu0_batch(points, normals, beta)
        single = [mu0(p, n, beta) for p, n in zip(points, normals)]
        assert batch[0] == single[0]
        assert abs(math.atan(batch[1]) - math.atan(single[1])) <= 1e-12
