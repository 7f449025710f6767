"""Haptic model families: how a controller's observed dynamics become haptic categories.

A family is contributed by a plugin through ``cb_haptic_models`` as a
:class:`HapticModelFamilySpec`; a schedule selects one and its parameters in one table::

    [parameters]
    haptic_models = { family = "linear_dynamics", delta = 1.0, threshold = 0.5, hazard = 0.9 }

An **observation** is ``[eps, eps_dot]``: the squared wrench residual at a probe and its
change per probe (``eps_{t+1} - eps_t``). An **epoch** is one controller's run from its
activation, an array ``(n, 2)`` of observations. The family fits a model set on the epochs
of every controller; at run time the model set builds one **tracker** per controller,
which turns the activation's observations, one at a time, into a **membership pattern**:
a ``frozenset`` of the indices (ints) of the controller's categories that explain what was
observed so far. The pattern is the haptic state the switching policy learns over.

The built-in family is ``linear_dynamics`` (paper 4.2: linear segments in the phase plane,
pruned with ``delta``, Bayesian membership; the haptic plugin). A model set is saved as JSON
naming its family (``"family"``), so :meth:`controlbasis.Kernel.load_haptic_models` finds
the family that reads it. :func:`controlbasis.checks.check_haptic_model_family` tests a
family's contract.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from pydantic import BaseModel

#: The ``format`` of model-set files written before families were named (version 1, no
#: ``"family"`` key): every one of them is a file of this family.
LEGACY_FORMATS = {"controlbasis.haptic.models": "linear_dynamics"}

Datasets = Mapping[str, Sequence[np.ndarray]]
"""``datasets[controller]``: that controller's epochs, each an array ``(n, 2)`` of
``[eps, eps_dot]`` (``n`` may be 0)."""

Tags = Mapping[str, Sequence["str | None"]]
"""``tags[controller]``, parallel to ``datasets[controller]``: each epoch's label (the object
family), for reports only; a family must not let it reach a pattern."""


@runtime_checkable
class HapticTracker(Protocol):
    """One controller's membership estimate during one activation.

    ``reset()`` forgets every observation (called at each activation); ``update(o)`` folds in
    one observation ``[eps, eps_dot]`` (finite floats) and returns the pattern now: a
    ``frozenset[int]`` of category indices, empty while nothing is known yet. Updates are
    deterministic (same observations from a reset, same patterns) and on the hot path: one
    per probe.
    """

    def reset(self) -> None: ...

    def update(self, observation: Sequence[float] | np.ndarray) -> frozenset[int]: ...


@runtime_checkable
class HapticModelSet(Protocol):
    """A fitted model set (see :func:`controlbasis.checks.check_haptic_model_family`).

    ``family``: the name of the family that fitted it. ``controllers``: the controllers it
    has data for, sorted (the policy chooses among them). ``counts()``: a JSON-ready summary
    with at least the integers ``datasets``, ``fitted``, ``retained`` (epochs seen, epochs
    that gave a model, categories kept; summed over controllers) and ``per_controller``
    (``{controller: the same three}``). ``to_dict()``: JSON-ready (floats round-trip), with
    ``"family"`` naming the family, read back by the spec's ``load``. ``tracker(controller,
    parameters)``: a fresh :class:`HapticTracker` for *controller* with the family's
    parameters (a tracker may use the run-time ones, threshold say, of a set fitted under
    others), or ``None`` for a controller that has no category (it then runs natively).

    Optional: ``phase_portrait(path, *, tag, title) -> bool`` draws the categories fitted on
    epochs tagged *tag* into the PNG *path* (False: none).
    """

    family: str

    @property
    def controllers(self) -> list[str]: ...

    def counts(self) -> dict: ...

    def to_dict(self) -> dict: ...

    def tracker(self, controller: str, parameters: Any) -> HapticTracker | None: ...


@dataclass(frozen=True)
class HapticModelFamilySpec:
    """A family a plugin provides.

    ``parameters``: the pydantic model of the schedule's ``haptic_models`` keys other than
    ``family`` (fit and tracker settings alike; its defaults are the family's defaults).
    ``fit(datasets, tags, parameters) -> HapticModelSet`` (see :data:`Datasets`,
    :data:`Tags`; ``tags`` may be ``None``) must be deterministic. ``load(data, where) ->
    HapticModelSet`` rebuilds a set from its ``to_dict()``, strictly: anything malformed is
    a :class:`~controlbasis.errors.ModelError` naming *where*. Both must be picklable
    (module-level functions): worker processes load model sets themselves.
    """

    name: str
    parameters: type[BaseModel]
    fit: Callable[[Datasets, Tags | None, Any], HapticModelSet]
    load: Callable[[dict, str], HapticModelSet]
    description: str = ""


def family_of(data: object) -> str | None:
    """The family a model-set file names (``"family"``, or that of a legacy ``format``)."""
    if not isinstance(data, dict):
        return None
    family = data.get("family")
    if family is None:
        family = LEGACY_FORMATS.get(data.get("format"))  # type: ignore[arg-type]
    return family if isinstance(family, str) else None
