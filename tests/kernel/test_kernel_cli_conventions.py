"""Command-line conventions (#29, part 5): did-you-mean on schedule names, ``schedules``,
``--workers`` defaulting to the available CPUs, ``-v/--verbose`` and ``check --json``."""

import json
import logging
import subprocess
import sys

import pytest

from controlbasis.cli import main
from controlbasis.errors import ScheduleError
from controlbasis.schedule import bundled_schedules, load_schedule, source_of


def error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err, err  # one line, no traceback
    return err


@pytest.mark.parametrize("argv", [
    ["check", "nativ"],
    ["supervisor", "nativ"],
    ["run", "nativ", "--out", "never-written"],
    ["sweep", "nativ", "--seeds", "0", "--out", "never-written"],
])
def test_a_misspelt_schedule_name_exits_2_with_a_did_you_mean(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = error_line(capsys)
    assert "unknown schedule 'nativ'" in err
    assert "(did you mean 'native'?)" in err
    assert not (tmp_path / "never-written").exists()


def test_an_unknown_schedule_name_lists_the_bundled_ones(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScheduleError, match=r"unknown schedule 'zzzz'; known: .*'native'") as info:
        load_schedule("zzzz")
    assert "did you mean" not in str(info.value)
    assert "native" in bundled_schedules() and "haptic_grasp" in bundled_schedules()


def test_paths_still_say_the_file_is_missing(tmp_path):
    with pytest.raises(ScheduleError, match="cannot read file"):
        load_schedule(tmp_path / "nativ.toml")
    with pytest.raises(ScheduleError, match="cannot read file"):
        load_schedule(str(tmp_path / "sub" / "nativ"))


def test_schedules_lists_every_bundled_schedule_with_its_kind_and_description(capsys):
    assert main(["schedules"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == bundled_schedules()
    native = next(line for line in lines if line.split()[0] == "native")
    assert native.split()[1] == "native"
    assert native.endswith(load_schedule("native").description)

    assert main(["schedules", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == bundled_schedules()
    by_name = {r["name"]: r for r in rows}
    assert by_name["haptic_then_visual"]["experiment"] == "trajectory"
    assert all(r["description"] and "\n" not in r["description"] for r in rows)


def test_schedules_falls_back_to_the_first_comment_line(tmp_path, monkeypatch, capsys):
    import controlbasis.paths

    (tmp_path / "plain.toml").write_text('# A plain schedule,   for the listing.\n# more\nname = "plain"\nrobot = "salisbury"\n')
    (tmp_path / "kinded.toml").write_text('# ignored\nname = "kinded"\nrobot = "salisbury"\nexperiment = "native"\n'
                                          'description = "the description key wins"\n')
    monkeypatch.setattr(controlbasis.paths, "schedules_dir", lambda: tmp_path)
    assert main(["schedules"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "kinded  native  the description key wins",
        "plain   -       A plain schedule, for the listing.",
    ]


WORKER_COMMANDS = {
    "run": ["run", "native", "--out", "o"],
    "sweep": ["sweep", "native", "--seeds", "0", "--out", "o"],
    "reproduce": ["reproduce", "--out", "o"],
}


@pytest.mark.parametrize("command", sorted(WORKER_COMMANDS))
def test_workers_default_to_the_cpus_available_to_the_process(command, monkeypatch):
    import os

    from controlbasis.cli import build_parser
    from controlbasis.runs.executors import executor_from_args

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 2, 5}, raising=False)
    args = build_parser().parse_args(WORKER_COMMANDS[command])
    assert args.workers == 3
    assert executor_from_args(args).to_json() == {"kind": "local", "workers": 3, "address": None}
    assert "(3 here)" in build_parser()._subparsers._group_actions[0].choices[command].format_help()

    serial = build_parser().parse_args([*WORKER_COMMANDS[command], "--workers", "1"])
    assert executor_from_args(serial).to_json() == {"kind": "serial", "workers": 1, "address": None}

    monkeypatch.delattr(os, "sched_getaffinity", raising=False)  # e.g. macOS, Windows
    monkeypatch.setattr(os, "cpu_count", lambda: 7)
    assert build_parser().parse_args(WORKER_COMMANDS[command]).workers == 7


@pytest.mark.parametrize("flags, level", [
    ([], logging.WARNING), (["-v"], logging.INFO), (["--verbose"], logging.INFO),
    (["-vv"], logging.DEBUG), (["-v", "-v"], logging.DEBUG), (["-vvv"], logging.DEBUG),
])
def test_verbose_sets_the_log_level_while_the_command_runs(flags, level, monkeypatch):
    import controlbasis.cli

    seen = []
    monkeypatch.setattr(controlbasis.cli, "cmd_schedules",
                        lambda args: seen.append(logging.getLogger().getEffectiveLevel()) or 0)
    root = logging.getLogger()
    before = root.level, list(root.handlers)
    assert main([*flags, "schedules"]) == 0
    assert seen == [level]
    assert (root.level, list(root.handlers)) == before  # left as it was found


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-c", "import sys; from controlbasis.cli import main; sys.exit(main(sys.argv[1:]))", *args],
        capture_output=True, text=True,
    )


def test_verbose_log_messages_go_to_stderr():
    quiet, debug = run_cli("schedules"), run_cli("-vv", "schedules")
    assert quiet.returncode == debug.returncode == 0
    assert quiet.stdout == debug.stdout
    assert "DEBUG controlbasis.cli:" not in quiet.stderr
    assert "DEBUG controlbasis.cli: controlbasis " in debug.stderr
    assert "DEBUG" not in run_cli("-v", "schedules").stderr


def test_verbose_combines_with_plugins_and_goes_before_the_command(capsys):
    for argv in (["-v", "-p", "no_such_plugin_module", "schedules"], ["-vp", "no_such_plugin_module", "schedules"],
                 ["--verbose", "--plugin=no_such_plugin_module", "schedules"]):
        assert main(argv) == 2
        assert "cannot import plugin module 'no_such_plugin_module'" in error_line(capsys)
    with pytest.raises(SystemExit) as exit_:
        main(["schedules", "-v"])
    assert exit_.value.code == 2
    assert "-v goes before the command" in capsys.readouterr().err


def test_check_json_holds_what_check_prints(capsys):
    import re

    assert main(["check", "native"]) == 0
    text = capsys.readouterr().out.strip()
    assert main(["check", "native", "--json"]) == 0
    out = capsys.readouterr().out
    data = json.loads(out)
    assert data["schedule"] == "native" and data["name"] == "native" and data["ok"] is True
    assert data["source"] == source_of(load_schedule("native"))
    assert data["experiment"] == "native"
    numbers = re.fullmatch(r"native: ok — robot '(\w+)', (\d+) controllers, (\d+) stage\(s\); supervisor: (\d+) "
                           r"states, (\d+) transitions \(plant (\d+) states\)", text).groups()
    assert [data[k] for k in ("robot", "controllers", "stages", "supervisor_states", "supervisor_transitions",
                              "plant_states")] == [numbers[0], *map(int, numbers[1:])]
    assert main(["check", "nativ", "--json"]) == 2  # errors stay one line on stderr, exit 2
    assert capsys.readouterr().out == ""


def test_set_overrides_schedule_fields_validated_as_the_file_is(capsys):
    from controlbasis.cli import with_settings

    native = load_schedule("native")
    changed = with_settings(native, ["trials.evaluation=4", "seed = 3", "learning.alpha=0.25",
                                     "stages.0.until.trials=2", "description=another one"])
    assert (changed.trials.evaluation, changed.seed, changed.learning.alpha) == (4, 3, 0.25)
    assert changed.stages[0].until.trials == 2 and changed.description == "another one"
    assert source_of(changed) == source_of(native) and native.trials.evaluation != 4  # a copy
    for name in bundled_schedules():  # no setting changes nothing: the dump validates back to itself
        schedule = load_schedule(name)
        assert with_settings(schedule, [f"seed={schedule.seed}"]) == schedule

    for setting, message in [
        ("trials.evaluaton=4", "trials.evaluaton: unknown key (did you mean 'evaluation'?)"),
        ("trials.evaluation=four", "trials.evaluation: Input should be a valid integer"),
        ("trials.evaluation=-1", "trials.evaluation"),
        ("seed.x=1", "seed is a value, not a table"),
        ("stages.3.name=x", "stages has 1 entries"),
        ("seed", "give KEY=VALUE"),
    ]:
        assert main(["check", "native", "--set", setting]) == 2
        line = error_line(capsys)
        assert message in line and "--set" in line, line


def test_a_run_records_its_settings(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "native", "--set", "trials.evaluation=4", "--set", "seed=5", "--out", str(out),
                 "--workers", "1", "--quiet"]) == 0
    held = json.loads((out / "run_schedule.json").read_text())
    assert held["schedule"]["trials"]["evaluation"] == 4 and held["seed"] == 5
    assert capsys.readouterr().out.strip().endswith(f"wrote {out / 'summary.json'}")
    # continuing with other settings is refused, as with an edited schedule file
    assert main(["run", "native", "--set", "trials.evaluation=3", "--set", "seed=5", "--out", str(out),
                 "--workers", "1", "--quiet", "--resume"]) == 2
    assert "evaluation" in error_line(capsys)
