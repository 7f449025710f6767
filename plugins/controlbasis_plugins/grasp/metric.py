"""The built-in grasp-quality metric ``mu0`` (docs/MATH.md 2), as the grasp-metric hook serves it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from controlbasis.errors import DegenerateGraspError

from .mu0 import DEFAULT_BETA, grasp_score, mu0


class Mu0Parameters(BaseModel):
    """``[parameters.quality]`` keys of ``metric = "mu0"``."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)  # "0.75" is not 0.75

    beta: float = Field(default=DEFAULT_BETA, ge=0, le=1, allow_inf_nan=False)


@dataclass(frozen=True)
class Mu0Metric:
    """``mu0`` at load-sharing floor ``beta``; score ``clip(1 - mu0, 0, 1)``. Coincident
    contacts carry no internal force: ``inf`` (score 0)."""

    beta: float = DEFAULT_BETA
    name: str = "mu0"
    worst: float = math.inf

    def value(self, points: np.ndarray, normals: np.ndarray) -> float:
        if len(points) < 2:
            return math.inf
        try:
            return mu0(points, normals, beta=self.beta)
        except DegenerateGraspError:
            return math.inf

    def score(self, value: float) -> float:
        return grasp_score(value)


def build_mu0(parameters: Mu0Parameters) -> Mu0Metric:
    return Mu0Metric(beta=parameters.beta)
