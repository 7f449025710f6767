"""Which feature to consult, and which mode of its mixture to predict with (paper 6.1).

A feature's *prediction potential* is the Kolmogorov-Smirnov distance between its
responses ``s_f`` in past correct and past wrong recommendations; the threshold ``t_f`` is
where that distance is attained, and ``f`` is consulted only when ``s_f >= t_f``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .vonmises import VonMisesMixture


def _strict_cdf(sample: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Empirical ``P(X < x)`` at each of *at*."""
    return np.searchsorted(np.sort(sample), at, side="left") / len(sample)


def ks_distance(
    correct: Sequence[float] | np.ndarray,
    wrong: Sequence[float] | np.ndarray,
    *,
    one_sided: bool = True,
) -> tuple[float, float]:
    """``(KSD, threshold)`` from the responses in past correct and wrong recommendations.

    With the strict empirical CDFs ``F(x) = P(X < x)`` evaluated at every observed value
    ``x``, a threshold ``t = x`` rejects exactly the responses below ``x``, so
    ``F_wrong(t) - F_correct(t)`` is the share of wrong recommendations the rule
    "consult only when ``s >= t``" avoids minus the share of correct ones it loses.

    ``one_sided=True`` (the default) maximises that signed difference: the direction in
    which thresholding *from below* helps, which is what the consultation rule needs.
    ``one_sided=False`` maximises ``|F_correct - F_wrong|`` (the textbook two-sided
    statistic); it can pick a threshold that keeps the wrong cases, e.g. when wrong
    responses are larger than correct ones. The sets of values are equal whenever correct
    responses are stochastically larger. Ties at the maximum take the smallest threshold.

    Edge cases: no correct responses -> ``(0.0, inf)`` (never consult); no wrong responses
    -> ``(1.0, min(correct))``, as if the wrong responses lay below every observed one.
    """
    c = np.asarray(correct, dtype=np.float64).reshape(-1)
    w = np.asarray(wrong, dtype=np.float64).reshape(-1)
    if c.size == 0:
        return 0.0, float("inf")
    if w.size == 0:
        return 1.0, float(c.min())
    at = np.unique(np.concatenate([c, w]))
    diff = _strict_cdf(w, at) - _strict_cdf(c, at)
    if not one_sided:
        diff = np.abs(diff)
    best = int(np.argmax(diff))
    return float(max(diff[best], 0.0)), float(at[best])


def prediction_mode(mixture: VonMisesMixture, offsets: np.ndarray, min_support: int = 3,
                    orders: np.ndarray | None = None) -> int:
    """Index of the mixture component to predict with.

    The component of largest kappa among those supported by at least *min_support* of the
    *offsets* (hard assignment ``argmax_k tau_ik``; *orders*, the offsets' symmetry orders,
    as in :mod:`.vonmises`). When no component has that much support (early on, with few
    cases), the best-supported component, ties broken by the larger kappa.
    """
    support = np.bincount(mixture.hard_assignments(offsets, orders), minlength=mixture.n_components)
    eligible = np.flatnonzero(support >= min_support)
    if eligible.size:
        return int(eligible[np.argmax(mixture.kappas[eligible])])
    order = np.lexsort((-mixture.kappas, -support))
    return int(order[0])


@dataclass(frozen=True)
class FeatureScore:
    """What the consultation rule needs to know about one feature in one image."""

    feature_id: str
    presence: float  # s_f in this image
    ksd: float
    threshold: float
    n_correct: int = 0  # past correct recommendations, a tie-breaker only


def select_feature(scores: Sequence[FeatureScore]) -> FeatureScore | None:
    """The super-threshold feature (``presence >= threshold``, ``presence > 0``) of largest KSD.

    Ties are broken by more past correct recommendations, then by the higher presence, then
    by the order of *scores*. ``None`` when no feature qualifies.
    """
    best: FeatureScore | None = None
    for score in scores:
        if score.presence <= 0.0 or score.presence < score.threshold:
            continue
        key = (score.ksd, score.n_correct, score.presence)
        if best is None or key > (best.ksd, best.n_correct, best.presence):
            best = score
    return best
