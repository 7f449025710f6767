"""What experiment and benchmark plugins contribute (see ``cb_experiments``, ``cb_benchmarks``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel

from .validation import StrictModel

if TYPE_CHECKING:
    from .kernel import Kernel
    from .schedule import Schedule


class NoParameters(StrictModel):
    """The parameter model of an experiment that takes no ``[parameters]``."""


@dataclass(frozen=True)
class ExperimentSpec:
    """An experiment kind: ``run(context) -> summary dict`` (*context* a
    :class:`~controlbasis.runs.RunContext`) and its parameter model.

    ``learners`` names the learners its stages may unlock (``None``: any name). ``world``
    is the model of the schedule's ``[world]`` table, which ``controlbasis check`` and the
    runner validate as they do ``[parameters]`` (``None``: the experiment reads the table
    itself, unchecked). ``check(kernel, schedule, parameters)``, given the validated
    parameters, raises :class:`~controlbasis.errors.ScheduleError` for what the models
    cannot see (a controller name the robot's basis lacks, a robot the experiment cannot
    simulate); ``controlbasis check`` and the runner call it before anything runs.
    """

    name: str
    run: Callable[..., dict[str, Any]]  # run(context: controlbasis.runs.RunContext)
    parameters: type[BaseModel] = NoParameters
    learners: tuple[str, ...] | None = ()
    description: str = ""
    world: type[BaseModel] | None = None
    check: Callable[[Kernel, Schedule, BaseModel], None] | None = None


@dataclass(frozen=True)
class BenchmarkSpec:
    """A named benchmark: ``run(**options) -> JSON-ready dict``, which ``controlbasis bench
    NAME`` calls with the spec's ``options``."""

    name: str
    run: Callable[..., dict[str, Any]]
    description: str = ""
    options: dict[str, Any] = field(default_factory=dict)
