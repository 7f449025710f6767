"""The native baseline experiment, reduced: fields, figures, determinism, the beta study."""

import json

import pydantic
import pytest
from experiment_runs import kill_when_then_resume, run, without_timing
from processes import interruptible

from controlbasis_plugins.experiments.common import ControlModel
from controlbasis_plugins.grasp.controller import ControllerParams

FIELDS = {"n", "frac_above_0_7", "mean_score", "std_score", "median_probes"}


def test_native_summary_and_figures(reduce, tmp_path):
    summary = run(reduce("native", evaluation=9), tmp_path / "a")
    native = summary["evaluation"]["native"]
    assert set(native) == FIELDS and native["n"] == 9
    assert 0.0 <= native["frac_above_0_7"] <= 1.0
    assert sum(v["native"]["n"] for v in summary["per_object"].values()) == 9
    assert set(summary["per_controller"]) == {"grasp(T,1)", "grasp(T,2)", "grasp(1,2)", "grasp(T,1,2)"}
    for table in summary["per_controller"].values():
        assert {"cylinder", "rectangular_prism", "triangular_prism"} <= set(table)
    assert set(summary["beta_study"]) == {"0.0", "0.5", "0.75"}
    # A looser load-sharing floor never makes a grasp worse.
    for controller in summary["per_controller"]:
        for family, loose in summary["beta_study"]["0.0"]["per_controller"][controller].items():
            tight = summary["beta_study"]["0.75"]["per_controller"][controller][family]
            assert loose is None or loose >= tight
    assert summary["quality"] == {"metric": "mu0", "beta": 0.75} and summary["seed"] == 0
    for name in ("native_histogram.png", "phase_portraits_triangle.png"):
        assert (tmp_path / "a" / "figures" / name).read_bytes()[:4] == b"\x89PNG"


def test_same_seed_same_summary_and_workers_do_not_matter(reduce, tmp_path):
    path = reduce("native", evaluation=6)
    first = run(path, tmp_path / "a")
    second = run(path, tmp_path / "b", workers=2)
    assert json.dumps(without_timing(first), sort_keys=True) == json.dumps(without_timing(second), sort_keys=True)
    other = run(path, tmp_path / "c", seed=1)
    assert without_timing(other) != without_timing(first)


def test_a_run_killed_mid_phase_resumes_its_finished_trials_to_the_uninterrupted_result(reduce, tmp_path):
    path = reduce("native", evaluation=60)
    reference = run(path, tmp_path / "reference")
    saved = tmp_path / "killed" / "checkpoints" / "native_trials"

    def ten_trials_saved(out):
        return saved.is_dir() and len([p for p in saved.glob("*.json") if p.stem.isdigit()]) >= 10

    def a_saved_trial(out):
        return min((p for p in saved.glob("*.json") if p.stem.isdigit()), key=lambda p: int(p.stem))

    resumed = kill_when_then_resume(path, tmp_path / "killed", ten_trials_saved, reads=a_saved_trial)
    assert json.dumps(without_timing(resumed), sort_keys=True) == json.dumps(without_timing(reference), sort_keys=True)
    assert not (tmp_path / "killed" / "checkpoints").exists()  # removed with the summary written


def test_ctrl_c_ends_a_run_with_how_to_continue_it(reduce, tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    code = "import sys; from controlbasis.cli import main; sys.exit(main(sys.argv[1:]))"
    process = subprocess.Popen([sys.executable, "-c", code, "run", str(reduce("native", evaluation=200)),
                                "--out", str(out), "--quiet"], stderr=subprocess.PIPE, text=True,
                               preexec_fn=interruptible)
    saved = out / "checkpoints" / "native_trials"
    deadline = time.time() + 60
    while time.time() < deadline and not (saved.is_dir() and len(list(saved.glob("*.json"))) > 3):
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130
    assert err.strip() == ("controlbasis: interrupted; the same command with --resume continues "
                           "from the trials that finished")


def test_the_control_table_reaches_the_grasp_controllers():
    assert ControlModel().params() == ControllerParams()
    assert ControlModel.model_validate({"planar": False, "settle": 3}).params() == ControllerParams(planar=False, settle=3)
    with pytest.raises(pydantic.ValidationError, match="grow"):
        ControlModel.model_validate({"grow": 2.0})  # not a schedule knob
