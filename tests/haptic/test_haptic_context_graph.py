"""Context transition graphs and the phase-portrait figure."""

import numpy as np
import pytest

from controlbasis.errors import ModelError
from controlbasis_plugins.haptic.context_graph import (
    ContextGraph,
    draw_phase_portrait,
    model_letter,
    pattern_label,
)
from controlbasis_plugins.haptic.models import DynamicModel, phase_observations

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_labels_follow_the_paper_letters():
    assert [model_letter(i) for i in (0, 1, 25, 26, 27, 51, 52)] == [
        "A", "B", "Z", "AA", "AB", "AZ", "BA"]
    assert pattern_label(frozenset({2, 0})) == "A,C"
    assert pattern_label(frozenset()) == "{}"
    assert pattern_label("B,C") == "B,C"


def fig5_graph():
    graph = ContextGraph("T1")
    A, B, C, D = (frozenset({i}) for i in range(4))
    BC = frozenset({1, 2})
    graph.record([frozenset(), A, A, B, BC, BC, C])
    graph.record([A, B, BC, D])
    graph.record([B, BC, C, C])
    return graph


def test_record_counts_changes_not_repeats():
    graph = fig5_graph()
    assert graph.transitions() == {
        ("A", "B"): 2, ("B", "B,C"): 3, ("B,C", "C"): 2, ("B,C", "D"): 1}
    assert graph.count(frozenset({1}), "B,C") == 3
    assert graph.count("C", "A") == 0
    assert not any(a == b for a, b in graph.transitions())
    nodes = graph.graph.nodes
    assert (nodes["A"]["starts"], nodes["B"]["starts"], nodes["B"]["visits"]) == (2, 1, 3)
    assert "{}" not in nodes


def test_graphml_round_trip(tmp_path):
    graph = fig5_graph()
    graph.record(["C", "B,C"])  # a cycle
    path = tmp_path / "context_T1.graphml"
    graph.save_graphml(path)
    loaded = ContextGraph.load_graphml(path)
    assert loaded.controller == "T1"
    assert loaded.transitions() == graph.transitions()
    assert dict(loaded.graph.nodes(data=True)) == dict(graph.graph.nodes(data=True))
    assert [p.name for p in tmp_path.iterdir()] == ["context_T1.graphml"]  # no temp left


def test_malformed_graphml_raises_model_error(tmp_path):
    path = tmp_path / "bad.graphml"
    path.write_text("<graphml><graph edgedefault='directed'><node")
    with pytest.raises(ModelError, match="bad.graphml"):
        ContextGraph.load_graphml(path)
    graph = fig5_graph()
    graph.graph.edges["A", "B"]["count"] = 0
    graph.save_graphml(path)
    with pytest.raises(ModelError, match="positive integer count"):
        ContextGraph.load_graphml(path)
    graph = fig5_graph()
    graph.graph.nodes["B"]["visits"] = -1
    graph.save_graphml(path)
    with pytest.raises(ModelError, match=r"node 'B': need integer visits and starts"):
        ContextGraph.load_graphml(path)
    graph = fig5_graph()
    del graph.graph.graph["controller"]
    graph.save_graphml(path)
    with pytest.raises(ModelError, match="not a directed context graph with a 'controller' attribute"):
        ContextGraph.load_graphml(path)


def test_layout_puts_later_patterns_further_right():
    position = fig5_graph().layout()
    assert position["A"][0] < position["B"][0] < position["B,C"][0] < position["C"][0]
    assert position["C"][0] == position["D"][0] and position["C"] != position["D"]


def test_layout_of_one_big_cycle_is_a_circle():
    """Patterns that all reach each other have no order: they are laid out on a circle."""
    graph = ContextGraph("T1")
    graph.record(["A", "B", "C", "D", "E", "A"])
    position = graph.layout()
    assert sorted(position) == ["A", "B", "C", "D", "E"]
    np.testing.assert_allclose([np.hypot(*xy) for xy in position.values()], 2.0)
    assert len({tuple(np.round(xy, 9)) for xy in position.values()}) == 5


def test_draw_writes_a_png(tmp_path):
    path = tmp_path / "figures" / "context_T1.png"
    graph = fig5_graph()
    graph.record(["C", "B,C"])
    graph.draw(path)
    assert path.read_bytes()[:8] == PNG_MAGIC
    ContextGraph("T2").draw(tmp_path / "empty.png")  # no nodes yet: still a figure
    assert (tmp_path / "empty.png").read_bytes()[:8] == PNG_MAGIC


def test_phase_portrait_writes_a_png(tmp_path):
    models = [
        DynamicModel("T1", K=0.5, eps0=0.2, sigma2=1e-4, domain=(0.15, 1.6), n_points=20),
        DynamicModel("T1", K=0.1, eps0=0.6, sigma2=4e-4, domain=(0.55, 1.6), n_points=20),
        DynamicModel("T1", K=0.0, eps0=0.4, sigma2=1e-6, domain=(0.398, 0.402), n_points=1),
    ]
    eps = 1.5 * 0.7 ** np.arange(10) + 0.2
    trials = {"box 1": phase_observations(eps), "empty": np.empty((0, 2))}
    draw_phase_portrait(models, trials, tmp_path / "phase.png")
    draw_phase_portrait(models, [phase_observations(eps)], tmp_path / "phase_list.png")
    for name in ("phase.png", "phase_list.png"):
        assert (tmp_path / name).read_bytes()[:8] == PNG_MAGIC
