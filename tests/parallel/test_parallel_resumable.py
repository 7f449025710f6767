"""resumable_map: finished results survive a kill, and a resumed map equals an uninterrupted one."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controlbasis.errors import ControlBasisError
from controlbasis.runs.executors import ExecutorConfig, resumable_map

CALLS: list[int] = []  # which tasks ran in this process (serial executor)
KILL_AT: list[int] = []  # a task that stops the process as a kill would


def trial(i: int) -> dict:
    """A result of every kind a trial returns: numbers, a tuple, numpy values, inf, an array."""
    if i in KILL_AT:
        raise KeyboardInterrupt
    CALLS.append(i)
    rng = np.random.default_rng(i)
    return {"score": float(rng.random()), "probes": np.int64(i + 3), "labels": ("T", str(i)),
            "mu0": math.inf if i % 3 == 0 else float(rng.random()), "image": rng.random((4, 5)).astype(np.float32),
            "nested": {"curve": rng.random(3)}}


def opaque(i: int) -> dict:
    return {"handle": object()}


def test_a_resumed_map_runs_only_the_missing_tasks_and_equals_an_uninterrupted_one(tmp_path):
    reference = resumable_map(trial, range(8), tmp_path / "ref", resume=False)
    KILL_AT.append(4)
    try:
        with pytest.raises(KeyboardInterrupt):
            resumable_map(trial, range(8), tmp_path / "run", resume=False)
    finally:
        KILL_AT.clear()
    CALLS.clear()
    seen = []
    resumed = resumable_map(trial, range(8), tmp_path / "run", resume=True, on_result=lambda i, r: seen.append(i))
    assert CALLS == [4, 5, 6, 7]  # 0-3 were saved before the kill
    assert sorted(seen) == list(range(8))
    for a, b in zip(resumed, reference):
        assert a["image"].dtype == np.float32 and np.array_equal(a["image"], b["image"])
        assert {k: v for k, v in a.items() if k != "image"} == {k: v for k, v in b.items() if k != "image"}
    first = reference[0]
    assert first["labels"] == ["T", "0"] and first["mu0"] == math.inf and type(first["probes"]) is int
    assert isinstance(first["nested"]["curve"], list)  # as read back, also when run now


def test_without_resume_saved_results_are_discarded(tmp_path):
    """Without resume every task runs again and the folder keeps nothing of the earlier run,
    not even the results of tasks the new map does not have."""
    resumable_map(trial, range(5), tmp_path / "run", resume=False)
    CALLS.clear()
    resumable_map(trial, range(3), tmp_path / "run", resume=False)
    assert CALLS == [0, 1, 2]
    held = sorted(p.name for p in (tmp_path / "run").iterdir())
    assert held == ["0.json", "0.npz", "1.json", "1.npz", "2.json", "2.npz", "tasks.json"]


def test_a_local_pool_saves_and_resumes_the_same_results(tmp_path):
    """A pool's results are saved; resumed, none runs again (the workers' CALLS are not this
    process's, so a result rewritten is how a rerun would show: its file replaced)."""
    pooled = resumable_map(trial, range(6), tmp_path / "run", ExecutorConfig("local", 2), resume=False)

    def files():
        return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (tmp_path / "run").iterdir()}

    before = files()
    assert {f"{i}.json" for i in range(6)} <= set(before)
    again = resumable_map(trial, range(6), tmp_path / "run", ExecutorConfig("local", 2), resume=True)
    assert files() == before  # nothing rewritten: no task ran again
    assert [r["score"] for r in again] == [r["score"] for r in pooled] == [trial(i)["score"] for i in range(6)]


def test_results_of_other_tasks_are_refused(tmp_path):
    resumable_map(trial, range(3), tmp_path / "run", resume=False)
    with pytest.raises(ControlBasisError, match="holds the results of 3 tasks"):
        resumable_map(trial, range(4), tmp_path / "run", resume=True)


def test_a_result_that_is_not_json_is_a_clear_error(tmp_path):
    with pytest.raises(ControlBasisError, match="cannot be saved as JSON"):
        resumable_map(opaque, range(1), tmp_path / "run", resume=False)


def test_the_saved_results_are_plain_json(tmp_path):
    resumable_map(trial, range(2), tmp_path / "run", resume=False)
    record = json.loads((tmp_path / "run" / "1.json").read_text())
    assert record["arrays"] == ["image"] and (tmp_path / "run" / "1.npz").exists()
