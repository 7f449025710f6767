"""What the visual-context and trajectory figures say to a reader who has not read the code:
a title naming what is plotted over how many trials, readable panel names, integer counts,
a legend entry for every mark."""

import types

import numpy as np
from experiment_runs import reduced, run

from controlbasis_plugins.experiments.common import QualityModel
from controlbasis_plugins.experiments import figures, trajectory, visual
from controlbasis_plugins.vision.vonmises import VonMisesMixture

PRISMS = ("rectangular_prism", "triangular_prism")
RAW_KEYS = ("native_two", "native_three", "visual\n", "oracle", "_prism")


def legend(figure) -> list[str]:
    return [t.get_text() for lg in figure.legends for t in lg.get_texts()]


def panels(figure) -> list:
    """The axes that are panels (a figure legend adds none)."""
    return [ax for ax in figure.axes if ax.get_title()]


def integer_ticks(ax) -> bool:
    return all(float(t).is_integer() for t in ax.get_yticks())


def grasp_results(probes_of=lambda k: 3 + 5 * k):
    families = [PRISMS[k % 2] for k in range(6)]
    results = [{name: {"score": 0.2 + 0.15 * k, "probes": probes_of(k)} for name in (*visual.CONDITIONS, "oracle")}
               for k in range(6)]
    return results, families


def test_fig16_names_conditions_titles_the_trials_and_explains_the_threshold(tmp_path, saved):
    results, families = grasp_results()
    conditions = (*visual.CONDITIONS, "oracle")
    visual.fig16_grasping(tmp_path / "fig16_scores.png", results, families, "score", conditions, fallbacks=1)
    figure = saved["fig16_scores.png"]
    title = figure._suptitle.get_text().replace("\n", " ")
    assert title.startswith("Grasp scores of 6 fresh test objects (3 rectangular prisms, 3 triangular prisms)")
    assert "1 of them had no recommendation" in title
    assert legend(figure) == ["trials per score bin of 0.1", "pass score 0.7"]
    axes = panels(figure)
    assert len(axes) == 2 * len(conditions)
    names = [ax.get_title().split("\n")[0] for ax in axes]
    assert names == 2 * ["two-fingered native", "three-fingered native", "vision-recommended",
                         "each object's own best labelled grasp"]
    for ax in axes:
        assert "(n=3)" in ax.get_title() and not any(key in ax.get_title() for key in RAW_KEYS)
        assert ax.get_xlabel() == "grasp score 1 - mu0 (0 to 1)" and integer_ticks(ax)
    assert [ax.get_ylabel() for ax in axes[::len(conditions)]] == ["trials", "trials"]


def test_fig16_probes_reach_the_longest_trial(tmp_path, saved):
    results, families = grasp_results(lambda k: 10 * k + 15)  # up to 65 probes
    visual.fig16_grasping(tmp_path / "fig16_probes.png", results, families, "probes")
    figure = saved["fig16_probes.png"]
    assert figure._suptitle.get_text().startswith("Probe counts of 6 fresh test objects")
    assert legend(figure) == ["trials per bin of 2 probes", "20 probes (longer: a long trial)"]
    for ax in panels(figure):
        assert ax.get_xlim()[1] >= 65 and integer_ticks(ax) and "median" in ax.get_title()
        assert sum(p.get_height() for p in ax.patches) == 3  # no trial falls outside the bins


def test_fig15_counts_test_cases_in_integers_and_marks_empty_panels(tmp_path, saved):
    cv = {"folds": [{"n_train": 5, "errors_deg": [3.0, 40.0, 12.0, 170.0]}, {"n_train": 4, "errors_deg": [8.0]}]}
    test_fams = [["rectangular_prism", "rectangular_prism", "triangular_prism", "rectangular_prism"],
                 ["rectangular_prism"]]
    visual.fig15_orientation_errors(tmp_path / "fig15.png", cv, test_fams)
    figure = saved["fig15.png"]
    assert "5 held-out test cases, 2-fold cross-validation" in figure._suptitle.get_text().replace("\n", " ")
    assert legend(figure) == ["test cases per 7.5 deg bin", "15 deg (within it: a correct prediction)"]
    (r1, r2), (t1, t2) = np.asarray(figure.axes[:4]).reshape(2, 2)
    assert r1.get_title() == "fold 1, rectangular prisms (n=3)\nmedian 40 deg, 33% within 15 deg"
    assert [t.get_text() for t in t2.texts] == ["no test cases"]
    assert r1.get_ylabel() == t1.get_ylabel() == "test cases"
    assert all(integer_ticks(ax) for ax in (r1, r2, t1))


def fake_learner(with_features: bool = True):
    """What fig13_mixtures reads of a learner: cases, params, per grasp type its models, and their orders."""
    rng = np.random.default_rng(0)
    cases = [types.SimpleNamespace(grasp_type=g, hand_orientation=float(rng.uniform(-3, 3)), symmetry_order=2)
             for g in ("two", "three") for _ in range(5)]

    def model(ksd):
        mixture = VonMisesMixture(np.array([0.6, 0.4]), np.array([0.5, -2.0]), np.array([8.0, 3.0]))
        return types.SimpleNamespace(mixture=mixture if with_features else None, ksd=ksd, n_correct=3,
                                     presence=np.ones(len(cases)), orientation=rng.uniform(-3, 3, len(cases)),
                                     feature=types.SimpleNamespace(order=1), offset=0.5)

    sets = {g: {f"{g}-{k}": model(0.5 + 0.1 * k) for k in range(3)} for g in ("two", "three")}
    return types.SimpleNamespace(cases=cases, sets=sets, params=types.SimpleNamespace(symmetric_offsets=True),
                                 order=lambda g, fid: sets[g][fid].feature.order)


def test_fig13_explains_every_mark_and_says_how_many_cases(tmp_path, saved):
    visual.fig13_mixtures(tmp_path / "fig13.png", fake_learner(), per_type=2)
    figure = saved["fig13.png"]
    title = figure._suptitle.get_text().replace("\n", " ")
    assert title.startswith("The features of largest KSD, at most 2 per grasp type (4 drawn), of the learner "
                            "trained on all 10 labelled cases")
    assert "Kolmogorov-Smirnov" in title
    assert legend(figure) == ["a labelled case where the feature is present", "unit circle (zero density)",
                              "mixture density of the offset (distance from the circle)",
                              "offset used for prediction (mean of its mode)"]
    top, bottom = figure.axes[:4], figure.axes[4:8]
    assert [ax.get_title().split("\n")[0] for ax in top] == [
        "two-fingered grasp, feature two-2 (order 1)", "two-fingered grasp, feature two-1 (order 1)",
        "three-fingered grasp, feature three-2 (order 1)", "three-fingered grasp, feature three-1 (order 1)"]
    for ax in top:
        assert ax.get_xlabel().startswith("feature orientation") and ax.get_ylabel().startswith("hand orientation")
        assert "present in 5" in ax.get_title()
    for ax in bottom:
        assert ax.get_xlabel().startswith("offset theta_h - theta_f")
        assert ax.get_title().startswith("2-component von Mises mixture")

    visual.fig13_mixtures(tmp_path / "fig13.png", fake_learner(with_features=False), per_type=2)
    figure = saved["fig13.png"]
    assert "has a fitted mixture" in figure._suptitle.get_text()
    assert [t.get_text() for t in figure.axes[0].texts] == ["no fitted feature"]


def test_score_histograms_have_a_legend_a_title_and_integer_counts(tmp_path, saved):
    figures.score_histograms(tmp_path / "h.png", {"native (random controller)": [0.9, 0.5, 0.95],
                                                           "blind learned policy": []}, "over 3 trials")
    figure = saved["h.png"]
    native, learned = figure.axes[:2]
    assert figure._suptitle.get_text() == "over 3 trials"
    assert legend(figure) == ["trials per score bin of 0.1", "pass score 0.7"]
    assert native.get_title() == "native (random controller)\n67% above 0.7 (n=3)" and integer_ticks(native)
    assert [t.get_text() for t in learned.texts] == ["no trials"]


def test_compound_histograms_name_the_conditions_and_the_trials(tmp_path, saved):
    results = [{"family": "cylinder", "recommended": k != 0,
                **{c: {"score": 0.1 * k, "probes": k + 1} for c in trajectory.CONDITIONS}} for k in range(8)]
    from controlbasis.kernel import Kernel
    from controlbasis_plugins.experiments.common import HapticModelsModel

    context = types.SimpleNamespace(
        out=tmp_path, kernel=Kernel.shared(), schedule=types.SimpleNamespace(robot="salisbury"),
        parameters=types.SimpleNamespace(
            haptic=types.SimpleNamespace(quality=QualityModel(beta=0.75), haptic_models=HapticModelsModel()),
            visual=types.SimpleNamespace(data=types.SimpleNamespace(potential=None),
                                         learner=types.SimpleNamespace(features=("edgel", "texel")))))
    models = types.SimpleNamespace(counts=dict)
    trajectory.summarise(context, results, ("cylinder",), types.SimpleNamespace(entries=[]), models,
                         {"trial": 8}, [0], {})
    figure = saved["compound_histograms.png"]
    title = figure._suptitle.get_text().replace("\n", " ")
    assert title.startswith("Compound stage: grasp scores of the same 8 fresh trials under each condition")
    assert "vision recommended a grasp in 7 of them" in title
    assert [ax.get_title().split("\n")[0] for ax in figure.axes[:4]] == [
        "native (random controller)", "blind learned policy", "vision-primed native", "vision-primed learned policy"]
    assert all("(n=8)" in ax.get_title() for ax in figure.axes[:4])
    assert legend(figure) == ["trials per score bin of 0.1", "pass score 0.7"]


def test_a_visual_run_titles_all_its_figures(tmp_path, saved, monkeypatch):
    monkeypatch.setenv("CONTROLBASIS_CACHE", str(tmp_path / "cache"))
    path = reduced("visual_context", tmp_path, evaluation=4, cylinder=1, rectangular_prism=5, triangular_prism=5,
                   candidates=6, max_epochs=1, oracle="false")
    summary = run(path, tmp_path / "run")
    n = summary["grasping"]["visual"]["n"]
    for name in ("fig13_mixtures.png", "fig15_orientation_errors.png", "fig16_scores.png", "fig16_probes.png"):
        figure = saved[name]
        assert figure._suptitle.get_text() and legend(figure), name
    for name in ("fig16_scores.png", "fig16_probes.png"):
        assert f" of {n} fresh test objects" in saved[name]._suptitle.get_text()
    n_test = summary["orientation_prediction"]["n_test"]
    assert f"on {n_test} held-out test cases" in saved["fig15_orientation_errors.png"]._suptitle.get_text()
