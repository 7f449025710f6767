"""docs/embedding_the_kernel.md: its robot, schedule and program run as written, gate, resume."""

from __future__ import annotations

import ast
import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

GUIDE = Path(__file__).parents[2] / "docs" / "embedding_the_kernel.md"


def _blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", GUIDE.read_text(), flags=re.S)


@pytest.fixture
def guide(tmp_path):
    """The page's robot folder, schedule and program, written to *tmp_path*."""
    (robot, schedule), (program,) = _blocks("toml"), _blocks("python")
    (tmp_path / "myhand").mkdir()
    (tmp_path / "myhand" / "robot.toml").write_text(robot)
    (tmp_path / "grasping.toml").write_text(schedule)
    (tmp_path / "grasp_loop.py").write_text(program)
    return tmp_path


def _module(folder: Path):
    spec = importlib.util.spec_from_file_location(f"grasp_loop_{id(folder)}", folder / "grasp_loop.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_program_runs_as_written_and_prints_what_the_page_shows(guide):
    code = ("import runpy, sys; sys.argv = ['grasp_loop.py', 'grasping.toml', 'out']; "
            "runpy.run_path('grasp_loop.py', run_name='__main__'); "
            "print(sorted(m for m in ('dartpy', 'cv2', 'casadi') if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], cwd=guide, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    printed, loaded = result.stdout.strip().splitlines()
    assert loaded == "[]"  # the kernel and the grasp plugins without the simulator, vision or CasADi
    summary = ast.literal_eval(printed)
    shown = ast.literal_eval(re.search(r"```\n(\{.*?\})\n```", GUIDE.read_text(), flags=re.S)[1])
    assert summary["stage"] == shown["stage"] == "three_fingers"
    for key in ("first_50", "last_50"):
        assert summary[key] == shown[key]
    assert summary["start_values"] == shown["start_values"]
    assert set(summary["start_values"]) == {"grasp(T,1)", "grasp(T,2)", "grasp(1,2)", "grasp(T,1,2)"}
    assert summary["last_50"] > 0.8
    assert (guide / "out" / "qtable.json").is_file()


def _actions(out: Path) -> set[str]:
    visits = json.loads((out / "qtable.json").read_text())["learner"]["visits"]
    return {json.loads(action) for row in visits.values() for action in row}


def test_the_first_stage_never_runs_the_three_fingered_controller(guide):
    module = _module(guide)
    first_stage = (guide / "grasping.toml").read_text().replace("training = 300", "training = 100")
    (guide / "first.toml").write_text(first_stage)
    assert module.main(str(guide / "first.toml"), str(guide / "first"))["stage"] == "two_fingers"
    assert _actions(guide / "first") == {"grasp(T,1)", "grasp(T,2)", "grasp(1,2)", "stop"}
    module.main(str(guide / "grasping.toml"), str(guide / "both"))
    assert "grasp(T,1,2)" in _actions(guide / "both")


def test_a_killed_run_continues_from_its_checkpoint(guide, monkeypatch):
    module = _module(guide)
    schedule = str(guide / "grasping.toml")
    expected = module.main(schedule, str(guide / "whole"))
    trial = module.trial

    def killed_at_130(kernel, session, learner, hand, rng, number, budget):
        if number == 130:
            raise KeyboardInterrupt
        return trial(kernel, session, learner, hand, rng, number, budget)

    monkeypatch.setattr(module, "trial", killed_at_130)
    with pytest.raises(KeyboardInterrupt):
        module.main(schedule, str(guide / "killed"))
    assert len(json.loads((guide / "killed" / "qtable.json").read_text())["scores"]) == 100
    monkeypatch.setattr(module, "trial", trial)
    assert module.main(schedule, str(guide / "killed")) == expected
    assert module.main(schedule, str(guide / "killed")) == expected  # a finished run reports the same again
    (guide / "seed5.toml").write_text((guide / "grasping.toml").read_text().replace("\n", "\nseed = 5\n", 1))
    with pytest.raises(SystemExit, match=r"qtable.json: holds another run than \['myhand_grasping', 5\]"):
        module.main(str(guide / "seed5.toml"), str(guide / "killed"))  # another run's checkpoint is not its own
    assert (guide / "killed" / "qtable.json").read_bytes() == (guide / "whole" / "qtable.json").read_bytes()


def _greedy_mean(module, schedule_file: Path, out: Path, controller: str | None = None, objects: int = 200) -> float:
    """Mean score on fresh objects of the learned greedy policy (or of *controller* alone)."""
    from controlbasis import Kernel, load_schedule
    from controlbasis.learning.qlearning import QLearner
    from controlbasis.control import Status

    schedule = load_schedule(schedule_file)
    kernel = Kernel.for_schedule(schedule)
    session = kernel.session(schedule)
    session.end_stage()
    learner = QLearner.from_json(json.loads((out / "qtable.json").read_text())["learner"])
    hand, scores = module.EllipseHand(np.random.default_rng(100)), []
    for _ in range(objects):
        session.reset_trial()
        hand.new_object()
        state, labels, probes = ("start",), (), 0
        while probes < schedule.trials.timeout_probes:
            actions = session.enabled_controllers() + (["stop"] if labels else [])
            if controller:  # that controller once, then stop
                action = "stop" if labels else controller
            else:
                action = learner.greedy(state, actions)
            if action == "stop":
                break
            session.activate(action)
            labels = session.basis[action].labels
            hand.engage(labels)
            pi = kernel.controller(session.basis[action])
            pi.begin()
            while pi.status is Status.RUNNING and probes < schedule.trials.timeout_probes:
                pi.step(hand)
                probes += 1
            (session.converged if pi.status is Status.CONVERGED else session.failed)(action)
            state = (action, pi.status.value)
        scores.append(hand.score(labels))
    return float(np.mean(scores))


def test_what_the_page_says_the_run_shows(guide):
    module = _module(guide)
    schedule, optimistic = guide / "grasping.toml", guide / "optimistic.toml"
    optimistic.write_text(schedule.read_text().replace("alpha = 0.05\n", "alpha = 0.05\ninitial_q = 1.0\n"))
    module.main(str(schedule), str(guide / "plain"))
    module.main(str(optimistic), str(guide / "optimistic"))
    assert round(_greedy_mean(module, schedule, guide / "plain"), 2) == 0.95
    assert round(_greedy_mean(module, schedule, guide / "plain", "grasp(T,2)"), 2) == 0.95
    assert round(_greedy_mean(module, schedule, guide / "plain", "grasp(T,1,2)"), 2) == 0.99
    assert round(_greedy_mean(module, optimistic, guide / "optimistic"), 2) == 0.74
