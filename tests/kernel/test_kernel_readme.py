"""The README's examples work as printed (plugin, entry point, schedule); its links resolve."""

import importlib
import re
from pathlib import Path

from controlbasis import check_plugin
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
    assert "seal" in kernel.benchmarks and "vacuum" in kernel.resource_types


def test_the_readme_schedule_checks(tmp_path):
    text = next(b for b in blocks("toml") if "[[stages]]" in b)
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
