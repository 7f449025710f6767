"""The one error hierarchy of controlbasis.

Every error a user can cause derives from :class:`ControlBasisError`; the CLI prints its
message and exits with code 2. A message names *where* (file, key path), *what* (the bad
value) and, for names, a did-you-mean (see :func:`did_you_mean`).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class ControlBasisError(Exception):
    """Base class of every error controlbasis raises on purpose."""


class ScheduleError(ControlBasisError):
    """A schedule file is unreadable, malformed, or asks for something impossible."""


class RobotError(ControlBasisError):
    """A robot description (robots/NAME/robot.toml or its URDF) is missing or invalid."""


class PluginError(ControlBasisError):
    """A plugin failed to load, registered a bad hook, or raised inside a hook. ``module``
    names the plugin module that could not be imported, if that was the failure."""

    def __init__(self, message: str, module: str | None = None):
        super().__init__(message)
        self.module = module


class SensorError(ControlBasisError):
    """A sensor produced a corrupt reading (NaN, inf, a zero normal, ...)."""


class EffectorError(ControlBasisError):
    """An effector was commanded outside its contract (unknown finger, bad target)."""


class SupervisorError(ControlBasisError):
    """DEDS synthesis failed, or the executor saw an event the plant cannot produce."""


class GraspError(ControlBasisError):
    """Bad input to a grasp computation (wrong shapes, NaN or zero normals)."""


class DegenerateGraspError(GraspError):
    """Well-formed grasp input whose geometry is degenerate (coincident contacts): callers
    may score it as carrying no internal force (``mu0 = inf``)."""


class VisionError(ControlBasisError):
    """Bad input to the vision system (wrong image shape or dtype, unparsable feature)."""


class ModelError(ControlBasisError):
    """A learned model or artifact file does not parse or is inconsistent."""


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest of *choices*, or ``""``."""
    close = difflib.get_close_matches(str(name), list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown_name(kind: str, name: str, choices: Iterable[str], where: str = "") -> str:
    """A uniform message for an unknown name: where, what, did-you-mean, the choices."""
    choices = sorted(set(choices))
    prefix = f"{where}: " if where else ""
    listed = ", ".join(repr(c) for c in choices[:12]) + (" ..." if len(choices) > 12 else "")
    return f"{prefix}unknown {kind} {name!r}{did_you_mean(name, choices)}; known: {listed or 'none'}"
