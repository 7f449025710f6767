"""Schedule files: form, meaning, synthesis, and clean exit-2 errors for bad input."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controlbasis.cli import main
from controlbasis.errors import ControlBasisError, ScheduleError
from controlbasis.kernel import Kernel
from controlbasis.schedule import load_schedule

ROBOT = (Path(__file__).parent / "data" / "robots" / "twofinger").as_posix()

GOOD = f"""
name = "toy"
robot = "{ROBOT}"
plugins = ["toy_plugin", "toy_press_plugin"]
objects = ["test_block"]

[[rules]]
kind = "max_running"
count = 1

[[stages]]
name = "first"
controllers = ["press(*)"]
until = {{ trials = 5 }}

[[stages]]
name = "second"
controllers = ["squeeze(L,R)"]
"""


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def check(path):
    schedule = load_schedule(path)
    kernel = Kernel.for_schedule(schedule, builtins=(), entry_points=False)
    return kernel.check(schedule)


def test_good_schedule_synthesises(tmp_path):
    synthesis = check(write(tmp_path, GOOD))
    assert len(synthesis.supervisor) > 0
    assert synthesis.basis.names == ("squeeze(L,R)", "press(L)", "press(R)")


@pytest.mark.parametrize(
    "old, new, pattern",
    [
        ('name = "toy"', 'name = "toy"\ncolour = "red"', r"s\.toml: colour: unknown key \(got 'red'\)$"),
        ('objects = ["test_block"]', 'objectz = ["test_block"]', r"s\.toml: objectz: unknown key \(did you mean 'objects'\?\)"),
        ("until = { trials = 5 }", "until = { trails = 5 }",
         r"stages\[0\]\.until\.trails: unknown key \(did you mean 'trials'\?\) \(got 5\)"),
        ("count = 1", "cuont = 1",  # a misspelt key is also a missing one: the unknown key is reported
         r"rules\[0\]\.cuont: unknown key \(did you mean 'count'\?\) \(got 1\) \[and 1 more"),
        ('objects = ["test_block"]', 'objects = ["test_block"]\n[learning]\ntemprature_min = 0.1',
         r"learning\.temprature_min: unknown key \(did you mean 'temperature_min'\?\)"),
        ("count = 1", 'count = "one"', r"s\.toml: rules\[0\]\.count: .*integer.* \(got 'one'\)"),
        ("count = 1", "count = 0", r"rules\[0\]\.count: .*greater than or equal to 1"),
        ('kind = "max_running"', 'kind = "max_runing"',
         r"s\.toml: rules\[0\]\.kind: unknown rule kind 'max_runing' \(did you mean 'max_running'\?\); known: "),
        ('kind = "max_running"\n', "", (r"s\.toml: rules\[0\]: missing key 'kind' \(one of 'exclusive_effectors', "
                                        r"'max_running', 'min_engaged_for_release', 'forbid_together', 'precedes'\)$")),
        ('[[rules]]', '[rules]', r"s\.toml: rules: expected an array \(use \[\[rules\]\] tables, not \[rules\]\)$"),
        ('controllers = ["press(*)"]', 'controllers = "press(*)"',
         r"s\.toml: stages\[0\]\.controllers: expected an array \(got 'press\(\*\)'\)$"),
        ("until = { trials = 5 }", "until = 5", r"s\.toml: stages\[0\]\.until: expected a table \(got 5\)$"),
        ("until = { trials = 5 }", 'until = { event = "reset" }',
         r"s\.toml: stages\[0\]\.until\.event: 'reset' is reserved \(the event that ends every trial\)"),
        # Strict scalars: a quoted number or a 0/1 for a boolean is refused; an integer is still a float.
        ('objects = ["test_block"]', 'objects = ["test_block"]\n[trials]\nevaluation = "100"',
         r"s\.toml: trials\.evaluation: Input should be a valid integer \(got '100'\)$"),
        ("count = 1", "count = 1.0", r"rules\[0\]\.count: .*integer \(got 1\.0\)$"),
        ("count = 1", "count = true", r"rules\[0\]\.count: .*integer \(got True\)$"),
        ("until = { trials = 5 }", 'until = { trials = "5" }', r"stages\[0\]\.until\.trials: .*integer \(got '5'\)$"),
        ('name = "toy"', 'name = "toy"\nseed = "3"', r"s\.toml: seed: .*integer \(got '3'\)$"),
        ('objects = ["test_block"]', 'objects = ["test_block"]\n[learning]\nalpha = "0.1"', r"learning\.alpha: .*number \(got '0\.1'\)$"),
        ('objects = ["test_block"]', 'objects = ["test_block"]\n[learning]\nsample_average = 1',
         r"learning\.sample_average: .*boolean \(got 1\)$"),
        ('controllers = ["squeeze(L,R)"]', 'controllers = ["squeeze(L,Q)"]',
         r"stages\[1\]\.controllers\[0\]: no controller .* matches 'squeeze\(L,Q\)' \(did you mean 'squeeze\(L,R\)'\?\)"),
        # '[' in a controller pattern is literal, not a character class (glob '[LR]' would match 'L')
        ('controllers = ["squeeze(L,R)"]', 'controllers = ["squeeze([LR],R)"]',
         r"stages\[1\]\.controllers\[0\]: no controller .* matches 'squeeze\(\[LR\],R\)'"),
        # every pattern of a precedes rule's 'then' is checked, not only the first
        ("count = 1\n", 'count = 1\n\n[[rules]]\nkind = "precedes"\nfirst = "press(L)"\nthen = ["press(R)", "sqeeze(*)"]\n',
         r"s\.toml: rules\[1\]\.then\[1\]: no controller .* matches 'sqeeze\(\*\)'"),
        ('objects = ["test_block"]', 'objects = ["test_blok"]', r"objects\[0\]: unknown object family 'test_blok' \(did you mean 'test_block'\?\)"),
        ("until = { trials = 5 }\n", "", r"s\.toml: stages\[0\]: stage 'first' is not the last, so it needs 'until'$"),
        (f'robot = "{ROBOT}"', 'robot = "twofingre"', r"robot: .*unknown robot 'twofingre'"),
        ('plugins = ["toy_plugin", "toy_press_plugin"]', 'plugins = ["toy_plugin", "toy_pres_plugin"]',
         r"cannot import plugin module 'toy_pres_plugin'"),
        ('[[stages]]\nname = "second"', '[[stages]]\nname = "first"',
         r"s\.toml: stages\[1\]\.name: duplicate stage name: stages\[0\] has it too \(got 'first'\)$"),
        ('objects = ["test_block"]', 'objects = ["test_block"]\n[learning]\nstep_exponent = 0.7',
         r"s\.toml: learning: step_exponent applies only with sample_average = true"),
        ('objects = ["test_block"]', 'objects = ["test_block"]\n[learning]\nsample_average = true\nstep_exponent = 0.5',
         r"learning\.step_exponent: .*greater than 0\.5"),
    ],
)
def test_bad_schedules_give_one_clear_message(tmp_path, old, new, pattern):
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ControlBasisError, match=pattern):
        check(path)


def test_rules_that_never_let_an_unlocked_controller_start(tmp_path):
    text = GOOD + '\n[[rules]]\nkind = "precedes"\nfirst = "squeeze(*)"\nthen = ["press(*)"]\n'
    with pytest.raises(ScheduleError, match=r"stage 'first' unlocks 'press\(L\)', but the rules never let it start"):
        check(write(tmp_path, text))
    # Once squeeze may run in the first stage too, press can follow it: no error.
    check(write(tmp_path, text.replace('controllers = ["press(*)"]', 'controllers = ["press(*)", "squeeze(*)"]')))


def test_unreadable_and_unparsable_files(tmp_path):
    with pytest.raises(ScheduleError, match="cannot read file"):
        load_schedule(tmp_path / "missing.toml")
    with pytest.raises(ScheduleError, match="not valid TOML"):
        load_schedule(write(tmp_path, "name = [unclosed"))
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(ScheduleError, match="cannot read file"):
        load_schedule(path)


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-c", "import sys; from controlbasis.cli import main; sys.exit(main(sys.argv[1:]))", *args],
        capture_output=True, text=True, cwd=Path(__file__).parent,
    )


def test_cli_check_exit_codes(tmp_path):
    good = write(tmp_path, GOOD)
    result = run_cli("check", str(good))
    assert result.returncode == 0, result.stderr
    assert "ok — robot 'twofinger', 3 controllers, 2 stage(s)" in result.stdout  # the robot's name, not its path
    bad = write(tmp_path, GOOD.replace("count = 1", 'count = "x"'), "bad.toml")
    result = run_cli("check", str(bad))
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert re.search(r"bad\.toml: rules\[0\]\.count: ", result.stderr)  # no union tag in the key path


def test_cli_schema_and_supervisor_formats(tmp_path, capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["additionalProperties"] is False and "stages" in schema["properties"]
    good = write(tmp_path, GOOD)
    for fmt, marker in (("dot", "digraph"), ("gen", "<Generator"), ("json", '"transitions"')):
        assert main(["supervisor", str(good), "--format", fmt]) == 0
        assert marker in capsys.readouterr().out
    assert main(["supervisor", str(good), "--stages", "--format", "dot"]) == 0
    out = capsys.readouterr().out
    assert "first" in out and "first.done" in out


@pytest.mark.parametrize("seed", ["-3", "x"])
@pytest.mark.parametrize("command", ["run", "reproduce"])
def test_a_bad_seed_is_a_clean_usage_error(tmp_path, command, seed):
    args = [command, str(write(tmp_path, GOOD))] if command == "run" else [command]
    result = run_cli(*args, "--out", str(tmp_path / "out"), "--seed", seed)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "--seed" in result.stderr and ("negative" in result.stderr or "not an integer" in result.stderr)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("seed", [-1, 1.5, True, "3"])
def test_run_schedule_refuses_a_bad_seed_before_it_writes(tmp_path, seed):
    from controlbasis.runs.runner import run_schedule

    schedule = load_schedule(write(tmp_path, GOOD))
    with pytest.raises(ControlBasisError, match="seed: need a non-negative integer"):
        run_schedule(Kernel.for_schedule(schedule, entry_points=False), schedule, tmp_path / "out", seed=seed)
    assert not (tmp_path / "out").exists()


# --- fuzzing: malformed schedules only ever produce clean ControlBasisErrors ------------

_values = st.recursive(
    st.none() | st.booleans() | st.integers(-3, 10**6) | st.floats(allow_nan=True) | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
    max_leaves=8,
)
_keys = st.sampled_from(["name", "robot", "seed", "plugins", "objects", "rules", "stages", "learning", "trials",
                         "world", "parameters", "experiment", "description", "bogus"])
_rule = st.fixed_dictionaries({"kind": st.sampled_from(["max_running", "exclusive_effectors", "precedes",
                                                        "forbid_together", "min_engaged_for_release", "nope"])},
                              optional={"count": _values, "first": _values, "then": _values, "controllers": _values})
_stage = st.fixed_dictionaries({}, optional={"name": st.text(max_size=6) | _values, "controllers": _values,
                                             "learners": _values, "until": _values})


@st.composite
def schedules(draw):
    data = {"name": "fuzz", "robot": ROBOT, "plugins": ["toy_plugin", "toy_press_plugin"]}
    for key in draw(st.lists(_keys, max_size=4)):
        data[key] = draw(_values)
    if draw(st.booleans()):
        data["rules"] = draw(st.lists(_rule, max_size=3))
    if draw(st.booleans()):
        data["stages"] = draw(st.lists(_stage, max_size=3))
    return data


def _to_toml(data) -> str:
    def value(v):
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(str(k))} = {value(x)}" for k, x in v.items() if x is not None) + "}"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v if x is not None) + "]"
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return repr(v) if v == v and abs(v) != float("inf") else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
        if v is None:
            return '""'
        return json.dumps(v) if isinstance(v, str) else str(v)

    return "\n".join(f"{json.dumps(k)} = {value(v)}" for k, v in data.items())


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(schedules())
def test_fuzzed_schedules_fail_cleanly(tmp_path, data):
    path = tmp_path / "fuzz.toml"
    path.write_text(_to_toml(data))
    try:
        check(path)
    except ControlBasisError:
        pass  # the only acceptable failure


def test_a_robot_folder_relative_to_the_schedule(tmp_path, monkeypatch):
    (tmp_path / "robots_here" / "mine").mkdir(parents=True)
    (tmp_path / "robots_here" / "mine" / "robot.toml").write_text((Path(ROBOT) / "robot.toml").read_text())
    (tmp_path / "plans").mkdir()
    path = write(tmp_path / "plans", GOOD.replace(f'robot = "{ROBOT}"', 'robot = "../robots_here/mine"'))
    schedule = load_schedule(path)
    assert schedule.robot == str((tmp_path / "robots_here" / "mine").resolve())
    monkeypatch.chdir(tmp_path / "robots_here")  # wherever the command runs from
    assert len(check(path).basis.names) == 3
    from controlbasis.robot import load_robot

    assert load_robot("./mine").name == "twofinger"  # in code, "./" is relative to the working folder
