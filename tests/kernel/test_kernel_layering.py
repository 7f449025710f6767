"""The kernel stays embeddable: no heavy imports, no generic top-level names."""

import ast
import subprocess
import sys
import textwrap
from pathlib import Path


def run_python(code: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=cwd, capture_output=True, text=True)


def test_no_generic_top_level_modules(tmp_path):
    result = run_python(
        """
        import importlib.util
        found = [n for n in ("framework", "plugins", "robots", "schedules") if importlib.util.find_spec(n)]
        print(",".join(found))
        """,
        tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == ""


def test_kernel_imports_none_of_dartpy_cv2_casadi(tmp_path):
    result = run_python(
        """
        import sys
        import controlbasis
        from controlbasis.kernel import Kernel
        from controlbasis import cli, deds, supervision, schedule, learning
        from controlbasis.learning import qlearning
        kernel = Kernel()                      # built-in plugins register, lazily
        kernel.potentials, kernel.resource_types, kernel.benchmarks, kernel.experiments
        cli.build_parser()
        heavy = [m for m in ("dartpy", "cv2", "casadi") if m in sys.modules]
        print(",".join(heavy))
        """,
        tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == ""


def test_only_the_designated_plugins_import_heavy_libraries():
    from pathlib import Path

    root = Path(__file__).parents[2]
    owners = {"dartpy": "plugins/controlbasis_plugins/dart", "cv2": "plugins/controlbasis_plugins/vision",
              "casadi": "plugins/controlbasis_plugins/grasp"}
    offenders = []
    for path in list((root / "framework").rglob("*.py")) + list((root / "plugins").rglob("*.py")):
        text = path.read_text()
        rel = path.relative_to(root).as_posix()
        for module, owner in owners.items():
            if (f"import {module}" in text or f"from {module}" in text) and not rel.startswith(owner):
                offenders.append((rel, module))
    assert offenders == []


# --- the core and the run machinery on top of it ---------------------------------------------

PACKAGE = Path(__file__).parents[2] / "framework" / "controlbasis"
ON_TOP = {"cli.py", "__main__.py"}  # the command line: the run machinery's commands and the core's
RUN_MACHINERY = "runs"
STATS_VOCABULARY = ("frac_above_0_7", "mean_score", "std_score", "median_probes")  # the grasp experiments'


def core_modules() -> list[Path]:
    """Every module of ``controlbasis`` but the run machinery (``runs/``) and the command line."""
    return sorted(path for path in PACKAGE.rglob("*.py")
                  if path.relative_to(PACKAGE).parts[0] not in {RUN_MACHINERY, *ON_TOP})


def imported_modules(path: Path) -> set[str]:
    """The absolute names of every module *path* imports, anywhere in it (in functions and
    under ``TYPE_CHECKING`` too), relative imports resolved."""
    package = ["controlbasis", *path.relative_to(PACKAGE).parent.parts]
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = ".".join(package[:len(package) - node.level + 1]) if node.level else ""
            module = ".".join(part for part in (base, node.module or "") if part)
            names.add(module)
            names.update(f"{module}.{alias.name}" for alias in node.names)  # from . import runs
    return names


def test_the_core_never_imports_the_run_machinery_tqdm_or_matplotlib():
    assert len(core_modules()) > 20 and PACKAGE / "kernel.py" in core_modules()
    offenders = sorted(
        (path.relative_to(PACKAGE).as_posix(), name)
        for path in core_modules() for name in imported_modules(path)
        if name.split(".")[0] in ("tqdm", "matplotlib") or name.startswith(f"controlbasis.{RUN_MACHINERY}")
    )
    assert offenders == []


def test_importing_the_core_loads_neither_the_run_machinery_nor_tqdm_nor_matplotlib(tmp_path):
    names = [".".join(("controlbasis", *path.relative_to(PACKAGE).with_suffix("").parts)).removesuffix(".__init__")
             for path in core_modules()]
    result = run_python(
        f"""
        import importlib, sys
        for name in {names!r}:
            importlib.import_module(name)
        from controlbasis.kernel import Kernel
        Kernel(builtins=(), entry_points=False).experiments
        print(",".join(m for m in sys.modules if m.split(".")[0] in ("tqdm", "matplotlib")
                       or m.startswith("controlbasis.{RUN_MACHINERY}")))
        """,
        tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == ""


def test_neither_the_core_nor_the_run_machinery_names_the_grasp_experiments_figures():
    """The stats vocabulary is the grasp experiments' (``ExperimentSpec.headline``)."""
    offenders = sorted((path.relative_to(PACKAGE).as_posix(), word) for path in PACKAGE.rglob("*.py")
                       for word in STATS_VOCABULARY if word in path.read_text())
    assert offenders == []
