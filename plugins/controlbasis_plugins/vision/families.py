"""The built-in visual feature families ``edgel`` and ``texel`` (``cb_visual_features``).

Both carry the features of :mod:`.features`: a family's features are those whose
reference primitive is of its kind; their parts may be edgels or texels (``expand`` draws
the kind). The two share one filter bank run and set of salient points per image and one
batched evaluation of their features (:class:`~controlbasis.vision.VisualFeatureFamily`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np

from controlbasis.errors import VisionError
from controlbasis.vision import VisualSettings

from .features import PRIMITIVE_KINDS, Feature, ImageResponses, evaluate_all, expand, measure_image, random_primitive
from .filters import FilterBank


class _Steerable:
    """What ``edgel`` and ``texel`` share: the filter bank, measuring and evaluating."""

    def __init__(self, settings: VisualSettings) -> None:
        self.settings = settings
        self.bank = FilterBank(settings.sigmas)

    def measure(self, image: np.ndarray) -> ImageResponses:
        return measure_image(image, self.bank, n_salient=self.settings.n_salient)

    def evaluate(self, features: Sequence[Feature], responses: ImageResponses) -> tuple[np.ndarray, np.ndarray]:
        return evaluate_all(features, responses)


@functools.lru_cache(maxsize=8)
def _steerable(settings: VisualSettings) -> _Steerable:
    return _Steerable(settings)


class SteerableFamily:
    """Compound features whose reference primitive is an edgel or a texel (*kind*)."""

    expands = True

    def __init__(self, kind: str, settings: VisualSettings) -> None:
        if kind not in PRIMITIVE_KINDS:
            raise VisionError(f"primitive kind must be one of {PRIMITIVE_KINDS}, got {kind!r}")
        shared = _steerable(settings)
        self.name = kind
        self.settings = settings
        self.measure = shared.measure
        self.evaluate = shared.evaluate

    def sample(self, responses: ImageResponses, rng: np.random.Generator) -> Feature:
        return random_primitive(responses, rng, kind=self.name)

    def expand(self, feature: Feature, responses: ImageResponses, rng: np.random.Generator) -> Feature | None:
        return expand(feature, responses, rng, min_distance=self.settings.min_part_distance,
                      max_distance=self.settings.max_part_distance)

    def order(self, feature: Feature) -> int:
        return feature.order

    def to_json(self, feature: Feature) -> dict[str, Any]:
        return feature.to_json()

    def from_json(self, data: Any) -> Feature:
        feature = Feature.from_json(data)
        if feature.reference.kind != self.name:
            raise VisionError(f"a {self.name} feature needs a {self.name} reference, got {feature.reference.kind!r}")
        return feature

