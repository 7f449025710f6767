"""The same seed gives the same summary.json (apart from timing) serially and on a local pool."""

from __future__ import annotations

import json

from controlbasis.kernel import Kernel
from controlbasis.runs.executors import ExecutorConfig
from controlbasis.runs.runner import run_schedule
from controlbasis.runs.sweep import run_sweep
from controlbasis.schedule import load_schedule


def summary(path) -> dict:
    data = json.loads(path.read_text())
    data.pop("timing")
    return data


def test_native_summary_is_the_same_on_one_and_two_workers(native_schedule, tmp_path):
    schedule = load_schedule(native_schedule)
    serial = run_schedule(Kernel.for_schedule(schedule), schedule, tmp_path / "w1", workers=1, progress=False)
    pooled = run_schedule(Kernel.for_schedule(schedule), schedule, tmp_path / "w2", workers=2, progress=False)
    assert summary(pooled) == summary(serial)
    assert summary(serial)["evaluation"]["native"]["n"] == 6


def test_sweep_seeds_on_a_pool_match_serial_sweep(reduced_native, tmp_path):
    schedule = load_schedule(reduced_native(3))
    run_sweep(schedule, [0, 1, 2], tmp_path / "serial", ExecutorConfig("serial"), progress=False)
    run_sweep(schedule, [0, 1, 2], tmp_path / "pool", ExecutorConfig("local", 2), progress=False)
    for seed in (0, 1, 2):
        assert summary(tmp_path / "pool" / f"seed_{seed}" / "summary.json") == \
            summary(tmp_path / "serial" / f"seed_{seed}" / "summary.json")
    serial = json.loads((tmp_path / "serial" / "sweep.json").read_text())
    pooled = json.loads((tmp_path / "pool" / "sweep.json").read_text())
    assert pooled["metrics"] == serial["metrics"]
