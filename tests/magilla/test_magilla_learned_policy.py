"""Magilla's reach-and-grasp with a learned Barrett policy (the policy of a haptic run)."""

from pathlib import Path

from experiment_runs import reduced, run


def test_reach_then_the_learned_policy_grasps(tmp_path, monkeypatch):
    haptic = reduced("haptic_grasp_barrett", tmp_path, model_epochs=2, training=20, evaluation=2)
    run(haptic, tmp_path / "barrett")
    path = reduced("magilla_reach_grasp", tmp_path, evaluation=3)
    path.write_text(path.read_text().replace("[parameters]\n", f"[parameters]\npolicy_run = {str(tmp_path / 'barrett')!r}\n", 1))
    summary = run(path, tmp_path / "magilla")
    assert summary["grasp_policy"] == "learned policy of barrett" and summary["grasp_controller"] is None
    assert summary["grasp"]["n"] == 3
    reached = [trial for trial in summary["trials_detail"] if trial["reach_status"] == "converged"]
    assert reached, "no reach converged: the learned policy was never asked to grasp"
    for trial in reached:
        assert trial["grasp_status"] == "policy" and trial["controllers"]
        assert all(c.startswith("grasp(") for c in trial["controllers"])
    assert Path(tmp_path / "magilla" / "figures" / "magilla_end.png").exists()
