"""Figures of the experiments (matplotlib's object API with the Agg canvas; no pyplot)."""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from controlbasis.artifacts import write_bytes


def new_figure(width: float = 6.0, height: float = 4.0, ncols: int = 1, nrows: int = 1):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=110)
    FigureCanvasAgg(figure)
    axes = figure.subplots(nrows, ncols, squeeze=False)
    return figure, axes


def save(figure, path: Path, rect: tuple[float, float, float, float] | None = None) -> Path:
    """Lay *figure* out (within *rect* of the figure, if given) and write it as a PNG, atomically."""
    buffer = io.BytesIO()
    figure.tight_layout(rect=rect)
    figure.savefig(buffer, format="png")
    write_bytes(path, buffer.getvalue())
    return path


def no_data(ax, note: str = "no trials") -> None:
    """Mark an axis that has nothing to show with *note*, centred."""
    ax.text(0.5, 0.5, note, transform=ax.transAxes, ha="center", va="center", fontsize=10, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def score_histograms(path: Path, panels: Mapping[str, Sequence[float]], title: str = "", *,
                     score: str = "1 - mu0") -> Path:
    """One histogram of grasp scores (*score*: what the metric's score is) per panel (the paper's Figs. 9, 10), with
    integer trial counts, each panel's n and share above 0.7, a legend for the bars and the
    dashed pass score 0.7, and *title* (what is plotted, over how many trials) above them; a
    panel without scores says "no trials"."""
    figure, axes = new_figure(3.2 * len(panels), 3.4, ncols=len(panels))
    bins = np.linspace(0.0, 1.0, 11)
    for ax, (label, scores) in zip(axes[0], panels.items()):
        scores = np.asarray(scores, float)
        ax.set_xlabel(f"grasp score {score} (0 to 1)")
        ax.set_xlim(0, 1)
        if not len(scores):
            ax.set_title(f"{label}\n(n=0)", fontsize=9)
            no_data(ax)
            continue
        ax.hist(scores, bins=bins, color="0.45", edgecolor="black")
        ax.axvline(0.7, color="tab:red", ls="--", lw=1)
        integer_counts(ax)
        ax.tick_params(labelsize=8)
        ax.set_title(f"{label}\n{np.mean(scores > 0.7):.0%} above 0.7 (n={len(scores)})", fontsize=9)
    axes[0][0].set_ylabel("trials")
    histogram_legend(figure, "trials per score bin of 0.1", "pass score 0.7")
    if title:
        figure.suptitle(title, fontsize=10)
    return save(figure, path, rect=(0, 0.08, 1, 1))


def phase_portraits(path: Path, runs: Mapping[str, Sequence[Sequence[tuple[float, float]]]], title: str = "") -> Path:
    """Trajectories in the [eps, eps_dot] plane, one panel per controller (Fig. 4).

    The k-th trajectory of every panel has colour ``Ck`` (so the same trial, when the
    panels list the same trials), one dot per observation, a black star at its last one
    (where the controller stopped); a panel without observations says "no trials".
    """
    from matplotlib.lines import Line2D

    figure, axes = new_figure(3.2 * len(runs), 3.6, ncols=len(runs))
    n_trials = max((len(trajectories) for trajectories in runs.values()), default=0)
    for ax, (label, trajectories) in zip(axes[0], runs.items()):
        drawn = 0
        for k, obs in enumerate(trajectories):
            obs = np.asarray(obs, float).reshape(-1, 2)
            if len(obs):
                ax.plot(obs[:, 0], obs[:, 1], "-o", ms=2.5, lw=1, color=f"C{k % 10}")
                ax.plot(obs[-1, 0], obs[-1, 1], "k*", ms=6)
                drawn += 1
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("eps")
        if drawn:
            ax.axhline(0, color="0.6", lw=0.8)
        else:
            no_data(ax)
    axes[0][0].set_ylabel("eps_dot (per probe)")
    handles = [Line2D([], [], color=f"C{k}", marker="o", ms=2.5, lw=1, label=f"trial {k + 1}")
               for k in range(min(n_trials, 10))]
    handles.append(Line2D([], [], color="k", marker="*", ms=6, lw=0, label="last observation (controller stopped)"))
    if n_trials:
        figure.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7, frameon=False)
    if title:
        figure.suptitle(title, fontsize=10)
    return save(figure, path, rect=(0, 0.07, 1, 1))


def learning_curves(path: Path, curves: Mapping[str, tuple[Sequence[int], Sequence[float]]], window: int = 10,
                    title: str | None = None, *, score: str = "1 - mu0") -> Path:
    """Moving averages of terminal scores (*score*) over the training trials (Fig. 8): each
    curve's mean of its last *window* scores, at its trials; *title* defaults to what is plotted."""
    figure, axes = new_figure(6.5, 3.8)
    ax = axes[0][0]
    for label, (trials, scores) in curves.items():
        scores = np.asarray(scores, float)
        if len(scores) < 1:
            continue
        kernel = np.ones(min(window, len(scores))) / min(window, len(scores))
        smooth = np.convolve(scores, kernel, mode="valid")
        x = np.asarray(trials)[len(scores) - len(smooth):]
        ax.plot(x, smooth, label=f"{label.replace('_', ' ')} ({len(scores)} trials)",
                lw=1.4 if label == "all" else 0.9)
    ax.set_xlabel("training trial")
    ax.set_ylabel(f"score, moving average of {window}")
    ax.set_ylim(0, 1)
    if ax.lines:
        ax.legend(fontsize=8)
    else:
        no_data(ax)
    n = max((len(scores) for _, scores in curves.values()), default=0)
    ax.set_title(title or f"Grasp score {score} over {n} training trials, moving average of {window}", fontsize=9)
    return save(figure, path)


def policy_comparison(path: Path, fractions: Mapping[str, Mapping[str, float]], target: float | None = None,
                      target_label: str = "target", title: str = "") -> Path:
    """Grouped bars: fraction of scores above 0.7 per policy (outer keys) and group (inner
    keys, e.g. ``all`` and the object families); NaN is no bar, a group of NaN says "no
    trials"; *target*, if given, is a dashed line labelled *target_label* in the legend."""
    policies = list(fractions)
    groups = list(dict.fromkeys(g for values in fractions.values() for g in values))
    figure, axes = new_figure(max(6.0, 1.4 * len(groups) * len(policies) / 3.0), 4.0)
    ax = axes[0][0]
    width = 0.8 / max(1, len(policies))
    x = np.arange(len(groups))
    for k, policy in enumerate(policies):
        values = [fractions[policy].get(g, np.nan) for g in groups]
        bars = ax.bar(x + (k - (len(policies) - 1) / 2) * width, values, width, label=policy)
        for bar, value in zip(bars, values):
            if np.isfinite(value):
                ax.text(bar.get_x() + bar.get_width() / 2, value + 0.01, f"{value:.0%}", ha="center", fontsize=6)
    for i, g in enumerate(groups):
        if not any(np.isfinite(fractions[p].get(g, np.nan)) for p in policies):
            ax.text(i, 0.5, "no trials", ha="center", va="center", fontsize=9, color="0.4")
    if target is not None:
        ax.axhline(target, color="tab:red", ls="--", lw=1, label=target_label)
    ax.set_xticks(x, [g.replace("_", " ") for g in groups])
    ax.set_xlim(-0.5, len(groups) - 0.5)
    ax.set_ylabel("fraction of scores above 0.7")
    ax.set_ylim(0, 1.08)
    ax.legend(fontsize=7, ncol=min(len(policies) + (target is not None), 4), loc="upper center",
              bbox_to_anchor=(0.5, -0.1), frameon=False)
    if title:
        ax.set_title(title, fontsize=10)
    return save(figure, path)


def integer_counts(ax) -> None:
    """Integer ticks only on *ax*'s y axis (it counts trials or test cases)."""
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))


def histogram_legend(figure, bars: str, line: str) -> None:
    """A legend below the panels for the grey histogram bars (*bars*) and the red dashed
    threshold line (*line*); lay the figure out with ``save(..., rect=(0, 0.07, 1, 1))``
    (or a larger bottom margin) so that it does not cover the panels."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(facecolor="0.45", edgecolor="black", label=bars),
               Line2D([], [], color="tab:red", ls="--", lw=1, label=line)]
    figure.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
