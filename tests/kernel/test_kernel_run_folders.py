"""Run folders lose nothing: a run removes only what runs write there, never follows a link
out of --out, and holds the folder's lock while it runs (issue #33, run folders)."""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
import types

import pytest

from controlbasis import hookimpl
from controlbasis.errors import ControlBasisError
from controlbasis.experiment import ExperimentSpec
from controlbasis.kernel import Kernel
from controlbasis.runs.folder import LOCK, clear_checkpoints
from controlbasis.runs.runner import run_schedule
from controlbasis.schedule import load_schedule

from test_kernel_schedule import GOOD, write

SCHEDULE = GOOD.replace('objects = ["test_block"]', 'objects = ["test_block"]\nexperiment = "phased"')


def _task(i):
    return {"value": i * i}


def _plugin(seen=None):
    plugin = types.ModuleType("phased_folders")

    def run(context):
        values = context.map(_task, list(range(3)), "squares")
        if seen is not None:
            seen.append(sorted(p.name for p in (context.out / "checkpoints" / "squares").iterdir()))
        return {"values": [v["value"] for v in values]}

    plugin.cb_experiments = hookimpl(lambda: [ExperimentSpec("phased", run=run)])
    return plugin


def go(tmp_path, out, seen=None, **options):
    schedule = load_schedule(write(tmp_path, SCHEDULE))
    kernel = Kernel.for_schedule(schedule, plugins=[_plugin(seen)], builtins=(), entry_points=False)
    return json.loads(run_schedule(kernel, schedule, out, seed=0, progress=False, **options).read_text())


def test_a_run_keeps_the_users_files_under_checkpoints(tmp_path):
    out = tmp_path / "mine"
    (out / "checkpoints" / "squares").mkdir(parents=True)
    (out / "checkpoints" / "thesis.tex").write_text("draft")
    (out / "checkpoints" / "squares" / "notes.txt").write_text("mine too")
    seen = []
    assert go(tmp_path, out, seen, force=True)["values"] == [0, 1, 4]
    assert seen == [["0.json", "1.json", "2.json", "notes.txt", "tasks.json"]]
    assert (out / "checkpoints" / "thesis.tex").read_text() == "draft"
    assert sorted(p.name for p in (out / "checkpoints" / "squares").iterdir()) == ["notes.txt"]
    assert go(tmp_path, out)["values"] == [0, 1, 4]  # a run folder now: a new run claims it again
    assert (out / "checkpoints" / "thesis.tex").read_text() == "draft"


def test_a_finished_run_leaves_no_checkpoints_behind(tmp_path):
    out = tmp_path / "run"
    go(tmp_path, out)
    assert not (out / "checkpoints").exists() and (out / "summary.json").exists()


def test_a_checkpoints_link_is_refused_and_its_target_untouched(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    (elsewhere / "squares").mkdir(parents=True)
    (elsewhere / "squares" / "0.json").write_text("precious")
    out = tmp_path / "run"
    go(tmp_path, out)
    (out / "checkpoints").symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(ControlBasisError, match=r"checkpoints: is a symbolic link; a run keeps its files inside"):
        go(tmp_path, out)
    assert (elsewhere / "squares" / "0.json").read_text() == "precious"
    clear_checkpoints(out / "checkpoints")  # nor does the clean-up follow it
    assert (elsewhere / "squares" / "0.json").read_text() == "precious"


def test_a_second_run_into_a_locked_folder_is_refused_at_once(tmp_path):
    out = tmp_path / "run"
    go(tmp_path, out)
    holder = subprocess.Popen([sys.executable, "-c", (
        "import fcntl, os, sys, time\n"
        f"fd = os.open({str(out / LOCK)!r}, os.O_RDWR)\n"
        "fcntl.flock(fd, fcntl.LOCK_EX); os.ftruncate(fd, 0); os.pwrite(fd, b'4242', 0)\n"
        "print('locked', flush=True); time.sleep(60)\n")], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        before = (out / "summary.json").read_text()
        with pytest.raises(ControlBasisError, match=r"run: another run is writing into this folder \(pid 4242\)"):
            go(tmp_path, out)
        with pytest.raises(ControlBasisError, match="another run is writing"):
            go(tmp_path, out, resume=True)
        assert (out / "summary.json").read_text() == before
    finally:
        holder.kill()
        holder.wait()
    go(tmp_path, out)  # free again
    fd = os.open(out / LOCK, os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # and released when the run ended
    os.close(fd)


def test_an_empty_out_is_refused_on_the_command_line(tmp_path):
    result = subprocess.run([sys.executable, "-m", "controlbasis", "run", "native", "--out", ""],
                            capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 2 and "--out: an empty path; name the output folder" in result.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("out", ["a" * 300 + "/run", "/proc/self/run", "/sys/kernel"])
def test_an_unusable_out_is_one_line_and_no_traceback(tmp_path, out):
    result = subprocess.run([sys.executable, "-m", "controlbasis", "run", "native", "--set", "trials.evaluation=1",
                             "--out", out], capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and result.stderr.count("\n") == 1
    assert "cannot create the output folder" in result.stderr or "cannot lock the run folder" in result.stderr
