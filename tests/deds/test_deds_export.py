"""to_dot, to_gen/from_gen (checked against libFAUDES' own writer and reader), JSON."""

from __future__ import annotations

import json

import faudes
import numpy as np
import pytest

from controlbasis.deds import (
    Automaton,
    from_gen,
    from_json,
    language_equivalent,
    supremal_controllable,
    to_dot,
    to_gen,
    to_json,
)
from controlbasis.deds.export import is_faudes_symbol
from controlbasis.errors import SupervisorError


def sample() -> Automaton:
    # Event names unique to this module: faudes orders an alphabet by its global symbol
    # table, so fresh names keep faudes' order equal to our declaration order.
    a = Automaton("my plant")
    a.add_event("xgen_start", True)
    a.add_event("xgen_finish", False)
    a.add_event("xgen_a_rather_long_event_name", True)
    a.add_state("idle", initial=True, marked=True)
    for s in ["w<1>", "12", "(a,b)", "+C+", "x&y", "_x"] + [f"s{i}" for i in range(9)]:
        a.add_state(s, marked=s.startswith("s") and s[1:] in "02468")
    a.add_transition("idle", "xgen_start", "w<1>")
    a.add_transition("w<1>", "xgen_finish", "idle")
    a.add_transition("12", "xgen_a_rather_long_event_name", "(a,b)")
    a.add_transition("12", "xgen_start", "+C+")
    a.add_transition("idle", "xgen_a_rather_long_event_name", "x&y")
    return a


def faudes_copy(a: Automaton) -> faudes.System:
    g = faudes.System()
    g.Name(a.name)
    for event, controllable in a.events.items():
        (g.InsControllableEvent if controllable else g.InsUncontrollableEvent)(event)
    for s in a.states:
        g.InsState(str(s))
    g.SetInitState(str(a.initial))
    for s in a.marked:
        g.SetMarkedState(str(s))
    for src, event, dst in a.transitions():
        g.SetTransition(str(src), event, str(dst))
    return g


def test_to_gen_is_byte_identical_to_faudes_write(tmp_path):
    a = sample()
    path = tmp_path / "faudes.gen"
    faudes_copy(a).Write(str(path))
    assert to_gen(a) == path.read_text()


def test_faudes_reads_our_gen_and_we_read_faudes(tmp_path):
    a = sample()
    path = tmp_path / "ours.gen"
    path.write_text(to_gen(a))
    g = faudes.System(str(path))
    assert faudes.LanguageEquality(g, faudes_copy(a))
    states, events, controllable, delta, initial, marked = g.ToLists()
    assert states == [str(s) for s in a.states]
    assert set(controllable) == a.controllable and set(events) == set(a.events)
    assert sorted(delta) == sorted(a.transitions())
    back = from_gen(path.read_text(), str(path))
    assert language_equivalent(a, back) and back.name == "my plant"
    assert back.states == a.states and back.controllable == a.controllable


def test_from_gen_reads_anonymous_states_ranges_and_explicit_indices(tmp_path):
    g = faudes.Generator()
    g.Name("anonymous")
    for _ in range(12):
        g.InsState()
    g.InsState("named")
    g.DelState(5)  # leaves a gap: faudes writes <Consecutive> ranges and named#13
    g.InsEvent("xgen_e")
    g.SetInitState(1)
    g.SetTransition(1, g.EventIndex("xgen_e"), 2)
    g.SetTransition(g.StateIndex("named"), g.EventIndex("xgen_e"), 7)
    g.SetMarkedState(7)
    path = tmp_path / "anon.gen"
    g.Write(str(path))
    text = path.read_text()
    assert "<Consecutive>" in text and "named#13" in text
    a = from_gen(text)
    assert set(a.states) == (set(range(1, 13)) - {5}) | {"named"}
    assert a.initial == 1 and a.marked == {7}
    assert a.step(1, "xgen_e") == 2 and a.step("named", "xgen_e") == 7
    assert a.events == {"xgen_e": False}


def test_gen_round_trip_of_random_automata_through_faudes(models, tmp_path):
    for seed in range(30):
        rng = np.random.default_rng(50_000 + seed)
        events = {"xr_a": True, "xr_b": False, "xr_c": bool(seed % 2)}
        a = models.random_automaton(rng, int(rng.integers(1, 20)), events, 0.6, 0.4, "q")
        text = to_gen(a)
        b = from_gen(text)
        assert language_equivalent(a, b) and b.states == a.states and b.marked == a.marked
        path = tmp_path / f"r{seed}.gen"
        path.write_text(text)
        g = faudes.System(str(path))
        g.Write(str(path))  # faudes re-writes it: the same bytes
        assert path.read_text() == text


def test_gen_sanitises_state_names_but_not_event_names():
    a = Automaton("tuples")
    a.add_event("go", True)
    a.add_state(("a", "b"), initial=True, marked=True)
    a.add_transition(("a", "b"), "go", ("a b", 'c"#'))
    a.add_transition(("a b", 'c"#'), "go", "('a','b')")  # clashes with the sanitised first
    text = to_gen(a)
    b = from_gen(text)
    assert all(is_faudes_symbol(s) for s in b.states) and len(set(b.states)) == 3
    assert language_equivalent(a, b)
    bad = Automaton()
    bad.add_event("has space", True)
    with pytest.raises(SupervisorError, match="not libFAUDES symbols"):
        to_gen(bad)


GEN_OK = """<Generator name="tiny">
% a comment
<Alphabet> a +C+ b </Alphabet>
<States> x y </States>
<TransRel> x a y  y b x </TransRel>
<InitStates> x </InitStates>
<MarkedStates> x </MarkedStates>
</Generator>
"""


def test_from_gen_handwritten_and_errors():
    a = from_gen(GEN_OK)
    assert a.name == "tiny" and a.controllable == {"a"} and a.step("y", "b") == "x"
    assert to_json(from_gen(to_gen(a))) == to_json(a)
    broken = {
        "nondeterministic": GEN_OK.replace("y b x", "y b x  x a x"),
        "unknown state 'z'": GEN_OK.replace("y b x", "y b z"),
        "unknown event 'c'": GEN_OK.replace("y b x", "y c x"),
        "more than one initial state": GEN_OK.replace("<InitStates> x", "<InitStates> x y"),
        "missing section <TransRel>": GEN_OK.replace("<TransRel> x a y  y b x </TransRel>", ""),
        "unterminated quoted string": GEN_OK.replace("<States> x y", '<States> x "y'),
        "expected </States>": GEN_OK.replace("</States>", "</Stats>"),
        "must come before": GEN_OK.replace("<InitStates> x </InitStates>\n", "") + "",
        "expected <Generator>": "<Automaton> </Automaton>",
        "missing </Alphabet>": "<Generator> <Alphabet> a",
    }
    broken["must come before"] = GEN_OK.replace(
        "<InitStates> x </InitStates>\n<MarkedStates> x </MarkedStates>",
        "<MarkedStates> x </MarkedStates>\n<InitStates> x </InitStates>",
    )
    for message, text in broken.items():
        with pytest.raises(SupervisorError, match=message):
            from_gen(text, "tiny.gen")
    with pytest.raises(SupervisorError, match=r"tiny.gen, line 5"):
        from_gen(broken["unknown state 'z'"], "tiny.gen")


def test_to_dot_marks_and_dashes():
    a = sample()
    dot = to_dot(a)
    assert dot.startswith('digraph "my plant" {') and dot.rstrip().endswith("}")
    assert '"__initial__" -> "idle";' in dot
    assert '"idle" [shape=doublecircle];' in dot and '"w<1>" [shape=circle];' in dot
    assert '"w<1>" -> "idle" [label="xgen_finish", style=dashed];' in dot
    assert '"idle" -> "w<1>" [label="xgen_start"];' in dot
    quoted = Automaton()
    quoted.add_state('say "hi"', initial=True)
    assert '"say \\"hi\\""' in to_dot(quoted)
    clash = Automaton()
    clash.add_state(1)
    clash.add_state("1")
    with pytest.raises(SupervisorError, match="relabel"):
        to_dot(clash)


def test_json_round_trip(models):
    plant, spec = models.cat_and_mouse()
    sup = supremal_controllable(plant, spec)
    data = to_json(sup)
    text = json.dumps(data)
    back = from_json(text)
    assert to_json(back) == data
    assert language_equivalent(back, sup.relabel(str))
    assert data["initial"] == str(sup.initial) and len(data["transitions"]) == 9
    assert {e["name"] for e in data["events"] if not e["controllable"]} == {"c7"}
    empty = to_json(Automaton("e"))
    assert from_json(empty).is_empty()


def test_from_json_errors_name_the_key():
    good = to_json(from_gen(GEN_OK))
    cases = {
        "transitionz: unknown key \\(did you mean 'transitions'\\?\\)": {**good, "transitionz": []},
        "states: missing": {k: v for k, v in good.items() if k != "states"},
        r"transitions\[0\]\[2\]: unknown state 'q'": {**good, "transitions": [["x", "a", "q"]]},
        r"transitions\[1\]: .*nondeterministic": {
            **good,
            "transitions": [["x", "a", "y"], ["x", "a", "x"]],
        },
        r"events\[0\]: expected": {**good, "events": [{"name": "a"}]},
        "initial: unknown state": {**good, "initial": "nope"},
        r"marked\[0\]: unknown state": {**good, "marked": ["nope"]},
        r"states\[1\]: duplicate": {**good, "states": ["x", "x"]},
        r"transitions\[0\]\[0\]: expected a state name \(a string\), got \['x'\]": {
            **good, "transitions": [[["x"], "a", "y"]]},
        r"transitions\[0\]\[1\]: expected an event name, got \['a'\]": {**good, "transitions": [["x", ["a"], "y"]]},
        r"initial: expected a state name": {**good, "initial": ["x"]},
        r"marked\[0\]: expected a state name": {**good, "marked": [0]},
    }
    for message, data in cases.items():
        with pytest.raises(SupervisorError, match=message):
            from_json(data, "sup.json")
    with pytest.raises(SupervisorError, match="not JSON"):
        from_json("{oops")
