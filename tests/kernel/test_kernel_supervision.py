"""The rule vocabulary, checked through the supervised session of a three-finger toy hand."""

import pytest

from controlbasis.errors import SupervisorError
from controlbasis.kernel import Kernel
from controlbasis.schedule import Schedule
from controlbasis.supervision import RESET, release_event


@pytest.fixture
def hand(robots_data, tmp_path):
    text = (robots_data / "fourfinger" / "robot.toml").read_text()
    head, _, _ = text.partition('[[effectors]]\nname = "finger_D"')
    sensors = text[text.index("[[sensors]]"):]
    sensors = sensors[: sensors.index('[[sensors]]\nname = "touch_D"')]
    (tmp_path / "robot.toml").write_text(head + sensors)
    return str(tmp_path / "robot.toml")


def session(hand, rules, stages=None):
    schedule = Schedule.model_validate(
        {"name": "rules", "robot": hand, "rules": rules, "stages": stages or [{"name": "all"}]}
    )
    return Kernel(["toy_plugin"], builtins=(), entry_points=False).session(schedule)


def test_without_rules_controllers_may_run_together(hand):
    """Without rules a second controller may start while the first still runs."""
    run = session(hand, [])
    run.activate("squeeze(A,B)")
    # Nothing forbids a second controller: the session switches (stop + start) ...
    assert "squeeze(A,C)" in run.enabled_controllers()
    # ... and the supervisor also lets it start beside the running one, without a stop.
    assert "start:squeeze(A,C)" in run.executor.enabled()
    run.executor.observe("start:squeeze(A,C)")
    assert "start:squeeze(B,C)" in run.executor.enabled()  # even a third


def test_max_running_and_switching_stop_first(hand):
    """max_running 1: no second start while one runs; the session switches by stopping first."""
    run = session(hand, [{"kind": "max_running", "count": 1}])
    run.activate("squeeze(A,B)")
    assert not any(e.startswith("start:") for e in run.executor.enabled())  # only a stop may come first
    run.activate("squeeze(A,B,C)")
    assert run.log[-2:] == ["stop:squeeze(A,B)", "start:squeeze(A,B,C)"]


def test_max_running_two_allows_a_pair_but_not_a_third(hand):
    """max_running 2: a second controller starts beside the first, a third does not."""
    run = session(hand, [{"kind": "max_running", "count": 2}])
    run.executor.observe("start:squeeze(A,B)")
    assert "start:squeeze(A,C)" in run.executor.enabled()
    run.executor.observe("start:squeeze(A,C)")
    assert not any(e.startswith("start:") for e in run.executor.enabled())
    run.executor.observe("stop:squeeze(A,B)")
    assert "start:squeeze(B,C)" in run.executor.enabled()


def test_a_converged_controller_starts_again(hand):
    """A controller that converged may be started again without a stop (its plant's
    converged -start-> running), under max_running 1 too."""
    run = session(hand, [{"kind": "max_running", "count": 1}])
    run.activate("squeeze(A,B)")
    run.converged("squeeze(A,B)")
    assert run.activate("squeeze(A,B)") == []
    assert run.log == ["start:squeeze(A,B)", "converged:squeeze(A,B)", "start:squeeze(A,B)"]


def test_min_engaged_for_release(hand):
    run = session(hand, [{"kind": "min_engaged_for_release", "count": 3}])
    run.activate("squeeze(A,B)")
    # Two engaged: switching to (A,C) engages C first, then three are engaged and B may go.
    assert run.activate("squeeze(A,C)") == ["finger_B"]
    with pytest.raises(SupervisorError):
        run.release("finger_A")  # only A and C are engaged now
    assert release_event("finger_A") not in run.executor.enabled()


def test_forbid_together_disables_the_forbidden_combination(hand):
    run = session(hand, [{"kind": "forbid_together", "controllers": ["squeeze(A,B)", "squeeze(B,C)"]}])
    run.synthesis.supervisor  # synthesised
    run.executor.observe("start:squeeze(A,B)")
    assert "start:squeeze(B,C)" not in run.executor.enabled()
    assert "start:squeeze(A,C)" in run.executor.enabled()


def test_precedes_orders_controllers_and_reset_restarts_the_order(hand):
    run = session(hand, [{"kind": "precedes", "first": "squeeze(A,B)", "then": ["squeeze(A,B,C)"]},
                         {"kind": "max_running", "count": 1}])
    assert "squeeze(A,B,C)" not in run.enabled_controllers()
    run.activate("squeeze(A,B)")
    assert "squeeze(A,B,C)" not in run.enabled_controllers()  # not converged yet
    run.converged("squeeze(A,B)")
    assert "squeeze(A,B,C)" in run.enabled_controllers()
    run.reset_trial()
    assert run.log[-1] == RESET
    assert "squeeze(A,B,C)" not in run.enabled_controllers()


def test_exclusive_effectors(hand):
    run = session(hand, [{"kind": "exclusive_effectors"}])
    run.executor.observe("start:squeeze(A,B)")
    enabled = run.executor.enabled()
    assert "start:squeeze(A,C)" not in enabled and "start:squeeze(B,C)" not in enabled
    run.executor.observe("converged:squeeze(A,B)")
    assert "start:squeeze(A,C)" in run.executor.enabled()
    # Converged, (A,B) holds A no longer: (A,C) takes it, and (A,B) may still be stopped.
    run.executor.observe("start:squeeze(A,C)")
    assert "stop:squeeze(A,B)" in run.executor.enabled()
    assert "start:squeeze(A,B)" not in run.executor.enabled()  # but not restarted while (A,C) holds A
