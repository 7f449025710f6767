"""Visual feature families through cb_visual_features: the built-ins, the contract checker,
schedule names, and a third-party family mixed into the learner."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from controlbasis.checks import check_plugin, check_visual_feature_family
from controlbasis.errors import ModelError, PluginError, ScheduleError
from controlbasis.kernel import Kernel
from controlbasis.vision import VisualSettings
from controlbasis_plugins.vision.features import Feature
from controlbasis_plugins.vision.learner import LearnerParams, VisualContextLearner, cross_validate
from controlbasis_plugins.vision.vision_bench import synthetic_case

sys.path.insert(0, str(Path(__file__).parent))  # histogram_family, importable by dotted name

from histogram_family import HistogramFamily, HistogramPlugin

MIXED = ("edgel", "texel", "histogram")


def cases(n_each: int, seed: int):
    rng = np.random.default_rng(seed)
    return [synthetic_case(shape, rng) for shape in ("rectangle", "triangle") * n_each]


def test_the_built_ins_come_through_the_hook_and_share_their_filtering():
    kernel = Kernel(entry_points=False)
    assert {"edgel", "texel"} <= set(kernel.visual_feature_families)
    edgel, texel = kernel.visual_feature_family("edgel"), kernel.visual_feature_family("texel")
    assert edgel.measure == texel.measure and edgel.evaluate == texel.evaluate
    assert LearnerParams().features == ("edgel", "texel")
    assert check_plugin("controlbasis_plugins.vision.plugin") == []


@pytest.mark.parametrize("name", ["edgel", "texel"])
def test_the_built_ins_keep_the_family_contract(name):
    check_visual_feature_family(Kernel(entry_points=False).visual_feature_family(name, VisualSettings((1.0, 2.0))))


def test_a_family_json_names_its_reference_kind():
    texel = Kernel(entry_points=False).visual_feature_family("texel")
    rng = np.random.default_rng(0)
    feature = texel.sample(texel.measure(synthetic_case("triangle", rng).image), rng)
    assert isinstance(feature, Feature) and feature.reference.kind == "texel"
    data = json.loads(json.dumps(texel.to_json(feature)))
    data["reference"]["kind"] = "edgel"
    with pytest.raises(Exception, match="texel reference"):
        texel.from_json(data)


def test_unknown_family_names_get_a_did_you_mean():
    kernel = Kernel(entry_points=False)
    with pytest.raises(ScheduleError, match=r"unknown visual feature family 'texle' \(did you mean 'texel'\?\)"):
        kernel.visual_feature_family("texle")
    with pytest.raises(ScheduleError, match="learner.features\\[1\\].*'edgle'.*did you mean 'edgel'"):
        VisualContextLearner(np.random.default_rng(0), LearnerParams(features=("texel", "edgle")), kernel=kernel)
    with pytest.raises(ModelError, match="features"):
        LearnerParams(features=())


def test_a_schedule_naming_an_unknown_family_is_refused_at_check(tmp_path):
    from controlbasis.schedule import load_schedule

    root = Path(__file__).parents[2] / "schedules"
    default = 'features = ["edgel", "texel"]'
    for name in ("visual_context", "visual_context_shapes", "haptic_then_visual"):
        text = (root / f"{name}.toml").read_text()
        assert text.count(default) == 1
        path = tmp_path / f"{name}.toml"
        path.write_text(text.replace(default, 'features = ["edgel", "texl"]'))
        schedule = load_schedule(path)
        with pytest.raises(ScheduleError, match=r"features\[1\]: unknown visual feature family 'texl' "
                                                r"\(did you mean 'texel'\?\)"):
            Kernel.for_schedule(schedule).check(schedule)
    path.write_text(text.replace(default, 'features = ["edgel", "edgel"]'))
    schedule = load_schedule(path)
    with pytest.raises(ScheduleError, match=r"features\[1\]: 'edgel' is listed twice"):
        Kernel.for_schedule(schedule).check(schedule)


def test_the_checker_refuses_a_broken_family():
    class TooPresent(HistogramFamily):
        def evaluate(self, features, responses):
            presence, theta = super().evaluate(features, responses)
            return presence + 0.5, theta

    class Unseeded(HistogramFamily):
        def sample(self, responses, rng):
            return super().sample(responses, np.random.default_rng())

    class Lax(HistogramFamily):
        def from_json(self, data):
            return tuple(data["histogram"])

    check_visual_feature_family(HistogramFamily())
    for family, message in ((TooPresent(), r"\[0, 1\]"), (Unseeded(), "same seed"), (Lax(), "must raise VisionError"),
                            (object(), "not a VisualFeatureFamily")):
        with pytest.raises(PluginError, match=message):
            check_visual_feature_family(family)


def test_a_third_party_family_mixes_into_the_learner():
    kernel = Kernel([HistogramPlugin()], entry_points=False)
    assert check_plugin(HistogramPlugin()) == []
    params = LearnerParams(features=MIXED, restarts=1, em_max_iter=30)
    train = cases(6, seed=1)

    def trained():
        learner = VisualContextLearner(np.random.default_rng(2), params, kernel=kernel)
        for case in train * 2:
            learner.learn(case)
        return learner

    learner = trained()
    families = {m.family for g in ("two", "three") for m in learner.sets[g].values()}
    assert "histogram" in families and families & {"edgel", "texel"}
    assert json.dumps(learner.to_json()) == json.dumps(trained().to_json())  # deterministic
    back = VisualContextLearner.from_json(json.loads(json.dumps(learner.to_json())), np.random.default_rng(0),
                                          kernel=kernel)
    probe = cases(2, seed=3)
    for case in probe:
        a, b = learner.recommend(case.image), back.recommend(case.image)
        assert (a is None) == (b is None) and (a is None or (a.feature_id, a.theta_h) == (b.feature_id, b.theta_h))
    histogram_ids = [fid for fid, m in learner.sets["two"].items() if m.family == "histogram"]
    assert all(learner.order("two", fid) == 1 for fid in histogram_ids)
    # A learner whose kernel lacks the family cannot read the checkpoint.
    with pytest.raises(ScheduleError, match="histogram"):
        VisualContextLearner.from_json(learner.to_json(), np.random.default_rng(0), kernel=Kernel(entry_points=False))

    result = cross_validate(cases(8, seed=4), folds=2, rng=np.random.default_rng(5), params=params, max_epochs=2,
                            kernel=kernel)
    assert len(result["folds"]) == 2 and math.isfinite(result["median_abs_error_deg"])


def test_a_reduced_visual_experiment_runs_with_a_third_party_family(tmp_path, monkeypatch):
    from experiment_runs import reduced, run

    monkeypatch.setenv("CONTROLBASIS_CACHE", str(tmp_path / "cache"))
    path = reduced("visual_context", tmp_path, evaluation=4, cylinder=1, rectangular_prism=5, triangular_prism=5,
                   candidates=4, max_epochs=1, oracle="false")
    text = path.read_text().replace('experiment = "visual_context"',
                                    'experiment = "visual_context"\nplugins = ["histogram_family"]', 1)
    path.write_text(text.replace('features = ["edgel", "texel"]', f"features = {json.dumps(MIXED)}", 1))
    summary = run(path, tmp_path / "out", workers=2)  # the learning workers reach the family by module name
    assert summary["orientation_prediction"]["n_test"] == 10 and summary["grasping"]["visual"]["n"] == 4
    saved = json.loads((tmp_path / "out" / "visual_learner.json").read_text())
    assert saved["params"]["features"] == list(MIXED)
    families = {m["family"] for models in saved["sets"].values() for m in models.values()}
    assert families <= set(MIXED) and families
