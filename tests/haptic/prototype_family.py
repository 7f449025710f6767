"""A haptic model family that is not a built-in: ``nearest_prototype``.

Per controller, ``k`` prototypes of ``[eps, eps_dot]``: the pooled observations of its
epochs sorted by ``eps`` and cut into ``k`` runs of (nearly) equal length, each run's mean.
The pattern of an observation is ``{index of the nearest prototype}``. A module plugin
(a schedule names it in ``plugins = ["prototype_family"]``) and, as :data:`PLUGIN`, a
plugin object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from controlbasis import hookimpl
from controlbasis.errors import ModelError
from controlbasis.haptics import HapticModelFamilySpec

NAME = "nearest_prototype"
FORMAT = "tests.haptic.prototypes"


class PrototypeParameters(BaseModel):
    """``haptic_models`` keys of ``family = "nearest_prototype"``."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    k: int = Field(default=3, ge=1, description="prototypes per controller")


class NearestTracker:
    """The pattern is the index of the prototype nearest the last observation."""

    def __init__(self, prototypes: np.ndarray):
        self.prototypes = prototypes
        self.reset()

    def reset(self) -> None:
        self.pattern: frozenset[int] = frozenset()

    def update(self, observation) -> frozenset[int]:
        o = np.asarray(observation, dtype=float)
        self.pattern = frozenset({int(np.argmin(((self.prototypes - o) ** 2).sum(axis=1)))})
        return self.pattern


@dataclass(frozen=True)
class PrototypeSet:
    prototypes: dict  # controller -> ((eps, eps_dot), ...)
    datasets: dict  # controller -> epochs seen
    fitted: dict  # controller -> epochs with at least one observation

    family = NAME

    @property
    def controllers(self) -> list[str]:
        return sorted(self.datasets)

    def counts(self) -> dict:
        per = {c: {"datasets": self.datasets[c], "fitted": self.fitted[c], "retained": len(self.prototypes[c])}
               for c in self.controllers}
        return {**{k: sum(v[k] for v in per.values()) for k in ("datasets", "fitted", "retained")},
                "per_controller": per}

    def to_dict(self) -> dict:
        return {"format": FORMAT, "family": NAME, "datasets": dict(self.datasets), "fitted": dict(self.fitted),
                "prototypes": {c: [list(p) for p in ps] for c, ps in self.prototypes.items()}}

    def tracker(self, controller: str, parameters) -> NearestTracker | None:
        prototypes = self.prototypes[controller]
        return NearestTracker(np.array(prototypes, dtype=float)) if prototypes else None


def fit(datasets, tags, parameters: PrototypeParameters) -> PrototypeSet:
    prototypes, fitted = {}, {}
    for controller, epochs in datasets.items():
        pooled = [np.asarray(e, dtype=float).reshape(-1, 2) for e in epochs]
        fitted[controller] = sum(len(e) > 0 for e in pooled)
        points = np.concatenate(pooled) if pooled else np.empty((0, 2))
        points = points[np.argsort(points[:, 0], kind="stable")]
        runs = [r for r in np.array_split(points, min(parameters.k, len(points))) if len(r)] if len(points) else []
        prototypes[controller] = tuple((float(r[:, 0].mean()), float(r[:, 1].mean())) for r in runs)
    return PrototypeSet(prototypes, {c: len(e) for c, e in datasets.items()}, fitted)


def load(data: dict, where: str) -> PrototypeSet:
    if not isinstance(data, dict) or data.get("format") != FORMAT or data.get("family") != NAME:
        raise ModelError(f"{where}: not a {FORMAT} file of family {NAME!r}")
    if set(data) != {"format", "family", "datasets", "fitted", "prototypes"}:
        raise ModelError(f"{where}: unexpected or missing keys {sorted(data)}")
    try:
        prototypes = {str(c): tuple((float(e), float(d)) for e, d in ps) for c, ps in data["prototypes"].items()}
        datasets = {str(c): int(n) for c, n in data["datasets"].items()}
        fitted = {str(c): int(n) for c, n in data["fitted"].items()}
    except (AttributeError, TypeError, ValueError) as exc:
        raise ModelError(f"{where}: malformed prototypes: {exc}") from None
    if set(prototypes) != set(datasets) or set(fitted) != set(datasets):
        raise ModelError(f"{where}: prototypes, datasets and fitted must name the same controllers")
    return PrototypeSet(prototypes, datasets, fitted)


SPEC = HapticModelFamilySpec(NAME, PrototypeParameters, fit, load, "k prototypes of [eps, eps_dot] per controller")


@hookimpl
def cb_haptic_models():
    return [SPEC]


class _Plugin:
    """The same family as a plugin object."""

    @hookimpl
    def cb_haptic_models(self):
        return [SPEC]


PLUGIN = _Plugin()
