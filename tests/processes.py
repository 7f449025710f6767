"""Helpers for tests that start and signal processes (POSIX)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def interruptible() -> None:
    """``preexec_fn`` for a child that a test sends SIGINT: restore its default action. A
    shell's background job (``.ci/run &``) starts with SIGINT ignored, its children too,
    and Python then installs no KeyboardInterrupt handler."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def alive(pid: int) -> bool:
    """Whether process *pid* runs: it exists and is not a zombie (a zombie has ended)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:  # ended meanwhile, or no /proc: os.kill found it
        return Path(f"/proc/{pid}").exists() or not Path("/proc").is_dir()


#: What :func:`pool_program` puts before a program: ``slow``, a pool task that writes a
#: file named by its worker's pid and then sleeps for a minute.
POOL_PROGRAM_HEADER = """
import os, sys, time
from pathlib import Path
from controlbasis.runs.executors import ExecutorConfig, map_tasks

PIDS = Path(sys.argv[1])

def slow(item):
    (PIDS / str(os.getpid())).write_text("")
    time.sleep(60)
    return item
"""


@contextlib.contextmanager
def pool_program(folder: Path, program: str, **popen):
    """Run *program* (Python source after :data:`POOL_PROGRAM_HEADER`) in a new session;
    yield ``(process, workers)`` once two pool workers have started ``slow``, and kill
    whatever is left at the end."""
    pids = folder / "pids"
    pids.mkdir()
    (folder / "program.py").write_text(POOL_PROGRAM_HEADER + program)
    process = subprocess.Popen([sys.executable, str(folder / "program.py"), str(pids)], start_new_session=True,
                               **popen)
    try:
        deadline = time.monotonic() + 30
        while len(list(pids.iterdir())) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        workers = [int(p.name) for p in pids.iterdir()]
        assert len(workers) == 2, "the workers did not start"
        yield process, workers
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        for pid in (int(p.name) for p in pids.iterdir()):
            if alive(pid):
                os.kill(pid, signal.SIGKILL)


def all_gone(pids: list[int], timeout: float) -> bool:
    """Whether every process of *pids* has ended within *timeout* seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and any(alive(pid) for pid in pids):
        time.sleep(0.05)
    return not any(alive(pid) for pid in pids)
