"""The squeeze potential's control law, the ``balance`` metric, the taxel fingertip sensor.

Contact positions in m, unit inward normals (the direction a finger pushes); readings and
probes in the hand frame (the hand approaches along hand z), scoring in the world frame.
``eps`` and the metric's value are dimensionless.
"""

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.optimize import nnls

from controlbasis.contact import ContactReading, ProbeOutcome
from controlbasis.control import Status, StepResult
from controlbasis.errors import SensorError

#: The squeeze's tuning (m, except eps_*, settle, grow, shrink); the law's ``params`` overrides
#: any of them by attribute (the experiments pass their ``[parameters.*.control]`` table).
DEFAULTS = {"initial_step": 0.006, "max_step": 0.02, "min_step": 0.0008, "eps_goal": 1e-3,
            "eps_dot_tol": 2e-3, "settle": 2, "grow": 1.5, "shrink": 0.5}


def squeeze_residual(normals: np.ndarray) -> float:
    """``eps = |mean inward normal|^2`` in [0, 1]: 0 when the normals balance (two contacts:
    antiparallel), 1 when all push one way."""
    mean = np.mean(np.asarray(normals, float), axis=0)
    return float(mean @ mean)


class Squeeze:
    """The control law: turn the contacts of ``spec.labels`` until their normals balance.

    On a convex surface a contact moved by ``d`` turns its inward normal against ``d``, so
    ``eps`` falls along the tangential part (in the grasp plane) of the mean normal. A step
    is one probe: the finger where that part is largest moves along it by a trust length
    that grows after a probe lowering ``eps`` and shrinks otherwise. CONVERGED once ``eps
    <= eps_goal``, ``|eps_dot| < eps_dot_tol`` for ``settle`` probes, or the trust length is
    under ``min_step``; FAILED when a finger loses contact or none can move."""

    def __init__(self, spec, params=None):
        self.labels, self.observations = tuple(spec.labels), []
        self.p = {k: getattr(params, k, v) for k, v in DEFAULTS.items()}

    def begin(self) -> None:
        self.trust, self.quiet = self.p["initial_step"], 0

    def sensed(self, world) -> np.ndarray | None:
        readings = [world.read(label) for label in self.labels]
        return np.array([r.normal for r in readings]) if all(r.in_contact for r in readings) else None

    def step(self, world) -> StepResult:
        p, normals = self.p, self.sensed(world)
        if normals is None:
            return StepResult(Status.FAILED, math.nan, 0.0, reason="a finger lost contact")
        eps = squeeze_residual(normals)
        if eps <= p["eps_goal"]:
            return StepResult(Status.CONVERGED, eps, 0.0, reason="normals balance")
        across = np.column_stack([-normals[:, 1], normals[:, 0], np.zeros(len(normals))])  # hand z x n
        across /= np.maximum(np.linalg.norm(across, axis=1, keepdims=True), 1e-9)
        push = (across @ normals.mean(axis=0))[:, None] * across
        size = np.linalg.norm(push, axis=1)
        for i in np.argsort(-size, kind="stable"):
            if size[i] < 1e-9:
                break
            if world.probe(self.labels[i], push[i] / size[i] * self.trust).outcome is not ProbeOutcome.CONTACT:
                self.trust *= p["shrink"]
                continue
            after = self.sensed(world)
            if after is None:
                return StepResult(Status.FAILED, eps, 0.0, self.labels[i], "a finger lost contact")
            eps_dot = squeeze_residual(after) - eps
            self.observations.append((eps, eps_dot))
            self.trust = min(p["max_step"], self.trust * (p["grow"] if eps_dot < 0 else p["shrink"]))
            self.quiet = self.quiet + 1 if abs(eps_dot) < p["eps_dot_tol"] else 0
            done = eps + eps_dot <= p["eps_goal"] or self.quiet >= p["settle"] or self.trust < p["min_step"]
            return StepResult(Status.CONVERGED if done else Status.RUNNING, eps + eps_dot, eps_dot, self.labels[i])
        stuck = self.trust < p["min_step"]  # every probe failed, or there is nothing to push along
        return StepResult(Status.FAILED if stuck else Status.CONVERGED, eps, 0.0, reason="no probe moved")


class BalanceParameters(BaseModel):
    """``[parameters.quality]`` keys of ``metric = "balance"``: ``length_scale`` (m)."""
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)
    length_scale: float = Field(default=0.05, gt=0, allow_inf_nan=False)


class BalanceMetric:
    """The distance from the origin to the convex hull of the contacts' unit normal wrenches
    ``(n_i, (p_i - centroid) x n_i / length_scale)``: the least net wrench that non-negative
    normal forces summing to 1 leave (no friction); 0: the normals alone hold the object.
    Score ``clip(1 - value, 0, 1)``; fewer than two distinct contacts: ``inf``, score 0."""

    name, worst = "balance", math.inf

    def __init__(self, parameters: BalanceParameters):
        self.length_scale = parameters.length_scale

    def value(self, points: np.ndarray, normals: np.ndarray) -> float:
        points, normals = np.asarray(points, float), np.asarray(normals, float)
        if len(points) < 2 or np.ptp(points, axis=0).max() < 1e-9:
            return math.inf
        wrenches = np.hstack([normals, np.cross((points - points.mean(axis=0)) / self.length_scale, normals)]).T
        weights, _ = nnls(np.vstack([wrenches, 1e3 * np.ones(len(points))]), np.r_[np.zeros(6), 1e3])  # sum 1
        return float(np.linalg.norm(wrenches @ (weights / weights.sum())))

    def score(self, value: float) -> float:
        return float(min(1.0, max(0.0, 1.0 - value)))


class TaxelSensor:
    """The ``taxel_contact`` sensor type's binding, ``build(sensor, rng, *, position_noise,
    normal_noise)``: a fingertip taxel array with its own noise model, from the sensor's
    ``robot.toml`` ``parameters = { pitch = m, normal_noise = rad }`` (defaults 1 mm, 0.02):
    the position snaps to a grid of ``pitch`` (hand frame); the normal turns by Gaussian
    noise of ``normal_noise`` per tangential axis, drawn from *rng*. The schedule's
    ``[world]`` noise figures are ignored."""

    def __init__(self, sensor, rng: np.random.Generator, *, position_noise: float, normal_noise: float):
        keys = {"pitch": 0.001, "normal_noise": 0.02} | dict(sensor.parameters)
        if set(keys) != {"pitch", "normal_noise"} or not all(
                isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 for v in keys.values()):
            raise SensorError(f"{sensor.name}: parameters are pitch (m) and normal_noise (rad), finite and >= 0; "
                              f"got {dict(sensor.parameters)}")
        self.pitch, self.noise, self.rng = float(keys["pitch"]), float(keys["normal_noise"]), rng

    def sense(self, finger: str, position: np.ndarray, normal: np.ndarray) -> ContactReading:
        position, normal = np.asarray(position, float), np.asarray(normal, float)
        if self.pitch > 0:
            position = np.round(position / self.pitch) * self.pitch
        normal = normal / np.linalg.norm(normal)
        xi = self.rng.standard_normal(3)
        turned = normal + self.noise * (xi - (xi @ normal) * normal)
        return ContactReading(finger, True, position.copy(), turned / np.linalg.norm(turned))
