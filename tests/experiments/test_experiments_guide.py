"""docs/writing_an_experiment.md: its plugin and schedule run as written, resume, and check."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from experiment_runs import kill_when_then_resume, without_timing

GUIDE = Path(__file__).parents[2] / "docs" / "writing_an_experiment.md"


def _blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", GUIDE.read_text(), flags=re.S)


def _cli(folder: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(folder), os.environ.get("PYTHONPATH", "")]))
    code = "import sys; from controlbasis.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=folder, env=env, capture_output=True, text=True)


@pytest.fixture
def guide(tmp_path):
    """The guide's plugin and schedule written to *tmp_path* (the schedule reduced to 12 trials)."""
    (plugin,), (schedule,) = _blocks("python"), _blocks("toml")
    (tmp_path / "orientation_study.py").write_text(plugin)
    schedule, n = re.subn(r"(?m)^evaluation = \d+$", "evaluation = 12", schedule)
    assert n == 1
    (tmp_path / "start_orientation.toml").write_text(schedule)
    return tmp_path


def test_the_guide_plugin_stays_short():
    assert len(_blocks("python")[0].splitlines()) <= 80


def test_the_guide_experiment_runs_as_written(guide):
    result = _cli(guide, "run", "start_orientation.toml", "--out", "runs/a", "--quiet", "--workers", "2")
    assert result.returncode == 0, result.stderr
    summary = json.loads((guide / "runs/a/summary.json").read_text())
    assert summary["experiment"] == "start_orientation" and summary["controller"] == "grasp(T,1)"
    assert len(summary["per_sector"]) == 4 and summary["evaluation"]["n"] == 12
    assert sum(block["n"] for block in summary["per_sector"].values()) == 12
    assert summary["evaluation"]["mean_score"] > 0.3  # grasp(T,1) grasps prisms
    assert (guide / "runs/a/figures/orientation.png").read_bytes()[:4] == b"\x89PNG"
    assert not (guide / "runs/a/checkpoints").exists()

    serial = _cli(guide, "run", "start_orientation.toml", "--out", "runs/b", "--quiet")
    assert serial.returncode == 0, serial.stderr
    assert without_timing(json.loads((guide / "runs/b/summary.json").read_text())) == without_timing(summary)


def test_the_guide_experiment_resumes_a_killed_run(guide):
    schedule = guide / "start_orientation.toml"
    schedule.write_text(schedule.read_text().replace("evaluation = 12", "evaluation = 60"))
    reference = _cli(guide, "run", str(schedule), "--out", "runs/reference", "--quiet")
    assert reference.returncode == 0, reference.stderr
    saved = guide / "runs/killed/checkpoints/trials"

    def some_saved(out):
        return saved.is_dir() and len([p for p in saved.glob("*.json") if p.stem.isdigit()]) >= 5

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(guide), os.environ.get("PYTHONPATH", "")]))
    def a_saved_trial(out):
        return min((p for p in saved.glob("*.json") if p.stem.isdigit()), key=lambda p: int(p.stem))

    resumed = kill_when_then_resume(schedule, guide / "runs/killed", some_saved, env=env, reads=a_saved_trial)
    expected = json.loads((guide / "runs/reference/summary.json").read_text())
    assert without_timing(resumed) == without_timing(expected)


def test_the_guide_schedule_checks_and_bad_parameters_are_one_clear_error(guide):
    assert _cli(guide, "check", "start_orientation.toml").returncode == 0
    text = (guide / "start_orientation.toml").read_text()
    (guide / "typo.toml").write_text(text.replace("sectors = 4", "sector = 4"))
    result = _cli(guide, "check", "typo.toml")
    assert result.returncode == 2 and "sector" in result.stderr and "Traceback" not in result.stderr
    (guide / "unknown.toml").write_text(text.replace('controller = "grasp(T,1)"', 'controller = "grasp(T,9)"'))
    for command in (("check",), ("run", "--out", "runs/c", "--quiet")):  # check sees it as run does
        result = _cli(guide, command[0], "unknown.toml", *command[1:])
        assert result.returncode == 2 and "Traceback" not in result.stderr
        assert "unknown.toml: parameters.controller: unknown controller 'grasp(T,9)'" in result.stderr
    assert not (guide / "runs" / "c" / "run_schedule.json").exists()  # refused before anything ran
