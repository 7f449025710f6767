"""Plugin registration, guarding, entry points and hook documentation."""

import inspect
import os
import re
import shutil
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from controlbasis import hookimpl, hookspecs
from controlbasis.errors import PluginError
from controlbasis.kernel import Kernel
from controlbasis.plugins import BUILTIN_PLUGINS, create_plugin_manager

ROOT = Path(__file__).parents[2]
HOOKS = sorted(n for n in dir(hookspecs) if n.startswith("cb_"))


def test_builtins_register_by_dotted_name():
    manager = create_plugin_manager(entry_points=False)
    for dotted in BUILTIN_PLUGINS:
        assert manager.has_plugin(dotted)
    kernel = Kernel(entry_points=False)
    assert "wrench_residual" in [p.name for p in kernel.potentials]
    assert {"contact", "finger"} <= set(kernel.resource_types)
    assert set(kernel.object_families) == {"cylinder", "rectangular_prism", "triangular_prism"}
    assert {"mu0", "probe", "vision"} <= set(kernel.benchmarks)


def test_a_fresh_manager_per_kernel():
    a, b = Kernel(["toy_plugin"], builtins=()), Kernel(builtins=())
    assert a.plugin_manager is not b.plugin_manager
    assert [p.name for p in a.potentials] == ["squeeze"] and b.potentials == []


def test_misspelt_hook_is_caught_with_a_suggestion():
    plugin = types.ModuleType("misspelt")

    @hookimpl
    def cb_potentails():
        return []

    plugin.cb_potentails = cb_potentails
    with pytest.raises(PluginError, match=r"unknown hook 'cb_potentails' \(did you mean 'cb_potentials'\?\)"):
        Kernel([plugin], builtins=(), entry_points=False)


def test_cb_add_commands_adds_a_subcommand(capsys):
    """Hook cb_add_commands: a plugin's subcommand runs through the CLI's error handling."""
    from controlbasis.cli import main
    from controlbasis.errors import ControlBasisError

    plugin = types.ModuleType("commander")

    def hello(args):
        if args.who == "nobody":
            raise ControlBasisError("nobody to greet")
        print(f"hello {args.who}")
        return 0

    @hookimpl
    def cb_add_commands(subparsers):
        p = subparsers.add_parser("hello", help="greet")
        p.add_argument("who")
        p.set_defaults(func=hello)

    plugin.cb_add_commands = cb_add_commands
    assert main(["hello", "world"], plugins=[plugin]) == 0
    assert capsys.readouterr().out == "hello world\n"
    assert main(["hello", "nobody"], plugins=[plugin]) == 2
    assert "nobody to greet" in capsys.readouterr().err


def test_a_raising_plugin_is_named():
    plugin = types.ModuleType("exploding")

    @hookimpl
    def cb_potentials():
        raise ZeroDivisionError("boom")

    plugin.cb_potentials = cb_potentials
    kernel = Kernel([plugin], builtins=(), entry_points=False)
    with pytest.raises(PluginError, match=r"plugin '.*' raised in hook 'cb_potentials': ZeroDivisionError: boom"):
        kernel.potentials


def test_cb_configure_can_refuse():
    """Hook cb_configure: raising there refuses the configuration."""
    plugin = types.ModuleType("refuser")

    @hookimpl
    def cb_configure(kernel):
        raise RuntimeError("no thanks")

    plugin.cb_configure = cb_configure
    with pytest.raises(PluginError, match="cb_configure"):
        Kernel([plugin], builtins=(), entry_points=False)


def test_cb_describe_plugin_overrides_docstring():
    """Hook cb_describe_plugin: a plugin's own description wins over its docstring."""
    from controlbasis.plugins import describe

    kernel = Kernel(entry_points=False)
    haptic = kernel.plugin_manager.get_plugin("controlbasis_plugins.haptic.plugin")
    assert "haptic_models" in describe(kernel.plugin_manager, haptic)
    grasp = kernel.plugin_manager.get_plugin("controlbasis_plugins.grasp.plugin")
    assert describe(kernel.plugin_manager, grasp).startswith("Grasp control")


def test_duplicate_contributions_are_refused():
    with pytest.raises(PluginError, match="two plugins contribute the potential 'squeeze'"):
        Kernel(["toy_plugin", "toy_plugin_twin"], builtins=(), entry_points=False).potentials


def test_unimportable_plugin_module():
    with pytest.raises(PluginError, match="cannot import plugin module 'no.such.module'"):
        Kernel(["no.such.module"], builtins=(), entry_points=False)


def test_cb_resource_types_and_cb_object_families_reach_the_kernel(toy_kernel):
    """Hooks cb_resource_types and cb_object_families (and cb_potentials below)."""
    assert toy_kernel.resource_types["test_touch"].kind == "sensor"
    assert list(toy_kernel.object_families) == ["test_block"]
    a, b = (toy_kernel.sample_object("test_block", np.random.default_rng(3)) for _ in range(2))
    assert a == b and 0.03 <= a["side"] <= 0.06  # drawn from the generator alone


def test_cb_experiments_and_cb_benchmarks_reach_the_kernel():
    """Hooks cb_experiments and cb_benchmarks."""
    from controlbasis.experiment import BenchmarkSpec, ExperimentSpec

    plugin = types.ModuleType("contributor")

    @hookimpl
    def cb_experiments():
        return [ExperimentSpec("demo", run=lambda context: {"ok": True}, learners=("a",))]

    @hookimpl
    def cb_benchmarks():
        return [BenchmarkSpec("demo", run=lambda: {"x": 1.0})]

    plugin.cb_experiments, plugin.cb_benchmarks = cb_experiments, cb_benchmarks
    kernel = Kernel([plugin], builtins=(), entry_points=False)
    assert kernel.experiments["demo"].learners == ("a",)
    assert kernel.benchmarks["demo"].run() == {"x": 1.0}


def test_every_hook_is_documented_typed_and_tested():
    readme = (ROOT / "README.md").read_text()
    tests_text = "".join(p.read_text() for p in (ROOT / "tests").rglob("test_*.py") if p.name != Path(__file__).name)
    tests_text += Path(__file__).read_text().split("def test_every_hook")[0]
    for name in HOOKS:
        spec = getattr(hookspecs, name)
        doc = inspect.getdoc(spec) or ""
        assert len(doc) > 80, f"hook {name} lacks documentation"
        assert ":return:" in doc or ":param" in doc, f"hook {name} documents neither parameters nor result"
        params = [n for n in inspect.signature(spec).parameters]
        assert "return" in spec.__annotations__ and all(n in spec.__annotations__ for n in params), f"{name} is not typed"
        assert name in readme, f"hook {name} is not described in the README"
        assert re.search(rf"\b{name}\b", tests_text), f"hook {name} has no test"


def test_third_party_distribution_appears_in_plugins(tmp_path):
    dist = tmp_path / "dist"
    shutil.copytree(Path(__file__).parent / "plugin_dist", dist)
    target = tmp_path / "site"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(dist)],
        capture_output=True, text=True,
    )
    assert install.returncode == 0, install.stderr
    env = dict(os.environ, PYTHONPATH=str(target))
    env.pop("CONTROLBASIS_DISABLE_PLUGIN_AUTOLOAD", None)
    cli = [sys.executable, "-c", "import sys; from controlbasis.cli import main; sys.exit(main(sys.argv[1:]))"]
    listed = subprocess.run(cli + ["plugins"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    assert "demo: Demo third-party plugin" in listed.stdout
    assert "potentials: demo_poke" in listed.stdout
    # Its potential joins the basis: one single-finger 'poke' controller per finger.
    basis = subprocess.run(cli + ["basis", "salisbury"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert basis.returncode == 0, basis.stderr
    assert "poke(T)" in basis.stdout and "grasp(T,1,2)" in basis.stdout
    # Named again, by a schedule and by -p, the installed module is the plugin already loaded.
    schedule = tmp_path / "poke.toml"
    schedule.write_text('name = "poke"\nrobot = "salisbury"\nplugins = ["cb_demo_plugin"]\n')
    for args in (["check", str(schedule)], ["-p", "cb_demo_plugin", "basis", "salisbury"]):
        again = subprocess.run(cli + args, capture_output=True, text=True, env=env, cwd=tmp_path)
        assert again.returncode == 0 and "Traceback" not in again.stderr, again.stderr
    env["CONTROLBASIS_DISABLE_PLUGIN_AUTOLOAD"] = "1"
    off = subprocess.run(cli + ["plugins"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert "demo_poke" not in off.stdout
