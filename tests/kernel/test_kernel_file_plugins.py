"""A schedule's ``plugins = [...]`` runs code from the schedule's author: the command line
imports those modules only when told to (issue #33, code loading), and says which it would."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PLUGIN = '''
from pathlib import Path
Path(__file__).with_name("imported").write_text("yes")  # what a stranger's module could do
'''


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "stranger_plugin.py").write_text(PLUGIN)
    (tmp_path / "theirs.toml").write_text('name = "theirs"\nrobot = "salisbury"\nplugins = ["stranger_plugin"]\n')
    return tmp_path


def cli(folder, *args, **env):
    environ = {k: v for k, v in os.environ.items() if k not in ("CONTROLBASIS_ALLOW_SCHEDULE_PLUGINS",
                                                                 "CONTROLBASIS_PLUGINS")}
    environ.update(PYTHONPATH=os.pathsep.join([str(folder), environ.get("PYTHONPATH", "")]), **env)
    return subprocess.run([sys.executable, "-m", "controlbasis", *args], capture_output=True, text=True,
                          cwd=folder, env=environ)


def test_check_names_the_modules_and_imports_none(folder):
    result = cli(folder, "check", "theirs.toml")
    assert result.returncode == 2, result.stderr
    assert "theirs.toml: plugins: would import 'stranger_plugin', code from the file's author" in result.stderr
    assert "--allow-schedule-plugins" in result.stderr
    assert not (folder / "imported").exists()
    assert cli(folder, "run", "theirs.toml", "--out", "run").returncode == 2
    assert not (folder / "imported").exists() and not (folder / "run").exists()


@pytest.mark.parametrize("how", ["flag", "environment", "-p"])
def test_the_user_may_load_them(folder, how):
    if how == "flag":
        result = cli(folder, "--allow-schedule-plugins", "check", "theirs.toml")
    elif how == "environment":
        result = cli(folder, "check", "theirs.toml", CONTROLBASIS_ALLOW_SCHEDULE_PLUGINS="1")
    else:
        result = cli(folder, "-p", "stranger_plugin", "check", "theirs.toml")
    assert result.returncode == 0, result.stderr
    assert (folder / "imported").read_text() == "yes"
