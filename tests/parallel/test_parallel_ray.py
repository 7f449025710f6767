"""The Ray executor on a local instance (2 CPUs) gives what the serial executor gives."""

from __future__ import annotations

import json
import socket
import sys

import numpy as np
import pytest
import ray  # in the test extra: a broken install fails here rather than skipping the file

from controlbasis.errors import ControlBasisError
from controlbasis.kernel import Kernel
from controlbasis.runs.executors import ExecutorConfig, map_tasks
from controlbasis.runs.runner import run_schedule
from controlbasis.runs.sweep import run_sweep
from controlbasis.schedule import load_schedule

# Ray workers are fresh interpreters that cannot import a test module by name.
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])


def draw(seed: int) -> list[float]:
    return np.random.default_rng(seed).normal(size=3).round(12).tolist()


def fail_on_two(i: int) -> int:
    if i == 2:
        raise ControlBasisError("task 2 is broken")
    return i


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    if ray.is_initialized():
        ray.shutdown()
    yield  # map_tasks starts the local instance itself
    ray.shutdown()


RAY = ExecutorConfig("ray", 2)


def test_an_unreachable_cluster_is_a_clean_error_not_a_hang():
    with socket.socket() as probe:  # a port nothing listens at
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with pytest.raises(ControlBasisError, match=f"cannot reach the Ray cluster at '127.0.0.1:{port}'"):
        map_tasks(draw, range(3), ExecutorConfig("ray", 2, f"127.0.0.1:{port}"))
    assert not ray.is_initialized()


def test_ray_gives_the_serial_results_in_order():
    seen = []
    results = map_tasks(draw, range(8), RAY, on_result=lambda i, r: seen.append(i))
    assert ray.is_initialized() and ray.cluster_resources()["CPU"] == 2
    assert results == map_tasks(draw, range(8), ExecutorConfig("serial"))
    assert sorted(seen) == list(range(8))


def test_a_user_error_in_a_ray_task_stays_a_control_basis_error():
    with pytest.raises(ControlBasisError, match="^task 2 is broken$"):
        map_tasks(fail_on_two, range(4), RAY)


def test_native_sweep_on_ray_matches_serial(reduced_native, tmp_path):
    schedule = load_schedule(reduced_native(3))
    run_sweep(schedule, [0, 1], tmp_path / "serial", ExecutorConfig("serial"), progress=False)
    result = json.loads(run_sweep(schedule, [0, 1], tmp_path / "ray", RAY, progress=False).read_text())
    assert result["sweep"]["executor"]["kind"] == "ray"
    for seed in (0, 1):
        on_ray, serial = (json.loads((tmp_path / d / f"seed_{seed}" / "summary.json").read_text())
                          for d in ("ray", "serial"))
        on_ray.pop("timing"), serial.pop("timing")
        assert on_ray == serial


def test_native_run_with_its_trials_on_ray_matches_serial(native_schedule, tmp_path):
    schedule = load_schedule(native_schedule)
    paths = {kind: run_schedule(Kernel.for_schedule(schedule), schedule, tmp_path / kind, executor=executor,
                                progress=False)
             for kind, executor in (("serial", ExecutorConfig("serial")), ("ray", RAY))}
    on_ray, serial = (json.loads(paths[k].read_text()) for k in ("ray", "serial"))
    on_ray.pop("timing"), serial.pop("timing")
    assert on_ray == serial
