"""A third-party visual feature family for the tests: intensity histograms of image patches.

A feature is the unit histogram (8 bins over the image's intensity range) of the 9x9 patch
around one of the image's 64 strongest-gradient pixels; its presence in an image is the
best cosine with a patch histogram there, its orientation the gradient direction at that
patch. No compounds. Registered as a plugin object (:class:`HistogramPlugin`) or as this
module (``plugins = ["histogram_family"]``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controlbasis import hookimpl
from controlbasis.errors import VisionError
from controlbasis.vision import NoSalientPoints, VisualFeatureFamilySpec

BINS, HALF, POINTS = 8, 4, 64


@dataclass(frozen=True)
class Patches:
    hists: np.ndarray  # (N, BINS) unit rows
    theta: np.ndarray  # (N,) rad


class HistogramFamily:
    name = "histogram"
    expands = False

    def __init__(self, settings=None) -> None:
        self.settings = settings

    def measure(self, image: np.ndarray) -> Patches:
        image = np.asarray(image, dtype=np.float64)
        gy, gx = np.gradient(image)
        magnitude = np.hypot(gx, gy)[HALF:-HALF, HALF:-HALF]
        if not magnitude.max() > 0:
            raise NoSalientPoints("a constant image")
        order = np.argsort(-magnitude, axis=None, kind="stable")[:POINTS]
        ys, xs = np.divmod(order, magnitude.shape[1])
        ys, xs = ys + HALF, xs + HALF
        low, high = image.min(), image.max()
        bins = np.minimum((BINS * (image - low) / (high - low)).astype(int), BINS - 1)
        dy, dx = np.mgrid[-HALF : HALF + 1, -HALF : HALF + 1]
        patches = bins[ys[:, None] + dy.ravel(), xs[:, None] + dx.ravel()]
        hists = (patches[..., None] == np.arange(BINS)).sum(axis=1).astype(np.float64)
        hists /= np.linalg.norm(hists, axis=1, keepdims=True)
        return Patches(hists, np.arctan2(gy[ys, xs], gx[ys, xs]))

    def sample(self, responses: Patches, rng: np.random.Generator) -> tuple[float, ...]:
        return tuple(float(v) for v in responses.hists[rng.integers(len(responses.hists))])

    def expand(self, feature, responses, rng):
        return None

    def evaluate(self, features, responses: Patches) -> tuple[np.ndarray, np.ndarray]:
        if not len(features):
            return np.zeros(0), np.zeros(0)
        scores = np.clip(np.array(features, dtype=np.float64) @ responses.hists.T, 0.0, 1.0)
        best = np.argmax(scores, axis=1)
        presence = scores[np.arange(len(features)), best]
        return presence, np.where(presence > 0, responses.theta[best], np.nan)

    def order(self, feature) -> int:
        return 1

    def to_json(self, feature) -> dict:
        return {"histogram": list(feature)}

    def from_json(self, data) -> tuple[float, ...]:
        if not isinstance(data, dict) or set(data) != {"histogram"} or not isinstance(data["histogram"], list):
            raise VisionError(f"a histogram feature is {{'histogram': [{BINS} numbers]}}, got {data!r}")
        values = data["histogram"]
        if len(values) != BINS or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0
                for v in values) or not any(values):
            raise VisionError(f"a histogram needs {BINS} finite non-negative numbers, not all 0, got {values!r}")
        return tuple(float(v) for v in values)


SPEC = VisualFeatureFamilySpec("histogram", HistogramFamily, "intensity histograms of 9x9 patches")


class HistogramPlugin:
    """The family as a plugin object."""

    @hookimpl
    def cb_visual_features(self):
        return [SPEC]


@hookimpl
def cb_visual_features():
    return [SPEC]
