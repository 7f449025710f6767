"""Reduced runs of the Barrett haptic experiment and of Magilla's reach-and-grasp."""

import json

import numpy as np

from controlbasis.kernel import Kernel
from controlbasis.paths import schedules_dir
from controlbasis.runs.runner import run_schedule
from controlbasis.schedule import load_schedule
from controlbasis_plugins.experiments import trials


def _reduced(name, **counts):
    schedule = load_schedule(schedules_dir() / name)
    return schedule.model_copy(update={"trials": schedule.trials.model_copy(update=counts)})


def test_haptic_experiment_runs_on_the_barrett_hand(tmp_path, monkeypatch):
    from controlbasis_plugins.dart.barrett import BarrettWorld

    schedule = _reduced("haptic_grasp_barrett.toml", model_epochs=2, training=20, evaluation=5)
    # Until world_for reads robot.toml's `world`, hand it the Barrett world for this robot.
    key = ("barrett_bh8", 0.0, 0.0)
    monkeypatch.setitem(trials._WORLDS, key, BarrettWorld("barrett_bh8", rng=np.random.default_rng(0)))
    summary = json.loads(run_schedule(Kernel.for_schedule(schedule), schedule, tmp_path, progress=False).read_text())
    assert set(summary["evaluation"]["per_controller"]) == {"grasp(T,1)", "grasp(T,2)", "grasp(1,2)", "grasp(T,1,2)"}
    assert summary["evaluation"]["learned"]["n"] == 5 and summary["training"]["trials"] == 20
    assert summary["timing"]["probes"] > 0


def test_magilla_reach_and_grasp_reduced(tmp_path):
    schedule = _reduced("magilla_reach_grasp.toml", evaluation=3)
    kernel = Kernel.for_schedule(schedule)
    session = kernel.session(schedule)
    assert session.enabled_controllers() == ["reach(head->wam)"]  # reach precedes grasp
    summary = json.loads(run_schedule(kernel, schedule, tmp_path, progress=False).read_text())
    assert summary["trials"] == 3 and summary["grasp_blocked_before_reach"]
    assert summary["reach"]["converged_rate"] == 1.0
    assert summary["reach"]["mean_error_m"] < 0.02
    assert 0.0 <= summary["grasp"]["mean_score"] <= 1.0
    for figure in ("magilla_start.png", "magilla_end.png", "reach_and_grasp.png"):
        assert (tmp_path / "figures" / figure).stat().st_size > 1000
