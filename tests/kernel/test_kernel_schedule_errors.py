"""Schedules and robots the kernel refuses, each with one line naming the file, the key path
and the bad value: dead stages, plants too large to build, robot paths, robot resources."""

import re
import time
from pathlib import Path

import pytest
from controlbasis import supervision
from controlbasis.deds import language_equivalent, product, supremal_controllable
from controlbasis.errors import RobotError, ScheduleError, SupervisorError
from controlbasis.kernel import Kernel
from controlbasis.resources import Effector, PotentialSpec, Sensor, compose_basis
from controlbasis.robot import load_robot
from controlbasis.schedule import load_schedule

DATA = Path(__file__).parent / "data" / "robots"
FOUR = (DATA / "fourfinger").as_posix()


def kernel():
    return Kernel(["toy_plugin"], builtins=(), entry_points=False)


@pytest.fixture
def hand(tmp_path):
    """The four-finger test hand without finger D: squeeze(A,B), (A,C), (B,C), (A,B,C)."""
    text = (DATA / "fourfinger" / "robot.toml").read_text()
    head, _, _ = text.partition('[[effectors]]\nname = "finger_D"')
    sensors = text[text.index("[[sensors]]"):]
    sensors = sensors[: sensors.index('[[sensors]]\nname = "touch_D"')]
    (tmp_path / "hand").mkdir()
    (tmp_path / "hand" / "robot.toml").write_text(head + sensors)
    return (tmp_path / "hand").as_posix()


def schedule_file(tmp_path, robot, body, name="s.toml"):
    path = tmp_path / name
    path.write_text(f'name = "t"\nrobot = "{robot}"\n' + body)
    return path


def check(path):
    schedule = load_schedule(path)
    return Kernel.for_schedule(schedule, builtins=(), entry_points=False).check(schedule)


def stages(*unlocks):
    """[[stages]] tables unlocking the given controller lists, each but the last for 5 trials."""
    out = ""
    for i, names in enumerate(unlocks):
        listed = ", ".join(f'"{n}"' for n in names)
        out += f'\n[[stages]]\nname = "s{i}"\ncontrollers = [{listed}]\n'
        if i < len(unlocks) - 1:
            out += "until = { trials = 5 }\n"
    return out


PLUGINS = 'plugins = ["toy_plugin"]\n'

# --- 1. a stage in which nothing can start -------------------------------------------


def test_a_stage_whose_unlocked_controllers_can_never_start_is_refused(tmp_path, hand):
    # Stage s0 unlocks squeeze(A,B) only, which may start only after squeeze(A,C) converged;
    # squeeze(A,C) is first unlocked in s1. squeeze(A,B) does start in s1: only s0 is dead.
    body = PLUGINS + '[[rules]]\nkind = "precedes"\nfirst = "squeeze(A,C)"\nthen = ["squeeze(A,B)"]\n'
    body += stages(["squeeze(A,B)"], ["squeeze(A,B)", "squeeze(A,C)"])
    with pytest.raises(ScheduleError, match=r"s\.toml: stages\[0\]\.controllers: in stage 's0' the rules let none "
                                            r"of the controllers it unlocks start \(squeeze\(A,B\)\)$"):
        check(schedule_file(tmp_path, hand, body))
    # With squeeze(A,C) unlocked in s0 too, s0 can start it, then squeeze(A,B).
    check(schedule_file(tmp_path, hand, body.replace('controllers = ["squeeze(A,B)"]',
                                                     'controllers = ["squeeze(A,B)", "squeeze(A,C)"]', 1)))


def test_no_stage_unlocking_a_controller_is_refused_but_one_learning_stage_is_not(tmp_path, hand):
    with pytest.raises(ScheduleError, match=r"s\.toml: stages: no stage unlocks a controller"):
        check(schedule_file(tmp_path, hand, PLUGINS + stages([], [])))
    synthesis = check(schedule_file(tmp_path, hand, PLUGINS + stages([], ["squeeze(A,B)"])))
    assert len(synthesis.supervisor) > 0


# --- 2. plants too large to build; controllers no stage unlocks left out --------------


def test_a_plant_too_large_is_refused_before_it_is_built(tmp_path):
    path = schedule_file(tmp_path, FOUR, PLUGINS + '[[rules]]\nkind = "max_running"\ncount = 1\n' + stages(["*"]))
    start = time.perf_counter()
    with pytest.raises(ScheduleError, match=r"s\.toml: stages: the stages unlock 11 controllers over 4 effectors, "
                                            r"a plant of 3\^11 x 2\^4 x 1 stage\(s\) = 2,834,352 states, more than the "
                                            r"250,000 synthesis allows; unlock fewer controllers"):
        check(path)
    assert time.perf_counter() - start < 10


def test_controllers_no_stage_unlocks_stay_out_of_the_plant(tmp_path):
    body = PLUGINS + ('[[rules]]\nkind = "max_running"\ncount = 1\n[[rules]]\nkind = "exclusive_effectors"\n'
                      '[[rules]]\nkind = "forbid_together"\ncontrollers = ["squeeze(A,B)", "squeeze(C,D)"]\n')
    body += stages(["squeeze(A,B)"], ["squeeze(A,B)", "squeeze(A,B,C)"])
    path = schedule_file(tmp_path, FOUR, body)
    synthesis = check(path)
    assert len(synthesis.basis) == 11  # the session still knows the whole basis
    assert len(synthesis.plant) == 3**2 * 2**3 * 2  # two controllers, fingers A, B, C, two stages
    run = kernel().session(load_schedule(path), synthesis)
    # squeeze(C,D) is never unlocked, so forbid_together cannot stop squeeze(A,B).
    assert run.enabled_controllers() == ["squeeze(A,B)"]
    with pytest.raises(SupervisorError, match="not enabled in stage 's0'"):
        run.activate("squeeze(C,D)")


def test_leaving_out_unused_controllers_keeps_the_supervisors_language(hand, tmp_path):
    """The supervisor of the reduced plant is the one the whole basis gives (built here the
    way synthesise built it before: every controller and effector in the plant)."""
    body = PLUGINS + '[[rules]]\nkind = "max_running"\ncount = 1\n[[rules]]\nkind = "exclusive_effectors"\n'
    body += stages(["squeeze(A,B)"], ["squeeze(A,B)", "squeeze(B,C)"])
    schedule = load_schedule(schedule_file(tmp_path, hand, body))
    reduced = Kernel.for_schedule(schedule, builtins=(), entry_points=False).check(schedule)
    basis = reduced.basis
    users = {}
    for c in basis:
        for e in c.effectors:
            users.setdefault(e, []).append(c)
    plants = [supervision._controller_plant(c) for c in basis]
    plants += [supervision._effector_plant(e, cs) for e, cs in users.items()]
    plants.append(supervision._stage_plant(schedule))
    specs = [supervision._stage_gating_spec(schedule, basis, [])]
    specs.append(supervision._status_spec("max 1", list(basis), lambda s: s.count(supervision.RUNNING) <= 1))
    specs += [supervision._exclusive_spec(e, cs) for e, cs in users.items() if len(cs) > 1]
    full = supremal_controllable(supervision._product_all(plants), supervision._product_all(specs))
    assert len(reduced.plant) < len(supervision._product_all(plants))
    assert language_equivalent(reduced.supervisor, full)
    assert product(reduced.supervisor, reduced.plant).states  # executable on its own plant


# --- 3. robot paths relative to the schedule file ------------------------------------


@pytest.mark.parametrize("robot", ["robots_here/mine", "robots_here/mine/robot.toml", "./robots_here/mine"])
def test_every_robot_path_is_relative_to_the_schedule_file(tmp_path, monkeypatch, robot):
    (tmp_path / "plans" / "robots_here" / "mine").mkdir(parents=True)
    (tmp_path / "plans" / "robots_here" / "mine" / "robot.toml").write_text((DATA / "twofinger" / "robot.toml").read_text())
    path = schedule_file(tmp_path / "plans", robot, PLUGINS + stages(["*"]))
    monkeypatch.chdir(tmp_path)  # not the schedule's folder
    assert check(path).basis.names == ("squeeze(L,R)",)


@pytest.mark.parametrize("robot, hint", [("./nothere", "paths starting ./"), ("r1/nothere", "robot paths")])
def test_a_missing_robot_folder_is_named_with_its_absolute_path(tmp_path, robot, hint):
    path = schedule_file(tmp_path, robot, PLUGINS)
    expected = f"{path}: robot: {(tmp_path / robot).resolve()}/robot.toml not found ({hint} are relative to the schedule file)"
    with pytest.raises(ScheduleError, match=f"^{re.escape(expected)}"):
        load_schedule(path)


def test_load_robot_says_a_missing_path_is_not_found(tmp_path):
    with pytest.raises(RobotError, match=rf"^{re.escape(str(tmp_path))}/nothere/robot\.toml not found$"):
        load_robot(tmp_path / "nothere")
    with pytest.raises(RobotError, match=r"unknown robot 'nothere'"):
        load_robot("nothere")  # a name: under robots/


# --- 4. robot resources ----------------------------------------------------------------


def robot_file(tmp_path, old, new, base="twofinger"):
    text = (DATA / base / "robot.toml").read_text()
    assert old in text
    (tmp_path / "robot.toml").write_text(text.replace(old, new, 1))
    return tmp_path / "robot.toml"


@pytest.mark.parametrize("old, new, pattern", [
    ('label = "R"', 'label = "L"', r"effectors\[1\]\.label: duplicate effector label: effectors\[0\] has it too \(got 'L'\)$"),
    ('name = "finger_R"', 'name = "finger_L"',
     r"effectors\[1\]\.name: duplicate effector name: effectors\[0\] has it too \(got 'finger_L'\)$"),
    ('effector = "finger_R"', 'effector = "finger_X"',
     r"sensors\[1\]\.effector: unknown effector 'finger_X' \(did you mean 'finger_R'\?\); known: 'finger_L', 'finger_R'$"),
])
def test_robot_errors_name_the_file_and_the_key_path(tmp_path, old, new, pattern):
    path = robot_file(tmp_path, old, new)
    with pytest.raises(RobotError, match="^" + re.escape(str(path)) + ": " + pattern):
        load_robot(path)


def test_sensor_labels_may_repeat_but_sensor_names_may_not(tmp_path):
    text = (DATA / "twofinger" / "robot.toml").read_text()
    sensors = [m.start() for m in re.finditer(r"\[\[sensors\]\]", text)]
    second = text[sensors[1]:].replace('label = "R"', 'label = "L"', 1)
    (tmp_path / "robot.toml").write_text(text[: sensors[1]] + second)
    load_robot(tmp_path / "robot.toml")  # labels of sensors name no controller
    name = re.search(r'name = "([^"]+)"', text[sensors[0]:])[1]
    renamed = re.sub(r'name = "[^"]+"', f'name = "{name}"', text[sensors[1]:], count=1)
    (tmp_path / "robot.toml").write_text(text[: sensors[1]] + renamed)
    with pytest.raises(RobotError, match=r"robot\.toml: sensors\[1\]\.name: duplicate sensor name: sensors\[0\] has it too"):
        load_robot(tmp_path / "robot.toml")


SQUEEZE = PotentialSpec("squeeze", "squeeze", "touch", "finger", min_count=2)
FINGERS = (Effector("finger_A", "finger", "A"), Effector("finger_B", "finger", "B"))


def test_a_controller_never_binds_one_effector_twice():
    sensors = (Sensor("touch_A", "touch", "A", "finger_A"), Sensor("touch_A2", "touch", "A2", "finger_A"))
    assert compose_basis("hand", sensors, FINGERS[:1], [SQUEEZE]).names == ()  # not squeeze(A,A)


def test_a_name_composed_twice_names_the_potentials_and_resources():
    sensors = (Sensor("touch_A", "touch", "A", "finger_A"), Sensor("touch_A2", "touch", "A2", "finger_A"),
               Sensor("touch_B", "touch", "B", "finger_B"))
    with pytest.raises(RobotError, match=r"^hand: controller 'squeeze\(A,B\)' is composed twice: by potential 'squeeze' "
                                         r"from sensors touch_A, touch_B and effectors finger_A, finger_B, and by "
                                         r"potential 'squeeze' from sensors touch_A2, touch_B and effectors finger_A, "
                                         r"finger_B \(potential 'squeeze' binds one sensor per effector, and an "
                                         r"effector carries two of its sensors\)$"):
        compose_basis("hand", sensors, FINGERS, [SQUEEZE])
    twin = PotentialSpec("press", "squeeze", "touch", "finger", min_count=2)
    with pytest.raises(RobotError, match=r"potentials 'squeeze' and 'press' share the prefix"):
        compose_basis("hand", sensors[:1] + sensors[2:], FINGERS, [SQUEEZE, twin])


# --- 7. strict scalars: integers still stand for floats ------------------------------


def test_an_integer_is_a_float_but_a_string_is_no_number(tmp_path, hand):
    path = schedule_file(tmp_path, hand, PLUGINS + "[learning]\nalpha = 1\ninitial_q = 2\n")
    schedule = load_schedule(path)
    assert schedule.learning.alpha == 1.0 and isinstance(schedule.learning.initial_q, float)
    with pytest.raises(ScheduleError, match=r"s\.toml: trials\.training: .*integer \(got '100'\)$"):
        load_schedule(schedule_file(tmp_path, hand, PLUGINS + '[trials]\ntraining = "100"\n'))


# --- 8. min_engaged_for_release beyond the fingers -------------------------------------


def test_min_engaged_for_release_above_the_number_of_fingers_is_refused(tmp_path, hand):
    rule = '[[rules]]\nkind = "min_engaged_for_release"\ncount = {}\n'
    with pytest.raises(ScheduleError, match=r"s\.toml: rules\[0\]\.count: min_engaged_for_release needs 4 engaged "
                                            r"effectors, but the controllers of robot 'fourfinger' bind only 3 "
                                            r"\(finger_A, finger_B, finger_C\), so no finger could ever be released "
                                            r"\(got 4\)$"):
        check(schedule_file(tmp_path, hand, PLUGINS + rule.format(4)))
    check(schedule_file(tmp_path, hand, PLUGINS + rule.format(3)))  # all three: fine



def test_a_list_too_short_says_how_long_it_must_be(tmp_path):
    path = tmp_path / "ft.toml"
    path.write_text('name = "ft"\nrobot = "salisbury"\n[[rules]]\nkind = "forbid_together"\n'
                    'controllers = ["grasp(T,1)"]\n')
    with pytest.raises(ScheduleError, match=r"ft.toml: rules\[0\]\.controllers: expected at least 2 entries "
                                            r"\(got \['grasp\(T,1\)'\]\)$"):
        load_schedule(path)
