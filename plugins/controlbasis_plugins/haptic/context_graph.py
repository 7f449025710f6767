"""Context transition graphs (paper Fig. 5, right) and phase portraits (Figs. 4, 5 left).

A membership pattern ``q`` (a frozenset of model indices of one controller) is labelled by
the models' letters — index 0 is ``A``, 25 ``Z``, 26 ``AA`` — joined by commas: ``"B,C"``.
The graph of a controller has one node per pattern seen and one edge per observed change
of pattern, counted. Figures are drawn on matplotlib's Agg canvas without pyplot, so
drawing touches no global state.
"""

from __future__ import annotations

import io
import math

import os
import textwrap
from xml.etree.ElementTree import ParseError
from collections.abc import Callable, Iterable, Mapping, Sequence

import matplotlib
import networkx as nx
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from controlbasis.artifacts import write_bytes
from controlbasis.errors import ModelError

from .models import DynamicModel

Pattern = frozenset[int] | str

#: Label of the empty pattern (no observation explained yet); never a graph node.
EMPTY_LABEL = "{}"


def model_letter(index: int) -> str:
    """Spreadsheet-style letter of model ``index``: 0 -> A, 25 -> Z, 26 -> AA."""
    if index < 0:
        raise ValueError(f"model index must be >= 0, got {index}")
    letters = ""
    index += 1
    while index:
        index, rest = divmod(index - 1, 26)
        letters = chr(ord("A") + rest) + letters
    return letters


def pattern_label(pattern: Pattern) -> str:
    """``"A,C"`` for ``frozenset({0, 2})``; ``"{}"`` for the empty set; strings pass through."""
    if isinstance(pattern, str):
        return pattern
    return ",".join(model_letter(i) for i in sorted(pattern)) or EMPTY_LABEL


def _write_png(fig: Figure, path: str | os.PathLike) -> None:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    write_bytes(path, buffer.getvalue())


MAX_DRAWN_EDGES = 30
"""The most frequent transitions drawn in a figure (all are kept in the GraphML)."""


class ContextGraph:
    """The context transition graph of one controller, on a :class:`networkx.DiGraph`.

    Node attributes: ``visits`` (times a recorded sequence entered the pattern) and
    ``starts`` (times a sequence began there). Edge attribute: ``count``.
    """

    def __init__(self, controller: str) -> None:
        self.controller = controller
        self.graph = nx.DiGraph(controller=controller)

    def record(self, patterns: Iterable[Pattern]) -> None:
        """Add one trial's sequence of patterns.

        Empty patterns are skipped and repeats collapse, so only changes become edges.
        """
        previous: str | None = None
        for pattern in patterns:
            label = pattern_label(pattern)
            if label == EMPTY_LABEL or label == previous:
                continue
            if label not in self.graph:
                self.graph.add_node(label, visits=0, starts=0)
            self.graph.nodes[label]["visits"] += 1
            if previous is None:
                self.graph.nodes[label]["starts"] += 1
            else:
                if not self.graph.has_edge(previous, label):
                    self.graph.add_edge(previous, label, count=0)
                self.graph.edges[previous, label]["count"] += 1
            previous = label

    def count(self, source: Pattern, target: Pattern) -> int:
        """How often the pattern changed from ``source`` to ``target`` (0 if never)."""
        edge = self.graph.get_edge_data(pattern_label(source), pattern_label(target))
        return int(edge["count"]) if edge else 0

    def transitions(self) -> dict[tuple[str, str], int]:
        """Every observed change ``(source label, target label) -> count``."""
        return {(a, b): int(d["count"]) for a, b, d in self.graph.edges(data=True)}

    def save_graphml(self, path: str | os.PathLike) -> None:
        """Write the graph as GraphML, atomically."""
        buffer = io.BytesIO()
        nx.write_graphml(self.graph, buffer)
        write_bytes(path, buffer.getvalue())

    @classmethod
    def load_graphml(cls, path: str | os.PathLike) -> ContextGraph:
        """Read a graph written by :meth:`save_graphml`; a malformed file raises ModelError."""
        try:
            graph = nx.read_graphml(path)
        except (OSError, ValueError, KeyError, ParseError, nx.NetworkXError) as exc:
            raise ModelError(f"{path}: cannot read GraphML: {exc}") from None
        controller = graph.graph.get("controller")
        if not isinstance(graph, nx.DiGraph) or not isinstance(controller, str):
            raise ModelError(f"{path}: not a directed context graph with a 'controller' attribute")
        context = cls(controller)
        for label, data in graph.nodes(data=True):
            visits, starts = data.get("visits"), data.get("starts")
            if not all(isinstance(v, int) and v >= 0 for v in (visits, starts)):
                raise ModelError(f"{path}: node {label!r}: need integer visits and starts")
            context.graph.add_node(label, visits=visits, starts=starts)
        for a, b, data in graph.edges(data=True):
            count = data.get("count")
            if not isinstance(count, int) or count < 1:
                raise ModelError(f"{path}: edge {a!r} -> {b!r}: need a positive integer count")
            context.graph.add_edge(a, b, count=count)
        return context

    def layout(self) -> dict[str, tuple[float, float]]:
        """Node positions: columns by depth in the graph of strongly connected components
        (patterns reached later stand further right), rows spread within a column."""
        condensed = nx.condensation(self.graph)
        depth: dict[str, int] = {}
        for layer, components in enumerate(nx.topological_generations(condensed)):
            for component in components:
                for label in condensed.nodes[component]["members"]:
                    depth[label] = layer
        columns: dict[int, list[str]] = {}
        for label in sorted(depth):
            columns.setdefault(depth[label], []).append(label)
        if len(columns) < 3 and len(depth) > 4:
            # Mostly one strongly connected component: columns say nothing; use a circle.
            labels = sorted(depth, key=lambda x: (len(x), x))
            return {
                label: (2.0 * math.cos(2 * math.pi * i / len(labels)), 2.0 * math.sin(2 * math.pi * i / len(labels)))
                for i, label in enumerate(labels)
            }
        return {
            label: (float(layer), (len(labels) - 1) / 2.0 - row)
            for layer, labels in columns.items()
            for row, label in enumerate(labels)
        }

    def draw(self, path_png: str | os.PathLike, title: str | None = None) -> Figure:
        """Draw the graph to a PNG and return the figure: nodes labelled by pattern, edges
        by count (line width and number), a caption saying what nodes and edges are."""
        position = self.layout()
        xs = [x for x, _ in position.values()] or [0.0]
        ys = [y for _, y in position.values()] or [0.0]
        width = max(6.4, 1.6 * (max(xs) - min(xs) + 1))
        span = (max(ys) - min(ys) + 1.2) / (max(xs) - min(xs) + 1.2)
        height = min(5.4, max(3.6, 0.96 * width * span + 1.3))
        fig = Figure(figsize=(width, height))
        ax = fig.add_axes((0.02, 0.65 / height, 0.96, 1 - 1.1 / height))
        max_count = max((d["count"] for *_, d in self.graph.edges(data=True)), default=1)
        # A dense graph is unreadable: draw its most frequent transitions only.
        edges = sorted(self.graph.edges(data=True), key=lambda e: -e[2]["count"])[:MAX_DRAWN_EDGES]
        placed = list(position.values())
        for a, b, data in edges:
            bend = 0.2 if self.graph.has_edge(b, a) else 0.0
            ax.annotate(
                "",
                xy=position[b],
                xytext=position[a],
                arrowprops=dict(
                    arrowstyle="-|>",
                    lw=0.8 + 4.0 * data["count"] / max_count,
                    color="0.35",
                    shrinkA=16,
                    shrinkB=16,
                    connectionstyle=f"arc3,rad={bend}",
                ),
            )
            ax.text(*_label_spot(position[a], position[b], bend, placed), str(data["count"]), fontsize=6,
                    color="0.1", ha="center", va="center", zorder=5,
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85})
        for label, (x, y) in position.items():
            ax.text(
                x, y, label, ha="center", va="center", fontsize=9, zorder=6,
                bbox=dict(boxstyle="round,pad=0.4", fc="#dde8f5", ec="#3b6ea5"),
            )
        ax.set_xlim(min(xs) - 0.6, max(xs) + 0.6)
        ax.set_ylim(min(ys) - 0.6, max(ys) + 0.6)
        ax.set_aspect("equal")  # arc3 bends in display space: keep it the data's
        ax.set_axis_off()
        ax.set_title(title or f"context transitions of {self.controller}")
        shown = (f"; the {len(edges)} most frequent of {self.graph.number_of_edges()} are drawn"
                 if len(edges) < self.graph.number_of_edges() else "")
        caption = (f"Node: a membership pattern, the set of {self.controller}'s dynamic models compatible with "
                   f"the observations so far; its letters name {self.controller}'s models by their index "
                   f"(A = its first model in models.json). Arrow: an observed change of pattern, its width and "
                   f"number saying how often it happened{shown}.")
        fig.text(0.5, 0.08 / height, textwrap.fill(caption, int(width * 17)), ha="center", va="bottom", fontsize=7)
        _write_png(fig, path_png)
        return fig


def _label_spot(start, end, bend: float, placed: list) -> tuple[float, float]:
    """A point on matplotlib's arc3 curve from *start* to *end* (in data units), as far
    from the points in *placed* as the middle stretch of the curve allows; it is added to
    *placed*. Near the middle first, so that the number stays by its own edge."""
    (xa, ya), (xb, yb) = start, end
    cx, cy = (xa + xb) / 2.0 + bend * (yb - ya), (ya + yb) / 2.0 - bend * (xb - xa)
    best, best_clearance = None, -1.0
    for t in (0.5, 0.4, 0.6, 0.3, 0.7):
        x = (1 - t) ** 2 * xa + 2 * t * (1 - t) * cx + t**2 * xb
        y = (1 - t) ** 2 * ya + 2 * t * (1 - t) * cy + t**2 * yb
        clearance = min((math.hypot(x - px, y - py) for px, py in placed), default=math.inf)
        if clearance > best_clearance:
            best, best_clearance = (x, y), clearance
        if clearance >= 0.3:
            break
    placed.append(best)
    return best


def draw_phase_portrait(
    models: Sequence[DynamicModel],
    observations_by_trial: Sequence[np.ndarray] | Mapping[str, np.ndarray],
    path_png: str | os.PathLike,
    title: str | None = None,
    *,
    shown: Callable[[DynamicModel], bool] | None = None,
) -> Figure:
    """Draw models and trial trajectories in the ``[eps, eps_dot]`` plane to a PNG and
    return the figure, one panel per controller of *models*.

    A model is labelled by its letter: its index among the models of its controller in
    *models* (in stored order, e.g. ``ModelSet.models``, these are the letters of the
    context graphs). ``shown(model)`` picks the models drawn (default: all); the others
    still count for the letters. Each model is its predicted segment
    ``eps_dot = -K (eps - eps0)`` over its domain (at ``eps >= 0``) with a +-2 sigma band, its
    equilibrium ``[eps0, 0]`` a dot when inside; each trial, drawn in every panel, is its
    observation sequence ``(n, 2)``, the start marked by a square.
    """
    trials = (
        observations_by_trial.items()
        if isinstance(observations_by_trial, Mapping)
        else ((f"trial {i}", o) for i, o in enumerate(observations_by_trial))
    )
    trials = [(name, np.asarray(o, dtype=float).reshape(-1, 2)) for name, o in trials]
    panels: dict[str, list[tuple[str, DynamicModel]]] = {}
    for model in models:
        of_controller = panels.setdefault(model.controller, [])
        of_controller.append((model_letter(len(of_controller)), model))
    panels = panels or {"": []}
    ncols = min(2, len(panels))
    nrows = -(-len(panels) // ncols)
    fig = Figure(figsize=(max(6.4, 5.4 * ncols), 3.6 * nrows + 0.9))
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    trial_colours = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.85, max(len(trials), 1)))
    for ax, (controller, lettered) in zip(axes, panels.items()):
        drawn = [(letter, m) for letter, m in lettered if shown is None or shown(m)]
        ax.axhline(0.0, color="0.6", lw=0.6)
        for index, (letter, model) in enumerate(drawn):
            colour = f"C{index % 10}"
            eps = np.linspace(max(model.domain[0], 0.0), model.domain[1], 32)  # eps >= 0; domains are widened
            rate = model.predict(eps)
            band = 2.0 * np.sqrt(model.sigma2)
            ax.fill_between(eps, rate - band, rate + band, color=colour, alpha=0.12, lw=0)
            ax.plot(eps, rate, color=colour, lw=2.0)
            ax.text(eps[-1], rate[-1], f" {letter}", color=colour, fontsize=9, fontweight="bold",
                    ha="left", va="center")
            if eps[0] <= model.eps0 <= eps[-1]:
                ax.plot([model.eps0], [0.0], "o", color=colour, ms=5, mec="black", mew=0.6)
        for (name, obs), colour in zip(trials, trial_colours):
            if len(obs):
                ax.plot(obs[:, 0], obs[:, 1], ".--", lw=0.8, ms=3, color=colour)
                ax.plot(obs[:1, 0], obs[:1, 1], "s", ms=4, color=colour)
        if not drawn and not any(len(obs) for _, obs in trials):
            ax.text(0.5, 0.5, "no models", transform=ax.transAxes, ha="center", va="center", color="0.4")
        subset = f"{len(drawn)} of its {len(lettered)} models" if len(drawn) < len(lettered) else (
            f"{len(lettered)} models")
        ax.set_title(f"{controller}: {subset}" if controller else "", fontsize=9)
        ax.set_xlabel("eps (squared wrench residual)", fontsize=8)
        ax.set_ylabel("eps_dot (change per probe)", fontsize=8)
    for ax in axes[len(panels):]:
        ax.set_axis_off()
    handles = [
        Line2D([], [], color="0.3", lw=2.0, label="model A, B, ... (letters of the context graphs):\n"
                                                  "eps_dot = -K (eps - eps0) over its domain"),
        Patch(color="0.3", alpha=0.25, lw=0, label="+-2 sigma of the model"),
        Line2D([], [], color="0.3", marker="o", mec="black", mew=0.6, lw=0, label="equilibrium [eps0, 0]"),
    ]
    if trials:
        handles += [Line2D([], [], color=c, marker=".", ls="--", lw=0.8, label=name)
                    for (name, obs), c in list(zip(trials, trial_colours))[:8] if len(obs)]
        handles.append(Line2D([], [], color="0.3", marker="s", ms=4, lw=0, label="a trial's first observation"))
    columns = 3 if len(handles) == 3 else 2
    fig.legend(handles=handles, loc="lower center", ncol=columns, fontsize=7, frameon=False)
    fig.suptitle(title or "phase portrait", fontsize=10)
    fig.tight_layout(rect=(0, (0.1 + 0.18 * -(-len(handles) // columns)) / fig.get_figheight(), 1, 1))
    _write_png(fig, path_png)
    return fig
