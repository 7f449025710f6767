"""The README's examples work as printed (plugin, entry point, schedule); its links resolve."""

import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

from controlbasis import check_plugin
from controlbasis.checks import check_controller
from controlbasis.kernel import Kernel
from controlbasis.schedule import load_schedule

README = (Path(__file__).parents[2] / "README.md").read_text()


def blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", README, flags=re.S)


def test_the_readme_plugin_is_about_thirty_lines_and_checks_clean(tmp_path, monkeypatch):
    source = next(b for b in blocks("python") if "@hookimpl" in b)
    assert 20 <= len(source.strip().splitlines()) <= 40
    (tmp_path / "suction_plugin.py").write_text(source)  # as a plugin author would save it
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module("suction_plugin")
    assert check_plugin(module) == []
    kernel = Kernel([module], entry_points=False)
    assert "vacuum" in kernel.resource_types


class _CupDriver:
    """A cup over a surface 4 mm below: the vacuum builds over the last 2 mm."""

    def __init__(self):
        self.height = {}

    def read(self, label):  # Pa below ambient: none until 2 mm down, the full seal at 4 mm
        return 20_000.0 * min(1.0, max(0.0, (self.height.get(label, 0.0) - 0.002) / 0.002))

    def lower(self, label, metres):
        self.height[label] = self.height.get(label, 0.0) + metres


def test_the_readme_plugin_carries_a_control_law_that_runs(tmp_path, monkeypatch):
    source = next(b for b in blocks("python") if "@hookimpl" in b)
    (tmp_path / "suction_plugin.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    kernel = Kernel([importlib.import_module("suction_plugin")], entry_points=False)
    robot = tmp_path / "cuphand"
    robot.mkdir()
    (robot / "robot.toml").write_text(next(b for b in blocks("toml") if "cuphand/robot.toml" in b))
    spec = kernel.basis(str(robot))["seal(C1)"]
    driver = _CupDriver()
    check_controller(lambda: kernel.controller(spec), driver, lambda: driver.height.clear(), budget=20)
    seal = kernel.controller(spec)
    seal.begin()
    driver.height.clear()
    steps = [seal.step(driver) for _ in range(5)]
    assert [s.status.value for s in steps] == ["running"] * 4 + ["converged"]
    assert seal.observations[-1][0] > 0.0 == steps[-1].eps


def test_the_readme_plugin_section_runs_as_written(tmp_path):
    """The plugin, its robot and its schedule, saved as the README says, through the CLI."""
    plugin = next(b for b in blocks("python") if "@hookimpl" in b)
    (tmp_path / "suction_plugin.py").write_text(plugin)
    (tmp_path / "cuphand").mkdir()
    (tmp_path / "cuphand" / "robot.toml").write_text(next(b for b in blocks("toml") if "cuphand/robot.toml" in b))
    (tmp_path / "suction.toml").write_text(next(b for b in blocks("toml") if "# suction.toml" in b))
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    env.pop("CONTROLBASIS_PLUGINS", None)
    env.pop("CONTROLBASIS_ALLOW_SCHEDULE_PLUGINS", None)  # as a user's shell: the README says the flag

    def cli(*args):
        code = "import sys; from controlbasis.cli import main; sys.exit(main(sys.argv[1:]))"
        result = subprocess.run([sys.executable, "-c", code, *args], cwd=tmp_path, env=env,
                                capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        return result.stdout

    basis = cli("-p", "suction_plugin", "basis", "./cuphand")
    assert "seal(C1)" in basis and "seal(C2)" in basis and "converged:seal(C2) (u)" in basis
    assert "robot 'cuphand', 2 controllers" in cli("--allow-schedule-plugins", "check", "suction.toml")
    assert "suction_plugin: Suction: a vacuum cup at the palm" in cli("-p", "suction_plugin", "plugins")


def test_the_readme_embedding_snippet_runs(monkeypatch):
    """The snippet runs, its session ends where the comments say: the controllers listed
    enabled first, a convergence, then the next stage."""
    snippet = next(b for b in blocks("python") if "kernel.session(schedule)" in b)
    monkeypatch.chdir(Path(__file__).parents[2])
    namespace: dict = {}
    exec(compile(snippet, "README.md", "exec"), namespace)  # the README's own code, not a file read at run time
    schedule, session = namespace["schedule"], namespace["session"]
    listed = re.findall(r"'([^']+)'", re.search(r"enabled_controllers\(\)\s+# \[(.*)\]", snippet)[1])
    assert listed  # the comment shows some
    assert namespace["kernel"].session(schedule).enabled_controllers()[: len(listed)] == listed
    assert session.log == ["start:grasp(T,1)", "converged:grasp(T,1)", schedule.stages[0].end_event]
    assert session.stage == schedule.stages[1].name


def test_the_readme_schedule_checks(tmp_path):
    text = next(b for b in blocks("toml") if "[[stages]]" in b and "experiment = " in b)
    path = tmp_path / "readme.toml"
    path.write_text(text)
    schedule = load_schedule(path)
    synthesis = Kernel.for_schedule(schedule, entry_points=False).check(schedule)
    assert synthesis.basis.names == ("grasp(T,1)", "grasp(T,2)", "grasp(1,2)", "grasp(T,1,2)")


def test_the_docs_the_readme_and_the_schedules_point_to_exist():
    root = Path(__file__).parents[2]
    links = re.findall(r"\]\(([^)#:]+)\)", README)
    named = {m for f in (root / "schedules").glob("*.toml")
             for m in re.findall(r"docs/[\w.]+\.md", f.read_text())}
    assert "docs/modelling_choices.md" in links and named
    for target in {*links, *named}:
        assert (root / target).is_file(), target


def test_the_readme_excerpt_of_the_example_schedule_is_in_it():
    excerpt = next(b for b in blocks("toml") if "examples/squeeze_plugin/trajectory.toml (excerpt)" in b)
    schedule = (Path(__file__).parents[2] / "examples" / "squeeze_plugin" / "trajectory.toml").read_text()
    lines = [line.split("#")[0].strip() for line in excerpt.splitlines()]
    missing = [line for line in lines if line and line not in schedule]
    assert not missing
