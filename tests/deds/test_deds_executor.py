"""SupervisorExecutor: enabled events, observation, errors, speed."""

from __future__ import annotations

import time

import numpy as np
import pytest

from controlbasis.deds import Automaton, SupervisorExecutor, product, supremal_controllable
from controlbasis.errors import SupervisorError


@pytest.fixture
def factory(models):
    plant, spec = models.chain(2)
    return plant, supremal_controllable(plant, spec)


def test_enabled_events_follow_the_buffer(factory):
    plant, sup = factory
    run = SupervisorExecutor(sup, plant)
    assert run.enabled() == {"start1"} and run.enabled_controllable() == {"start1"}
    assert run.is_marked()
    run.observe("start1")
    assert run.enabled() == {"finish1"} and run.enabled_controllable() == frozenset()
    assert not run.is_marked()
    run.observe("finish1")  # buffer full: start1 is disabled, start2 allowed
    assert run.enabled() == {"start2"}
    run.observe("start2")
    assert run.enabled() == {"start1", "finish2"}
    assert run.plant_state == ("I", "W")
    assert run.state == (run.supervisor_state, run.plant_state)
    run.reset()
    assert run.enabled() == {"start1"} and run.is_marked()


def test_observe_rejections_say_why(factory):
    plant, sup = factory
    run = SupervisorExecutor(sup, plant)
    disabled = r"disabled by the supervisor in state .*enabled events: 'start1'"
    with pytest.raises(SupervisorError, match=disabled):
        run.observe("start2")  # the plant could, the supervisor (empty buffer) forbids
    with pytest.raises(SupervisorError, match=r"cannot produce event 'finish1' now"):
        run.observe("finish1")
    typo = r"unknown event 'strat1' \(did you mean 'start1'\?\)"
    with pytest.raises(SupervisorError, match=typo):
        run.observe("strat1")
    assert run.enabled() == {"start1"}  # a rejected event does not move the executor


def test_uncontrollable_event_the_supervisor_cannot_follow(factory):
    plant, _ = factory
    # a hand-made, non-controllable "supervisor": it forbids finish1 after start1
    bad = Automaton("bad")
    for e, c in plant.events.items():
        bad.add_event(e, c)
    bad.add_state(0, initial=True, marked=True)
    bad.add_transition(0, "start1", 1)
    run = SupervisorExecutor(bad, plant)
    run.observe("start1")
    assert "finish1" in run.enabled()  # the plant produces it regardless
    with pytest.raises(SupervisorError, match="not controllable.*'finish1'"):
        run.observe("finish1")


def test_events_outside_the_supervisor_alphabet_are_free(models):
    plant = product(models.machine(1), models.machine(2))
    only_m1 = Automaton("only M1 once")
    only_m1.add_event("start1", True)
    only_m1.add_state(0, initial=True, marked=True)
    only_m1.add_transition(0, "start1", 1)
    only_m1.set_marked(1)
    run = SupervisorExecutor(only_m1, plant)
    assert run.enabled() == {"start1", "start2"}
    run.observe("start1")
    assert not run.is_marked()  # the supervisor's state 1 is marked, the working plant's is not
    run.observe("finish1")
    assert run.enabled() == {"start2"} and run.is_marked()


def test_construction_errors(factory, models):
    plant, sup = factory
    with pytest.raises(SupervisorError, match="supervisor 'nothing' is empty"):
        SupervisorExecutor(Automaton("nothing"), plant)
    no_plant = Automaton("no plant")
    for e, c in plant.events.items():
        no_plant.add_event(e, c)
    with pytest.raises(SupervisorError, match="plant 'no plant' is empty"):
        SupervisorExecutor(sup, no_plant)
    with pytest.raises(SupervisorError, match="does not have"):
        SupervisorExecutor(sup, models.machine(1))
    flipped = Automaton("flipped")
    flipped.add_event("finish1", True)
    flipped.add_state(0, initial=True)
    with pytest.raises(SupervisorError, match="controllability"):
        SupervisorExecutor(flipped, plant)


def test_random_walks_on_the_cat_and_mouse_stay_safe(models):
    plant, spec = models.cat_and_mouse()
    sup = supremal_controllable(plant, spec)
    run = SupervisorExecutor(sup, plant)
    rng = np.random.default_rng(3)
    returned = 0
    for _ in range(2000):
        enabled = sorted(run.enabled())
        assert enabled, "the supervised maze never deadlocks"
        assert run.enabled() == sup.events_at(run.supervisor_state)
        run.observe(enabled[int(rng.integers(len(enabled)))])
        cat, mouse = run.plant_state
        assert cat != mouse
        returned += run.is_marked()
    assert returned > 50


def test_per_probe_cost_is_small(models):
    plant, spec = models.chain(6)
    sup = supremal_controllable(plant, spec)
    run = SupervisorExecutor(sup, plant)
    assert run.closed_loop_size == len(sup)
    rng = np.random.default_rng(0)
    choices = rng.random(50_000)
    started = time.perf_counter()
    for u in choices:
        enabled = tuple(run.enabled())
        run.observe(enabled[int(u * len(enabled))])
    per_step = (time.perf_counter() - started) / len(choices)
    print(f"\nexecutor: {per_step * 1e6:.2f} us per enabled()+observe(), {len(sup)} states")
    assert per_step < 50e-6
