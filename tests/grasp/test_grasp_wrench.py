"""Wrench residual, its gradient, and input validation (plugins/controlbasis_plugins/grasp/wrench.py)."""

import numpy as np
import pytest

from controlbasis.errors import GraspError
from controlbasis_plugins.grasp.wrench import (
    DEFAULT_LENGTH_SCALE,
    contact_wrenches,
    reference_point,
    residual_and_gradient,
    residual_gradient,
    residual_gradient_batch,
    squared_residual,
    squared_residual_batch,
    wrench_residual,
    wrench_residual_batch,
)


def random_grasp(rng, k):
    return rng.normal(scale=0.04, size=(k, 3)), rng.normal(size=(k, 3))


def test_antipodal_pair_has_zero_residual():
    points = np.array([[-0.03, 0.0, 0.0], [0.03, 0.0, 0.0]])
    normals = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    assert squared_residual(points, normals) == pytest.approx(0.0, abs=1e-30)
    np.testing.assert_allclose(residual_gradient(points, normals), 0.0, atol=1e-15)


def test_wrenches_by_hand():
    # Two contacts; centroid c = (0, 0.01, 0). Contact 0 at (0.02, 0, 0) pushing +y:
    # arm (0.02, -0.01, 0) x (0, 1, 0) = (0, 0, 0.02), divided by L = 0.05 -> 0.4.
    points = np.array([[0.02, 0.0, 0.0], [-0.02, 0.02, 0.0]])
    normals = np.array([[0.0, 2.0, 0.0], [0.0, 0.0, -1.0]])  # normalised inside
    w = contact_wrenches(points, normals)
    np.testing.assert_allclose(reference_point(points), [0.0, 0.01, 0.0])
    np.testing.assert_allclose(w[0], [0, 1, 0, 0, 0, 0.4])
    # arm (-0.02, 0.01, 0) x (0, 0, -1) = (-0.01, -0.02, 0) / 0.05
    np.testing.assert_allclose(w[1], [0, 0, -1, -0.2, -0.4, 0])
    np.testing.assert_allclose(wrench_residual(points, normals), w.sum(axis=0))


def test_torque_scaling_and_rigid_invariance():
    rng = np.random.default_rng(3)
    p, n = random_grasp(rng, 3)
    rho = wrench_residual(p, n, length_scale=0.1)
    rho2 = wrench_residual(p, n, length_scale=0.05)
    np.testing.assert_allclose(rho[:3], rho2[:3])
    np.testing.assert_allclose(rho[3:] * 2, rho2[3:])
    # A translation leaves eps unchanged (the centroid moves with the contacts) ...
    assert squared_residual(p + [0.3, -1.0, 2.0], n) == pytest.approx(squared_residual(p, n))
    # ... and so does a rotation of points and normals together.
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    assert squared_residual(p @ q.T, n @ q.T) == pytest.approx(squared_residual(p, n))


@pytest.mark.parametrize("k", [1, 2, 3, 4, 6])
@pytest.mark.parametrize("scale", [DEFAULT_LENGTH_SCALE, 0.2])
def test_gradient_matches_finite_differences(k, scale):
    rng = np.random.default_rng(10 + k)
    for _ in range(5):
        p, n = random_grasp(rng, k)
        grad = residual_gradient(p, n, scale)
        step = 1e-7
        numeric = np.zeros_like(p)
        for i in range(k):
            for d in range(3):
                dp = np.zeros_like(p)
                dp[i, d] = step
                numeric[i, d] = (squared_residual(p + dp, n, scale) - squared_residual(p - dp, n, scale)) / (2 * step)
        np.testing.assert_allclose(grad, numeric, rtol=1e-6, atol=1e-6)


def test_gradient_descent_reduces_eps():
    rng = np.random.default_rng(5)
    p, n = random_grasp(rng, 3)
    eps0 = squared_residual(p, n)
    p1 = p - 1e-5 * residual_gradient(p, n)
    assert squared_residual(p1, n) < eps0


def test_batch_equals_single():
    rng = np.random.default_rng(6)
    P = rng.normal(scale=0.04, size=(7, 3, 3))
    N = rng.normal(size=(7, 3, 3))
    np.testing.assert_allclose(wrench_residual_batch(P, N), [wrench_residual(p, n) for p, n in zip(P, N)])
    np.testing.assert_allclose(squared_residual_batch(P, N), [squared_residual(p, n) for p, n in zip(P, N)])
    np.testing.assert_allclose(residual_gradient_batch(P, N), [residual_gradient(p, n) for p, n in zip(P, N)])


def test_residual_and_gradient_are_the_separate_functions_bit_for_bit():
    rng = np.random.default_rng(7)
    for k in (2, 3, 4):
        for scale in (DEFAULT_LENGTH_SCALE, 0.1):
            points, normals = random_grasp(rng, k)  # normals not unit: both paths normalise them
            rho, gradient = residual_and_gradient(points, normals, scale)
            assert np.array_equal(rho, wrench_residual(points, normals, scale))
            assert np.array_equal(gradient, residual_gradient(points, normals, scale))
    with pytest.raises(GraspError, match="zero"):
        residual_and_gradient(np.zeros((2, 3)) + [[0, 0, 0], [0.01, 0, 0]], np.zeros((2, 3)))
    with pytest.raises(GraspError, match="length_scale"):
        residual_and_gradient(*random_grasp(rng, 3), 0.0)


def test_normals_are_normalised():
    rng = np.random.default_rng(8)
    p, n = random_grasp(rng, 3)
    np.testing.assert_allclose(wrench_residual(p, n * [[3.0], [0.1], [7.0]]), wrench_residual(p, n))


@pytest.mark.parametrize(
    "points, normals, match",
    [
        (np.zeros((2, 2)), np.ones((2, 2)), "shape"),
        (np.zeros((2, 3)), np.ones((3, 3)), "shape of points"),
        (np.zeros((0, 3)), np.ones((0, 3)), "at least 1"),
        (np.array([[0.0, np.nan, 0.0]]), np.ones((1, 3)), "points contain NaN"),
        (np.zeros((1, 3)), np.array([[np.inf, 0.0, 0.0]]), "normals contain NaN or inf"),
        (np.zeros((2, 3)), np.array([[1.0, 0, 0], [0.0, 0, 0]]), "normal at index \\[1\\] is zero"),
        ([["a", 0, 0]], [[1, 0, 0]], "numeric"),
    ],
)
def test_bad_input_raises(points, normals, match):
    with pytest.raises(GraspError, match=match):
        wrench_residual(points, normals)


def test_bad_length_scale_and_batch_shape():
    p, n = np.zeros((2, 3)), np.eye(3)[:2]
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(GraspError, match="length_scale"):
            squared_residual(p, n, bad)
    with pytest.raises(GraspError, match=r"\(N, k, 3\)"):
        squared_residual_batch(p, n)


@pytest.mark.parametrize("shapes", [((3,), (3,)), ((4, 3), (4, 3)), ((7, 2, 3), (7, 2, 3)), ((3,), (4, 3)),
                                    ((5, 1, 3), (5, 2, 3))])
def test_the_fast_cross_product_is_bitwise_numpys(shapes):
    from controlbasis_plugins.grasp.wrench import cross

    rng = np.random.default_rng(len(shapes[1]))
    for _ in range(50):
        a, b = rng.normal(size=shapes[0]) * 10.0 ** rng.integers(-6, 6), rng.normal(size=shapes[1])
        assert np.array_equal(cross(a, b), np.cross(a, b))


@pytest.mark.parametrize("shape", [(3,), (4, 3), (7, 2, 3)])
def test_the_fast_norms_and_centroid_are_bitwise_numpys(shape):
    from controlbasis_plugins.grasp.wrench import row_norms

    rng = np.random.default_rng(len(shape))
    for _ in range(50):
        v = rng.normal(size=shape) * 10.0 ** rng.integers(-6, 6)
        assert np.array_equal(row_norms(v), np.linalg.norm(v, axis=-1))
        assert np.array_equal(row_norms(v, keepdims=True), np.linalg.norm(v, axis=-1, keepdims=True))
        if v.ndim > 1:
            assert np.array_equal(reference_point(v), v.mean(axis=-2))
