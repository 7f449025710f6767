"""The proof of the plugin hooks (#28): examples/squeeze_plugin, a distribution installed with
pip and found through its ``controlbasis`` entry point, runs the developmental trajectory on
its own potential, metric, haptic family, visual features and sensor, in DART, end to end."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controlbasis import Kernel, checks
from controlbasis.engine import place_only

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "squeeze_plugin"
SCHEDULE = EXAMPLE / "trajectory.toml"
REDUCED = ["--set", "trials.model_epochs=3", "--set", "trials.evaluation=6", "--set", "parameters.stable_min_trials=0",
           "--set", "parameters.stable_window=10", "--set", "parameters.visual.data.candidates=6",
           "--set", "parameters.visual.data.objects={ cylinder = 1, rectangular_prism = 3, triangular_prism = 3 }"]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The example pip-installed (no network, no build isolation) into a fresh --target folder,
    from a copy, so the checkout gains no build files."""
    root = tmp_path_factory.mktemp("squeeze")
    shutil.copytree(EXAMPLE, root / "dist", ignore=shutil.ignore_patterns("*.egg-info", "build", "__pycache__"))
    target = root / "site"
    install = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                              "--target", str(target), str(root / "dist")], capture_output=True, text=True)
    assert install.returncode == 0, install.stderr
    return target


def cli(installed, *args, cwd, cache):
    env = dict(os.environ, PYTHONPATH=str(installed), CONTROLBASIS_CACHE=str(cache))
    for name in ("CONTROLBASIS_DISABLE_PLUGIN_AUTOLOAD", "CONTROLBASIS_PLUGINS"):
        env.pop(name, None)  # found through the entry point, nothing else
    done = subprocess.run([sys.executable, "-m", "controlbasis", *args], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=600)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    return done.stdout


@pytest.fixture(scope="module")
def plugin(installed):
    sys.path.insert(0, str(installed))
    try:
        import cb_squeeze.plugin

        yield cb_squeeze.plugin
    finally:
        sys.path.remove(str(installed))


def test_every_contribution_passes_its_checker(plugin):
    assert checks.check_plugin(plugin) == []
    kernel = Kernel([plugin], entry_points=False)
    checks.check_grasp_metric(kernel.grasp_metric("balance", {"length_scale": 0.05}))
    checks.check_haptic_model_family(kernel.haptic_model_family("kmeans_phase"), {"k": 3, "memory": 0.5})
    checks.check_visual_feature_family(kernel.visual_feature_family("orientation_histogram"))
    robot = str(EXAMPLE / "squeeze_hand")
    basis = kernel.basis(robot)
    squeezes = ("squeeze(T,1)", "squeeze(T,2)", "squeeze(1,2)", "squeeze(T,1,2)")
    # taxel_contact provides 'contact': the built-in wrench residual binds it too.
    assert basis.names == ("grasp(T,1)", "grasp(T,2)", "grasp(1,2)", "grasp(T,1,2)") + squeezes
    world = kernel.world(robot, position_noise=0.0005, normal_noise=0.02, rng=np.random.default_rng(0))
    assert {type(s).__name__ for s in world.sensors.values()} == {"TaxelSensor"}  # the robot's sensor type
    for family in ("cylinder", "rectangular_prism", "triangular_prism"):
        obj = kernel.sample_object(family, np.random.default_rng(1))
        checks.check_world(world, obj)
        for spec in (basis[name] for name in squeezes):
            def prepare(spec=spec, obj=obj):
                world.reseed(np.random.default_rng(3))
                world.reset(obj, 0.3)
                place_only(world, spec.labels)

            checks.check_controller(lambda spec=spec: kernel.controller(spec), world, prepare)


def test_the_taxel_sensor_snaps_positions_to_its_pitch(plugin):
    kernel = Kernel([plugin], entry_points=False)
    world = kernel.world(str(EXAMPLE / "squeeze_hand"), position_noise=0.0, normal_noise=0.0,
                         rng=np.random.default_rng(0))
    world.reseed(np.random.default_rng(2))
    world.reset(kernel.sample_object("cylinder", np.random.default_rng(2)), 0.0)
    world.place(["T", "1"])
    position = world.read("T").position
    np.testing.assert_allclose(position / 0.001, np.round(position / 0.001), atol=1e-9)
    assert abs(np.linalg.norm(world.read("T").normal) - 1.0) < 1e-9


def check_run(out: Path) -> dict:
    summary = json.loads((out / "summary.json").read_text())
    assert summary["experiment"] == "trajectory"
    assert summary["quality"]["metric"] == "balance"
    assert [s["event"] for s in summary["stages"]] == ["models_built", "policy_stable", "features_stable"]
    assert summary["figures"] and all((out / "figures" / f).is_file() for f in summary["figures"])
    assert summary["models"]["per_controller"].keys() == {"squeeze(T,1)", "squeeze(T,2)", "squeeze(1,2)",
                                                          "squeeze(T,1,2)"}
    assert json.loads((out / "models.json").read_text())["family"] == "kmeans_phase"
    assert '"orientation_histogram"' in (out / "visual_learner.json").read_text()
    for condition in ("native", "learned", "visual", "compound"):
        assert summary["evaluation"][condition]["n"] == summary["evaluation"]["native"]["n"] > 0
    return summary


def test_a_reduced_trajectory_runs_from_the_installed_distribution(installed, tmp_path):
    listed = cli(installed, "plugins", cwd=tmp_path, cache=tmp_path / "cache")
    assert "squeeze" in listed and "normal_balance" in listed
    runs = []
    for workers in ("1", "2"):
        out = tmp_path / f"run{workers}"
        cli(installed, "run", str(SCHEDULE), "--out", str(out), "--workers", workers, "--quiet", *REDUCED,
            cwd=tmp_path, cache=tmp_path / f"cache{workers}")
        summary = check_run(out)
        summary.pop("timing")
        runs.append(summary)
    assert runs[0] == runs[1]  # same seed, same results, whatever the workers


@pytest.mark.slow
def test_the_full_example_schedule(installed, tmp_path):
    out = tmp_path / "full"
    cli(installed, "run", str(SCHEDULE), "--out", str(out), "--workers", "2", "--quiet", cwd=tmp_path,
        cache=tmp_path / "cache")
    summary = check_run(out)
    assert summary["evaluation"]["native"]["n"] == 200
    assert summary["evaluation"]["learned"]["mean_score"] > summary["evaluation"]["native"]["mean_score"]
