"""Brock-style fingertip tactile sensing: contact position and inward normal, with noise.

A reading is expressed in the HAND frame (see :mod:`.hand`). Noise model, per reading:

- position: ``p + N(0, position_noise^2 I3)`` (m, isotropic);
- normal: ``normalize(n + normal_noise * xi_t)``, ``xi_t`` the projection of ``N(0, I3)``
  onto the plane perpendicular to ``n``; for small noise each of the two tangential
  components of the angular error has standard deviation ``normal_noise`` (rad).

NaN or inf never leaves the sensor: a corrupt input raises :class:`SensorError`.
"""

from __future__ import annotations

import math

import numpy as np

from controlbasis.contact import ContactReading, no_contact
from controlbasis.errors import SensorError

__all__ = ["ContactReading", "TactileSensor", "no_contact"]



class TactileSensor:
    """Turns true contacts (hand frame) into noisy :class:`ContactReading` s, drawing from *rng*."""

    def __init__(self, position_noise: float, normal_noise: float, rng: np.random.Generator):
        for name, value in (("position_noise", position_noise), ("normal_noise", normal_noise)):
            if not (math.isfinite(value) and value >= 0.0):
                raise SensorError(f"tactile sensor: {name} must be finite and >= 0, got {value!r}")
        self.position_noise = float(position_noise)
        self.normal_noise = float(normal_noise)
        self._rng = rng

    def sense(self, finger: str, position: np.ndarray, normal: np.ndarray) -> ContactReading:
        """A noisy reading of a contact at *position* with inward *normal* (hand frame)."""
        position = np.array(position, dtype=float)  # a copy: the reading is frozen
        normal = np.asarray(normal, dtype=float)
        if position.shape != (3,) or normal.shape != (3,):
            raise SensorError(f"tactile_{finger}: contact position and normal must be (3,), "
                              f"got {position.shape}, {normal.shape}")
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(normal))):
            raise SensorError(f"tactile_{finger}: corrupt contact (non-finite) position={position} normal={normal}")
        length = math.sqrt(float(normal @ normal))
        if length < 1e-9:
            raise SensorError(f"tactile_{finger}: corrupt contact normal of length {length:.3g}")
        normal = normal / length
        noise = self._rng.standard_normal(6)
        if self.position_noise > 0.0:
            position = position + self.position_noise * noise[:3]
        if self.normal_noise > 0.0:
            xi = noise[3:]
            xi = xi - (xi @ normal) * normal
            normal = normal + self.normal_noise * xi
            normal = normal / math.sqrt(float(normal @ normal))
        position.setflags(write=False)
        normal.setflags(write=False)
        return ContactReading(finger, True, position, normal)
