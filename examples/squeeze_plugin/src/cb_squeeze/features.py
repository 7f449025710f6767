"""The ``orientation_histogram`` visual feature family: rotation-invariant gradient histograms.

At each of an image's strongest-gradient pixels (at most ``min(64, n_salient)``, away from
the border), the magnitude-weighted histogram of the gradient directions in the 9 x 9 patch
around it, measured from the centre pixel's own gradient direction (8 bins over a full
turn), as a unit vector. A feature is one such histogram; its presence in an image is the
best cosine with the image's patches, its orientation (rad, image coordinates) the
gradient direction of that patch's centre. No compounds.
"""

import math

import numpy as np

from controlbasis.errors import VisionError
from controlbasis.vision import NoSalientPoints

BINS, HALF = 8, 4


class OrientationHistogramFamily:
    """The family; an image's responses are ``(hists (N, BINS) unit rows, theta (N,) rad)``."""

    name, expands = "orientation_histogram", False

    def __init__(self, settings) -> None:
        self.points = min(64, settings.n_salient)

    def measure(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        image = np.asarray(image, np.float64)
        gy, gx = np.gradient(image)
        magnitude, direction = np.hypot(gx, gy), np.arctan2(gy, gx)
        inner = magnitude[HALF:-HALF, HALF:-HALF]
        if inner.size == 0 or not inner.max() > 1e-9:
            raise NoSalientPoints("no gradient in the image")
        ys, xs = np.divmod(np.argsort(-inner, axis=None, kind="stable")[:self.points], inner.shape[1])
        ys, xs = ys + HALF, xs + HALF
        dy, dx = (a.ravel() for a in np.mgrid[-HALF:HALF + 1, -HALF:HALF + 1])
        rows, cols = ys[:, None] + dy, xs[:, None] + dx
        relative = np.mod(direction[rows, cols] - direction[ys, xs][:, None], 2 * math.pi)
        bins = np.minimum((relative * BINS / (2 * math.pi)).astype(int), BINS - 1)
        hists = (magnitude[rows, cols][..., None] * (bins[..., None] == np.arange(BINS))).sum(axis=1)
        return hists / np.linalg.norm(hists, axis=1, keepdims=True), direction[ys, xs]

    def sample(self, responses, rng: np.random.Generator) -> tuple[float, ...]:
        return tuple(float(v) for v in responses[0][rng.integers(len(responses[0]))])

    def expand(self, feature, responses, rng):
        return None

    def evaluate(self, features, responses) -> tuple[np.ndarray, np.ndarray]:
        if not len(features):
            return np.zeros(0), np.zeros(0)
        hists, theta = responses
        cosines = np.clip(np.array(features, np.float64) @ hists.T, 0.0, 1.0)
        best = np.argmax(cosines, axis=1)
        presence = cosines[np.arange(len(features)), best]
        return presence, np.where(presence > 0, theta[best], np.nan)

    def order(self, feature) -> int:
        return 1

    def to_json(self, feature) -> dict:
        return {"orientation_histogram": list(feature)}

    def from_json(self, data) -> tuple[float, ...]:
        values = data.get("orientation_histogram") if isinstance(data, dict) and len(data) == 1 else None
        if not isinstance(values, list) or len(values) != BINS or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0
                for v in values) or not any(values):
            raise VisionError(f"an orientation_histogram feature is {{'orientation_histogram': [{BINS} numbers "
                              f">= 0, not all 0]}}, got {data!r}")
        return tuple(float(v) for v in values)
