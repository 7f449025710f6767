"""The visual context learner (paper 6.1) on synthetic rectangles and triangles."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controlbasis.errors import ModelError, VisionError
from controlbasis_plugins.vision.features import random_primitive
from controlbasis_plugins.vision.learner import (
    Case,
    LearnerParams,
    VisualContextLearner,
    angular_error,
    cross_validate,
)
from controlbasis_plugins.vision.vision_bench import render_shape, synthetic_case


def cases(n_each: int, seed: int) -> list[Case]:
    rng = np.random.default_rng(seed)
    return [synthetic_case(shape, rng) for shape in ("rectangle", "triangle") * n_each]


def test_angular_error_modulo_symmetry():
    assert angular_error(0.1, 0.1 + math.pi, 2) == pytest.approx(0.0, abs=1e-12)
    assert angular_error(0.1, 0.1 + math.pi, 1) == pytest.approx(math.pi)
    assert angular_error(0.0, 2 * math.pi / 3 + 0.2, 3) == pytest.approx(0.2)
    assert angular_error(0.3, -2.0, None) == 0.0
    np.testing.assert_allclose(angular_error(np.array([0.0, 0.0]), np.array([3.0, 3.0]), np.array([1, 2])),
                               [3.0, math.pi - 3.0])


def test_cross_validation_learns_orientations_and_grasp_types():
    result = cross_validate(cases(20, seed=0), folds=2, rng=np.random.default_rng(0))
    assert set(result) == {"folds", "median_abs_error_deg", "frac_within_15deg",
                           "frac_no_recommendation", "grasp_type_accuracy"}
    assert len(result["folds"]) == 2 and all(f["n_test"] == 20 for f in result["folds"])
    assert result["median_abs_error_deg"] < 15.0
    assert result["frac_within_15deg"] >= 0.55  # chance is about 0.2
    assert result["grasp_type_accuracy"] >= 0.6  # chance is 0.5
    # Training gets easier with each pass over the training set.
    for fold in result["folds"]:
        assert fold["wrong_per_epoch"][-1] < fold["wrong_per_epoch"][0]


def test_a_wrong_recommendation_triggers_re_estimation_and_new_features():
    rng = np.random.default_rng(1)
    learner = VisualContextLearner(np.random.default_rng(2))
    first = synthetic_case("triangle", rng)
    outcome = learner.learn(first)
    assert outcome.recommendation is None and outcome.re_estimated
    assert len(outcome.new_features) == 1  # a primitive; nothing to expand yet
    assert set(learner.features("three")) == set(outcome.new_features) and not learner.features("two")

    again = learner.learn(first)  # the same experience: now predicted exactly
    assert again.error_deg == pytest.approx(0.0, abs=1e-6)
    assert not again.re_estimated and again.new_features == ()

    turned = Case(first.image, first.hand_orientation + 2.0, "three", first.mu0, 1)
    wrong = learner.learn(turned)
    assert wrong.error_deg > 15.0 and wrong.re_estimated
    if wrong.second_error_deg is None or wrong.second_error_deg > 15.0:
        assert len(wrong.new_features) == 2  # a random primitive and an expansion
        orders = sorted(learner.features("three")[f].order for f in wrong.new_features)
        assert orders == [1, 2]


def test_cylinders_teach_nothing():
    rng = np.random.default_rng(3)
    learner = VisualContextLearner(np.random.default_rng(4))
    cylinder = Case(render_shape("rectangle", 0.0, rng), 0.0, "two", {"two": 0.2}, None)
    outcome = learner.learn(cylinder)
    assert outcome.recommendation is None and not outcome.re_estimated and outcome.new_features == ()
    assert learner.cases == [] and not learner.features("two") and not learner.features("three")
    assert learner.recommend(cylinder.image) is None


def test_unused_features_are_discarded_periodically():
    params = LearnerParams(prune_every=3)
    learner = VisualContextLearner(np.random.default_rng(5), params)
    pruned_any = False
    rng = np.random.default_rng(6)
    for case in cases(6, seed=6):
        # Random labels: nothing is learnable, features keep being generated and dropped.
        noisy = Case(case.image, rng.uniform(-math.pi, math.pi), case.grasp_type, case.mu0, 1)
        outcome = learner.learn(noisy)
        if learner.n_learned % 3 == 0:
            since = learner.n_learned - 3
            for models in learner.sets.values():
                assert all(m.last_used > since or m.born > since for m in models.values())
            pruned_any |= bool(outcome.pruned)
            for fid in outcome.pruned:
                assert fid not in learner.features("two") and fid not in learner.features("three")
        else:
            assert outcome.pruned == ()
    assert pruned_any


def test_recommendation_prefers_the_grasp_type_with_lower_expected_mu0():
    learner = VisualContextLearner(np.random.default_rng(7))
    train = cases(10, seed=8)
    for _ in range(2):
        for case in train:
            learner.learn(case)
    rng = np.random.default_rng(9)
    hits = 0
    for shape, grasp in (("rectangle", "two"), ("triangle", "three")) * 5:
        rec = learner.recommend(synthetic_case(shape, rng).image)
        hits += rec is not None and rec.grasp_type == grasp
        if rec is not None:
            assert rec.expected_mu0 == pytest.approx(learner._expected_mu0(rec.grasp_type, learner.sets[rec.grasp_type][rec.feature_id]), nan_ok=True)
    assert hits >= 7


def test_a_per_type_clock_discards_a_feature_only_after_cases_of_its_type():
    """A feature is consulted only on cases of its own grasp type; on the shared clock a rare
    type's features are discarded for the other type's cases."""
    learner = VisualContextLearner(np.random.default_rng(5), LearnerParams(prune_every=3, prune_clock="per_type"))
    rng = np.random.default_rng(6)
    for k, case in enumerate(cases(9, seed=6)):
        grasp_type = "three" if k % 6 == 5 else "two"  # one case in six is three-fingered
        noisy = Case(case.image, rng.uniform(-math.pi, math.pi), grasp_type, case.mu0, 1)
        before = set(learner.features("three"))
        outcome = learner.learn(noisy)
        if grasp_type == "two":  # the three-fingered set's clock stands still
            assert before <= set(learner.features("three")) and not set(outcome.pruned) & before
        if learner.n_seen[grasp_type] % 3 == 0:
            since = learner.n_seen[grasp_type] - 3
            assert all(m.last_used > since or m.born > since for m in learner.sets[grasp_type].values())
    assert learner.n_seen == {"two": 15, "three": 3}
    back = VisualContextLearner.from_json(json.loads(json.dumps(learner.to_json())), np.random.default_rng(0))
    assert back.n_seen == learner.n_seen
    older = learner.to_json()
    del older["n_seen"]  # files written before the per-type clock: fine on the shared clock only
    with pytest.raises(ModelError, match="n_seen"):
        VisualContextLearner.from_json(older, np.random.default_rng(0))
    older["params"]["prune_clock"] = "shared"
    VisualContextLearner.from_json(older, np.random.default_rng(0))
    with pytest.raises(ModelError, match="prune_clock"):
        LearnerParams(prune_clock="weekly")


def test_checkpoint_round_trip():
    learner = VisualContextLearner(np.random.default_rng(10))
    for case in cases(4, seed=11):
        learner.learn(case)
    data = json.loads(json.dumps(learner.to_json()))  # must be plain JSON
    back = VisualContextLearner.from_json(data, np.random.default_rng(0))
    assert back.n_learned == learner.n_learned and len(back.cases) == len(learner.cases)
    assert {g: set(back.features(g)) for g in ("two", "three")} == {g: set(learner.features(g)) for g in ("two", "three")}
    probe = synthetic_case("triangle", np.random.default_rng(12))
    assert back.recommend(probe.image) == learner.recommend(probe.image)
    np.testing.assert_array_equal(back.cases[0].image, learner.cases[0].image)
    # Learning continues from the checkpoint.
    assert back.learn(probe).recommendation == learner.learn(probe).recommendation


@pytest.mark.parametrize(
    "corrupt",
    [
        lambda d: d.pop("format"),
        lambda d: d.update(params={"n_salient": 0}),
        lambda d: d.update(params={"colour": 1}),
        lambda d: d["cases"][0]["image"].update(shape=[3, 3]),
        lambda d: d["cases"][0].update(grasp_type="four"),
        lambda d: d["sets"].pop("two"),
        lambda d: next(iter(d["sets"]["three"].values()))["presence"].pop(),
        lambda d: next(iter(d["sets"]["three"].values())).update(feature={"reference": 1, "parts": []}),
    ],
)
def test_malformed_checkpoint_is_a_model_error(corrupt):
    learner = VisualContextLearner(np.random.default_rng(13))
    for case in cases(1, seed=14):
        learner.learn(case)
    data = json.loads(json.dumps(learner.to_json()))
    corrupt(data)
    with pytest.raises(ModelError):
        VisualContextLearner.from_json(data, np.random.default_rng(0))


def test_case_validation():
    image = render_shape("triangle", 0.0, np.random.default_rng(15))
    with pytest.raises(VisionError, match="grasp_type"):
        Case(image, 0.0, "four", {}, 1)
    with pytest.raises(VisionError, match="symmetry_order"):
        Case(image, 0.0, "two", {}, 0)
    with pytest.raises(VisionError, match="mu0"):
        Case(image, 0.0, "two", {"five": 0.1}, 2)
    with pytest.raises(VisionError, match="finite"):
        Case(image, math.nan, "two", {}, 2)
    with pytest.raises(VisionError, match="constant"):
        Case(np.zeros((32, 32)), 0.0, "two", {}, 2)
    with pytest.raises(VisionError, match="folds"):
        cross_validate(cases(1, seed=0), folds=5, rng=np.random.default_rng(0))


def test_same_seed_same_learner():
    train = cases(3, seed=16)
    a, b = VisualContextLearner(np.random.default_rng(17)), VisualContextLearner(np.random.default_rng(17))
    for case in train:
        a.learn(case)
        b.learn(case)
    assert json.dumps(a.to_json()) == json.dumps(b.to_json())


def test_a_second_pass_over_the_same_cases_stores_each_case_once():
    train = cases(4, seed=18)
    learner = VisualContextLearner(np.random.default_rng(19))
    for _ in range(3):
        for case in train:
            learner.learn(case)
    assert len(learner.cases) == len(train) and learner.n_learned == 3 * len(train)
    # Every feature holds one measurement per distinct case, so a mode's support counts objects.
    for models in learner.sets.values():
        for model in models.values():
            assert len(model.presence) == len(model.orientation) == len(train)
    # An equal case built anew (as after a checkpoint) is recognised by content, a turned one is not.
    copy = Case(train[0].image.copy(), train[0].hand_orientation, train[0].grasp_type, train[0].mu0,
                train[0].symmetry_order)
    learner.learn(copy)
    assert len(learner.cases) == len(train)
    back = VisualContextLearner.from_json(json.loads(json.dumps(learner.to_json())), np.random.default_rng(0))
    back.learn(copy)
    assert len(back.cases) == len(train)
    back.learn(Case(copy.image, copy.hand_orientation + 1.0, copy.grasp_type, copy.mu0, copy.symmetry_order))
    assert len(back.cases) == len(train) + 1


def test_mixtures_are_refit_on_the_cases_their_feature_is_consulted_in(monkeypatch):
    from controlbasis_plugins.vision import learner as learner_module

    rng = np.random.default_rng(20)
    image = render_shape("triangle", 0.0, rng)
    learner = VisualContextLearner(np.random.default_rng(21))
    # Consulted-to-be: strong responses, offsets near 1.0; the rest respond weakly, anywhere.
    strong = rng.random(30) < 0.4
    presence = np.where(strong, rng.uniform(0.8, 1.0, 30), rng.uniform(0.1, 0.4, 30))
    offsets = np.where(strong, 1.0 + rng.normal(0, 0.05, 30), rng.uniform(-np.pi, np.pi, 30))
    learner.cases = [Case(image, float(o), "three", {"three": 0.1}, 1) for o in offsets]
    feature = random_primitive(learner.measure(image)[0], rng)
    model = learner_module._Model(feature, feature.reference.kind, presence=presence.tolist(), orientation=[0.0] * 30)
    calls = []
    real = learner_module.select_mixture

    def recording(theta, *args, **kwargs):
        calls.append(np.asarray(theta).copy())
        return real(theta, *args, **kwargs)

    monkeypatch.setattr(learner_module, "select_mixture", recording)
    learner._fit("three", model)
    assert len(calls) == 2 and len(calls[0]) == 30
    refit = np.array([np.any(np.abs(calls[1] - o) < 1e-9) for o in offsets])
    assert 3 <= refit.sum() < 30
    assert presence[refit].min() > presence[~refit].max()  # a superlevel set of the responses
    assert abs(model.offset - 1.0) < 0.1 and model.n_correct >= strong.sum() - 1
    calls.clear()
    plain = VisualContextLearner(np.random.default_rng(21), LearnerParams(fit_on_consulted=False))
    plain.cases = learner.cases
    plain._fit("three", learner_module._Model(model.feature, model.family, presence=presence.tolist(), orientation=[0.0] * 30))
    assert len(calls) == 1


def _two_family_learner(k: int) -> VisualContextLearner:
    """Four stored cases: two rectangle-like (two fingers better), two triangle-like
    (three better), and one feature per set whose presences tell them apart."""
    from controlbasis_plugins.vision.learner import _Model

    learner = VisualContextLearner(np.random.default_rng(0), LearnerParams(type_neighbours=k))
    image = render_shape("rectangle", 0.0, np.random.default_rng(1))
    good_two, good_three = {"two": 0.1, "three": 0.5}, {"two": 0.6, "three": 0.2}
    learner.cases = [Case(image, 0.0, g, m, 2) for g, m in
                     (("two", good_two), ("two", good_two), ("three", good_three), ("three", good_three))]
    learner.sets = {"two": {"a": _Model(None, "edgel", presence=[0.9, 0.8, 0.6, 0.7])},
                    "three": {"b": _Model(None, "edgel", presence=[0.2, 0.3, 0.9, 0.8])}}
    return learner


def test_neighbour_mu0_is_the_mean_over_the_nearest_cases():
    learner = _two_family_learner(2)
    assert learner._neighbour_mu0(np.array([0.85, 0.25])) == pytest.approx({"two": 0.1, "three": 0.5})
    assert learner._neighbour_mu0(np.array([0.65, 0.85])) == pytest.approx({"two": 0.6, "three": 0.2})
    learner = _two_family_learner(4)
    assert learner._neighbour_mu0(np.array([0.85, 0.25])) == pytest.approx({"two": 0.35, "three": 0.35})


@pytest.mark.parametrize(("k", "chosen", "expected"), [(0, "three", 0.3), (2, "two", 0.1)])
def test_type_choice_for_an_image_like_the_stored_ones(monkeypatch, k, chosen, expected):
    """Both sets recommend on a rectangle-like image. The per-feature statistic (k = 0)
    pools every case the feature fires on and prefers three fingers; the neighbours
    (k = 2) are the rectangle-like cases, where two fingers did better."""
    from controlbasis_plugins.vision.learner import Recommendation

    learner = _two_family_learner(k)
    presence = {"two": 0.85, "three": 0.25}
    pooled = {"two": 0.35, "three": 0.3}  # what _expected_mu0 would say of these two features
    fid = {"two": "a", "three": "b"}
    monkeypatch.setattr(learner, "measure", lambda image: None)
    monkeypatch.setattr(learner, "_evaluate", lambda g, r: ([fid[g]], np.array([presence[g]]), np.array([0.0])))
    monkeypatch.setattr(learner, "_recommend", lambda g, ids, p, t: Recommendation(0.0, g, ids[0], pooled[g], float(p[0]), 0.5))
    rec = learner.recommend(np.zeros((8, 8)))
    assert rec.grasp_type == chosen and rec.expected_mu0 == pytest.approx(expected)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3"])
def test_type_neighbours_must_be_a_non_negative_integer(bad):
    with pytest.raises(ModelError, match="type_neighbours must be an integer >= 0"):
        LearnerParams(type_neighbours=bad)
    assert LearnerParams.from_json(LearnerParams(type_neighbours=7).to_json()).type_neighbours == 7


def test_an_image_without_salient_points_gets_no_recommendation_not_an_error():
    rng = np.random.default_rng(1)
    learner = VisualContextLearner(np.random.default_rng(2))
    case = synthetic_case("triangle", rng)
    learner.learn(case)
    learner.learn(case)
    blank = np.zeros_like(case.image)
    blank[0, 0] = 255  # an edge, but outside the border
    assert learner.recommend(case.image) is not None
    assert learner.recommend(blank) is None and learner.recommend_for(blank, "three") is None
    with pytest.raises(VisionError, match="no salient points"):
        learner.learn(Case(blank, 0.0, "three", {"three": 0.1}, 3))  # an experience needs something to learn from
