"""Shared fixtures: paths to the test data and a kernel with the toy plugin."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).parent
ROOT = TESTS.parent
KERNEL_DATA = TESTS / "kernel" / "data"

sys.path.insert(0, str(TESTS / "kernel"))  # toy_plugin, importable by dotted name
sys.path.insert(0, str(TESTS))  # experiment_runs


@pytest.fixture
def toy_kernel():
    from controlbasis.kernel import Kernel

    return Kernel(["toy_plugin"], builtins=(), entry_points=False)


@pytest.fixture
def robots_data() -> Path:
    return KERNEL_DATA / "robots"


@pytest.fixture(autouse=True)
def _schedule_plugins_allowed(monkeypatch):
    """The suite's schedules are ours: their plugins = [...] may load (the command line asks
    for --allow-schedule-plugins; tests/kernel/test_kernel_file_plugins.py tests the refusal)."""
    monkeypatch.setenv("CONTROLBASIS_ALLOW_SCHEDULE_PLUGINS", "1")
