"""The hooks that carry behaviour: worlds (cb_worlds), control laws (cb_potentials'
control_law) and grasp metrics (cb_grasp_metrics), as the kernel serves them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controlbasis import Kernel, hookimpl
from controlbasis.checks import check_grasp_metric, check_plugin
from controlbasis.contact import WorldSpec
from controlbasis.control import Controller
from controlbasis.errors import ControlBasisError, PluginError, RobotError, ScheduleError
from controlbasis.quality import GraspMetricSpec
from controlbasis.resources import PotentialSpec



def test_the_builtins_register_worlds_metrics_and_control_laws():
    kernel = Kernel(entry_points=False)
    assert {"dart_grasp", "dart_barrett"} <= set(kernel.worlds)
    assert "mu0" in kernel.grasp_metrics
    assert kernel.world_spec("barrett_bh8").name == "dart_barrett"
    assert kernel.world_spec("salisbury").name == "dart_grasp"  # names none: the default
    basis = kernel.basis("salisbury")
    controller = kernel.controller(basis["grasp(T,1,2)"])
    assert isinstance(controller, Controller) and controller.labels == ("T", "1", "2")


def test_naming_worlds_imports_no_simulator():
    import subprocess
    import sys

    code = ("import sys; from controlbasis import Kernel; k = Kernel(entry_points=False); "
            "print(sorted(k.worlds)); print('dartpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert "dart_grasp" in out[0] and out[1] == "False"


def test_an_unknown_world_name_is_refused_with_a_suggestion():
    kernel = Kernel(entry_points=False)
    with pytest.raises(RobotError, match=r"parameters\.world.*dart_grsp.*did you mean 'dart_grasp'"):
        kernel.world_spec(_robot_with_world(kernel, "dart_grsp"))


def test_a_module_path_is_not_a_world_name():
    # The former `world = "module:Class"` imported a module a file named; now only names.
    kernel = Kernel(entry_points=False)
    with pytest.raises(RobotError, match="unknown world"):
        kernel.world_spec(_robot_with_world(kernel, "controlbasis_plugins.dart.world:GraspWorld"))


def _robot_with_world(kernel, world):
    from controlbasis.robot import Robot, RobotModel

    model = kernel.robot("salisbury").model
    return Robot(RobotModel.model_validate(model.model_dump() | {"parameters": {"world": world}}), None)


class _Toy:
    """A plugin whose world and metric are plain Python (no simulator)."""

    @hookimpl
    def cb_worlds(self):
        return [WorldSpec("toy_world", _ToyWorld, "a world that only counts")]

    @hookimpl
    def cb_grasp_metrics(self):
        from controlbasis_plugins.grasp.metric import Mu0Parameters, build_mu0

        return [GraspMetricSpec("toy_mu0", build_mu0, Mu0Parameters, "mu0 again, under another name")]


class _ToyWorld:
    def __init__(self, robot_dir, **options):
        self.robot_dir, self.options = robot_dir, options


def test_a_plugin_world_is_built_by_name_with_the_options():
    kernel = Kernel([_Toy()], entry_points=False)
    robot = _robot_with_world(kernel, "toy_world")
    spec = kernel.world_spec(robot)
    world = spec.build("salisbury", position_noise=0.1, rng=None)
    assert isinstance(world, _ToyWorld) and world.options["position_noise"] == 0.1


def test_two_plugins_with_one_world_name_are_refused():
    class _Twin:
        @hookimpl
        def cb_worlds(self):
            return [WorldSpec("dart_grasp", _ToyWorld)]

    with pytest.raises(PluginError, match="two plugins contribute the world 'dart_grasp'"):
        Kernel([_Twin()], entry_points=False).worlds


def test_grasp_metrics_are_built_with_validated_parameters():
    kernel = Kernel([_Toy()], entry_points=False)
    metric = kernel.grasp_metric("mu0", {"beta": 0.5})
    points = np.array([[0.0, 0.0, 0.0], [0.08, 0.0, 0.0]])
    tilt = math.radians(30.0)
    normals = np.array([[math.cos(tilt), math.sin(tilt), 0.0], [-math.cos(tilt), math.sin(tilt), 0.0]])
    assert metric.value(points, normals) == pytest.approx(math.tan(tilt))
    assert metric.score(metric.value(points, normals)) == pytest.approx(1.0 - math.tan(tilt))
    assert kernel.grasp_metric("toy_mu0").beta == 0.75  # the defaults
    with pytest.raises(ScheduleError, match=r"quality.*beta"):
        kernel.grasp_metric("mu0", {"beta": 1.5})
    with pytest.raises(ScheduleError, match=r"quality.*beta"):
        kernel.grasp_metric("mu0", {"beta": float("nan")})
    with pytest.raises(ScheduleError, match="unknown grasp metric 'mu00'.*did you mean 'mu0'"):
        kernel.grasp_metric("mu00")


def test_check_grasp_metric_passes_every_builtin_and_catches_a_broken_one():
    kernel = Kernel(entry_points=False)
    for spec in kernel.grasp_metrics.values():
        check_grasp_metric(spec.build(spec.parameters()))

    class Inverted:  # scores the worst grasp best
        name, worst = "inverted", math.inf

        def value(self, points, normals):
            return kernel.grasp_metric("mu0").value(points, normals)

        def score(self, value):
            return 1.0 - kernel.grasp_metric("mu0").score(value)

    with pytest.raises(PluginError, match="inverted"):
        check_grasp_metric(Inverted())


def test_check_plugin_checks_the_metrics_a_plugin_contributes():
    assert check_plugin(_Toy()) == []


def test_a_potential_without_a_control_law_cannot_be_run(tmp_path):
    class _NamesOnly:
        @hookimpl
        def cb_potentials(self):
            return [PotentialSpec("touch", "touch", "contact", "finger", 1, 1)]

    kernel = Kernel([_NamesOnly()], entry_points=False)
    basis = kernel.basis("salisbury")
    with pytest.raises(PluginError, match="'touch\\(T\\)'.*no control law"):
        kernel.controller(basis["touch(T)"])


def test_controllers_are_found_by_the_labels_they_bind():
    basis = Kernel(entry_points=False).basis("salisbury")
    assert basis.with_labels(("T", "2")).name == "grasp(T,2)"
    with pytest.raises(ControlBasisError, match="no controller binds 2, T"):
        basis.with_labels(("2", "T"))


def test_the_shared_kernel_is_built_once_per_plugin_list():
    assert Kernel.shared() is Kernel.shared()
    assert Kernel.shared(("toy_plugin",)) is not Kernel.shared()
