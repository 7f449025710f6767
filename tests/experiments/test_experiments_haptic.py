"""The haptic-policy experiment, reduced: it learns, it is deterministic, it resumes."""

import json

import pytest
from experiment_runs import kill_then_resume, run, without_timing

SMALL = {"model_epochs": 8, "training": 800, "evaluation": 60, "temperature_decay": 0.996, "haptic_stop_trials": 100}
TINY = {"model_epochs": 2, "training": 60, "evaluation": 4, "haptic_stop_trials": 8}


def test_reduced_experiment_learns_to_beat_the_native_controllers(reduce, tmp_path):
    summary = run(reduce("haptic_grasp", **SMALL), tmp_path / "run")
    evaluation = summary["evaluation"]
    assert summary["models"]["datasets"] == 8 * 4 * 3
    assert 0 < summary["models"]["retained"] <= summary["models"]["datasets"]
    assert summary["training"]["trials"] == 800 and len(summary["training"]["learning_curve"]) == 800
    for name in ("native", "learned", "best_single", "fixed_order", "fixed_order_haptic"):
        assert evaluation[name]["n"] == 60
    # Told only the haptic state, the fixed order still stops at good grasps more often
    # than a random native controller does.
    assert evaluation["fixed_order_haptic"]["frac_above_0_7"] > evaluation["native"]["frac_above_0_7"]
    stop = json.loads((tmp_path / "run" / "haptic_stop.json").read_text())
    assert stop["trials"] == 100 and stop["stop_states"] and stop["probes"] > 0
    # The best single controller is chosen on the model epochs, not on the evaluation setups.
    epochs = json.loads((tmp_path / "run" / "models_run.json").read_text())["scores"]
    assert {len(scores) for by_family in epochs.values() for scores in by_family.values()} == {8}
    epoch_mean = {c: sum(sum(v) for v in by.values()) / 24 for c, by in epochs.items()}
    assert evaluation["best_single"]["controller"] == max(epoch_mean, key=epoch_mean.get)
    assert evaluation["best_single"] == {"controller": evaluation["best_single"]["controller"], "chosen_on": "model epochs",
                                         **evaluation["per_controller"][evaluation["best_single"]["controller"]]}
    per_controller = evaluation["per_controller"]
    hindsight = evaluation["best_single_hindsight"]["controller"]
    assert per_controller[hindsight]["mean_score"] == max(t["mean_score"] for t in per_controller.values())
    assert evaluation["learned"]["mean_score"] > evaluation["native"]["mean_score"]
    assert evaluation["learned"]["frac_above_0_7"] > evaluation["native"]["frac_above_0_7"]
    figures = set(summary["figures"])
    assert {"learning_curve.png", "histogram_native_vs_learned.png", "policies_per_family.png"} <= figures
    assert any(name.startswith("context_graph_") for name in figures)
    assert list((tmp_path / "run").glob("context_graph_*.graphml"))
    from controlbasis_plugins.haptic.models import ModelSet

    assert len(ModelSet.load(tmp_path / "run" / "models.json").models) == summary["models"]["retained"]
    assert json.loads((tmp_path / "run" / "models.json").read_text())["family"] == "linear_dynamics"


def test_kill_and_resume_gives_the_uninterrupted_result(reduce, tmp_path):
    path = reduce("haptic_grasp", model_epochs=2, training=240, evaluation=4, checkpoint_every=20, haptic_stop_trials=8)
    reference = run(path, tmp_path / "reference")
    resumed = kill_then_resume(path, tmp_path / "killed", "checkpoint.json", after_trial=40)
    assert json.dumps(without_timing(resumed), sort_keys=True) == json.dumps(without_timing(reference), sort_keys=True)


def test_bad_parameters_are_a_schedule_error(reduce):
    from controlbasis.errors import ScheduleError

    path = reduce("haptic_grasp", **TINY)
    path.write_text(path.read_text().replace("delta = 1.0", "delta = -1"))
    with pytest.raises(ScheduleError, match=r"parameters.haptic_models: delta: .*greater than 0"):
        run(path, path.parent / "out")


@pytest.mark.slow
def test_full_haptic_experiment_targets(tmp_path):
    """The full run (paper sizes); its figures go in the closing note."""
    from pathlib import Path

    summary = run(Path(__file__).parents[2] / "schedules" / "haptic_grasp.toml", tmp_path / "full")
    assert summary["models"]["datasets"] == 420
    assert summary["evaluation"]["learned"]["frac_above_0_7"] > summary["evaluation"]["native"]["frac_above_0_7"]
    assert summary["evaluation"]["learned"]["std_score"] < summary["evaluation"]["native"]["std_score"]


@pytest.mark.slow
def test_full_long_haptic_experiment(tmp_path):
    """The long schedule in full (about a minute)."""
    from pathlib import Path

    summary = run(Path(__file__).parents[2] / "schedules" / "haptic_grasp_long.toml", tmp_path / "long")
    evaluation = summary["evaluation"]
    assert summary["training"]["trials"] == 3200
    assert evaluation["learned"]["frac_above_0_7"] > evaluation["best_single"]["frac_above_0_7"]
    assert evaluation["learned"]["std_score"] < evaluation["native"]["std_score"]


def test_the_haptic_stop_rule_takes_the_majority_outcome_of_each_state():
    from controlbasis_plugins.experiments.policy import stop_states_of

    visited = [("a", True), ("a", True), ("a", False), ("b", True), ("b", False), ("c", False)]
    assert stop_states_of(visited) == {"a"}  # ties do not stop
    assert stop_states_of([]) == frozenset()


def test_the_schedules_learning_table_builds_the_learner(reduce):
    from controlbasis import load_schedule
    from controlbasis_plugins.experiments.haptic import _new_learner

    path = reduce("haptic_grasp", **TINY)
    learner = _new_learner(load_schedule(path))
    assert (learner.alpha, learner.gamma, learner.sample_average, learner.step_exponent) == (0.01, 1.0, True, 0.7)
    assert (learner.schedule.t0, learner.schedule.t_min, learner.schedule.decay) == (0.5, 0.02, 0.998)
    path.write_text(path.read_text().replace("step_exponent = 0.7", "step_exponent = 0.9").replace("gamma = 1.0", "gamma = 0.9"))
    learner = _new_learner(load_schedule(path))
    assert (learner.gamma, learner.step_exponent) == (0.9, 0.9)
    path.write_text(path.read_text().replace("gamma = 0.9", "gamma = 0.9\ndouble = false"))
    assert not _new_learner(load_schedule(path)).double
    path.write_text(path.read_text().replace("double = false", "double = true"))
    assert _new_learner(load_schedule(path)).double


def test_double_q_learning_with_a_trace_is_a_schedule_error(reduce):
    from controlbasis import load_schedule
    from controlbasis.errors import ScheduleError

    path = reduce("haptic_grasp", **TINY)
    path.write_text(path.read_text().replace("gamma = 1.0", "gamma = 1.0\ndouble = true\ntrace_decay = 0.5"))
    with pytest.raises(ScheduleError, match="double Q-learning has no trace"):
        load_schedule(path)


def test_the_long_schedule_is_the_haptic_one_with_twice_the_trials_and_no_replay():
    from pathlib import Path

    from controlbasis import load_schedule

    schedules = Path(__file__).parents[2] / "schedules"
    base, long = (load_schedule(schedules / f"{name}.toml").model_dump() for name in ("haptic_grasp", "haptic_grasp_long"))
    assert (base["trials"]["training"], base["parameters"]["replay_model_epochs"]) == (1600, True)
    assert (long["trials"]["training"], long["learning"]["temperature_decay"], long["parameters"]["replay_model_epochs"]) == (3200, 0.999, False)
    assert base["parameters"]["haptic_models"]["hazard"] == long["parameters"]["haptic_models"]["hazard"] == 0.9
    # The temperature reaches its floor at the end of training, as in the 1600-trial schedule.
    for s in (base, long):
        assert abs(s["learning"]["temperature_start"] * s["learning"]["temperature_decay"] ** s["trials"]["training"]
                   - s["learning"]["temperature_min"]) < 0.002
    for s in (base, long):
        for key in ("name", "description", "source"):
            s.pop(key, None)
        del s["trials"]["training"], s["learning"]["temperature_decay"], s["parameters"]["replay_model_epochs"]
    assert long == base


def test_a_replayed_model_epoch_backs_up_its_terminal_value_then_the_start():
    from controlbasis.learning.qlearning import BoltzmannSchedule, QLearner
    from controlbasis_plugins.experiments.policy import START, TERMINATE, HapticPolicyRunner
    from controlbasis_plugins.haptic.membership import MembershipEstimator
    from controlbasis_plugins.haptic.models import DynamicModel, phase_observations

    fast = DynamicModel("grasp(T,1)", K=0.5, eps0=0.2, sigma2=1e-4, domain=(0.15, 1.6), n_points=20)
    slow = DynamicModel("grasp(T,1)", K=0.1, eps0=0.6, sigma2=1e-4, domain=(0.55, 1.6), n_points=20)
    eps = [1.2]
    for _ in range(12):
        eps.append(eps[-1] - 0.5 * (eps[-1] - 0.2))
    runner = HapticPolicyRunner.__new__(HapticPolicyRunner)  # replay needs only labels and estimators
    runner.labels = {"grasp(T,1)": ("T", "1"), "grasp(T,2)": ("T", "2")}
    runner.estimators = {"grasp(T,1)": MembershipEstimator([fast, slow], 0.5)}
    learner = QLearner(0.01, 1.0, BoltzmannSchedule(0.5), sample_average=True)

    runner.replay(learner, "grasp(T,1)", phase_observations(eps), "converged", 0.8)
    converged = ("grasp(T,1)", (0,), "converged")
    assert learner.q(converged, TERMINATE) == pytest.approx(0.8)
    assert learner.q(START, "grasp(T,1)") == pytest.approx(0.8)  # bootstrapped on the terminal value
    runner.replay(learner, "grasp(T,1)", phase_observations(eps), "timeout", 0.2)  # the budget ended: terminal
    assert learner.q(START, "grasp(T,1)") == pytest.approx(0.5)
    runner.replay(learner, "grasp(T,1)", [], "failed", 0.0)  # the fingers could not be placed
    assert learner.q(("grasp(T,1)", (), "failed"), TERMINATE) == 0.0
    assert learner.visits[canonical(START)] == {canonical("grasp(T,1)"): 3}


def test_the_schedules_model_epochs_are_the_learners_first_experience(reduce, tmp_path):
    summary = run(reduce("haptic_grasp", **TINY), tmp_path / "run")  # replay_model_epochs = true
    epochs = json.loads((tmp_path / "run" / "models_run.json").read_text())["epochs"]
    assert len(epochs) == summary["models"]["datasets"] == 2 * 4 * 3
    # Interleaved: no family or controller comes in one block.
    assert [e["family"] for e in epochs[:3]] == ["cylinder"] * 3 and epochs[0]["controller"] != epochs[1]["controller"]
    learner = json.loads((tmp_path / "run" / "checkpoint.json").read_text())["learner"]
    # Every trial and every replayed epoch updates one action of the start state once.
    assert sum(learner["visits"][canonical(("start",))].values()) == 60 + len(epochs)


def canonical(value):
    from controlbasis.learning.qlearning import canonical_key

    return canonical_key(value)
