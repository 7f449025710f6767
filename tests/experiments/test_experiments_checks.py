"""The grasp experiments' ``check``: what their parameter models cannot see is refused by
``controlbasis check`` itself, before a run trains for minutes and then fails."""

from pathlib import Path

import pytest

from controlbasis.errors import ScheduleError
from controlbasis.kernel import Kernel
from controlbasis.schedule import load_schedule
from experiment_runs import check_edited

SCHEDULES = Path(__file__).parents[2] / "schedules"
ROBOTS = Path(__file__).parents[2] / "robots"


check = check_edited  # tests/experiment_runs.py


@pytest.mark.parametrize("name", ["haptic_grasp", "native", "visual_context", "haptic_then_visual"])
def test_the_shipped_schedules_pass(tmp_path, name):
    check(tmp_path, name)


@pytest.mark.parametrize("order, message", [
    ('["grasp(T,1)", "grasp(T,3)"]',
     r"parameters.fixed_order\[1\]: unknown controller 'grasp\(T,3\)' \(did you mean 'grasp\(T,2\)'\?\)"),
    ("[]", r"parameters.fixed_order: empty"),
])
def test_the_fixed_order_names_controllers_of_the_robot(tmp_path, order, message):
    with pytest.raises(ScheduleError, match=r"haptic_grasp.toml: " + message):
        check(tmp_path, "haptic_grasp", "checkpoint_every = 100", f"checkpoint_every = 100\nfixed_order = {order}")


def test_the_membership_floor_is_below_the_threshold(tmp_path):
    with pytest.raises(ScheduleError, match=r"parameters.haptic_models: .*floor 0.6 must be below threshold 0.5"):
        check(tmp_path, "haptic_grasp", "threshold = 0.5,", "threshold = 0.5, floor = 0.6,")


def test_a_robot_dart_cannot_simulate_is_refused_by_check(tmp_path):
    (tmp_path / "nourdf").mkdir()
    text = (ROBOTS / "salisbury" / "robot.toml").read_text()
    (tmp_path / "nourdf" / "robot.toml").write_text("\n".join(
        line for line in text.splitlines() if not line.startswith("urdf")))
    with pytest.raises(ScheduleError, match=r"nourdf/robot.toml names no urdf, and experiment 'native' simulates"):
        check(tmp_path, "native", 'robot = "salisbury"', 'robot = "./nourdf"')


def test_visual_families_and_magillas_controller_are_checked(tmp_path):
    with pytest.raises(ScheduleError, match=r"parameters.grasp_families\[0\]: unknown object family 'cylindre' "
                                            r"\(did you mean 'cylinder'\?\)"):
        check(tmp_path, "visual_context", 'grasp_families = ["rectangular_prism", "triangular_prism"]',
              'grasp_families = ["cylindre"]')
    check(tmp_path, "magilla_reach_grasp")
    with pytest.raises(ScheduleError, match=r"parameters.grasp_controller: unknown controller 'grasp\(T,3\)'"):
        check(tmp_path, "magilla_reach_grasp", 'grasp_controller = "grasp(T,1,2)"', 'grasp_controller = "grasp(T,3)"')


@pytest.mark.parametrize("old, new, message", [
    ("checkpoint_every = 100", 'checkpoint_every = "100"', r"parameters: checkpoint_every: expected a number \(got '100'\)"),
    ("checkpoint_every = 100", "checkpoint_every = 100.5", r"checkpoint_every: expected an integer"),
    ("decide_on_pattern = false", "decide_on_pattern = 0", r"decide_on_pattern: expected true or false \(got 0\)"),
    ("beta = 0.75 }", 'beta = "0.75" }', r"parameters\.quality: beta: Input should be a valid number"),
])
def test_parameter_tables_take_numbers_and_booleans_as_written(tmp_path, old, new, message):
    with pytest.raises(ScheduleError, match=message):
        check(tmp_path, "haptic_grasp", old, new)
    check(tmp_path, "haptic_grasp", "beta = 0.75 }", "beta = 1 }")  # an integer is a float


@pytest.mark.parametrize("old, new, message", [
    ('metric = "mu0"', 'metric = "mu1"', r"haptic_grasp\.toml: parameters\.quality\.metric: unknown grasp metric "
                                         r"'mu1' \(did you mean 'mu0'\?\)"),
    ("beta = 0.75 }", "beta = 1.5 }", r"parameters\.quality: beta: Input should be less than or equal to 1"),
    ("beta = 0.75 }", "beta = 0.75, gamma = 1 }", r"parameters\.quality: gamma: unknown key \(got 1\)"),
    ('quality = { metric = "mu0", beta = 0.75 }', "beta = 0.75",
     r"beta: the metric's parameters moved to the quality table: write quality = \{ metric = \"mu0\", beta = 0.75 \}"),
])
def test_the_grasp_metric_and_its_parameters_are_checked_before_anything_runs(tmp_path, old, new, message):
    with pytest.raises(ScheduleError, match=message):
        check(tmp_path, "haptic_grasp", old, new)


def test_each_quality_table_of_the_trajectory_is_checked(tmp_path):
    text = (SCHEDULES / "haptic_then_visual.toml").read_text()
    head, tail = text.rsplit('metric = "mu0"', 1)  # the visual table's
    (tmp_path / "t.toml").write_text(head + 'metric = "mu1"' + tail)
    schedule = load_schedule(tmp_path / "t.toml")
    with pytest.raises(ScheduleError, match=r"parameters\.visual\.quality\.metric: unknown grasp metric 'mu1'"):
        Kernel.for_schedule(schedule).check(schedule)


def test_a_second_potential_on_the_same_fingers_must_be_named_for_the_grasp_types(tmp_path):
    """The visual grasp types are finger sets (T, 1 and T, 1, 2); with two potentials binding
    them the schedule names the one to use, and check says so before anything runs."""
    import types

    from controlbasis import hookimpl
    from controlbasis.resources import PotentialSpec
    from controlbasis.cli import with_settings
    from controlbasis_plugins.grasp.controller import grasp_control_law

    twin = types.ModuleType("twin_potential")
    twin.cb_potentials = hookimpl(lambda: [PotentialSpec("wrench_twin", "twin", "contact", "finger", min_count=2,
                                                         control_law=grasp_control_law)])
    for name, table in (("visual_context", "parameters.data"), ("haptic_then_visual", "parameters.visual.data")):
        path = tmp_path / f"{name}.toml"
        path.write_text((SCHEDULES / f"{name}.toml").read_text())
        schedule = load_schedule(path)
        kernel = Kernel.for_schedule(schedule, plugins=[twin])
        pattern = (rf"{table}\.potential: grasp type 'two': .*2 controllers \(grasp\(T,1\), twin\(T,1\)\) "
                   rf"binds T, 1; name the one to use in {table}\.potential \(one of: wrench_residual, wrench_twin\)")
        with pytest.raises(ScheduleError, match=pattern):
            kernel.check(schedule)
        kernel.check(with_settings(schedule, [f'{table}.potential="wrench_twin"']))
