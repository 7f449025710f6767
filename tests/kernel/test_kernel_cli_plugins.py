"""Plugins loaded without installing them: ``controlbasis -p MODULE`` and ``CONTROLBASIS_PLUGINS``."""

import os
import types
from pathlib import Path

import pytest

from controlbasis import hookimpl
from controlbasis.cli import main
from controlbasis.errors import PluginError, ScheduleError, SupervisorError
from controlbasis.kernel import Kernel
from controlbasis.plugins import PLUGINS_ENV, create_plugin_manager, describe
from controlbasis.schedule import load_schedule

PLUGIN = '''"""Greeter: a benchmark that says hello.

More text that the plugin listing leaves out."""

from controlbasis import hookimpl
from controlbasis.experiment import BenchmarkSpec


@hookimpl
def cb_benchmarks():
    return [BenchmarkSpec("hello", lambda greeting="hi": {"said": greeting}, "says hello",
                          options={"greeting": "hello"})]
'''


@pytest.fixture
def greeter(tmp_path, monkeypatch):
    (tmp_path / "greeter_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(PLUGINS_ENV, raising=False)
    return "greeter_plugin"


def test_dash_p_loads_a_module_into_every_command_and_leaves_the_environment(greeter, capsys):
    assert main(["-p", greeter, "bench", "hello"]) == 0
    assert '"said": "hello"' in capsys.readouterr().out  # called with the spec's options
    assert main(["-p", greeter, "plugins"]) == 0
    assert "greeter_plugin: Greeter: a benchmark that says hello." in capsys.readouterr().out
    assert PLUGINS_ENV not in os.environ
    assert main(["bench", "hello"]) == 2  # not loaded without it
    assert "unknown benchmark 'hello'" in capsys.readouterr().err


def test_the_environment_variable_loads_modules_for_third_party_kernels_only(greeter, monkeypatch):
    monkeypatch.setenv(PLUGINS_ENV, f" {greeter} ,")
    assert "hello" in Kernel().benchmarks
    assert "hello" not in Kernel(builtins=(), entry_points=False).benchmarks


def test_a_module_not_on_the_path_says_how_to_put_it_there(monkeypatch):
    monkeypatch.setenv(PLUGINS_ENV, "no_such_plugin_module")
    with pytest.raises(PluginError, match=r"No module named 'no_such_plugin_module' \(install its distribution, "
                                          r"or put the folder that holds it on PYTHONPATH\)"):
        create_plugin_manager(builtins=())


def test_a_plugins_line_is_its_docstrings_first_sentence():
    plugin = types.ModuleType("p", "Two lines: this one,\nand this one. Not this one.\n\nNor this.")
    plugin.cb_benchmarks = hookimpl(lambda: [])
    manager = create_plugin_manager(builtins=(), extra=[plugin], entry_points=False)
    assert describe(manager, plugin) == "Two lines: this one, and this one."


def test_activating_the_running_controller_says_so():
    schedule = load_schedule(os.path.join(os.path.dirname(__file__), "..", "..", "schedules", "native.toml"))
    session = Kernel.for_schedule(schedule).session(schedule)
    session.activate("grasp(T,1)")
    with pytest.raises(SupervisorError, match=r"'grasp\(T,1\)' is already running"):
        session.activate("grasp(T,1)")
    session.converged("grasp(T,1)")
    session.activate("grasp(T,1)")  # a converged controller starts again


def test_load_schedule_takes_a_name_as_the_command_line_does(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_schedule("native").name == "native"
    (tmp_path / "native.toml").write_text((Path(__file__).parents[2] / "schedules" / "haptic_grasp.toml").read_text())
    assert load_schedule("native.toml").name == "haptic_grasp"  # a file here is a file


def test_releasing_an_effector_that_is_not_engaged_says_so():
    schedule = load_schedule("native")
    session = Kernel.for_schedule(schedule).session(schedule)
    session.activate("grasp(T,1)")
    with pytest.raises(SupervisorError, match=r"effector 'finger_2' is not engaged; engaged: finger_1, finger_T"):
        session.release("finger_2")


def test_dash_p_with_an_equals_sign_names_the_module(greeter, capsys):
    assert main([f"-p={greeter}", "bench", "hello"]) == 0
    assert main([f"--plugin={greeter}", "bench", "hello"]) == 0


def test_a_module_named_again_after_its_entry_point_loaded_it_is_not_registered_twice(greeter):
    import importlib

    module = importlib.import_module(greeter)
    manager = create_plugin_manager(builtins=(), entry_points=False)
    manager.register(module, "greeter")  # as an entry point named 'greeter' would
    assert manager.import_plugin(greeter) is module
    assert [name for name, _ in manager.list_name_plugin()] == ["greeter"]


def test_dash_p_after_the_command_says_where_it_goes(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["basis", "salisbury", "-p", "some_module"])
    assert exit_.value.code == 2
    assert "-p MODULE goes before the command" in capsys.readouterr().err


def test_a_robot_name_that_is_a_folder_beside_the_schedule_gets_a_hint(tmp_path):
    robots = Path(__file__).parents[2] / "robots"
    (tmp_path / "myhand").mkdir()
    (tmp_path / "myhand" / "robot.toml").write_text((robots / "salisbury" / "robot.toml").read_text())
    (tmp_path / "s.toml").write_text('name = "s"\nrobot = "myhand"\n')
    schedule = load_schedule(tmp_path / "s.toml")
    with pytest.raises(ScheduleError, match=r"unknown robot 'myhand'.*\(one is beside the schedule: robot = './myhand'\)"):
        Kernel.for_schedule(schedule).check(schedule)
