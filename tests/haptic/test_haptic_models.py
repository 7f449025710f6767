"""Fitting, pruning and storing models of control dynamics."""

import json

import numpy as np
import pytest

from controlbasis.errors import ModelError
from controlbasis_plugins.haptic.models import (
    SIGMA2_FLOOR,
    DynamicModel,
    ModelSet,
    build_models,
    fit_model,
    phase_observations,
    prune_redundant,
)


def epoch(rng, K, eps0, eps_start, n=25, noise=0.0):
    """Residuals of eps_{t+1} = eps_t - K (eps_t - eps0) + noise, as observations."""
    eps = [eps_start]
    for _ in range(n):
        eps.append(eps[-1] - K * (eps[-1] - eps0) + (noise and noise * rng.standard_normal()))
    return phase_observations(eps)


def test_phase_observations_are_forward_differences():
    obs = phase_observations([1.0, 0.6, 0.5])
    np.testing.assert_allclose(obs, [[1.0, -0.4], [0.6, -0.1]])


@pytest.mark.parametrize("K, eps0", [(0.3, 0.2), (0.1, 0.05), (0.6, 0.8)])
def test_fit_recovers_known_dynamics_from_noisy_segments(K, eps0):
    rng = np.random.default_rng(7)
    obs = epoch(rng, K, eps0, eps_start=eps0 + 1.5, n=40, noise=0.003)
    model = fit_model(obs, "T1", tag="box")
    assert model.K == pytest.approx(K, abs=0.02)
    assert model.eps0 == pytest.approx(eps0, abs=0.03)
    assert model.sigma2 == pytest.approx(0.003**2, rel=0.5)
    assert model.domain[0] < obs[:, 0].min() and model.domain[1] > obs[:, 0].max()
    assert (model.controller, model.n_points, model.tag) == ("T1", 40, "box")


def test_sigma2_is_the_unbiased_residual_variance_and_the_domain_its_widened_range():
    """sigma2 = SSR / (n - 2) of the line fit; the domain reaches max(DOMAIN_MARGIN x range,
    2 sigma) past the observed eps on each side."""
    from controlbasis_plugins.haptic.models import DOMAIN_MARGIN

    rng = np.random.default_rng(12)
    for eps_start, noise, margin_decides in ((1.5, 0.003, True), (0.25, 0.02, False)):
        obs = epoch(rng, 0.3, 0.2, eps_start=eps_start, n=12, noise=noise)
        model = fit_model(obs, "T1")
        assert (DOMAIN_MARGIN * np.ptp(obs[:, 0]) > 2 * np.sqrt(model.sigma2)) == margin_decides
        design = np.column_stack([np.ones(len(obs)), obs[:, 0]])
        coefficients, *_ = np.linalg.lstsq(design, obs[:, 1], rcond=None)
        ssr = float(np.sum((obs[:, 1] - design @ coefficients) ** 2))
        assert model.sigma2 == pytest.approx(ssr / (len(obs) - 2), rel=1e-9)
        gap = max(DOMAIN_MARGIN * np.ptp(obs[:, 0]), 2 * np.sqrt(model.sigma2))
        assert model.domain == pytest.approx((obs[:, 0].min() - gap, obs[:, 0].max() + gap), rel=1e-12)


def test_a_stationary_epoch_needs_its_mean_rate_within_three_standard_errors():
    """Every eps alike: a stationary model when the mean eps_dot is within three standard
    errors of zero, None (a drift with no equilibrium) beyond."""
    wiggle = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0]) * 0.01  # std 0.01, mean 0
    standard_error = 0.01 / np.sqrt(len(wiggle))
    for errors, fitted in ((2.5, True), (3.5, False)):
        obs = np.column_stack([np.full(len(wiggle), 0.4), wiggle + errors * standard_error])
        model = fit_model(obs, "T2")
        assert (model is not None) == fitted, errors
        if fitted:
            assert (model.K, model.eps0) == (0.0, 0.4)


def test_noise_free_fit_is_exact_and_floored():
    model = fit_model(epoch(None, 0.25, 0.1, 1.0, n=10), "T12")
    assert model.K == pytest.approx(0.25) and model.eps0 == pytest.approx(0.1)
    assert model.sigma2 == SIGMA2_FLOOR


def test_immediate_convergence_gives_a_point_model():
    model = fit_model([[0.4, 0.0]], "T2")
    assert (model.K, model.eps0, model.n_points) == (0.0, 0.4, 1)
    assert model.domain[0] < 0.4 < model.domain[1]
    assert model.sigma2 == SIGMA2_FLOOR
    stationary = fit_model([[0.4, 1e-5], [0.4, -1e-5], [0.4, 0.0]], "T2")
    assert stationary.K == 0.0 and stationary.eps0 == pytest.approx(0.4)


def test_unidentifiable_epochs_give_none():
    assert fit_model(np.empty((0, 2)), "T1") is None
    assert fit_model([[0.4, -0.2]], "T1") is None  # moving, but one point: no equilibrium
    assert fit_model([[0.5, -0.1], [0.4, -0.1], [0.3, -0.1]], "T1") is None  # constant drift


def test_fit_rejects_bad_shapes_and_nan():
    with pytest.raises(ModelError, match="shape"):
        fit_model(np.zeros((3, 3)), "T1")
    with pytest.raises(ModelError, match="NaN"):
        fit_model([[0.1, np.nan]], "T1")


def model(controller="T1", K=0.3, eps0=0.2, sigma2=1e-4, domain=(0.2, 1.0), n=10, tag=None):
    return DynamicModel(controller, K, eps0, sigma2, domain, n, tag)


def test_pruning_keeps_distinct_models_and_merges_near_duplicates():
    a = model(K=0.30, eps0=0.20, domain=(0.2, 1.0), n=10, tag="box")
    a_twin = model(K=0.305, eps0=0.201, domain=(0.15, 1.2), n=30, tag="cyl")
    b = model(K=0.10, eps0=0.60, domain=(0.6, 1.5))
    c = model(K=0.60, eps0=0.05, sigma2=4e-4)
    other = model(controller="T2", K=0.30, eps0=0.20)  # same theta, other controller
    kept = prune_redundant([a, b, a_twin, c, other], delta=0.1)
    assert len(kept) == 4
    merged = kept[1]  # the twin has more points, so it represents the pair
    assert (merged.K, merged.n_points, merged.tag) == (0.305, 40, "box+cyl")
    assert merged.domain == (0.15, 1.2)
    assert b in kept and c in kept and other in kept
    assert len(prune_redundant([a, b, a_twin, c], delta=0.0)) == 4


def test_pruning_scale_resists_one_wild_equilibrium():
    models = [model(K=0.3, eps0=0.1 * k) for k in range(1, 20)]
    wild = model(K=1e-4, eps0=500.0)  # would shrink the eps0 range 300-fold
    assert len(prune_redundant(models + [wild], delta=0.05)) == 20


def test_build_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    datasets = {
        "T1": [epoch(rng, 0.3, 0.2, 1.5, noise=0.002) for _ in range(4)]
        + [epoch(rng, 0.1, 0.7, 1.6, noise=0.002)],
        "T12": [epoch(rng, 0.5, 0.05, 1.0, noise=0.002), np.empty((0, 2))],
    }
    tags = {"T1": ["box"] * 4 + ["tri"], "T12": ["cyl", "cyl"]}
    models = build_models(datasets, delta=0.5, tags=tags)
    counts = models.counts()
    assert counts["datasets"] == 7 and counts["fitted"] == 6
    assert counts["per_controller"]["T1"]["retained"] == 2
    assert counts["per_controller"]["T12"] == {"datasets": 2, "fitted": 1, "retained": 1}
    path = tmp_path / "models.json"
    models.save(path)
    assert ModelSet.load(path) == models
    assert [m.tag for m in ModelSet.load(path).for_controller("T1")] == ["box", "tri"]
    with pytest.raises(ModelError, match="did you mean"):
        models.for_controller("T21")


@pytest.mark.parametrize(
    "corrupt, message",
    [
        (lambda d: d["models"][0].update(sigma2=-1.0), r"models\[0\]\.sigma2"),
        (lambda d: d["models"][0].update(domain=[0.5, 0.1]), r"eps_min < eps_max"),
        (lambda d: d["models"][0].pop("K"), r"missing keys \['K'\]"),
        (lambda d: d["models"][0].update(n_points=1.5), "n_points"),
        (lambda d: d.update(version=99), "version"),
        (lambda d: d.update(datasets={"T1": -1}), "datasets"),
        # JSON's true is no count, though Python's True == 1
        (lambda d: d["models"][0].update(n_points=True), r"models\[0\]\.n_points: expected a positive integer"),
        (lambda d: d.update(fitted={"T1": True}), "fitted: expected an object of non-negative integers"),
        (lambda d: d["models"][0].update(tag=3), r"models\[0\]\.tag: expected a string or null"),
    ],
)
def test_malformed_model_files_raise_model_error(tmp_path, corrupt, message):
    path = tmp_path / "models.json"
    ModelSet((model(),), delta=0.1, datasets={"T1": 1}, fitted={"T1": 1}).save(path)
    data = json.loads(path.read_text())
    corrupt(data)
    path.write_text(json.dumps(data))
    with pytest.raises(ModelError, match=message):
        ModelSet.load(path)


def test_tags_must_match_the_epochs_one_for_one():
    """build_models refuses tags that are not one per epoch rather than tagging the wrong ones."""
    rng = np.random.default_rng(2)
    epochs = [epoch(rng, 0.3, 0.2, 1.5, noise=0.002) for _ in range(3)]
    with pytest.raises(ModelError, match=r"build_models: 2 tags for 3 epochs of 'T1'"):
        build_models({"T1": epochs}, delta=0.5, tags={"T1": ["box", "cyl"]})


def test_unparsable_model_file_raises_model_error(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text("{not json")
    with pytest.raises(ModelError, match="broken.json"):
        ModelSet.load(path)
