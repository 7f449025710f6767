"""What the experiments' figures say: titles, legends of every mark, "no trials" panels."""

import numpy as np

from controlbasis_plugins.experiments import figures


def texts(ax) -> list[str]:
    return [t.get_text() for t in ax.texts]


def legend(container) -> list[str]:
    """The entries of an axis' legend, or of a figure's legends."""
    legends = container.legends if hasattr(container, "legends") else [container.get_legend()]
    return [t.get_text() for legend in legends if legend for t in legend.get_texts()]


def test_policy_comparison_labels_its_target_line_and_marks_groups_without_trials(tmp_path, saved):
    nan = float("nan")
    figures.policy_comparison(tmp_path / "p.png", {"native": {"all": 0.8, "cylinder": nan},
                                                   "learned": {"all": 0.9, "cylinder": nan}},
                              target=0.93, target_label="paper: learned policy (93%)", title="per policy")
    ax = saved["p.png"].axes[0]
    assert ax.get_title() == "per policy"
    assert sorted(legend(ax)) == ["learned", "native", "paper: learned policy (93%)"]
    assert "no trials" in texts(ax)


def test_phase_portraits_explain_stars_and_mark_empty_panels(tmp_path, saved):
    eps = 1.5 * 0.7 ** np.arange(6)
    obs = np.column_stack([eps[:-1], np.diff(eps)])
    figures.phase_portraits(tmp_path / "f.png", {"T1": [obs, obs[:3]], "T2": [], "T3": [np.empty((0, 2))]}, "t")
    figure = saved["f.png"]
    assert legend(figure) == ["trial 1", "trial 2", "last observation (controller stopped)"]
    t1, t2, t3 = figure.axes
    assert [line.get_color() for line in t1.lines[:3:2]] == ["C0", "C1"]  # colour k is trial k in every panel
    assert texts(t2) == texts(t3) == ["no trials"] and not texts(t1)


def test_histograms_of_no_scores_say_no_trials(tmp_path, saved):
    figures.score_histograms(tmp_path / "h.png", {"native": [0.9, 0.5], "learned": []})
    native, learned = saved["h.png"].axes
    assert texts(learned) == ["no trials"] and not texts(native)
    assert native.get_title() == "native\n50% above 0.7 (n=2)"


def test_learning_curves_say_what_is_averaged_over_how_many_trials(tmp_path, saved):
    curve = list(np.linspace(0.2, 0.9, 30))
    figures.learning_curves(tmp_path / "l.png", {"all": (list(range(30)), curve), "cylinder": ([], [])}, window=5)
    ax = saved["l.png"].axes[0]
    assert ax.get_title() == "Grasp score 1 - mu0 over 30 training trials, moving average of 5"
    assert legend(ax) == ["all (30 trials)"]
    figures.learning_curves(tmp_path / "l.png", {"all": ([], [])}, window=5, title="none yet")
    ax = saved["l.png"].axes[0]
    assert ax.get_title() == "none yet" and texts(ax) == ["no trials"]


def test_the_experiments_title_their_figures(reduce, tmp_path, saved):
    from experiment_runs import run

    run(reduce("native", evaluation=6), tmp_path / "native")
    portrait = saved["phase_portraits_triangle.png"]
    assert portrait._suptitle.get_text().startswith("Phase portraits of each controller alone: ")
    for ax in portrait.axes:
        assert ax.lines or texts(ax) == ["no trials"]
