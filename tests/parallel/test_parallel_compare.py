"""controlbasis compare: paired differences of two sweeps over their common seeds."""

from __future__ import annotations

import json
import math
import statistics

import pytest
from scipy.stats import wilcoxon

from controlbasis.cli import main
from controlbasis.errors import ControlBasisError
from controlbasis.runs import compare, sweep
from controlbasis.runs.executors import ExecutorConfig
from controlbasis.schedule import load_schedule


def _sweep_folder(root, name, figures: dict[int, float], schedule: dict | None = None, extra=None):
    """A folder laid out as run_sweep leaves it: seed_<n>/summary.json and the manifest."""
    folder = root / name
    for seed, value in figures.items():
        (folder / f"seed_{seed}").mkdir(parents=True)
        summary = {"seed": seed, "experiment": "native",  # whose headline names frac_above_0_7 first
                   "evaluation": {"learned": {"frac_above_0_7": value, "n": 100}, "native": {"frac_above_0_7": 0.8}}}
        summary.update((extra or {}).get(seed, {}))
        (folder / f"seed_{seed}" / "summary.json").write_text(json.dumps(summary))
    (folder / "seed_99").mkdir()  # an unfinished seed: no summary yet
    if schedule is not None:
        (folder / sweep.MANIFEST).write_text(json.dumps({"format": sweep.SWEEP_FORMAT, "schedule": schedule}))
    return folder


A = {0: 0.95, 1: 0.90, 2: 0.93, 3: 0.97, 4: 0.91}
B = {0: 0.92, 1: 0.90, 2: 0.94, 3: 0.93, 4: 0.88, 5: 0.99}  # seed 5 only in B


def test_paired_statistics_over_the_common_seeds(tmp_path):
    a = _sweep_folder(tmp_path, "a", A, {"trials": {"training": 3200}, "name": "x"})
    b = _sweep_folder(tmp_path, "b", B, {"trials": {"training": 1600}, "name": "x", "extra": [1]})
    result = compare.compare_sweeps(a, b)
    assert result["seeds"] == [0, 1, 2, 3, 4] and result["only_b"] == [5] and result["only_a"] == []
    assert list(result["metrics"]) == ["evaluation.learned.frac_above_0_7", "evaluation.native.frac_above_0_7"]
    stats = result["metrics"]["evaluation.learned.frac_above_0_7"]
    diffs = [A[s] - B[s] for s in range(5)]
    assert stats["n"] == 5
    assert stats["mean_a"] == pytest.approx(statistics.mean(A.values()))
    assert stats["mean_b"] == pytest.approx(statistics.mean(B[s] for s in range(5)))
    assert stats["diff_mean"] == pytest.approx(statistics.mean(diffs), abs=1e-6)
    assert stats["diff_se"] == pytest.approx(statistics.stdev(diffs) / math.sqrt(5), abs=1e-6)
    assert (stats["better"], stats["worse"], stats["ties"]) == (3, 1, 1)
    assert stats["p_wilcoxon"] == pytest.approx(wilcoxon([d for d in diffs if d]).pvalue, abs=1e-6)
    native = result["metrics"]["evaluation.native.frac_above_0_7"]
    assert native["diff_mean"] == 0.0 and native["ties"] == 5 and native["p_wilcoxon"] is None
    assert result["schedule_changes"] == [
        {"key": "extra", "a": None, "b": [1]},
        {"key": "trials.training", "a": 3200, "b": 1600},
    ]


def test_seeds_of_one_side_only_are_named_and_identical_schedules_said_so(tmp_path):
    """A seed finished in one folder only is left out and named, on whichever side it is;
    two folders of the same schedule say so."""
    a = _sweep_folder(tmp_path, "a", A, {"trials": {"training": 1600}, "name": "x"})
    b = _sweep_folder(tmp_path, "b", B, {"trials": {"training": 1600}, "name": "x"})
    swapped = compare.compare_sweeps(b, a)
    assert (swapped["only_a"], swapped["only_b"], swapped["schedule_changes"]) == ([5], [], [])
    lines = compare.format_table(swapped).splitlines()
    assert "only in A (left out): 5" in lines and "schedules: identical" in lines
    assert "only in B (left out): 5" in compare.format_table(compare.compare_sweeps(a, b)).splitlines()


def test_patterns_seeds_and_the_table(tmp_path):
    extra = {s: {"timing": {"wall_s": 10.0 + s}} for s in A}
    a = _sweep_folder(tmp_path, "a", A, extra=extra)
    b = _sweep_folder(tmp_path, "b", B, extra=extra)
    result = compare.compare_sweeps(a, b, ["*learned*", "timing.*"], seeds=[1, 3])
    assert list(result["metrics"]) == ["evaluation.learned.frac_above_0_7", "evaluation.learned.n", "timing.wall_s"]
    assert result["seeds"] == [1, 3] and result["schedule_changes"] is None
    assert result["metrics"]["evaluation.learned.frac_above_0_7"]["diff_mean"] == pytest.approx(0.02)
    table = compare.format_table(result)
    assert "2 common seeds: 1,3" in table and "schedules: not recorded in both folders" in table
    row = next(line for line in table.splitlines() if line.startswith("evaluation.learned.frac_above_0_7"))
    assert "+0.020 +- 0.020" in row and "1/0/1" in row


@pytest.mark.parametrize(("make", "message"), [
    (lambda t: (t / "missing", t / "b"), "no such sweep folder"),
    (lambda t: ((t / "empty").mkdir() or t / "empty", t / "b"), "no finished seed"),
    (lambda t: (_sweep_folder(t, "c", {7: 0.5}), t / "b"), r"no finished seed in common \(.*c: 7; .*b: 0-5\)"),
])
def test_bad_folders_are_clear_errors(tmp_path, make, message):
    _sweep_folder(tmp_path, "b", B)
    a, b = make(tmp_path)
    with pytest.raises(ControlBasisError, match=message):
        compare.compare_sweeps(a, b)


def test_unmatched_pattern_and_unfinished_seed_are_errors(tmp_path):
    a, b = _sweep_folder(tmp_path, "a", A), _sweep_folder(tmp_path, "b", B)
    with pytest.raises(ControlBasisError, match=r"no figure matching \*mu0\* is in both .*\(none in"):
        compare.compare_sweeps(a, b, ["*mu0*"])
    with pytest.raises(ControlBasisError, match="seed 5 is not finished there"):
        compare.compare_sweeps(a, b, seeds=[4, 5])


def test_seed_ranges_round_trip_through_parse_seeds():
    for seeds in ([0, 1, 2, 5], [3], [0, 2, 4, 5, 6, 9]):
        assert sweep.parse_seeds(compare._seed_ranges(seeds)) == seeds


def test_command_line_compares_two_real_sweeps(reduced_native, tmp_path, capsys):
    """Two sweeps of the native schedule, one with more evaluation trials: the command
    names the changed setting and writes the JSON and the figure."""
    for name, evaluation in (("small", 4), ("large", 6)):
        sweep.run_sweep(load_schedule(reduced_native(evaluation)), [0, 1], tmp_path / name,
                        ExecutorConfig("serial"), progress=False)
    saved = tmp_path / "cmp" / "small_vs_large.json"
    assert main(["compare", str(tmp_path / "small"), str(tmp_path / "large"), "--save", str(saved)]) == 0
    out = capsys.readouterr().out
    assert "trials.evaluation: 4 | 6" in out and "evaluation.native.frac_above_0_7" in out
    result = json.loads(saved.read_text())
    assert result["format"] == compare.COMPARE_FORMAT and result["seeds"] == [0, 1]
    assert saved.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["compare", str(tmp_path / "small"), str(tmp_path / "nowhere")]) == 2
    assert "no such sweep folder" in capsys.readouterr().err


def test_a_summary_that_is_not_an_object_and_a_save_path_that_is_not_json(tmp_path, capsys):
    a, b = _sweep_folder(tmp_path, "a", A), _sweep_folder(tmp_path, "b", B)
    assert main(["compare", str(a), str(b), "--save", str(tmp_path / "out.png")]) == 2
    assert "name a .json file" in capsys.readouterr().err and not (tmp_path / "out.png").exists()
    (a / "seed_0" / "summary.json").write_text("[1, 2]")
    with pytest.raises(ControlBasisError, match=r"seed_0/summary.json: not a summary"):
        compare.compare_sweeps(a, b)


def test_a_manifest_that_is_not_a_schedule_record_is_a_clear_error(tmp_path, capsys):
    a, b = _sweep_folder(tmp_path, "a", A, {"name": "x"}), _sweep_folder(tmp_path, "b", B, {"name": "x"})
    (a / sweep.MANIFEST).write_text("[1]")
    assert main(["compare", str(a), str(b)]) == 2
    assert "sweep_schedule.json: not a sweep's schedule record" in capsys.readouterr().err


def test_save_is_checked_before_the_table_and_an_unwritable_one_is_a_clear_error(tmp_path, capsys):
    a, b = _sweep_folder(tmp_path, "a", A), _sweep_folder(tmp_path, "b", B)
    assert main(["compare", str(a), str(b), "--save", str(tmp_path / "out.txt")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "name a .json file" in err
    (tmp_path / "file").write_text("")
    assert main(["compare", str(a), str(b), "--save", str(tmp_path / "file" / "c.json")]) == 2
    assert f"--save {tmp_path / 'file' / 'c.json'}: cannot write it" in capsys.readouterr().err
    assert main(["compare", str(tmp_path / "file"), str(b)]) == 2
    assert "is a file, not a sweep folder" in capsys.readouterr().err


def test_rows_paired_over_fewer_seeds_say_so(tmp_path, monkeypatch):
    """A figure some summaries lack (no triangle drawn on a seed, say) is paired over fewer
    seeds than the common ones: the table's n column and the figure's label say how many."""
    from matplotlib.axes import Axes

    extra = {0: {"evaluation": {"learned": {"frac_above_0_7": None, "n": 0}, "native": {"frac_above_0_7": 0.8}}}}
    a, b = _sweep_folder(tmp_path, "a", A, extra=extra), _sweep_folder(tmp_path, "b", B)
    result = compare.compare_sweeps(a, b)
    assert len(result["seeds"]) == 5 and result["metrics"]["evaluation.learned.frac_above_0_7"]["n"] == 4
    lines = compare.format_table(result).splitlines()
    header = next(line for line in lines if line.startswith("figure"))
    assert header.split()[:2] == ["figure", "n"]
    assert next(line for line in lines if line.startswith("evaluation.learned")).split()[1] == "4"
    assert next(line for line in lines if line.startswith("evaluation.native")).split()[1] == "5"

    labels = []
    original = Axes.set_yticks
    monkeypatch.setattr(Axes, "set_yticks", lambda ax, ticks, names=None, **kw: (
        labels.extend(names or []), original(ax, ticks, names, **kw))[1])
    compare.plot_comparison(tmp_path / "c.png", result)
    assert sorted(labels) == ["evaluation.learned.frac_above_0_7 (n=4)", "evaluation.native.frac_above_0_7"]


@pytest.mark.parametrize(("n", "quantile"), [(2, 12.706205), (5, 2.776445), (80, 1.990450)])
def test_the_figure_interval_is_students_t_not_the_normal_one(n, quantile):
    stats = {"n": n, "diff_se": 0.01}
    assert compare.half_interval_95(stats) == pytest.approx(quantile * 0.01, rel=1e-5)
    assert compare.half_interval_95({"n": 1, "diff_se": None}) == 0.0


def test_a_change_inside_a_stage_is_named_by_its_key_path(tmp_path):
    """A list of tables (the stages) is compared item by item, not printed whole twice."""
    stages = [{"name": "models", "until": {"event": "models_built", "trials": None}},
              {"name": "policy", "until": {"event": None, "trials": 400}}]
    longer = [stages[0], {"name": "policy", "until": {"event": None, "trials": 800}}]
    a = _sweep_folder(tmp_path, "a", A, {"stages": longer, "objects": ["cylinder"]})
    b = _sweep_folder(tmp_path, "b", B, {"stages": stages, "objects": ["cylinder", "triangular_prism"]})
    assert compare.compare_sweeps(a, b)["schedule_changes"] == [
        {"key": "objects", "a": ["cylinder"], "b": ["cylinder", "triangular_prism"]},
        {"key": "stages[1].until.trials", "a": 800, "b": 400},
    ]


def test_figures_of_one_sweep_only_are_named_not_dropped(tmp_path):
    """A figure matching the pattern that only one sweep holds (a baseline added since, say)
    cannot be paired: the result and the table name it, on whichever side it is."""
    extra = {s: {"evaluation": {"learned": {"frac_above_0_7": A[s]}, "double": {"frac_above_0_7": 0.9}}} for s in A}
    a, b = _sweep_folder(tmp_path, "a", A, extra=extra), _sweep_folder(tmp_path, "b", B)
    result = compare.compare_sweeps(a, b)
    assert list(result["metrics"]) == ["evaluation.learned.frac_above_0_7"]
    only = (["evaluation.double.frac_above_0_7"], ["evaluation.native.frac_above_0_7"])
    assert (result["figures_only_a"], result["figures_only_b"]) == only
    table = compare.format_table(result)
    assert "figures only in A (not compared): evaluation.double.frac_above_0_7" in table
    assert "figures only in B (not compared): evaluation.native.frac_above_0_7" in table
    swapped = compare.compare_sweeps(b, a)
    assert (swapped["figures_only_b"], swapped["figures_only_a"]) == only


def test_a_summary_in_another_seeds_folder_is_refused(tmp_path):
    a, b = _sweep_folder(tmp_path, "a", A, extra={3: {"seed": 4}}), _sweep_folder(tmp_path, "b", B)
    with pytest.raises(ControlBasisError, match=r"seed_3.summary\.json: is the summary of seed 4, not of seed 3"):
        compare.compare_sweeps(a, b)


def test_the_figure_title_names_a_folder_given_as_dot(tmp_path, monkeypatch):
    from matplotlib.axes import Axes

    _sweep_folder(tmp_path, "theirs", B)
    monkeypatch.chdir(_sweep_folder(tmp_path, "mine", A))
    titles = []
    original = Axes.set_title
    monkeypatch.setattr(Axes, "set_title", lambda ax, text, *args, **kw: (titles.append(text),
                                                                           original(ax, text, *args, **kw))[1])
    compare.plot_comparison(tmp_path / "c.png", compare.compare_sweeps(".", "../theirs"))
    assert titles == ["A = mine, B = theirs"]


def test_without_metric_an_experiment_without_a_headline_is_a_clear_error(tmp_path):
    extra = {s: {"experiment": "orientation_study"} for s in B}
    a, b = _sweep_folder(tmp_path, "a", A, extra=extra), _sweep_folder(tmp_path, "b", B, extra=extra)
    with pytest.raises(ControlBasisError, match=r"experiment 'orientation_study' names no headline figures .*--metric"):
        compare.compare_sweeps(a, b)
    assert list(compare.compare_sweeps(a, b, ["*native*"])["metrics"]) == ["evaluation.native.frac_above_0_7"]
    (a / "seed_0" / "summary.json").write_text(json.dumps({"seed": 0}))
    with pytest.raises(ControlBasisError, match="a summary names no experiment: name the figures"):
        compare.compare_sweeps(a, b)
