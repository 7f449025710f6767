"""Runnable controllers: what a potential's control law builds, and the steps it takes.

A potential (:class:`~controlbasis.resources.PotentialSpec`) carries a *control law*: a
callable ``control_law(controller_spec, params) -> Controller``. The kernel composes the
basis (which resources each controller binds) and builds the runnable controller from the
law (:meth:`controlbasis.Kernel.controller`). A controller runs one step at a time against
a world (a :class:`~controlbasis.contact.ContactWorld` for the grasp controllers), each step
one contact movement (probe), and reports its status; the DEDS events ``converged:`` and
``failed:`` are the statuses it ends in.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable


class Status(enum.Enum):
    """A controller's state: running, at its attractor (converged), or unable to go on."""

    RUNNING = "running"
    CONVERGED = "converged"
    FAILED = "failed"


@dataclass
class StepResult:
    """One :meth:`Controller.step`: the status after it, the potential ``eps`` before the
    step and its change ``eps_dot`` over the step, the effector that moved and why it stopped."""

    status: Status
    eps: float
    eps_dot: float
    finger: str | None = None
    reason: str = ""


@runtime_checkable
class Controller(Protocol):
    """A closed-loop controller bound to its resources (see :func:`controlbasis.checks.check_controller`).

    :meth:`begin` (re)starts it from the world's current state; :meth:`step` moves once and
    returns the status; call it while RUNNING. ``observations`` holds ``(eps, eps_dot)`` of
    every step that moved, the stream haptic models learn from.
    """

    labels: tuple[str, ...]
    observations: list[tuple[float, float]]

    def begin(self) -> None: ...

    def step(self, world: Any) -> StepResult: ...


ControlLaw = Callable[[Any, Any], Controller]
"""``control_law(spec, params)``: the runnable controller of *spec* (a composed
``resources.ControllerSpec``: its labels, sensors and effectors) with tuning *params*
(``None``: the law's defaults). Must be picklable (a module-level class or function).
Typed loosely here so that this module needs nothing of :mod:`.resources`."""
