"""The trial engine runs a composed controller under a session; a sensor type's build is what a
world reads its contacts through; object families sample through the kernel."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from controlbasis import Kernel, hookimpl
from controlbasis.contact import ContactReading
from controlbasis.control import Status
from controlbasis.engine import TrialEngine
from controlbasis.paths import robots_dir
from controlbasis.resources import ResourceType
from controlbasis.schedule import load_schedule
from controlbasis_plugins.dart.objects import sample_object
from controlbasis_plugins.dart.world import GraspWorld


@pytest.fixture(scope="module")
def setting():
    kernel = Kernel.shared()
    schedule = load_schedule("haptic_grasp")
    world = kernel.world("salisbury", position_noise=0.0005, normal_noise=0.02, rng=np.random.default_rng(0))
    return kernel, schedule, world


def _begin(world, seed=3):
    world.reseed(np.random.default_rng(seed))
    world.reset(sample_object("rectangular_prism", np.random.default_rng(seed)), 0.3)


def test_the_engine_runs_a_controller_to_convergence_and_reports_it(setting):
    kernel, schedule, world = setting
    session = kernel.session(schedule)
    engine = TrialEngine(kernel, world, budget=50, session=session)
    _begin(world)
    engine.begin()
    run = engine.run(engine.activate("grasp(T,1)"))
    assert run.placed and run.status is Status.CONVERGED
    assert session.log[-2:] == ["start:grasp(T,1)", "converged:grasp(T,1)"]
    assert engine.spent == world.probes and 0 < engine.spent <= 50
    assert len(run.observations) > 0


def test_the_budget_and_a_decision_stop_a_running_controller(setting):
    kernel, schedule, world = setting
    engine = TrialEngine(kernel, world, budget=2, session=kernel.session(schedule))
    _begin(world)
    engine.begin()
    run = engine.run(engine.activate("grasp(T,1,2)"))
    assert run.status is Status.RUNNING and engine.spent == 2 and engine.exhausted

    seen = []
    engine = TrialEngine(kernel, world, budget=50, session=kernel.session(schedule))
    _begin(world)
    engine.begin()
    run = engine.run(engine.activate("grasp(T,1,2)"), decide=lambda o: seen.append(o) or True)
    assert run.status is Status.RUNNING and len(seen) == 1 == len(run.observations)
    engine.run(run)  # continues where it stopped
    assert run.status is not Status.RUNNING or engine.exhausted


def test_the_engine_refuses_what_the_supervisor_disables(setting):
    from controlbasis.errors import SupervisorError

    kernel, schedule, world = setting
    session = kernel.session(schedule)
    engine = TrialEngine(kernel, world, budget=50, session=session)
    _begin(world)
    engine.activate("grasp(T,1)")
    with pytest.raises(SupervisorError, match="already running"):
        engine.activate("grasp(T,1)")


class _MarkedSensor:
    """Reports every contact 1 cm higher than it is, and counts its readings."""

    def __init__(self, sensor, rng, **noise):
        self.offset = float(sensor.parameters["offset"])
        self.noise = noise
        self.count = 0

    def sense(self, finger, position, normal):
        self.count += 1
        return ContactReading(finger, True, np.asarray(position) + [0.0, 0.0, self.offset], np.asarray(normal))


class _SensorPlugin:
    built: list = []

    @hookimpl
    def cb_resource_types(self):
        def build(sensor, rng, **noise):
            made = _MarkedSensor(sensor, rng, **noise)
            self.built.append(made)
            return made
        return [ResourceType("marked_contact", "sensor", "a contact sensor 1 cm off", build=build)]


def test_a_world_reads_through_the_sensor_its_robot_names(tmp_path):
    folder = tmp_path / "marked"
    shutil.copytree(robots_dir() / "salisbury", folder)
    toml = (folder / "robot.toml").read_text()
    toml = toml.replace('name = "salisbury"', 'name = "marked"')
    toml = toml.replace('name = "tactile_1"\ntype = "contact"', 'name = "tactile_1"\ntype = "marked_contact"\n'
                        'parameters = { offset = 0.01 }')
    (folder / "robot.toml").write_text(toml)
    plugin = _SensorPlugin()
    kernel = Kernel([plugin])
    world = kernel.world(str(folder), position_noise=0.0, normal_noise=0.0, rng=np.random.default_rng(0))
    _begin(world)
    world.place(["T", "1"])
    truth = GraspWorld(str(folder), position_noise=0.0, normal_noise=0.0, rng=np.random.default_rng(0))
    _begin(truth)
    truth.place(["T", "1"])  # built without the kernel: every finger reads the tactile sensor
    assert plugin.built and plugin.built[-1].noise == {"position_noise": 0.0, "normal_noise": 0.0}
    assert plugin.built[-1].count >= 1
    np.testing.assert_allclose(world.read("1").position, truth.read("1").position + [0, 0, 0.01])
    np.testing.assert_allclose(world.read("T").position, truth.read("T").position)


def test_the_built_in_contact_sensor_binding_draws_what_the_world_drew_alone():
    kernel = Kernel.shared()
    bound = kernel.world("salisbury", position_noise=0.0005, normal_noise=0.02, rng=np.random.default_rng(0))
    alone = GraspWorld("salisbury", position_noise=0.0005, normal_noise=0.02, rng=np.random.default_rng(0))
    for world in (bound, alone):
        _begin(world, seed=8)
        world.place(["T", "1", "2"])
    for finger in ("T", "1", "2"):
        assert np.array_equal(bound.read(finger).position, alone.read(finger).position)
        assert np.array_equal(bound.read(finger).normal, alone.read(finger).normal)


def test_object_families_come_from_the_plugins():
    kernel = Kernel.shared()
    assert list(kernel.object_families) == ["cylinder", "rectangular_prism", "triangular_prism"]
    a = kernel.sample_object("triangular_prism", np.random.default_rng(5))
    b = sample_object("triangular_prism", np.random.default_rng(5))
    assert np.array_equal(a.polygon, b.polygon) and a.dimensions == b.dimensions
    from controlbasis.errors import ScheduleError

    with pytest.raises(ScheduleError, match="did you mean 'cylinder'"):
        kernel.sample_object("cylindre", np.random.default_rng(0))


def test_the_demo_distribution_s_potential_runs_through_the_engine(setting, monkeypatch):
    """tests/kernel/plugin_dist: a third party's potential is not just a name in the basis."""
    import pathlib

    monkeypatch.syspath_prepend(str(pathlib.Path(__file__).parents[1] / "kernel" / "plugin_dist"))
    import cb_demo_plugin

    _, _, world = setting
    kernel = Kernel([cb_demo_plugin], entry_points=False)
    engine = TrialEngine(kernel, world, budget=10)
    _begin(world)
    engine.begin()
    run = engine.run(engine.activate(kernel.basis("salisbury")["poke(1)"]))
    assert run.status is Status.CONVERGED and engine.spent == 3 and world.engaged == ("1",)


def _marked_robot(tmp_path, second_sensor: bool = False):
    folder = tmp_path / "marked"
    shutil.copytree(robots_dir() / "salisbury", folder)
    toml = (folder / "robot.toml").read_text().replace('name = "salisbury"', 'name = "marked"')
    toml = toml.replace('name = "tactile_1"\ntype = "contact"', 'name = "tactile_1"\ntype = "marked_contact"\n'
                        'parameters = { offset = 0.01 }')
    if second_sensor:
        toml = toml.replace("[parameters]\n", '[[sensors]]\nname = "extra_1"\ntype = "marked_contact"\nlabel = "1"\n'
                            'effector = "finger_1"\nparameters = { offset = 0.0 }\n\n[parameters]\n', 1)
    (folder / "robot.toml").write_text(toml)
    return folder


class _ProvidingPlugin(_SensorPlugin):
    @hookimpl
    def cb_resource_types(self):
        return [ResourceType("marked_contact", "sensor", "a contact sensor 1 cm off", build=_MarkedSensor,
                             provides="contact")]


def test_a_sensor_type_that_provides_contact_binds_the_grasp_potential(tmp_path):
    folder = _marked_robot(tmp_path)
    without = Kernel([_SensorPlugin()]).basis(str(folder)).names
    assert "grasp(T,2)" in without and "grasp(T,1)" not in without  # tactile_1 is no 'contact' sensor
    basis = Kernel([_ProvidingPlugin()]).basis(str(folder))
    assert set(basis.names) == {"grasp(T,1)", "grasp(T,2)", "grasp(1,2)", "grasp(T,1,2)"}
    assert basis["grasp(T,1)"].sensors == ("tactile_T", "tactile_1")


def test_two_contact_sensors_on_one_finger_are_refused_by_the_world(tmp_path):
    from controlbasis.errors import RobotError

    folder = _marked_robot(tmp_path, second_sensor=True)
    with pytest.raises(RobotError, match="sensors 'tactile_1' and 'extra_1' both read finger '1'"):
        Kernel([_ProvidingPlugin()]).world(str(folder), position_noise=0.0, normal_noise=0.0,
                                           rng=np.random.default_rng(0))
