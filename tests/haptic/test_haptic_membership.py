"""Eq. 1 and the Bayesian membership pattern."""

import math
import time

import numpy as np
import pytest
from scipy import integrate

from controlbasis.errors import ModelError
from controlbasis_plugins.haptic.membership import (
    MembershipEstimator,
    log_membership,
    membership,
)
from controlbasis_plugins.haptic.models import DynamicModel, phase_observations

# A and B share a start region and separate: A converges fast to 0.2, B slowly to 0.6.
A = DynamicModel("T1", K=0.5, eps0=0.2, sigma2=1e-4, domain=(0.15, 1.6), n_points=20)
B = DynamicModel("T1", K=0.1, eps0=0.6, sigma2=1e-4, domain=(0.55, 1.6), n_points=20)
C = DynamicModel("T1", K=0.3, eps0=0.0, sigma2=1e-4, domain=(0.0, 0.3), n_points=20)


def trajectory(model, eps_start, n, rng=None, noise=0.0):
    eps = [eps_start]
    for _ in range(n):
        eps.append(eps[-1] - model.K * (eps[-1] - model.eps0))
        if rng is not None:
            eps[-1] += noise * rng.standard_normal()
    return phase_observations(eps)


def test_membership_is_eq_1_and_zero_outside_the_domain():
    o = [1.0, -0.39]  # A predicts -0.4: eta = 0.01 = one sigma
    expected = 1 / 1.45 / math.sqrt(2 * math.pi * 1e-4) * math.exp(-0.5)
    assert membership(A, o) == pytest.approx(expected)
    assert log_membership(A, o) == pytest.approx(math.log(expected))
    assert membership(A, [0.1, 0.0]) == 0.0 and membership(B, [1.7, 0.0]) == 0.0
    assert log_membership(A, [2.0, 0.0]) == -math.inf


def test_membership_integrates_to_one_over_its_domain():
    total, _ = integrate.dblquad(
        lambda rate, eps: membership(A, [eps, rate]),
        *A.domain,
        lambda eps: A.predict(eps) - 0.1,
        lambda eps: A.predict(eps) + 0.1,
    )
    assert total == pytest.approx(1.0, abs=1e-6)


def test_vectorised_likelihoods_match_the_scalar_formula():
    estimator = MembershipEstimator([A, B, C], threshold=0.2)
    for o in ([1.0, -0.3], [0.56, -0.001], [0.2, -0.05], [3.0, 0.0]):
        expected = [log_membership(m, o) for m in (A, B, C)]
        np.testing.assert_allclose(estimator.log_likelihoods(o), expected)


def test_a_sequence_of_model_a_ends_with_pattern_a():
    rng = np.random.default_rng(0)
    estimator = MembershipEstimator([A, B, C], threshold=0.2)
    assert estimator.pattern == frozenset()
    patterns = [estimator.update(o) for o in trajectory(A, 1.5, 12, rng, noise=0.005)]
    assert patterns[-1] == {0}
    assert estimator.posterior[0] > 0.99
    assert estimator.posterior.sum() == pytest.approx(1.0)


def test_an_ambiguous_start_yields_both_then_resolves():
    # Near eps = 0.65 A predicts -0.225 and B -0.005; an observation halfway fits both.
    estimator = MembershipEstimator([A, B], threshold=0.2)
    ambiguous = [0.65, -0.115]
    e_a, e_b = ambiguous[1] - A.predict(0.65), ambiguous[1] - B.predict(0.65)
    assert e_a == pytest.approx(-e_b)
    assert estimator.update(ambiguous) == {0, 1}
    for o in trajectory(B, 0.64, 6):
        pattern = estimator.update(o)
    assert pattern == {1}


def test_a_switch_of_dynamics_is_tracked_despite_long_history():
    # Fifteen probes of B, then the trajectory follows D, which overlaps B's domain.
    D = DynamicModel("T1", K=0.4, eps0=0.5, sigma2=1e-4, domain=(0.5, 1.2), n_points=20)
    estimator = MembershipEstimator([A, B, C, D], threshold=0.2)
    for o in trajectory(B, 1.5, 15):
        estimator.update(o)
    assert estimator.pattern == {1}
    after = [estimator.update(o) for o in trajectory(D, 0.78, 4)]
    assert after[0] == {3}  # the posterior floor lets D take over at once


def test_one_outlier_does_not_remove_a_model_for_good():
    estimator = MembershipEstimator([A, B], threshold=0.2)
    observations = trajectory(B, 1.5, 10)
    observations[3] = [0.5, A.predict(0.5)]  # a wild probe outside B's domain
    patterns = [estimator.update(o) for o in observations]
    assert patterns[3] == {0}
    assert patterns[4] == {1}


def test_observation_outside_every_domain_changes_nothing():
    estimator = MembershipEstimator([B, C], threshold=0.3)
    assert estimator.update([0.4, -0.01]) == frozenset()
    estimator.update([1.0, -0.04])
    before = estimator.posterior
    assert estimator.update([0.4, -0.01]) == {0}
    np.testing.assert_array_equal(estimator.posterior, before)
    assert estimator.n_observations == 1  # only the observation inside a domain was folded in


def test_when_no_model_passes_the_top_one_is_the_pattern():
    twins = [A, A, A]
    estimator = MembershipEstimator(twins, threshold=0.5, prior=[1.0, 1.2, 1.0])
    assert estimator.update([1.0, -0.4]) == {1}


def test_prior_shifts_the_posterior_and_reset_restores_it():
    estimator = MembershipEstimator([A, B], threshold=0.2, prior=[3.0, 1.0])
    np.testing.assert_allclose(estimator.posterior, [0.75, 0.25])
    estimator.update([1.0, -0.4])
    assert estimator.n_observations == 1 and estimator.pattern == {0}
    estimator.reset()
    np.testing.assert_allclose(estimator.posterior, [0.75, 0.25])
    assert estimator.pattern == frozenset() and estimator.n_observations == 0


@pytest.mark.parametrize(
    "kwargs",
    [dict(threshold=0.0), dict(threshold=1.5), dict(threshold=0.2, prior=[1.0]),
     dict(threshold=0.2, prior=[1.0, -1.0]), dict(threshold=1e-5), dict(threshold=0.2, hazard=1.0),
     dict(threshold=0.2, hazard=-0.1)],
)
def test_bad_estimator_arguments_raise_model_error(kwargs):
    with pytest.raises(ModelError):
        MembershipEstimator([A, B], **kwargs)


def test_a_hazard_bounds_how_long_old_evidence_holds_the_pattern():
    # Two models over the same eps range, about 10 nats apart per observation.
    a = DynamicModel("T1", K=0.5, eps0=0.2, sigma2=1e-2, domain=(0.0, 2.0), n_points=20)
    b = DynamicModel("T1", K=0.1, eps0=0.6, sigma2=1e-2, domain=(0.0, 2.0), n_points=20)
    eps = np.random.default_rng(3).uniform(0.8, 1.5, 60)

    def probes_to_switch(estimator):
        for e in eps[:40]:
            estimator.update([e, float(a.predict(e))])
        assert estimator.pattern == frozenset({0})
        for n, e in enumerate(eps[40:], start=1):
            if estimator.update([e, float(b.predict(e))]) == frozenset({1}):
                return n
        return None

    # With hazard h the other model keeps prior mass >= h/2 before each observation, so one
    # observation of b suffices; without it, forty observations of a must be outweighed.
    assert probes_to_switch(MembershipEstimator([a, b], threshold=0.5, hazard=0.3)) == 1
    sticky = probes_to_switch(MembershipEstimator([a, b], threshold=0.5, floor=1e-300))
    assert sticky is None or sticky > 10


def test_the_hazard_mixes_the_prior_in_with_weight_h_before_each_observation():
    """With hazard h the prediction step is (1 - h) posterior + h prior, then Bayes' rule."""
    h, prior = 0.3, np.array([0.25, 0.75])
    estimator = MembershipEstimator([A, B], threshold=0.2, prior=[1.0, 3.0], hazard=h)
    posterior = prior.copy()
    # observations about halfway between A's and B's predictions: no model reaches the floor
    for e, shift in ((0.65, 0.001), (0.7, -0.002), (0.8, 0.0015)):
        o = [e, 0.5 * (A.predict(e) + B.predict(e)) + shift]
        likelihood = np.array([membership(A, o), membership(B, o)])
        posterior = ((1 - h) * posterior + h * prior) * likelihood
        posterior /= posterior.sum()
        estimator.update(o)
        np.testing.assert_allclose(estimator.posterior, posterior, rtol=1e-9)


def test_update_is_fast_enough_for_every_probe():
    models = [
        DynamicModel("T1", K=0.05 + 0.01 * k, eps0=0.02 * k, sigma2=1e-4,
                     domain=(0.02 * k, 2.0), n_points=10)
        for k in range(60)
    ]
    estimator = MembershipEstimator(models, threshold=0.1)
    observations = trajectory(models[7], 1.8, 2000)
    start = time.perf_counter()
    for o in observations:
        estimator.update(o)
    per_update = (time.perf_counter() - start) / len(observations)
    assert per_update < 2e-4, f"{per_update * 1e6:.0f} us per update"


@pytest.mark.parametrize("o", [(float("nan"), 0.0), (0.5, float("nan")), (float("inf"), 0.0)])
def test_a_non_finite_observation_is_an_error_not_ignored(o):
    with pytest.raises(ModelError, match="must be finite"):
        membership(A, o)
    with pytest.raises(ModelError, match="must be finite"):
        MembershipEstimator([A, B], 0.5).update(o)
