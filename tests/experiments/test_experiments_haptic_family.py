"""The haptic experiment with a haptic model family that is not a built-in
(``nearest_prototype``, tests/haptic/prototype_family.py), end to end; and the learner the
``[learning]`` table names."""

import json
from pathlib import Path

import pytest
from experiment_runs import run

TINY = {"model_epochs": 2, "training": 60, "evaluation": 4, "haptic_stop_trials": 8}
HAPTIC = Path(__file__).parents[1] / "haptic"


@pytest.fixture
def prototype_schedule(reduce, monkeypatch):
    monkeypatch.syspath_prepend(str(HAPTIC))  # the plugin module, as a schedule names it
    path = reduce("haptic_grasp", **TINY, haptic_models='{ family = "nearest_prototype", k = 3 }')
    text = path.read_text().replace('experiment = "haptic_grasp"\n',
                                    'experiment = "haptic_grasp"\nplugins = ["prototype_family"]\n', 1)
    path.write_text(text)
    return path


def test_a_plugin_family_runs_the_haptic_experiment_end_to_end(prototype_schedule, tmp_path):
    from controlbasis import Kernel

    summary = run(prototype_schedule, tmp_path / "run")
    models = summary["models"]
    assert models["datasets"] == 2 * 4 * 3
    assert models["retained"] == 4 * 3  # k prototypes per controller
    assert set(models["per_controller"]) == {"grasp(T,1)", "grasp(T,2)", "grasp(1,2)", "grasp(T,1,2)"}
    saved = json.loads((tmp_path / "run" / "models.json").read_text())
    assert saved["family"] == "nearest_prototype" and saved["format"] == "tests.haptic.prototypes"
    loaded = Kernel.shared(("prototype_family",)).load_haptic_models(tmp_path / "run" / "models.json")
    assert type(loaded).__name__ == "PrototypeSet" and loaded.counts() == models
    # The policy's haptic states are the prototype patterns: one index of 0..2 each.
    assert len(list((tmp_path / "run").glob("context_graph_*.graphml"))) == 4
    checkpoint = json.loads((tmp_path / "run" / "checkpoint.json").read_text())
    assert checkpoint["algorithm"] == "q_learning" and checkpoint["state"]["trial"] == 60
    patterns = {tuple(q) for sequences in checkpoint["state"]["transitions"].values()
                for sequence in sequences for q in sequence}
    assert patterns and patterns <= {(0,), (1,), (2,)}
    assert summary["evaluation"]["learned"]["n"] == 4
    assert "models_triangular_prism.png" not in summary["figures"]  # the family draws no portrait


def test_a_plugin_family_is_checked_with_its_own_keys(prototype_schedule):
    from controlbasis import Kernel, load_schedule
    from controlbasis.errors import ScheduleError

    schedule = load_schedule(prototype_schedule)
    Kernel.for_schedule(schedule).check(schedule)
    prototype_schedule.write_text(prototype_schedule.read_text().replace("k = 3", "k = 0"))
    schedule = load_schedule(prototype_schedule)
    with pytest.raises(ScheduleError, match=r"parameters.haptic_models: k: .*greater than or equal to 1"):
        Kernel.for_schedule(schedule).check(schedule)
    prototype_schedule.write_text(prototype_schedule.read_text().replace('plugins = ["prototype_family"]\n', ""))
    schedule = load_schedule(prototype_schedule)
    with pytest.raises(ScheduleError, match=r"parameters.haptic_models.family: unknown haptic model family "
                                            r"'nearest_prototype'.*known: 'linear_dynamics'"):
        Kernel.for_schedule(schedule).check(schedule)


def test_the_former_haptic_keys_say_where_they_moved(reduce):
    from controlbasis import Kernel, load_schedule
    from controlbasis.errors import ScheduleError

    path = reduce("haptic_grasp", **TINY)
    path.write_text(path.read_text().replace("checkpoint_every = 100", "checkpoint_every = 100\nmembership_threshold = 0.4"))
    schedule = load_schedule(path)
    with pytest.raises(ScheduleError, match=r"membership_threshold: the haptic model family's parameters moved to "
                                            r"the haptic_models table: write haptic_models = \{ family = "
                                            r"\"linear_dynamics\", threshold = 0.4 \}"):
        Kernel.for_schedule(schedule).check(schedule)


def test_the_trajectory_schedule_names_the_family_in_its_haptic_table():
    from controlbasis import load_schedule

    schedule = load_schedule(Path(__file__).parents[2] / "schedules" / "haptic_then_visual.toml")
    table = schedule.parameters["haptic"]["haptic_models"]
    assert table == {"family": "linear_dynamics", "delta": 1.0, "threshold": 0.5, "hazard": 0.3}


def test_the_learning_table_names_the_algorithm(reduce):
    from controlbasis import Kernel, load_schedule
    from controlbasis.errors import ScheduleError
    from controlbasis_plugins.experiments.haptic import _new_learner

    path = reduce("haptic_grasp", **TINY)
    default = _new_learner(load_schedule(path)).to_dict()
    path.write_text(path.read_text().replace("[learning]\n", '[learning]\nalgorithm = "q_learning"\n', 1))
    assert _new_learner(load_schedule(path)).to_dict() == default  # the default, named
    path.write_text(path.read_text().replace('algorithm = "q_learning"', 'algorithm = "q_lerning"'))
    schedule = load_schedule(path)  # another algorithm's keys are its own: checked against it at check
    with pytest.raises(ScheduleError, match=r"learning.algorithm: unknown learning algorithm 'q_lerning' "
                                            r"\(did you mean 'q_learning'\?\)"):
        Kernel.for_schedule(schedule).check(schedule)


def test_the_experiments_reach_the_haptic_models_only_through_the_kernel():
    root = Path(__file__).parents[2] / "plugins" / "controlbasis_plugins" / "experiments"
    for name in ("haptic.py", "policy.py", "trajectory.py", "magilla.py"):
        text = (root / name).read_text()
        assert "haptic.models" not in text and "haptic.membership" not in text, name
