"""The visual context experiment: labelled data and its cache, angle conventions, bad input,
and a reduced run of schedules/visual_context.toml (summary fields, figures)."""

import dataclasses
import functools
import json
import math
import types

import numpy as np
import pytest
from experiment_runs import reduced

from controlbasis import hookimpl
from controlbasis.artifacts import read_json, write_json
from controlbasis.errors import ModelError, ScheduleError, VisionError
from controlbasis.experiment import ExperimentSpec
from controlbasis_plugins.dart.camera import world_yaw_to_image_angle
from controlbasis_plugins.experiments import visual, visual_data
from controlbasis_plugins.experiments.common import QualityModel
from controlbasis_plugins.experiments.trials import WorldConfig
from controlbasis_plugins.experiments.visual_data import (
    CameraModel,
    DataModel,
    DataSettings,
    best_orientation,
    build_data,
    load_data,
    smoothed,
)
from controlbasis_plugins.grasp.controller import ControllerParams
from controlbasis_plugins.vision.learner import Recommendation

STATS = {"n", "frac_above_0_7", "mean_score", "median_probes", "frac_single_probe", "frac_over_20_probes"}
PRISMS = ("rectangular_prism", "triangular_prism")


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CONTROLBASIS_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def kernel_for(schedule):
    """A kernel that knows the experiment, registering it here if plugin.py does not yet."""
    from controlbasis.kernel import Kernel
    from controlbasis_plugins.experiments.common import WorldModel

    kernel = Kernel.for_schedule(schedule)
    if "visual_context" in kernel.experiments:
        return kernel
    plugin = types.ModuleType("visual_context_test_plugin")

    @hookimpl
    def cb_experiments():
        return [ExperimentSpec("visual_context", visual.run, visual.VisualParameters, learners=("visual_features",),
                               world=WorldModel)]

    plugin.cb_experiments = cb_experiments
    return Kernel.for_schedule(schedule, plugins=[plugin])


def run(path, out, **kwargs):
    from controlbasis.runs.runner import run_schedule
    from controlbasis.schedule import load_schedule

    schedule = load_schedule(path)
    return read_json(run_schedule(kernel_for(schedule), schedule, out, progress=False, **kwargs))


def tiny_settings(cache_dir=None, seed=0, **data) -> DataSettings:
    model = DataModel(**({"objects": {"rectangular_prism": 2, "triangular_prism": 1}, "candidates": 4,
                          "cache_dir": cache_dir} | data))
    return DataSettings(seed, model, CameraModel(), WorldConfig(), ControllerParams(), QualityModel(beta=0.75), 20)


# --- data ---------------------------------------------------------------------------------------


def test_objects_are_new_shapes_or_poses_of_a_fixed_pool():
    from controlbasis_plugins.experiments.trials import TrialSetup, begin_trial

    fresh = [visual_data.visual_object(0, "triangular_prism", 0, "p", i) for i in range(4)]
    assert len({tuple(np.round(o.polygon.ravel(), 9)) for o in fresh}) == 4
    # With 0 the object is the one begin_trial samples for the same phase and index.
    world = types.SimpleNamespace(reseed=lambda rng: None, reset=lambda obj, yaw: setattr(world, "obj", obj))
    begin_trial(world, TrialSetup("triangular_prism", 0.0, 0, "p", 2))
    np.testing.assert_array_equal(world.obj.polygon, fresh[2].polygon)
    np.testing.assert_array_equal(world.obj.pose, fresh[2].pose)
    pooled = [visual_data.visual_object(0, "triangular_prism", 2, "p", i) for i in range(6)]
    shapes = [tuple(np.round(o.polygon.ravel(), 9)) for o in pooled]
    assert len(set(shapes)) == 2 and shapes[0] == shapes[2] == shapes[4] and shapes[1] == shapes[3] == shapes[5]
    assert len({round(o.yaw, 9) for o in pooled}) == 6  # every object in its own pose
    for shapes in (0, 1):
        kinds = [visual_data.visual_object(0, "triangular_prism", shapes, "p", i, "equilateral") for i in range(4)]
        assert {o.symmetry_order for o in kinds} == {3}


def test_smoothing_pools_equivalent_orientations():
    yaws = np.array([0.0, math.pi / 2, math.pi, 3 * math.pi / 2])
    values = np.array([1.0, 0.0, 0.5, 0.0])
    # With symmetry 2, yaw 0 and yaw pi are the same grasp: their runs are averaged.
    assert smoothed(values, yaws, np.array([0.0]), 2, 0.05)[0] == pytest.approx(0.75)
    assert smoothed(values, yaws, np.array([0.0]), 1, 0.05)[0] == pytest.approx(1.0)
    best = best_orientation(np.array([0.9, 0.9, 0.9, 0.9]), np.array([30, 2, 30, 2]), yaws, 2,
                            probe_cost=0.3, timeout=50, width=math.pi / 4)
    assert best["hand_yaw"] == pytest.approx(math.pi / 2, abs=math.radians(1))  # fewest probes wins
    assert best["score"] == pytest.approx(0.9) and best["mu0"] == pytest.approx(0.1)


def test_data_is_labelled_cached_and_loaded_not_recomputed(tmp_path, monkeypatch):
    settings = tiny_settings(str(tmp_path / "here"))
    data, loaded = build_data(settings)
    assert not loaded and len(data) == 3 and data.images.shape == (3, 128, 128)
    assert data.images.dtype == np.float32 and data.scores.shape == data.probes.shape == (3, 2, 4)
    assert (settings.cache_folder() / "images.npz").exists() and settings.cache_folder().parent == tmp_path / "here"
    for label in data.labels:
        assert label["grasp_type"] in ("two", "three")
        # The learner gets image angles: camera yaw minus the hand's world yaw.
        expected = world_yaw_to_image_angle(label["hand_yaw"], settings.camera.yaw)
        assert label["hand_image_angle"] == pytest.approx(expected)
    cases = data.cases()
    assert [c.hand_orientation for c in cases] == [lab["hand_image_angle"] for lab in data.labels]
    assert [c.symmetry_order for c in cases] == [lab["symmetry_order"] for lab in data.labels]
    # The learner ranks grasp types by the label's own criterion: mu0 penalised by probes.
    for case, label in zip(cases, data.labels):
        assert case.mu0 == pytest.approx({g: 1.0 - label["best"][g]["utility"] for g in ("two", "three")})
        assert case.mu0[case.grasp_type] == pytest.approx(min(case.mu0.values()))

    def no_recomputing(task):
        raise AssertionError("the cached data set was recomputed")

    monkeypatch.setattr(visual_data, "label_object", no_recomputing)
    again, loaded = build_data(settings)
    assert loaded and again.labels == data.labels
    np.testing.assert_array_equal(again.images, data.images)
    # Anything that changes the data changes the key.
    assert tiny_settings(str(tmp_path / "here"), seed=1).key() != settings.key()
    assert tiny_settings(str(tmp_path / "here"), candidates=6).key() != settings.key()
    free = dataclasses.replace(settings, control=ControllerParams(planar=False))
    assert free.key() != settings.key()  # labels found with the other probe geometry
    assert tiny_settings(str(tmp_path / "here"), triangles="equilateral").key() != settings.key()
    # The default triangles keep the key data sets had before the option existed.
    assert "triangles" not in settings.describe()["data"]


def test_an_interrupted_labelling_continues_where_it_stopped(tmp_path, monkeypatch):
    reference, _ = build_data(tiny_settings(str(tmp_path / "reference")))
    settings = tiny_settings(str(tmp_path / "here"))
    label_object, labelled = visual_data.label_object, []

    @functools.wraps(label_object)
    def killed_at_the_third(task):
        if len(labelled) == 2:
            raise KeyboardInterrupt  # as a kill: nothing after it runs
        labelled.append(task[1:])
        return label_object(task)

    monkeypatch.setattr(visual_data, "label_object", killed_at_the_third)
    with pytest.raises(KeyboardInterrupt):
        build_data(settings)
    assert not (settings.cache_folder() / "labels.json").exists()
    labelled.clear()
    monkeypatch.setattr(visual_data, "label_object", functools.wraps(label_object)(
        lambda task: labelled.append(task[1:]) or label_object(task)))
    data, loaded = build_data(settings)
    assert not loaded and len(labelled) == 1  # the two labelled before the kill were kept
    assert data.labels == reference.labels
    np.testing.assert_array_equal(data.images, reference.images)
    np.testing.assert_array_equal(data.scores, reference.scores)
    assert not settings.cache_folder().with_name(settings.cache_folder().name + ".partial").exists()


def test_default_cache_folder_is_the_environment_variable(cache):
    assert tiny_settings().cache_folder().parent == cache


def test_a_corrupt_cache_is_refused(tmp_path):
    settings = tiny_settings(str(tmp_path))
    build_data(settings)
    folder = settings.cache_folder()
    labels = read_json(folder / "labels.json")

    broken = json.loads(json.dumps(labels))
    del broken["labels"][0]["grasp_type"]
    write_json(folder / "labels.json", broken)
    with pytest.raises(ModelError, match="corrupt visual data cache.*labels\\[0\\]"):
        build_data(settings)

    write_json(folder / "labels.json", labels | {"labels": labels["labels"][:2]})  # arrays hold 3 objects
    with pytest.raises(ModelError, match="images must be"):
        load_data(folder)

    write_json(folder / "labels.json", labels)
    with pytest.raises(ModelError, match="other settings"):
        load_data(folder, tiny_settings(str(tmp_path), seed=5))

    (folder / "images.npz").write_bytes(b"not an npz")
    with pytest.raises(ModelError, match="cannot read NPZ"):
        build_data(settings)
    (folder / "labels.json").write_text("{ nope")
    with pytest.raises(ModelError, match="cannot read JSON"):
        build_data(settings)


# --- recommendations ----------------------------------------------------------------------------


class FixedLearner:
    def __init__(self, recommendation):
        self.recommendation = recommendation

    def recommend(self, image):
        from controlbasis_plugins.vision.filters import validate_image

        validate_image(image)
        return self.recommendation


def test_recommendation_is_turned_into_controller_and_world_yaw():
    camera = CameraModel(yaw=0.4).camera()
    image = np.random.default_rng(0).random((128, 128)).astype(np.float32)
    rec = Recommendation(theta_h=1.0, grasp_type="three", feature_id="three-1", expected_mu0=0.1, presence=0.9, ksd=0.8)
    labels, yaw, _ = visual.recommend_grasp(FixedLearner(rec), image, camera)
    assert labels == ("T", "1", "2")
    assert yaw == pytest.approx(0.4 - 1.0)
    assert world_yaw_to_image_angle(yaw, 0.4) == pytest.approx(1.0)  # and back
    assert visual.recommend_grasp(FixedLearner(None), image, camera) is None


@pytest.mark.parametrize("image, message", [
    (np.zeros((64, 64), np.float32) + np.eye(64, dtype=np.float32), "shape"),
    (np.zeros((128, 128, 3), np.float32), "shape"),
    (np.ones((128, 128), np.int32), "dtype"),
    (np.full((128, 128), 0.5, np.float32), "constant"),
    (np.full((128, 128), np.nan, np.float32), "NaN"),
    ([[0.0, 1.0]], "numpy array"),
])
def test_bad_images_raise_clear_errors(image, message):
    from controlbasis_plugins.vision.learner import VisualContextLearner

    learner = VisualContextLearner(np.random.default_rng(0))
    with pytest.raises(VisionError, match=message):
        visual.recommend_grasp(learner, image, CameraModel().camera())


def test_a_learner_file_that_does_not_parse_is_refused(tmp_path):
    path = tmp_path / "visual_learner.json"
    path.write_text('{"format": "controlbasis.visual_context_learner/1", "params": {}}')
    with pytest.raises(ModelError, match="visual_learner.json"):
        visual.load_learner(path, np.random.default_rng(0))
    path.write_text("[1, 2")
    with pytest.raises(ModelError, match="cannot read JSON"):
        visual.load_learner(path, np.random.default_rng(0))


# --- the experiment -----------------------------------------------------------------------------


def small(tmp_path):
    return reduced("visual_context", tmp_path, evaluation=6, cylinder=1, rectangular_prism=7,
                   triangular_prism=7, candidates=8, max_epochs=1, oracle="false")


def test_the_oracle_grasps_each_test_object_from_its_own_best_labelled_grasp(tmp_path):
    path = reduced("visual_context", tmp_path, evaluation=6, cylinder=1, rectangular_prism=7,
                   triangular_prism=7, candidates=8, max_epochs=1, oracle="true")
    summary = run(path, tmp_path / "oracle", workers=2)
    oracle, two = summary["grasping"]["oracle"], summary["grasping"]["native_two"]
    assert STATS <= set(oracle) and oracle["n"] == 6 and set(oracle["per_family"]) == set(PRISMS)
    # The best of 2 x 8 candidate grasps of the same object beats one random orientation.
    assert oracle["mean_score"] >= two["mean_score"]
    assert oracle["median_probes"] <= two["median_probes"]
    # The Fig. 16 checks applied to the oracle: what any recommendation could meet.
    assert set(summary["oracle_targets"]) == set(PRISMS)
    for family, reach in summary["oracle_targets"].items():
        cell = {c: summary["grasping"][c]["per_family"][family] for c in ("native_two", "native_three", "oracle")}
        assert reach["score_at_least_best_native"] == (
            cell["oracle"]["frac_above_0_7"] >= max(cell["native_two"]["frac_above_0_7"], cell["native_three"]["frac_above_0_7"]))
        assert reach["median_probes_halved"] == (
            cell["oracle"]["median_probes"] <= 0.5 * min(cell["native_two"]["median_probes"], cell["native_three"]["median_probes"]))
        assert set(reach) == set(summary["targets"][family])
    assert {"fig16_scores.png", "fig16_probes.png"} <= set(summary["figures"])


def test_reduced_run_summary_figures_and_cache(tmp_path):
    path = small(tmp_path)
    summary = run(path, tmp_path / "a", workers=2)
    assert summary["experiment"] == "visual_context" and summary["seed"] == 0
    orientation = summary["orientation_prediction"]
    assert {"folds", "n_test", "median_abs_error_deg", "frac_within_15deg"} <= set(orientation)
    assert orientation["folds"] == 2 and orientation["n_test"] == 14  # the cylinder is not tested
    assert sum(f["n_test"] for f in orientation["per_family"].values()) == 14
    assert set(orientation["per_family"]) == set(PRISMS)
    assert 0.0 <= orientation["median_abs_error_deg"] <= 180.0
    for name in ("native_two", "native_three", "visual"):
        table = summary["grasping"][name]
        assert STATS <= set(table) and table["n"] == 6
        assert set(table["per_family"]) == set(PRISMS)
        assert all(STATS == set(t) and t["n"] == 3 for t in table["per_family"].values())
        assert 0.0 <= table["frac_single_probe"] <= 1.0 and 0.0 <= table["frac_over_20_probes"] <= 1.0
    visual_table = summary["grasping"]["visual"]
    recommended = sum(sum(c.values()) for c in visual_table["controllers"].values())
    assert recommended + visual_table["fallbacks"] == 6
    assert set(summary["targets"]) == set(PRISMS) and "oracle_targets" not in summary
    assert summary["data"]["n_objects"] == 15 and summary["data"]["per_family"]["cylinder"] == 1
    for name in ("fig13_mixtures.png", "fig15_orientation_errors.png", "fig16_scores.png", "fig16_probes.png"):
        assert (tmp_path / "a" / "figures" / name).read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "a" / "visual_learner.json").exists()
    assert summary["timing"]["data_cached"] is False

    second = run(path, tmp_path / "b", workers=1)
    assert second["timing"]["data_cached"] is True
    strip = lambda s: {k: v for k, v in s.items() if k != "timing"}  # noqa: E731
    assert json.dumps(strip(second), sort_keys=True) == json.dumps(strip(summary), sort_keys=True)


def test_unknown_family_in_parameters_is_a_schedule_error(tmp_path):
    path = small(tmp_path)
    path.write_text(path.read_text().replace('grasp_families = ["rectangular_prism"', 'grasp_families = ["rectangle_prism"'))
    with pytest.raises(ScheduleError, match="did you mean 'rectangular_prism'"):
        run(path, tmp_path / "out")


@pytest.mark.slow
def test_full_visual_experiment_primes_grasps(tmp_path):
    """The full run with the paper's objects (seed 0): vision meets all three Fig. 16
    findings on both families, as a perfect recommendation does; its figures go in the
    closing note."""
    from pathlib import Path

    from experiment_runs import run

    summary = run(Path(__file__).parents[2] / "schedules" / "visual_context.toml", tmp_path / "full")
    assert summary["data"]["per_family"] == {"cylinder": 6, "rectangular_prism": 60, "triangular_prism": 60}
    assert summary["data"]["candidates"] == 48
    for family in PRISMS:
        assert all(summary["targets"][family].values()), (family, summary["targets"][family])
        assert all(summary["oracle_targets"][family].values()), (family, summary["oracle_targets"][family])
    # The paper's other finding: far more grasps that take a single probe.
    for family in PRISMS:
        cells = {c: summary["grasping"][c]["per_family"][family]["frac_single_probe"] for c in ("native_two", "native_three", "visual")}
        assert cells["visual"] >= 3 * max(cells["native_two"], cells["native_three"], 0.02), (family, cells)


@pytest.mark.slow
def test_full_visual_experiment_on_new_shapes(tmp_path):
    """The variant with a new random shape in every image (seed 0): vision beats both
    natives' scores on both families and removes the rectangles' long trials; on triangles
    the probe findings are out of reach even of the oracle (README)."""
    from pathlib import Path

    from experiment_runs import run

    summary = run(Path(__file__).parents[2] / "schedules" / "visual_context_shapes.toml", tmp_path / "shapes")
    for family in PRISMS:
        assert summary["targets"][family]["score_at_least_best_native"], family
    assert summary["targets"]["rectangular_prism"]["long_trials_nearly_gone"]
    rect = {c: summary["grasping"][c]["per_family"]["rectangular_prism"]["median_probes"] for c in ("native_two", "visual")}
    assert rect["visual"] <= 0.6 * rect["native_two"], rect
    # Each object's own best labelled grasp beats both natives' scores on both families.
    assert all(reach["score_at_least_best_native"] for reach in summary["oracle_targets"].values())


def test_the_paper_protocol_schedule_differs_from_the_shapes_one_only_in_its_objects():
    from pathlib import Path

    from controlbasis import load_schedule

    schedules = Path(__file__).parents[2] / "schedules"
    paper, shapes = (load_schedule(schedules / f"{name}.toml").model_dump()
                     for name in ("visual_context", "visual_context_shapes"))
    data = paper["parameters"]["data"]
    assert (data["shapes_per_family"], data["triangles"]) == (1, "equilateral")
    assert shapes["parameters"]["data"]["shapes_per_family"] == 0 and "triangles" not in shapes["parameters"]["data"]
    for s in (paper, shapes):
        for key in ("name", "description", "source"):
            s.pop(key, None)
        s["parameters"]["data"].pop("triangles", None)
        del s["parameters"]["data"]["shapes_per_family"]
    assert paper == shapes


def test_the_schedule_learner_table_reaches_every_learner_parameter():
    """A new LearnerParams field is either settable from [parameters.learner] or left out
    here on purpose (memory and geometry limits of feature generation)."""
    import pydantic
    from controlbasis_plugins.vision.learner import LearnerParams

    left_out = set(LearnerParams.__dataclass_fields__) - set(visual.LearnerModel.model_fields)
    assert left_out == {"cache_images", "min_part_distance", "max_part_distance"}
    params = visual.LearnerModel(type_neighbours=3, prune_clock="per_type").params()
    assert (params.type_neighbours, params.prune_clock) == (3, "per_type")
    with pytest.raises(pydantic.ValidationError):
        visual.LearnerModel(type_neighbours=-1)
