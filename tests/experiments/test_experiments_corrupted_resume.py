"""``--resume`` over corrupted or edited files (issue #33, artifacts): each variant is one
ModelError naming the file, never a traceback, and nothing of the run is lost by it."""

from __future__ import annotations

import json
import shutil

import pytest

from controlbasis.errors import ControlBasisError

from experiment_runs import reduced, run


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A small haptic_grasp run, finished: its checkpoint, models and stop states on disk."""
    tmp = tmp_path_factory.mktemp("corrupted")
    path = reduced("haptic_grasp", tmp, model_epochs=1, training=20, evaluation=4, haptic_stop_trials=4,
                   checkpoint_every=10)
    run(path, tmp / "run", workers=1)
    return path, tmp / "run"


def _nested(depth: int) -> str:
    return "[" * depth + "]" * depth


VARIANTS = [
    ("checkpoint.json", "[]", "checkpoint.json: "),
    ("checkpoint.json", lambda d: {k: v for k, v in d.items() if k != "learner"}, r"checkpoint.json: .*learner"),
    ("checkpoint.json", lambda d: {**d, "state": {**d["state"], "trial": "x"}}, r"checkpoint.json: .*state.trial"),
    ("checkpoint.json", lambda d: {**d, "state": {**d["state"], "trial": -5}}, r"checkpoint.json: .*state.trial"),
    ("checkpoint.json", lambda d: {**d, "state": {**d["state"], "trial": 999}}, r"checkpoint.json: .*state"),
    ("checkpoint.json", lambda d: {**d, "learner": {"format": "garbage"}}, r"checkpoint.json: learner"),
    ("checkpoint.json", '{"format": ', r"checkpoint.json: cannot read JSON"),
    ("haptic_stop.json", "{}", r"haptic_stop.json: .*trials"),
    ("models_run.json", "5", r"models_run.json: "),
    ("models_run.json", '{"epochs": []}', r"models_run.json: "),
    ("models_run.json", lambda d: {**d, "epochs": d["epochs"][:3]}, r"models_run.json: holds 3 model epochs, this run makes 12"),
    ("run_schedule.json", _nested(100_000), r"run_schedule.json: cannot read JSON: nested too deeply"),
]


@pytest.mark.parametrize("name, change, message", VARIANTS, ids=[f"{v[0]}-{i}" for i, v in enumerate(VARIANTS)])
def test_a_corrupted_file_is_one_clear_error_on_resume(finished, tmp_path, name, change, message):
    schedule, done = finished
    out = tmp_path / "run"
    shutil.copytree(done, out)
    target = out / name
    if callable(change):
        target.write_text(json.dumps(change(json.loads(target.read_text()))))
    else:
        target.write_text(change)
    with pytest.raises(ControlBasisError, match=message) as error:
        run(schedule, out, workers=1, resume=True)
    assert "\n" not in str(error.value)


def test_an_extra_or_malformed_task_result_is_one_clear_error(finished, tmp_path):
    from controlbasis.errors import ModelError
    from controlbasis.runs.executors import resumable_map

    folder = tmp_path / "evaluation"
    resumable_map(abs, [1, -2], folder, resume=False)
    (folder / "999.json").write_text('{"result": 5, "arrays": []}')
    with pytest.raises(ModelError, match=r"999.json: task 999 of 2 tasks \(0 to 1\): not a result of this run"):
        resumable_map(abs, [1, -2], folder, resume=True)
    (folder / "999.json").unlink()
    (folder / "0.json").write_text('{"result": 5, "arrays": ["x"]}')
    with pytest.raises(ModelError, match=r"0.json: not a saved task result"):
        resumable_map(abs, [1, -2], folder, resume=True)
