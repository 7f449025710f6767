"""Helpers for tests that start and signal processes (POSIX)."""

from __future__ import annotations

import os
from pathlib import Path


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
