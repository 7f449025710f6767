"""map_tasks: the same results in the same order on every executor; clean errors; no nesting."""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import pytest

from processes import all_gone, interruptible, pool_program

from controlbasis.errors import ControlBasisError
from controlbasis.runs.executors import ExecutorConfig, add_executor_arguments, executor_from_args, in_worker, map_tasks


def draw(seed: int) -> list[float]:
    """Deterministic in its seed; early tasks finish last, so results arrive out of order."""
    time.sleep(0.02 * (5 - seed % 5))
    return np.random.default_rng(seed).normal(size=3).round(12).tolist()


def fail_on_three(i: int) -> int:
    if i == 3:
        raise ControlBasisError("task 3 is broken")
    return i


def inner_pids(n: int) -> tuple[int, list[int], bool]:
    return os.getpid(), map_tasks(_pid, range(n), ExecutorConfig("local", 2)), in_worker()


def _pid(_: int) -> int:
    return os.getpid()


def test_serial_and_local_pool_give_identical_ordered_results():
    seeds = list(range(10))
    serial = map_tasks(draw, seeds, ExecutorConfig("serial"))
    pooled = map_tasks(draw, seeds, ExecutorConfig("local", 2))
    assert pooled == serial == [draw(s) for s in seeds]


def test_on_result_sees_every_index_once_with_its_result():
    seen = {}
    results = map_tasks(draw, range(6), ExecutorConfig("local", 2), on_result=lambda i, r: seen.setdefault(i, r))
    assert sorted(seen) == list(range(6))
    assert [seen[i] for i in range(6)] == results


def test_a_task_error_reaches_the_caller_as_itself():
    with pytest.raises(ControlBasisError, match="task 3 is broken"):
        map_tasks(fail_on_three, range(8), ExecutorConfig("local", 2))


def test_map_tasks_inside_a_worker_runs_serially_there():
    outer = map_tasks(inner_pids, [3, 3], ExecutorConfig("local", 2))
    for worker_pid, pids, flagged in outer:
        assert flagged and worker_pid != os.getpid()
        assert pids == [worker_pid] * 3  # no pool of its own
    assert not in_worker()


def test_executor_config_normalises_and_validates():
    assert ExecutorConfig("local", 1).kind == "serial"
    assert ExecutorConfig("local", 2) == ExecutorConfig("local", 2)
    assert hash(ExecutorConfig("ray", 2, "ray://head:10001")) == hash(ExecutorConfig("ray", 2, "ray://head:10001"))
    with pytest.raises(ControlBasisError, match="unknown executor 'dask'"):
        ExecutorConfig("dask", 2)
    with pytest.raises(ControlBasisError, match="at least 1"):
        ExecutorConfig("local", 0)
    with pytest.raises(ControlBasisError, match="only applies to the ray executor"):
        ExecutorConfig("local", 2, "ray://head:10001")


def test_executor_options_on_a_command_line():
    parser = argparse.ArgumentParser()
    add_executor_arguments(parser)
    assert executor_from_args(parser.parse_args([])) == ExecutorConfig("serial")
    assert executor_from_args(parser.parse_args(["--workers", "2"])) == ExecutorConfig("local", 2)
    ray = executor_from_args(parser.parse_args(["--executor", "ray", "--address", "auto"]))
    assert (ray.kind, ray.address) == ("ray", "auto") and ray.workers >= 1
    with pytest.raises(SystemExit):
        parser.parse_args(["--executor", "threads"])


def test_ray_executor_without_ray_is_a_clean_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ControlBasisError, match=r"pip install -e '\.\[distributed\]'"):
        map_tasks(draw, range(3), ExecutorConfig("ray", 2))


CTRL_C_PROGRAM = """
import sys, time
from controlbasis.runs.executors import ExecutorConfig, map_tasks

def slow(item):
    time.sleep(60)
    return item

if __name__ == "__main__":
    print("started", flush=True)
    try:
        map_tasks(slow, list(range(8)), ExecutorConfig("local", 2))
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        sys.exit(130)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="process groups and SIGINT are POSIX")
def test_ctrl_c_on_a_pool_ends_the_run_at_once(tmp_path):
    """Ctrl-C reaches the whole process group; the parent ends the workers and leaves, where
    it used to hang now and then on a pool whose workers died mid-message."""
    import signal
    import subprocess

    (tmp_path / "ctrl_c.py").write_text(CTRL_C_PROGRAM)
    process = subprocess.Popen([sys.executable, str(tmp_path / "ctrl_c.py")], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=interruptible)
    assert process.stdout.readline().strip() == "started"
    time.sleep(1.5)  # the workers are sleeping in their first tasks
    started = time.perf_counter()
    os.killpg(process.pid, signal.SIGINT)
    try:
        out, err = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 130 and "interrupted" in out, err
    assert time.perf_counter() - started < 10


ORPHAN_PROGRAM = """
if __name__ == "__main__":
    map_tasks(slow, list(range(4)), ExecutorConfig("local", 2))
"""


@pytest.mark.skipif(sys.platform == "win32", reason="fork and SIGKILL are POSIX")
def test_workers_leave_when_their_parent_is_killed_outright(tmp_path):
    """SIGKILL leaves the parent no chance to end its pool: the workers notice it is gone
    and leave, where they used to finish their task and then wait for work forever."""
    from controlbasis.runs.executors import PARENT_POLL_S

    with pool_program(tmp_path, ORPHAN_PROGRAM) as (process, workers):
        process.kill()
        process.wait(timeout=10)
        assert all_gone(workers, timeout=10 * PARENT_POLL_S + 5)

