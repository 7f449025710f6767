"""The built-in haptic model family ``linear_dynamics`` (paper 4.2), as ``cb_haptic_models``
serves it: one linear model of ``[eps, eps_dot]`` per epoch, near-duplicates pruned with
``delta`` (:mod:`.models`), and the Bayesian membership of eq. 1 as the tracker
(:mod:`.membership`)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from controlbasis.haptics import HapticModelFamilySpec

from .membership import POSTERIOR_FLOOR
from .models import FAMILY, ModelSet, build_models


class LinearDynamicsParameters(BaseModel):
    """``haptic_models`` keys of ``family = "linear_dynamics"``.

    ``delta``: the redundancy threshold of pruning, in the normalised ``theta = [K, eps0,
    sigma2]``; ``threshold``: the posterior a model needs to be in the pattern; ``floor``:
    the smallest posterior a model keeps after an update (below ``threshold``); ``hazard``:
    the chance per probe that the trajectory moves to another model (0: none)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)  # "0.5" is not 0.5

    delta: float = Field(default=0.5, gt=0, allow_inf_nan=False, description="model redundancy threshold (normalised)")
    threshold: float = Field(default=0.15, gt=0, le=1, description="posterior of a member of the pattern")
    floor: float = Field(default=POSTERIOR_FLOOR, gt=0, lt=1, description="smallest posterior a model keeps")
    hazard: float = Field(default=0.0, ge=0, lt=1,
                          description="chance per probe that the trajectory moves to another model")

    @model_validator(mode="after")
    def _floor_below_threshold(self):
        if self.floor >= self.threshold:
            raise ValueError(f"floor {self.floor} must be below threshold {self.threshold}")
        return self


def fit(datasets, tags, parameters: LinearDynamicsParameters) -> ModelSet:
    """One model per epoch of every controller, pruned with ``parameters.delta``."""
    return build_models(datasets, parameters.delta, tags=tags)


def load(data: dict, where: str) -> ModelSet:
    """A :class:`ModelSet` from its ``to_dict()`` (versions 1 and 2)."""
    return ModelSet.from_dict(data, where=where)


LINEAR_DYNAMICS = HapticModelFamilySpec(
    FAMILY, LinearDynamicsParameters, fit, load,
    "linear segments eps_dot = -K (eps - eps0) per epoch, pruned with delta; Bayesian membership (paper 4.2)",
)
