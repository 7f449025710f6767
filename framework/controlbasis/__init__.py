"""controlbasis: closed-loop control bases, DEDS supervision and developmental learning.

The kernel (this package) knows resources, potentials, the control basis, supervisors and
learners; it imports neither dartpy, OpenCV nor CasADi. Plugins (``controlbasis_plugins``
and third parties, through the ``controlbasis`` entry-point group) contribute the rest.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .errors import (
    ControlBasisError,
    DegenerateGraspError,
    EffectorError,
    GraspError,
    ModelError,
    PluginError,
    RobotError,
    ScheduleError,
    SensorError,
    SupervisorError,
    VisionError,
)
from .hookspecs import hookimpl

__version__ = "0.1.0"

if TYPE_CHECKING:
    from .kernel import Kernel, Session
    from .schedule import Schedule, load_schedule

_LAZY = {
    "Kernel": ("kernel", "Kernel"),
    "Session": ("kernel", "Session"),
    "Schedule": ("schedule", "Schedule"),
    "load_schedule": ("schedule", "load_schedule"),
    "load_robot": ("robot", "load_robot"),
    "ResourceType": ("resources", "ResourceType"),
    "PotentialSpec": ("resources", "PotentialSpec"),
    "ExperimentSpec": ("experiment", "ExperimentSpec"),
    "BenchmarkSpec": ("experiment", "BenchmarkSpec"),
    "check_plugin": ("checks", "check_plugin"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(f".{module}", __name__), attr)
    raise AttributeError(f"module 'controlbasis' has no attribute {name!r}")


__all__ = [
    "hookimpl",
    "ControlBasisError",
    "EffectorError",
    "DegenerateGraspError",
    "GraspError",
    "ModelError",
    "PluginError",
    "RobotError",
    "ScheduleError",
    "SensorError",
    "SupervisorError",
    "VisionError",
    *_LAZY,
]
