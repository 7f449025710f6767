"""Helpers for experiment tests: reduced copies of the schedules, running them."""

from __future__ import annotations

import re
from pathlib import Path

SCHEDULES = Path(__file__).parents[1] / "schedules"


def reduced(name: str, tmp_path: Path, **trials: int) -> Path:
    """schedules/NAME.toml with [trials] counts replaced, written to tmp_path."""
    text = (SCHEDULES / f"{name}.toml").read_text()
    for key, value in trials.items():
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
        assert n == 1, f"{name}.toml has no single '{key} = ' line"
    path = tmp_path / f"{name}_reduced.toml"
    path.write_text(text)
    return path


def check_edited(tmp_path: Path, name: str, old: str = "", new: str = "") -> None:
    """``controlbasis check`` of schedules/NAME.toml with its first *old* replaced by *new*
    (written to tmp_path); raises what the check raises."""
    from controlbasis.kernel import Kernel
    from controlbasis.schedule import load_schedule

    text = (SCHEDULES / f"{name}.toml").read_text()
    assert old in text
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace(old, new, 1))
    schedule = load_schedule(path)
    Kernel.for_schedule(schedule).check(schedule)


def run(path: Path, out: Path, **kwargs):
    from controlbasis.artifacts import read_json
    from controlbasis.kernel import Kernel
    from controlbasis.runs.runner import run_schedule
    from controlbasis.schedule import load_schedule

    schedule = load_schedule(path)
    summary = run_schedule(Kernel.for_schedule(schedule), schedule, out, progress=False, **kwargs)
    return read_json(summary)


def without_timing(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k != "timing"}


def _cli(*args: str) -> list[str]:
    import sys

    return [sys.executable, "-c", "import sys; from controlbasis.cli import main; sys.exit(main(sys.argv[1:]))", *args]


def kill_then_resume(path: Path, out: Path, checkpoint: str, after_trial: int, env: dict | None = None) -> dict:
    """Start ``controlbasis run`` on *path*, SIGKILL it once *checkpoint* (in *out*) records
    *after_trial* trials, then ``--resume`` it (checking that the resumed run reads
    *checkpoint*); returns the resumed summary."""
    import json

    def trained(out: Path) -> bool:
        marker = out / checkpoint
        return marker.exists() and json.loads(marker.read_text())["state"]["trial"] >= after_trial

    return kill_when_then_resume(path, out, trained, env, reads=lambda out: out / checkpoint)


def assert_resume_reads(path: Path, out: Path, saved: Path, env: dict | None = None) -> None:
    """A ``--resume`` of the killed run in *out* continues from *saved*: with *saved*
    corrupted it fails naming it (a run that started over instead would never read it).
    *saved* is restored afterwards."""
    import subprocess

    original = saved.read_bytes()
    saved.write_text("{ not json")
    try:
        result = subprocess.run(_cli("run", str(path), "--out", str(out), "--resume", "--quiet"), env=env,
                                capture_output=True, text=True)
    finally:
        saved.write_bytes(original)
    assert result.returncode != 0 and saved.name in result.stderr, (
        f"the resumed run did not read {saved}: exit {result.returncode}\n{result.stderr}")


def kill_when_then_resume(path: Path, out: Path, ready, env: dict | None = None, reads=None) -> dict:
    """Start ``controlbasis run`` on *path*, SIGKILL it as soon as ``ready(out)``, then
    ``--resume`` it; returns the resumed summary. With *reads*, ``reads(out)`` names a file
    the killed run saved that the resumed one must continue from (see
    :func:`assert_resume_reads`): a resume that started over gives the same summary too."""
    import json
    import signal
    import subprocess
    import time

    process = subprocess.Popen(_cli("run", str(path), "--out", str(out), "--quiet"), env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and process.poll() is None and not ready(out):
        time.sleep(0.05)
    assert process.poll() is None, "the run finished before it could be killed; make it longer"
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert ready(out) and not (out / "summary.json").exists()
    if reads is not None:
        assert_resume_reads(path, out, reads(out), env)
    result = subprocess.run(_cli("run", str(path), "--out", str(out), "--resume", "--quiet"), env=env,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return json.loads((out / "summary.json").read_text())
