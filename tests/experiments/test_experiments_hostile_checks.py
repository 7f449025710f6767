"""Values ``controlbasis check`` used to accept that then failed or gave nonsense at run time
(issue #33, item 4): each is refused at check, naming the file and the key."""

from pathlib import Path

import pytest

from controlbasis.errors import ScheduleError
from controlbasis.kernel import Kernel
from controlbasis.schedule import load_schedule
from experiment_runs import check_edited

SCHEDULES = Path(__file__).parents[2] / "schedules"


check = check_edited  # tests/experiment_runs.py

CASES = [
    ("haptic_grasp", "[parameters]\n", "[parameters]\ncontrol = { min_step = 0.5, max_step = 0.001 }\n",
     r"parameters: control: steps must satisfy min_step <= initial_step <= max_step, got 0.5 <= 0.012 <= 0.001"),
    ("native", "beta_study = [0.0, 0.5, 0.75]", "beta_study = [nan]", r"parameters: beta_study\[0\]: .*finite number"),
    ("native", "beta_study = [0.0, 0.5, 0.75]", "beta_study = [5.0]", r"parameters: beta_study\[0\]: .*less than or equal to 1"),
    ("native", "beta_study = [0.0, 0.5, 0.75]", "beta_study = [-1.0]", r"parameters: beta_study\[0\]: .*greater than or equal to 0"),
    ("haptic_grasp", "position_noise = 0.0005", "position_noise = 1e308", r"world: position_noise: .*less than or equal to 0.01"),
    ("haptic_grasp", "normal_noise = 0.02", "normal_noise = 1e308", r"world: normal_noise: .*less than or equal to 1"),
    ("haptic_grasp", "temperature_start = 0.5", "temperature_start = inf", r"learning\.temperature_start: .*finite number"),
    ("haptic_grasp", "temperature_start = 0.5", "temperature_start = 0.5\ninitial_q = nan", r"learning\.initial_q: .*finite number"),
    ("haptic_grasp", "delta = 1.0,", "delta = inf,", r"haptic_models: delta: .*finite number"),
    ("haptic_grasp", "model_epochs = 35", "model_epochs = 0", r"trials\.model_epochs: 0 epochs give the haptic models no data"),
    ("haptic_then_visual", "model_epochs = ", "model_epochs = 0 #", r"trials\.model_epochs: 0 epochs"),
]


@pytest.mark.parametrize("name, old, new, message", CASES, ids=[f"{c[0]}:{c[2][:28]}" for c in CASES])
def test_check_refuses_what_the_run_would_trip_on(tmp_path, name, old, new, message):
    with pytest.raises(ScheduleError, match=rf"{name}\.toml: .*{message}"):
        check(tmp_path, name, old, new)


def test_a_robot_error_of_a_path_robot_gives_no_beside_hint(tmp_path):
    """robot = "./hand" with an error in hand/robot.toml: the message names that file and
    does not suggest writing robot = './/abs/path' (issue #33, item 7)."""
    import shutil

    hand = tmp_path / "hand"
    shutil.copytree(Path(__file__).parents[2] / "robots" / "salisbury", hand)
    (hand / "robot.toml").write_text((hand / "robot.toml").read_text().replace('type = "contact"', 'type = "contactt"', 1))
    text = (SCHEDULES / "native.toml").read_text().replace('robot = "salisbury"', 'robot = "./hand"')
    (tmp_path / "native.toml").write_text(text)
    schedule = load_schedule(tmp_path / "native.toml")
    with pytest.raises(ScheduleError) as error:
        Kernel.for_schedule(schedule).check(schedule)
    message = str(error.value)
    assert "hand/robot.toml: sensors[0].type: unknown sensor type 'contactt' (did you mean 'contact'?)" in message
    assert "beside the schedule" not in message


def test_a_schedule_whose_stages_unlock_no_controller_says_so_despite_rules(tmp_path):
    """With a rule, the plant without controllers used to fail in synthesis: "specification
    'stage gating||at most 1 running' uses events the plant 'stages' does not have"."""
    text = (SCHEDULES / "native.toml").read_text().replace('controllers = ["grasp(*)"]', "controllers = []", 1)
    assert "[[rules]]" in text
    (tmp_path / "native.toml").write_text(text)
    schedule = load_schedule(tmp_path / "native.toml")
    with pytest.raises(ScheduleError, match=r"native.toml: stages: no stage unlocks a controller"):
        Kernel.for_schedule(schedule).check(schedule)


@pytest.mark.parametrize("points, message", [
    ('[[true, 0, 0], [-0.03, 0, 0]]', "'points' must be k x 3 arrays of numbers"),
    ("[" * 990 + "]" * 990, "cannot read JSON: nested too deeply"),
    ("[" * 50_000 + "]" * 50_000, "cannot read JSON: nested too deeply"),
])
def test_mu0_input_of_booleans_or_deep_nesting_is_refused(tmp_path, points, message):
    import subprocess
    import sys

    path = tmp_path / "contacts.json"
    path.write_text(f'{{"points": {points}, "normals": [[-1, 0, 0], [1, 0, 0]]}}')
    result = subprocess.run([sys.executable, "-m", "controlbasis", "mu0", str(path)], capture_output=True, text=True)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert message in result.stderr
