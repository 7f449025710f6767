"""controlbasis sweep: strict --seeds, aggregation of every figure, resuming without rework."""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys

import pytest

from processes import all_gone, pool_program

from controlbasis.errors import ControlBasisError
from controlbasis.runs import sweep
from controlbasis.runs.executors import ExecutorConfig
from controlbasis.schedule import load_schedule


@pytest.mark.parametrize(("text", "seeds"), [
    ("0-9", list(range(10))), ("0,3,5", [0, 3, 5]), ("7, 0-2", [0, 1, 2, 7]), ("4", [4]), ("3-3", [3]),
])
def test_parse_seeds(text, seeds):
    assert sweep.parse_seeds(text) == seeds


@pytest.mark.parametrize(("text", "message"), [
    ("", "'' is not a seed or a range"), ("0-", "'0-' is not a seed"), ("-3", "'-3' is not a seed"),
    ("a", "'a' is not a seed"), ("0,,2", "'' is not a seed"), ("1.5", "'1.5' is not a seed"),
    ("9-0", "runs backwards; write 0-9"), ("0-3,2", "seed 2 is named twice"), ("0-99999", "more than 10000 seeds"),
])
def test_parse_seeds_rejects_bad_input(text, message):
    with pytest.raises(ControlBasisError, match=message.replace("(", r"\(")):
        sweep.parse_seeds(text)


@pytest.mark.parametrize("seeds", [[], [0, 0], [-1, 2]])
def test_run_sweep_refuses_seeds_that_are_not_distinct_and_non_negative(native_schedule, tmp_path, seeds):
    """run_sweep checks its seeds itself (a program may call it without parse_seeds)."""
    with pytest.raises(ControlBasisError, match=r"a sweep needs distinct non-negative seeds"):
        sweep.run_sweep(load_schedule(native_schedule), seeds, tmp_path / "sweep", progress=False)
    assert not (tmp_path / "sweep").exists()


def test_aggregate_every_numeric_leaf():
    summaries = [
        {"seed": 0, "a": {"x": 1.0, "flag": True, "name": "s"}, "b": 2, "timing": {"wall_s": 3.0}, "figures": ["f.png"]},
        {"seed": 1, "a": {"x": 3.0, "y": 5.0}, "b": None, "timing": {"wall_s": 5.0}},
        {"seed": 2, "a": {"x": 8.0}, "b": 4, "timing": {"wall_s": 4.0}},
    ]
    stats = sweep.aggregate(summaries)
    assert list(stats) == ["a.x", "a.y", "b", "timing.wall_s"]  # seed, bools, strings, lists, None left out
    assert stats["a.x"] == {"mean": 4.0, "std": round(statistics.stdev([1, 3, 8]), 6), "min": 1.0, "max": 8.0, "n": 3}
    assert stats["a.y"] == {"mean": 5.0, "std": None, "min": 5.0, "max": 5.0, "n": 1}
    assert stats["b"]["n"] == 2 and stats["b"]["mean"] == 3.0


def test_sweep_aggregates_and_resumes_without_recomputing(native_schedule, tmp_path, monkeypatch):
    schedule = load_schedule(native_schedule)
    out = tmp_path / "sweep"
    path = sweep.run_sweep(schedule, [0, 1], out, ExecutorConfig("serial"), progress=False)
    result = json.loads(path.read_text())
    seeds = [json.loads((out / f"seed_{s}" / "summary.json").read_text()) for s in (0, 1)]
    assert result["seeds"] == [0, 1] and result["sweep"]["computed"] == [0, 1]
    fracs = [s["evaluation"]["native"]["frac_above_0_7"] for s in seeds]
    frac = result["metrics"]["evaluation.native.frac_above_0_7"]
    assert frac["n"] == 2 and frac["mean"] == pytest.approx(statistics.mean(fracs), abs=1e-6)
    assert frac["std"] == pytest.approx(statistics.stdev(fracs), abs=1e-6)
    assert "timing.wall_s" in result["timing"] and not any(k.startswith("timing.") for k in result["metrics"])
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    mtimes = {s: (out / f"seed_{s}" / "summary.json").stat().st_mtime_ns for s in (0, 1)}

    def must_not_run(task):
        raise AssertionError(f"seed {task[1]} was recomputed")

    monkeypatch.setattr(sweep, "run_seed", must_not_run)
    again = json.loads(sweep.run_sweep(schedule, [0, 1], out, progress=False).read_text())
    assert again["sweep"]["computed"] == [] and again["sweep"]["reused"] == [0, 1]
    assert again["metrics"] == result["metrics"]
    assert {s: (out / f"seed_{s}" / "summary.json").stat().st_mtime_ns for s in (0, 1)} == mtimes

    # an interrupted sweep: seed 1 never finished; only it runs, and it comes out the same
    monkeypatch.undo()
    (out / "seed_1" / "summary.json").unlink()
    resumed = json.loads(sweep.run_sweep(schedule, [0, 1], out, progress=False).read_text())
    assert resumed["sweep"]["computed"] == [1]
    assert resumed["metrics"] == result["metrics"]


def test_sweep_refuses_a_folder_of_another_schedule(reduced_native, tmp_path):
    out = tmp_path / "sweep"
    sweep.run_sweep(load_schedule(reduced_native(2)), [0], out, progress=False)
    with pytest.raises(ControlBasisError, match="was swept with a different schedule"):
        sweep.run_sweep(load_schedule(reduced_native(3)), [0], out, progress=False)


def test_sweep_refuses_a_summary_of_another_seed(native_schedule, tmp_path):
    out = tmp_path / "sweep"
    (out / "seed_4").mkdir(parents=True)
    (out / "seed_4" / "summary.json").write_text(json.dumps({"schedule": "native", "seed": 0}))
    with pytest.raises(ControlBasisError, match="seed_4/summary.json: holds schedule 'native' seed 0"):
        sweep.run_sweep(load_schedule(native_schedule), [4], out, progress=False)


def test_sweep_command(reduced_native, tmp_path, capsys):
    parser = argparse.ArgumentParser()
    sweep.add_commands(parser.add_subparsers(dest="command"))
    schedule = str(reduced_native(2))
    args = parser.parse_args(["sweep", schedule, "--seeds", "0-1", "--out", str(tmp_path / "s"), "--workers", "2",
                              "--quiet"])
    assert args.func(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    result = json.loads((tmp_path / "s" / "sweep.json").read_text())
    native = result["metrics"]["evaluation.native.frac_above_0_7"]
    assert lines[0] == "frac_above_0_7 over 2 seeds (mean +- std, min-max):"
    assert lines[1].split() == ["evaluation.native", f"{native['mean']:.3f}", "+-", f"{native['std']:.3f}",
                                f"({native['min']:.2f}-{native['max']:.2f})"]
    assert lines[-1] == f"wrote {tmp_path / 's' / 'sweep.json'}" and len(lines) == 3
    assert result["sweep"]["executor"]["workers"] == 2
    bad = parser.parse_args(["sweep", schedule, "--seeds", "0..9", "--out", str(tmp_path / "t")])
    with pytest.raises(ControlBasisError, match="'0..9' is not a seed or a range"):
        bad.func(bad)
    assert not (tmp_path / "t").exists()


def test_seeds_run_serially_inside_workers_and_a_lone_seed_gets_the_executor(native_schedule, tmp_path, monkeypatch):
    import controlbasis.runs.runner
    from controlbasis.artifacts import write_json

    def record_executor(kernel, schedule, out, *, seed, executor, resume, **_):
        write_json(out / "summary.json", {"schedule": schedule.name, "seed": seed, "executor": executor.to_json(),
                                          "pid": os.getpid(), "resume": resume})
        return out / "summary.json"

    monkeypatch.setattr(controlbasis.runs.runner, "run_schedule", record_executor)  # forked workers inherit it
    schedule, pool = load_schedule(native_schedule), ExecutorConfig("local", 2)
    sweep.run_sweep(schedule, [0, 1], tmp_path, pool, progress=False)
    for seed in (0, 1):
        summary = json.loads((tmp_path / f"seed_{seed}" / "summary.json").read_text())
        assert summary["executor"]["kind"] == "serial" and summary["pid"] != os.getpid()
        assert summary["resume"] is True  # a seed killed mid-run continues from its checkpoints
    sweep.run_sweep(schedule, [0, 1, 2], tmp_path, pool, progress=False)
    lone = json.loads((tmp_path / "seed_2" / "summary.json").read_text())
    assert lone["executor"] == pool.to_json() and lone["pid"] == os.getpid()


def test_a_folder_of_another_schedule_names_what_differs(reduced_native, tmp_path):
    out = tmp_path / "sweep"
    sweep.run_sweep(load_schedule(reduced_native(2)), [0], out, progress=False)
    with pytest.raises(ControlBasisError, match=r"\(trials.evaluation: 2 there, 3 here\)"):
        sweep.run_sweep(load_schedule(reduced_native(3)), [0], out, progress=False)
    with pytest.raises(ControlBasisError, match=r"\(a sweep of schedule 'native', not 'haptic_grasp'\)"):
        sweep.run_sweep(load_schedule("haptic_grasp"), [0], out, progress=False)
    (out / sweep.MANIFEST).write_text("[1]")
    with pytest.raises(ControlBasisError, match="sweep_schedule.json is not a record of a sweep"):
        sweep.run_sweep(load_schedule(reduced_native(2)), [0], out, progress=False)


def test_an_unreadable_summary_says_how_to_run_the_seed_again(native_schedule, tmp_path):
    out = tmp_path / "sweep"
    (out / "seed_0").mkdir(parents=True)
    (out / "seed_0" / "summary.json").write_text('{"schedule": "nat')
    with pytest.raises(ControlBasisError, match=r"seed_0/summary.json: cannot read JSON: .*; remove it to run the seed"):
        sweep.run_sweep(load_schedule(native_schedule), [0], out, progress=False)


def test_the_figure_says_which_bars_have_fewer_seeds(tmp_path, monkeypatch):
    from matplotlib.axes import Axes

    labels = []
    original = Axes.set_yticks
    monkeypatch.setattr(Axes, "set_yticks", lambda ax, ticks, names=None, **kw: (
        labels.extend(names or []), original(ax, ticks, names, **kw))[1])
    stats = {"mean": 0.5, "std": 0.1, "min": 0.4, "max": 0.6}
    sweep.plot_sweep(tmp_path / "sweep.png", {"all.frac_above_0_7": {**stats, "n": 3},
                                              "triangles.frac_above_0_7": {**stats, "n": 2}},
                     figures=("frac_above_0_7", "mean_score"))
    assert labels == ["all", "triangles (n=2)"]
    sweep.plot_sweep(tmp_path / "none.png", {"all.frac_above_0_7": {**stats, "n": 3}})  # no headline figures
    assert (tmp_path / "none.png").read_bytes()[:4] == b"\x89PNG" and len(labels) == 2


def test_resume_is_accepted_as_run_and_reproduce_take_it(native_schedule, tmp_path, monkeypatch):
    """A sweep always continues from what --out holds; --resume, typed by habit, is no error."""
    from controlbasis.cli import main

    ran = []

    def run_sweep(schedule, seeds, out, executor, progress):
        ran.append(seeds)
        out.mkdir()
        (out / "sweep.json").write_text(json.dumps({"seeds": seeds, "metrics": {}}))
        return out / "sweep.json"

    monkeypatch.setattr(sweep, "run_sweep", run_sweep)
    assert main(["sweep", str(native_schedule), "--seeds", "0-1", "--out", str(tmp_path / "s"), "--resume"]) == 0
    assert ran == [[0, 1]]


KILL_PROGRAM = """
from controlbasis import cli

def command(args):  # a sweep's shape: seeds as the tasks of a pool
    map_tasks(slow, list(range(4)), ExecutorConfig("local", 2))
    return 0

if __name__ == "__main__":
    cli.cmd_check = command
    sys.exit(cli.main(["check", "x"]))
"""


@pytest.mark.skipif(sys.platform == "win32", reason="SIGTERM and fork are POSIX")
def test_kill_ends_the_workers_with_the_command(tmp_path):
    """``kill PID`` (SIGTERM) of a command running a pool unwinds as Ctrl-C does: the workers
    end too, where they used to run on without a parent and then wait forever."""
    import signal
    import subprocess

    with pool_program(tmp_path, KILL_PROGRAM, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                      text=True) as (process, workers):
        process.send_signal(signal.SIGTERM)  # the parent alone, as `kill PID` does
        _, err = process.communicate(timeout=20)
        assert process.returncode == 143 and "controlbasis: terminated" in err, err
        assert all_gone(workers, timeout=10)


def test_a_finished_seed_of_other_settings_is_not_reused(reduced_native, tmp_path):
    """The folder's record removed (to sweep a changed schedule into it, say), a seed run
    with the old settings is refused, not averaged in with the new ones."""
    out = tmp_path / "sweep"
    sweep.run_sweep(load_schedule(reduced_native(2)), [0], out, progress=False)
    (out / sweep.MANIFEST).unlink()
    with pytest.raises(ControlBasisError, match=r"seed_0: holds a run of 'native' seed 0 with other settings"):
        sweep.run_sweep(load_schedule(reduced_native(3)), [0], out, progress=False)


def test_a_schedule_that_cannot_run_claims_no_folder(reduced_native, tmp_path):
    """A typo in the schedule fails the sweep before --out is made; once it is fixed, the
    same --out takes it."""
    from controlbasis.errors import ScheduleError

    good = reduced_native(2)
    bad = tmp_path / "typo.toml"
    bad.write_text(good.read_text().replace('experiment = "native"', 'experiment = "nativ"'))
    out = tmp_path / "sweep"
    with pytest.raises(ScheduleError, match="unknown experiment 'nativ'"):
        sweep.run_sweep(load_schedule(bad), [0], out, progress=False)
    assert not out.exists()
    assert json.loads(sweep.run_sweep(load_schedule(good), [0], out, progress=False).read_text())["seeds"] == [0]


def test_the_figure_title_tells_a_modified_copy_from_the_schedule(reduced_native):
    assert sweep._figure_title(load_schedule("native"), 10) == "native: 10 seeds"
    assert sweep._figure_title(load_schedule(reduced_native(2)), 1) == "native (native_2.toml): 1 seed"


def test_the_headline_lists_each_policys_fraction_and_says_where_seeds_are_fewer():
    def stats(mean, std, n):
        return {"mean": mean, "std": std, "min": mean - 0.1, "max": mean + 0.1, "n": n}

    result = {"seeds": [0, 1, 2], "metrics": {
        "evaluation.native.frac_above_0_7": stats(0.85, 0.03, 3),
        "evaluation.native.mean_score": stats(0.8, 0.02, 3),
        "per_object.cylinder.learned.frac_above_0_7": stats(1.0, 0.0, 3),
        "evaluation.learned.frac_above_0_7": stats(0.93, None, 1),
    }}
    assert sweep.headline(result, "frac_above_0_7") == [
        "frac_above_0_7 over 3 seeds (mean +- std, min-max):",
        "  evaluation.native   0.850 +- 0.030  (0.75-0.95)",
        "  evaluation.learned  0.930           (0.83-1.03, n=1)",
    ]
    assert sweep.headline({"seeds": [0], "metrics": {"timing.wall_s": stats(3.0, None, 1)}}, "frac_above_0_7") == []
    assert sweep.headline(result, None) == []  # an experiment without a headline


def test_the_run_command_prints_each_policys_figures(reduced_native, tmp_path, capsys):
    from controlbasis.cli import main

    assert main(["run", str(reduced_native(2)), "--out", str(tmp_path / "r"), "--quiet"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    native = json.loads((tmp_path / "r" / "summary.json").read_text())["evaluation"]["native"]
    assert lines[0].split()[:2] == ["evaluation.native", f"{native['frac_above_0_7']:.2f}"]
    assert lines[0].endswith("(n=2)") and lines[1] == f"wrote {tmp_path / 'r' / 'summary.json'}"
