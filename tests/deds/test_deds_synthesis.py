"""supremal_controllable, is_controllable, is_nonblocking; two textbook examples."""

from __future__ import annotations

import pytest

from controlbasis.deds import (
    Automaton,
    is_controllable,
    is_nonblocking,
    language_equivalent,
    minimise,
    product,
    supremal_controllable,
)
from controlbasis.errors import SupervisorError


def test_uncontrollable_escape_prunes_back_to_the_controllable_decision():
    # plant: 0 -c-> 1 -u-> 2 (bad per spec), 0 -d-> 3; everything marked.
    plant = Automaton("P")
    plant.add_event("c", True)
    plant.add_event("d", True)
    plant.add_event("u", False)
    for s in range(4):
        plant.add_state(s, marked=True)
    plant.set_initial(0)
    plant.add_transition(0, "c", 1)
    plant.add_transition(1, "u", 2)
    plant.add_transition(0, "d", 3)
    spec = plant.restrict({0, 1, 3})  # state 2 forbidden
    sup = supremal_controllable(plant, spec)
    assert {s[0] for s in sup.states} == {0, 3}  # 1 must go: u cannot be stopped
    assert sup.events_at(sup.initial) == {"d"}
    assert is_controllable(plant, sup) and is_nonblocking(sup)
    assert not is_controllable(plant, spec)


def test_blocking_is_removed_and_iterates_with_controllability():
    # 0 -c-> 1 -u-> 2, state 2 is a deadlock (unmarked): 1 blocks through u, so c goes.
    plant = Automaton("P")
    plant.add_event("c", True)
    plant.add_event("u", False)
    plant.add_event("e", True)
    plant.add_state(0, initial=True, marked=True)
    plant.add_transition(0, "c", 1)
    plant.add_transition(1, "u", 2)
    plant.add_transition(1, "e", 0)
    spec = plant.copy("all")
    sup = supremal_controllable(plant, spec)
    assert len(sup) == 1 and sup.num_transitions == 0 and sup.marked == {sup.initial}
    assert not is_nonblocking(plant)


def test_empty_results():
    plant = Automaton("P")
    plant.add_event("u", False)
    plant.add_state(0, initial=True, marked=True)
    plant.add_transition(0, "u", 1)
    spec = Automaton("S")  # forbids the uncontrollable u from the start
    spec.add_event("u", False)
    spec.add_state(0, initial=True, marked=True)
    sup = supremal_controllable(plant, spec)
    assert sup.is_empty() and len(sup) == 0 and set(sup.events) == {"u"}
    assert supremal_controllable(plant, Automaton("nothing")).is_empty()
    assert is_nonblocking(sup) and is_controllable(plant, sup)


def test_spec_is_lifted_by_self_loops_of_missing_plant_events():
    plant = product(line_machine("a"), line_machine("b"))
    spec = Automaton("only-a-once")
    spec.add_event("a", True)
    spec.add_state(0, initial=True, marked=True)
    spec.add_transition(0, "a", 1)
    spec.set_marked(1)
    sup = supremal_controllable(plant, spec)
    lifted = spec.copy()
    lifted.add_event("b", True)
    for s in lifted.states:
        lifted.add_transition(s, "b", s)
    assert language_equivalent(sup, supremal_controllable(plant, lifted))
    assert sup.step(sup.initial, "b") is not None


def line_machine(event: str) -> Automaton:
    m = Automaton(event)
    m.add_event(event, True)
    m.add_state(0, initial=True, marked=True)
    m.add_transition(0, event, 0)
    return m


def test_spec_events_outside_the_plant_are_rejected():
    plant = line_machine("a")
    spec = line_machine("z")
    with pytest.raises(SupervisorError, match="'z'.*subset of the plant"):
        supremal_controllable(plant, spec)
    mismatch = Automaton("S")
    mismatch.add_event("a", False)
    mismatch.add_state(0, initial=True, marked=True)
    with pytest.raises(SupervisorError, match="controllable"):
        supremal_controllable(plant, mismatch)


def test_two_machines_with_a_buffer_of_one(models):
    """Wonham's small factory: the supervisor stops start1 while the buffer is full."""
    plant, spec = models.chain(2)
    sup = supremal_controllable(plant, spec)
    assert (len(sup), sup.num_transitions) == (6, 8)
    assert is_controllable(plant, sup) and is_nonblocking(sup)
    for (machines, buffered), out in ((s, sup.events_at(s)) for s in sup.states):
        m1, m2 = machines
        if buffered == 1:  # full: M1 must not start (its finish would overflow)
            assert "start1" not in out
        else:  # empty: M2 cannot start (underflow)
            assert "start2" not in out
        if m1 == "W":
            assert buffered == 0  # M1 works only when its output has room
    # the known supervisor, by hand: (M1, M2, buffer)
    known = Automaton("known")
    for e, c in plant.events.items():
        known.add_event(e, c)
    known.add_state("II0", initial=True, marked=True)
    for src, e, dst in [
        ("II0", "start1", "WI0"), ("WI0", "finish1", "II1"), ("II1", "start2", "IW0"),
        ("IW0", "finish2", "II0"), ("IW0", "start1", "WW0"), ("WW0", "finish2", "WI0"),
        ("WW0", "finish1", "IW1"), ("IW1", "finish2", "II1"),
    ]:  # fmt: skip
        known.add_transition(src, e, dst)
    assert language_equivalent(sup, known)


def test_cat_and_mouse(models):
    """Ramadge & Wonham (1987): the supremal supervisor keeps 6 states and 9 transitions."""
    plant, spec = models.cat_and_mouse()
    assert len(plant) == 25
    sup = supremal_controllable(plant, spec)
    rooms = {s[0] for s in sup.states}  # (plant state, spec state) -> plant state
    assert rooms == {(2, 4), (0, 4), (1, 4), (3, 4), (2, 3), (2, 0)}
    moves = sorted((x[0], e, y[0]) for x, e, y in sup.transitions())
    assert moves == sorted([
        ((2, 4), "c3", (0, 4)), ((2, 4), "m5", (2, 3)),
        ((0, 4), "c1", (1, 4)), ((0, 4), "c4", (3, 4)),
        ((1, 4), "c2", (2, 4)), ((1, 4), "c7", (3, 4)),
        ((3, 4), "c7", (1, 4)),
        ((2, 3), "m6", (2, 0)),
        ((2, 0), "m4", (2, 4)),
    ])  # fmt: skip
    assert sup.marked == {((2, 4), (2, 4))}
    assert is_controllable(plant, sup) and is_nonblocking(sup)
    assert len(minimise(sup)) == 6
    # the uncontrollable c7 stays enabled wherever the cat can take it
    for x in sup.states:
        if plant.step(x[0], "c7") is not None:
            assert "c7" in sup.events_at(x)


def test_supervisor_is_supremal_against_more_permissive_candidates(models):
    """Putting back any pruned transition (with its whole future) breaks controllability
    or nonblocking, as it must if the result is the supremal one."""
    plant, spec = models.cat_and_mouse()
    sup = supremal_controllable(plant, spec)
    closed = product(plant, spec)
    kept = set(sup.transitions())
    tried = 0
    for src, event, dst in closed.transitions():
        if src in sup and (src, event, dst) not in kept:
            future = closed.copy()
            future.set_initial(dst)
            grown = closed.restrict(set(sup.states) | future.accessible_states())
            assert not (is_controllable(plant, grown) and is_nonblocking(grown))
            tried += 1
    assert tried > 0


def test_is_controllable_lifts_events_the_supervisor_does_not_know(models):
    """An uncontrollable plant event outside the supervisor's alphabet is never disabled by
    it; one inside it that the supervisor omits is."""
    plant = product(models.machine(1), models.machine(2))
    only_m1 = Automaton("M1 runs once")
    only_m1.add_event("start1", True)
    only_m1.add_event("finish1", False)
    only_m1.add_state(0, initial=True, marked=True)
    only_m1.add_transition(0, "start1", 1)
    only_m1.add_transition(1, "finish1", 2)
    only_m1.set_marked(2)
    assert is_controllable(plant, only_m1)  # finish2 is not its business
    cut = only_m1.copy("M1 never finishes")
    cut.add_event("finish2", False)  # now it knows finish2 and never allows it
    assert not is_controllable(plant, cut)
