"""Visual feature families: the kinds of feature the visual learner samples, grows and scores.

A plugin contributes families through ``cb_visual_features`` as
:class:`VisualFeatureFamilySpec`; a schedule lists those its learner samples new features
from in ``[parameters.learner] features = [...]`` (the vision plugin's ``edgel`` and
``texel`` by default). The learner builds each family with its :class:`VisualSettings` and
treats features as opaque values the family measures, samples, expands, evaluates and
serialises (:class:`VisualFeatureFamily`); :func:`controlbasis.checks.check_visual_feature_family`
tests that contract.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from .errors import VisionError

if TYPE_CHECKING:
    import numpy as np


class NoSalientPoints(VisionError):
    """An image without anything salient to measure a feature at (``measure`` raises it;
    the learner then makes no recommendation for the image)."""


@dataclass(frozen=True)
class VisualSettings:
    """The learner's image knobs, handed to every family's ``build`` (a family uses those it
    needs): filter-bank scales ``sigmas`` (pixels), at most ``n_salient`` salient points per
    image, and the distance range (pixels) of a part added by ``expand``."""

    sigmas: tuple[float, ...] = (1.0, 2.0, 4.0, 8.0)
    n_salient: int = 256
    min_part_distance: float = 3.0
    max_part_distance: float = 32.0


@runtime_checkable
class VisualFeatureFamily(Protocol):
    """A built family. Images are 2-D float grey arrays (rows = image y, columns = x);
    angles are radians in image coordinates; a feature is any value the family's methods
    accept.

    - ``measure(image)`` -> the image's responses (anything; the learner keeps them and
      passes them back unchanged); raises :class:`NoSalientPoints` for an image with
      nothing to measure.
    - ``sample(responses, rng)`` -> a new feature taken from those responses at a salient
      location, drawing only from the numpy Generator *rng*.
    - ``expand(feature, responses, rng)`` -> the feature grown by one part (a compound of
      order + 1) near its strongest occurrence in *responses*, or ``None``; called only if
      ``expands`` is true and ``order(feature)`` is below the learner's ``max_order``.
    - ``evaluate(features, responses)`` -> ``(presence, orientation)``, float arrays of
      shape ``(len(features),)``: presence in [0, 1] (0: absent), orientation (rad) of the
      strongest occurrence, finite where presence > 0 (nan allowed where 0). A feature's
      values must not depend on the other features of the batch.
    - ``order(feature)`` -> 1 for a primitive, 1 + its number of parts for a compound.
    - ``to_json(feature)`` -> a JSON-ready value; ``from_json(data)`` reads it back (equal
      evaluation), raising :class:`~controlbasis.errors.VisionError` for anything malformed.

    Families whose ``measure`` compare equal (``==``: bound methods of one shared object,
    as the built-in ``edgel`` and ``texel`` are) get one measurement per image between them;
    those whose ``evaluate`` compare equal are evaluated in one call on their features
    together (it must then accept each other's features). Same inputs, same outputs.
    """

    name: str
    expands: bool

    def measure(self, image: np.ndarray) -> Any: ...

    def sample(self, responses: Any, rng: np.random.Generator) -> Any: ...

    def expand(self, feature: Any, responses: Any, rng: np.random.Generator) -> Any | None: ...

    def evaluate(self, features: Sequence[Any], responses: Any) -> tuple[np.ndarray, np.ndarray]: ...

    def order(self, feature: Any) -> int: ...

    def to_json(self, feature: Any) -> Any: ...

    def from_json(self, data: Any) -> Any: ...


@dataclass(frozen=True)
class VisualFeatureFamilySpec:
    """A family a plugin provides: ``build(settings) -> VisualFeatureFamily``, whose
    ``name`` is the spec's. Worker processes build their own through
    :meth:`Kernel.shared <controlbasis.Kernel.shared>`."""

    name: str
    build: Callable[[VisualSettings], VisualFeatureFamily]
    description: str = ""
