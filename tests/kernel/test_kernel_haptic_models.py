"""The hooks cb_haptic_models (haptic model families) and cb_learners (learning algorithms),
as the kernel serves them, and their checkers."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from controlbasis import Kernel, hookimpl
from controlbasis.checks import check_haptic_model_family, check_learner, check_plugin
from controlbasis.errors import ModelError, PluginError, ScheduleError
from controlbasis.haptics import HapticModelFamilySpec
from controlbasis.learning.spec import LearnerSpec

sys.path.insert(0, str(Path(__file__).parents[1] / "haptic"))
import prototype_family  # noqa: E402, I001  (tests/haptic/prototype_family.py)


def kernel(*plugins) -> Kernel:
    return Kernel(list(plugins), entry_points=False)


def test_the_builtins_register_a_family_and_an_algorithm():
    k = kernel()
    assert "linear_dynamics" in k.haptic_model_families and "q_learning" in k.learning_algorithms
    check_haptic_model_family(k.haptic_model_family("linear_dynamics"))
    check_haptic_model_family(k.haptic_model_family("linear_dynamics"), {"delta": 1.0, "threshold": 0.5, "hazard": 0.9})
    check_learner(k.learning_algorithm("q_learning"))
    check_learner(k.learning_algorithm("q_learning"), {"trace_decay": 0.6})
    check_learner(k.learning_algorithm("q_learning"), {"double": True, "sample_average": True, "step_exponent": 0.7})


def test_a_plugin_object_contributes_a_family_that_passes_the_checker():
    k = kernel(prototype_family.PLUGIN)
    spec = k.haptic_model_family("nearest_prototype")
    check_haptic_model_family(spec, {"k": 2})
    assert check_plugin(prototype_family.PLUGIN) == []
    parameters = k.haptic_model_parameters("nearest_prototype", {"k": 2})
    models = spec.fit({"T1": [np.array([[1.0, -0.5], [0.5, -0.25], [0.25, -0.1]])]}, None, parameters)
    tracker = models.tracker("T1", parameters)
    assert tracker.update([0.2, -0.1]) == frozenset({0}) and tracker.update([1.0, -0.4]) == frozenset({1})
    assert type(k.load_haptic_models(json.loads(json.dumps(models.to_dict())))) is type(models)


def test_two_plugins_of_one_family_name_are_refused():
    with pytest.raises(PluginError, match="two plugins contribute the haptic model family 'nearest_prototype'"):
        _ = kernel(prototype_family.PLUGIN, prototype_family).haptic_model_families


def test_unknown_families_are_refused_with_a_suggestion(tmp_path):
    k = kernel()
    with pytest.raises(ScheduleError, match=r"unknown haptic model family 'linear_dynamic' \(did you mean "
                                            r"'linear_dynamics'\?\)"):
        k.haptic_model_parameters("linear_dynamic", {})
    path = tmp_path / "models.json"
    path.write_text(json.dumps({"format": "tests.haptic.prototypes", "family": "nearest_prototype"}))
    with pytest.raises(ModelError, match=r"models.json: family: unknown haptic model family 'nearest_prototype'.*"
                                         r"is the plugin that wrote it loaded"):
        k.load_haptic_models(path)
    with pytest.raises(ModelError, match="not a haptic model set"):
        k.load_haptic_models({"models": []})


def test_a_version_1_models_file_is_read_as_the_builtin_family(tmp_path):
    from controlbasis_plugins.haptic.models import DynamicModel, ModelSet

    models = ModelSet((DynamicModel("T1", 0.5, 0.1, 1e-4, (0.0, 1.0), 5, "box"),), 0.5, {"T1": 1}, {"T1": 1})
    data = models.to_dict()
    assert (data["version"], data["family"]) == (2, "linear_dynamics")
    legacy = {k: v for k, v in data.items() if k != "family"} | {"version": 1}
    (tmp_path / "v1.json").write_text(json.dumps(legacy))
    assert kernel().load_haptic_models(tmp_path / "v1.json") == models
    with pytest.raises(ModelError, match="missing key"):
        kernel().load_haptic_models({k: v for k, v in data.items() if k != "delta"})


def test_the_builtin_tracker_is_the_membership_estimator_with_the_tables_keys():
    from controlbasis_plugins.haptic.membership import MembershipEstimator
    from controlbasis_plugins.haptic.models import DynamicModel, ModelSet

    k = kernel()
    models = ModelSet((DynamicModel("T1", 0.5, 0.1, 1e-4, (0.0, 1.0), 5),), 0.5, {"T1": 1, "T2": 1}, {"T1": 1})
    parameters = k.haptic_model_parameters("linear_dynamics", {"threshold": 0.5, "hazard": 0.9})
    tracker = models.tracker("T1", parameters)
    assert isinstance(tracker, MembershipEstimator) and (tracker.threshold, tracker.hazard) == (0.5, 0.9)
    assert models.tracker("T2", parameters) is None  # no model: the controller runs natively
    with pytest.raises(ScheduleError, match=r"floor 0.6 must be below threshold 0.5"):
        k.haptic_model_parameters("linear_dynamics", {"threshold": 0.5, "floor": 0.6})
    with pytest.raises(ScheduleError, match=r"delta: Input should be a valid number"):
        k.haptic_model_parameters("linear_dynamics", {"delta": "1.0"})


def _broken_fit(datasets, tags, parameters):
    models = prototype_family.fit(datasets, tags, parameters)
    return _Broken(models.prototypes, models.datasets, models.fitted)


def _broken_load(data, where):
    if not isinstance(data, dict) or data.get("family") != "broken":
        raise ModelError(f"{where}: not a broken set")
    models = prototype_family.load(data | {"family": "nearest_prototype"}, where)
    return _Broken(models.prototypes, models.datasets, models.fitted)


class _Broken(prototype_family.PrototypeSet):
    """A family whose tracker breaks the contract: its patterns are lists of strings."""

    family = "broken"

    def to_dict(self):
        return super().to_dict() | {"family": "broken"}

    def tracker(self, controller, parameters):
        class Listing:
            def reset(self):
                pass

            def update(self, o):
                return ["0"]

        return Listing()


def test_the_family_checker_names_a_broken_contract():
    broken = HapticModelFamilySpec("broken", prototype_family.PrototypeParameters, _broken_fit, _broken_load)
    with pytest.raises(PluginError, match=r"tracker of grasp\(A\) returned \['0'\], not a frozenset"):
        check_haptic_model_family(broken)
    unnamed = HapticModelFamilySpec("unnamed", prototype_family.PrototypeParameters, prototype_family.fit,
                                    prototype_family.load)
    with pytest.raises(PluginError, match="haptic model family unnamed: its model set says family 'nearest_prototype'"):
        check_haptic_model_family(unnamed)


# --- learning algorithms ------------------------------------------------------------------


class _CountingLearner:
    """Greedy on visit counts, an algorithm that is not a built-in."""

    trace_decay = 0.0

    def __init__(self, counts=None):
        self.counts = counts or {}

    def _row(self, state):
        return self.counts.get(repr(state), {})

    def choose(self, state, actions, rng, trial):
        return actions[int(rng.integers(len(actions)))]

    def greedy(self, state, actions):
        row = self._row(state)
        return max(actions, key=lambda a: (row.get(a, 0.0), -actions.index(a)))

    def has_state(self, state):
        return repr(state) in self.counts

    def update(self, state, action, reward, next_state, next_actions, terminal):
        row = self.counts.setdefault(repr(state), {})
        row[action] = row.get(action, 0.0) + reward
        return reward

    def update_episode(self, transitions):
        return [self.update(*t) for t in transitions]

    def to_dict(self):
        return {"format": "tests.counting", "counts": self.counts}


def _from_dict(data, where):
    if not isinstance(data, dict) or data.get("format") != "tests.counting":
        raise ModelError(f"{where}: not a counting learner")
    return _CountingLearner({s: dict(row) for s, row in data["counts"].items()})


class _Counting:
    @hookimpl
    def cb_learners(self):
        from pydantic import BaseModel

        class NoKeys(BaseModel):
            model_config = {"extra": "forbid"}

        return [LearnerSpec("counting", NoKeys, lambda p: _CountingLearner(), _from_dict)]


def test_a_plugin_algorithm_is_built_checked_and_reloaded_through_its_spec():
    k = kernel(_Counting())
    check_learner(k.learning_algorithm("counting"))
    learner = k.learner("counting")
    learner.update(("start",), "stop", 1.0, None, [], True)
    again = k.load_learner("counting", json.loads(json.dumps(learner.to_dict())))
    assert again.greedy(("start",), ["go", "stop"]) == "stop"
    with pytest.raises(ScheduleError, match=r"learning: alpha: unknown key"):
        k.learner("counting", {"alpha": 0.1})
    with pytest.raises(ModelError, match="ckpt: not a counting learner"):
        k.load_learner("counting", {"format": "controlbasis.qlearner"}, where="ckpt")


def test_the_q_learning_checkpoint_round_trips_through_the_spec():
    k = kernel()
    learner = k.learner("q_learning", {"alpha": 0.3, "sample_average": True, "step_exponent": 0.7})
    learner.update(("start",), "a", 1.0, ("s",), ["a", "b"], False)
    learner.update(("s",), "b", 0.5, ("s",), [], True)
    again = k.load_learner("q_learning", json.loads(json.dumps(learner.to_dict())))
    assert again.to_dict() == learner.to_dict() == learner.to_json()
    with pytest.raises(ScheduleError, match=r"unknown learning algorithm 'q_lerning' \(did you mean 'q_learning'\?\)"):
        k.learner("q_lerning")
    with pytest.raises(ModelError, match="not a controlbasis.qlearner checkpoint"):
        k.load_learner("q_learning", {"format": "tests.counting"})


def test_a_learning_table_keeps_another_algorithms_keys_for_its_own_model():
    from controlbasis.schedule import Learning

    assert Learning().algorithm == "q_learning" and Learning().options() == {}
    assert Learning(alpha=0.2).options() == {"alpha": 0.2}
    table = Learning(algorithm="counting", window=3)
    assert table.options() == {"window": 3}
    from controlbasis.validation import validate

    with pytest.raises(ScheduleError, match=r"s.toml: learning: alpah: unknown key \(did you mean 'alpha'\?\)"):
        validate(Learning, {"alpah": 0.1}, "s.toml: learning", ScheduleError)  # a Q-learning table
