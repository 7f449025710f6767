"""The Barrett hand's robot files, its composed basis and its probe semantics."""

import math

import numpy as np
import pytest

from controlbasis.kernel import Kernel
from controlbasis.robot import load_robot
from controlbasis_plugins.dart.barrett import BarrettWorld
from controlbasis_plugins.dart.objects import rectangular_prism
from controlbasis_plugins.dart.world import ProbeOutcome

PLUGIN = "controlbasis_plugins.dart.magilla_plugin"


def test_barrett_basis_is_the_four_grasp_controllers():
    kernel = Kernel([PLUGIN])
    assert kernel.basis("barrett_bh8").names == ("grasp(T,1)", "grasp(T,2)", "grasp(1,2)", "grasp(T,1,2)")
    assert kernel.basis("wam").names == ("grasp(T,1)", "grasp(T,2)", "grasp(1,2)", "grasp(T,1,2)", "reach(head->wam)")
    assert kernel.robot("barrett_bh8").effectors[-1].type == "spread"


def test_urdf_matches_published_dimensions():
    world = BarrettWorld("barrett_bh8", rng=np.random.default_rng(0))
    sk = world.hand.skeleton
    assert np.allclose(world.hand.spread_axes["1"], [0, 0.025, 0]) and np.allclose(world.hand.spread_axes["2"], [0, -0.025, 0])
    assert sk.getJoint("1_flex").getTransformFromParentBodyNode().translation()[0] == pytest.approx(0.05)
    assert sk.getJoint("T_outer").getTransformFromParentBodyNode().translation()[0] == pytest.approx(0.07)
    assert world.hand.spread_range == pytest.approx((0.0, math.pi), abs=1e-5)
    assert world.hand.flex_range == pytest.approx((0.0, 2.44))
    assert world.hand.coupling == pytest.approx(0.84 / 2.44, rel=1e-4)
    assert load_robot("barrett_bh8").parameters["world"] == "dart_barrett"


@pytest.fixture()
def placed():
    world = BarrettWorld("barrett_bh8", rng=np.random.default_rng(0))
    world.reset(rectangular_prism(0.06, 0.04, 0.06), 0.3, "lateral")
    assert all(r.outcome is ProbeOutcome.CONTACT for r in world.place(world.fingers).values())
    return world


def test_thumb_cannot_move_sideways(placed):
    before = placed.read("T").position.copy()
    result = placed.probe("T", np.array([0.0, 0.005, 0.0]))
    assert result.outcome is ProbeOutcome.UNREACHABLE and "lateral" in result.reason
    assert np.array_equal(placed.read("T").position, before) and placed.probes == 1


def test_probe_of_finger_1_turns_the_shared_spread(placed):
    spread, other = placed.spread, placed.read("2").position.copy()
    normal = placed.read("1").normal
    step = np.cross(normal, [0.0, 0.0, 1.0]) * 0.004
    result = placed.probe("1", step)
    assert result.outcome is ProbeOutcome.CONTACT
    assert placed.spread != pytest.approx(spread)
    assert set(placed.engaged) == {"T", "1", "2"}
    assert not np.allclose(placed.read("2").position, other)  # finger 2 rode along


def test_a_missing_or_bad_robot_parameter_is_one_clear_error(tmp_path):
    import shutil
    from pathlib import Path

    from controlbasis.errors import RobotError

    robot = tmp_path / "barrett_bh8"
    shutil.copytree(Path(load_robot("barrett_bh8").directory), robot)
    text = (robot / "robot.toml").read_text()
    assert "\npress_steps = " in text
    (robot / "robot.toml").write_text(text.replace("\npress_steps = ", "\npress_stepz = "))
    with pytest.raises(RobotError, match=r"robot\.toml: \[parameters\]: missing key 'press_steps' "
                                         r"\(did you mean 'press_stepz'\?\)"):
        BarrettWorld(robot, rng=np.random.default_rng(0))
    (robot / "robot.toml").write_text(text.replace("\npress_steps = ", '\npress_steps = "many" #'))
    with pytest.raises(RobotError, match=r"\[parameters\] malformed \(invalid literal for int"):
        BarrettWorld(robot, rng=np.random.default_rng(0))


def test_a_sensor_that_reads_no_force_leaves_the_finger_open_and_free(monkeypatch):
    """The TrialWorld contract: a placement that fails leaves the finger as it was, released."""
    from controlbasis_plugins.dart.tactile import no_contact

    world = BarrettWorld("barrett_bh8", rng=np.random.default_rng(0))
    world.reset(rectangular_prism(0.06, 0.04, 0.06), 0.3, "lateral")
    open_q = world._state["T"].q
    monkeypatch.setattr(world, "_sense", lambda finger: no_contact(finger))
    result = world.place("T")["T"]
    assert result.outcome is ProbeOutcome.UNREACHABLE and "no force" in result.reason
    state = world._state["T"]
    assert not state.engaged and state.q == open_q and state.centre is None and state.point is None
    assert "T" not in world.engaged
