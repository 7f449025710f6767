"""von Mises densities, EM mixtures and ICL model selection."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import integrate, special, stats

from controlbasis.errors import ModelError
from controlbasis_plugins.vision.vonmises import (
    KAPPA_MAX,
    VonMisesMixture,
    a1,
    a1_inverse,
    fit_vonmises_mixture,
    icl,
    log_i0,
    select_mixture,
    vonmises_logpdf,
    vonmises_pdf,
    wrap_angle,
)


def circular_distance(a, b):
    return np.abs(wrap_angle(np.asarray(a) - np.asarray(b)))


def test_log_i0_matches_scipy_and_does_not_overflow():
    k = np.array([0.0, 1e-3, 0.5, 3.0, 50.0, 300.0])
    np.testing.assert_allclose(log_i0(k), np.log(special.i0(k)), rtol=1e-12, atol=1e-15)
    assert not np.isfinite(special.i0(800.0))
    big = log_i0(np.array([800.0, 1e4, 1e6]))
    assert np.all(np.isfinite(big))
    # I0(k) ~ e^k / sqrt(2 pi k) for large k.
    np.testing.assert_allclose(big, [k - 0.5 * math.log(2 * math.pi * k) for k in (800.0, 1e4, 1e6)], rtol=1e-6)


@pytest.mark.parametrize("kappa", [0.0, 0.7, 8.0, 900.0])
def test_density_is_normalised_and_matches_scipy(kappa):
    total, _ = integrate.quad(lambda t: float(vonmises_pdf(t, 0.4, kappa)), -math.pi, math.pi, points=[0.4], limit=200)
    assert total == pytest.approx(1.0, abs=1e-8)
    theta = np.linspace(-3, 3, 7)
    if kappa > 0:
        np.testing.assert_allclose(vonmises_logpdf(theta, 0.4, kappa), stats.vonmises.logpdf(theta, kappa, loc=0.4), rtol=1e-9, atol=1e-9)


def test_a1_inverse_inverts_a1_and_caps_as_r_goes_to_one():
    r = np.linspace(0.0, 0.999, 500)
    kappa = a1_inverse(r)
    np.testing.assert_allclose(a1(kappa[1:]), r[1:], rtol=1e-10)
    assert kappa[0] == 0.0
    assert a1_inverse(1.0) == KAPPA_MAX
    assert a1_inverse(0.999999, kappa_max=50.0) == 50.0
    # Banerjee's approximation is noticeably worse in the middle of the range.
    banerjee = r * (2 - r**2) / (1 - r**2)
    assert np.max(np.abs(a1(banerjee[1:]) - r[1:])) > 1e-3


def test_em_recovers_two_components():
    rng = np.random.default_rng(0)
    theta = np.concatenate([rng.vonmises(0.3, 20, 50), rng.vonmises(2.0, 20, 50)])
    mixture = fit_vonmises_mixture(theta, 2, rng)
    order = np.argsort(mixture.means)
    assert circular_distance(mixture.means[order], [0.3, 2.0]).max() < 0.1
    np.testing.assert_allclose(mixture.weights[order], [0.5, 0.5], atol=0.05)
    assert np.all((mixture.kappas > 10) & (mixture.kappas < 40))
    # EM never does worse than a single component.
    single = fit_vonmises_mixture(theta, 1, rng)
    assert mixture.log_likelihood(theta) > single.log_likelihood(theta)


def test_single_component_is_the_closed_form_estimate():
    rng = np.random.default_rng(1)
    theta = rng.vonmises(-2.8, 5.0, 200)
    m = fit_vonmises_mixture(theta, 1, rng)
    mean = math.atan2(np.sin(theta).mean(), np.cos(theta).mean())
    assert m.means[0] == pytest.approx(mean)
    assert a1(m.kappas[0]) == pytest.approx(np.hypot(np.sin(theta).mean(), np.cos(theta).mean()))


@pytest.mark.parametrize("seed", range(4))
def test_icl_selects_two_components(seed):
    rng = np.random.default_rng(seed)
    theta = np.concatenate([rng.vonmises(0.3, 20, 50), rng.vonmises(2.0, 20, 50)])
    mixture = select_mixture(theta, 4, rng)
    assert mixture.n_components == 2
    assert circular_distance(np.sort(mixture.means), [0.3, 2.0]).max() < 0.1


@pytest.mark.parametrize("seed", range(3))
def test_icl_selects_one_component_and_small_k_for_uniform(seed):
    rng = np.random.default_rng(seed)
    one = select_mixture(rng.vonmises(3.0, 10.0, 60), 4, rng)
    assert one.n_components == 1 and circular_distance(one.means[0], 3.0) < 0.15
    uniform = select_mixture(rng.uniform(-math.pi, math.pi, 100), 4, rng)
    assert uniform.n_components <= 2
    assert uniform.kappas.max() < 3.0 or uniform.n_components == 1


def test_wrap_around_cluster_is_one_component():
    rng = np.random.default_rng(5)
    theta = wrap_angle(rng.vonmises(math.pi, 30.0, 80))  # straddles -pi / pi
    mixture = select_mixture(theta, 3, rng)
    assert mixture.n_components == 1 and circular_distance(mixture.means[0], math.pi) < 0.05


@pytest.mark.parametrize("seed", range(3))
def test_a_component_on_one_angle_is_not_a_candidate(seed):
    # Five angles near 0.1 and one at 1.77: with K = 2 the second component sits on 1.77
    # alone at the kappa cap, and its likelihood gain beats ICL's penalty.
    theta = np.array([0.107, -0.03, -0.122, 1.77, 0.527, 0.217])
    plain = select_mixture(theta, 3, np.random.default_rng(seed), min_component_support=0.0)
    assert plain.n_components == 2 and np.sort(plain.support(theta)) == pytest.approx([1.0, 5.0], abs=1e-3)
    assert plain.kappas.max() == KAPPA_MAX
    mixture = select_mixture(theta, 3, np.random.default_rng(seed))
    assert mixture.n_components == 1 and mixture.kappas[0] < 10.0
    # Two clusters of three are two components still.
    pairs = np.array([0.1, 0.15, 0.2, 2.0, 2.1, 2.2])
    two = select_mixture(pairs, 3, np.random.default_rng(seed))
    assert two.n_components == 2 and two.support(pairs) == pytest.approx([3.0, 3.0], abs=1e-3)


def test_support_sums_responsibilities_over_members():
    m = VonMisesMixture([0.5, 0.5], [0.3, -1.5], [20.0, 20.0])
    theta = wrap_angle(np.array([0.3, 0.3 + np.pi, -1.5]))
    np.testing.assert_allclose(m.support(theta), m.responsibilities(theta).sum(axis=0))
    np.testing.assert_allclose(m.support(theta, np.array([2, 2, 1])), [2.0, 1.0], atol=1e-6)


def test_icl_is_complete_log_likelihood_minus_penalty():
    m = VonMisesMixture(np.array([0.3, 0.7]), np.array([0.0, 2.0]), np.array([5.0, 10.0]))
    theta = np.array([0.1, -0.2, 1.9, 2.2, 2.0])
    comp = np.log(m.weights) + np.array(
        [[vonmises_logpdf(t, mu, k) for mu, k in zip(m.means, m.kappas)] for t in theta]
    )
    expected = comp.max(axis=1).sum() - 0.5 * (3 * 2 - 1) * math.log(5)
    assert icl(theta, m) == pytest.approx(expected)
    assert m.n_parameters == 5
    assert np.array_equal(m.hard_assignments(theta), [0, 0, 1, 1, 1])
    np.testing.assert_allclose(m.responsibilities(theta).sum(axis=1), 1.0)


def test_fit_is_deterministic_given_the_generator():
    theta = np.random.default_rng(9).vonmises(1.0, 3.0, 40)
    a = select_mixture(theta, 3, np.random.default_rng(3))
    b = select_mixture(theta, 3, np.random.default_rng(3))
    assert a.to_json() == b.to_json()


def test_identical_angles_cap_kappa():
    m = fit_vonmises_mixture(np.full(5, 0.25), 1, np.random.default_rng(0))
    assert m.kappas[0] == KAPPA_MAX and m.means[0] == pytest.approx(0.25)
    assert np.isfinite(m.log_likelihood(np.full(5, 0.25)))


def test_json_round_trip_and_validation():
    m = VonMisesMixture([0.25, 0.75], [0.5, -3.0], [4.0, 12.0])
    back = VonMisesMixture.from_json(json.loads(json.dumps(m.to_json())))
    for name in ("weights", "means", "kappas"):
        np.testing.assert_allclose(getattr(back, name), getattr(m, name))
    for bad in (
        None,
        {"weights": [1.0], "means": [0.0]},
        {"weights": [1.0], "means": [0.0], "kappas": [1.0], "extra": 1},
        {"weights": [0.5], "means": [0.0], "kappas": [1.0]},
        {"weights": [1.0], "means": ["0"], "kappas": [1.0]},
        {"weights": [1.0], "means": [0.0], "kappas": [-1.0]},
        {"weights": [0.5, 0.5], "means": [0.0], "kappas": [1.0, 2.0]},
    ):
        with pytest.raises(ModelError):
            VonMisesMixture.from_json(bad)


def test_bad_fit_arguments():
    rng = np.random.default_rng(0)
    with pytest.raises(ModelError, match="K"):
        fit_vonmises_mixture([0.1, 0.2], 3, rng)
    with pytest.raises(ModelError, match="no angles"):
        select_mixture([], 2, rng)
    with pytest.raises(ModelError, match="finite"):
        select_mixture([0.0, np.nan], 2, rng)
    assert select_mixture([0.4], 3, rng).n_components == 1


@pytest.mark.parametrize("seed", [0, 1])
def test_symmetric_observations_are_one_component_modulo_their_period(seed):
    # Offsets of order-2 objects (rectangles) are known modulo pi: drawn around 0.5 and
    # reported as 0.5 or 0.5 + pi at random; order-1 objects (triangles) around -1.5.
    rng = np.random.default_rng(seed)
    axial = rng.vonmises(0.5, 30.0, 40) + np.pi * rng.integers(0, 2, 40)
    plain = rng.vonmises(-1.5, 30.0, 20)
    theta = wrap_angle(np.concatenate([axial, plain]))
    orders = np.array([2] * 40 + [1] * 20)
    full_circle = select_mixture(theta, 4, rng)
    assert full_circle.n_components == 3  # 0.5, 0.5 + pi and -1.5
    mixture = select_mixture(theta, 4, rng, orders=orders)
    assert mixture.n_components == 2
    axial_mode = int(np.argmax(mixture.weights))
    assert mixture.weights[axial_mode] == pytest.approx(40 / 60, abs=0.02)
    # The axial mode is 0.5 or its equivalent 0.5 - pi; its kappa is the draws' (not halved by a split).
    assert min(circular_distance(mixture.means[axial_mode], 0.5), circular_distance(mixture.means[axial_mode], 0.5 - np.pi)) < 0.1
    assert 15.0 < mixture.kappas[axial_mode] < 60.0
    assert circular_distance(mixture.means[1 - axial_mode], -1.5) < 0.1
    drawn = mixture.likeliest_members(theta, orders)
    assert (circular_distance(drawn[:40], mixture.means[axial_mode]) < np.pi / 2).all()  # the nearer equivalent
    np.testing.assert_allclose(drawn[40:], theta[40:])
    assignments = mixture.hard_assignments(theta, orders)
    assert (assignments[:40] == axial_mode).all() and (assignments[40:] != axial_mode).all()
    # The set likelihood: each member equally likely a priori.
    expected = sum(
        np.log(np.mean([np.exp(mixture.log_density(np.array([t + 2 * np.pi * r / n]))[0]) for r in range(n)]))
        for t, n in zip(theta, orders)
    )
    assert mixture.log_likelihood(theta, orders) == pytest.approx(expected, rel=1e-10)


def test_orders_of_one_are_the_plain_fit():
    rng = np.random.default_rng(3)
    theta = wrap_angle(np.concatenate([rng.vonmises(0.0, 8.0, 30), rng.vonmises(2.5, 8.0, 30)]))
    plain = fit_vonmises_mixture(theta, 2, np.random.default_rng(4))
    ones = fit_vonmises_mixture(theta, 2, np.random.default_rng(4), orders=np.ones(60, dtype=int))
    np.testing.assert_allclose(ones.means, plain.means, atol=1e-9)
    np.testing.assert_allclose(ones.kappas, plain.kappas, rtol=1e-9)
    assert icl(theta, plain, np.ones(60, dtype=int)) == pytest.approx(icl(theta, plain), rel=1e-12)
    for bad in (np.ones(59, dtype=int), np.zeros(60, dtype=int), [1.5] * 60, [None] * 60):
        with pytest.raises(ModelError, match="orders"):
            fit_vonmises_mixture(theta, 2, rng, orders=bad)
