"""What experiment and benchmark plugins contribute (see ``cb_experiments``, ``cb_benchmarks``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ConfigDict

from .parallel import ExecutorConfig, resumable_map

if TYPE_CHECKING:
    from .kernel import Kernel
    from .schedule import Schedule


CHECKPOINTS = "checkpoints"  # the folder of a run's saved task results (RunContext.map)


class NoParameters(BaseModel):
    """The parameter model of an experiment that takes no ``[parameters]``."""

    model_config = ConfigDict(extra="forbid", frozen=True)


@dataclass(frozen=True)
class RunContext:
    """Everything an experiment's ``run`` receives.

    ``parameters`` and ``world`` are the schedule's ``[parameters]`` and ``[world]`` tables,
    validated by the spec's models (``world`` is None for a spec without one). ``executor``
    runs the experiment's independent work: :meth:`map` (results that survive a kill), or
    ``map_tasks(f, tasks, context.executor)``. With ``resume``, the experiment continues
    from the checkpoints it left in ``out``: those :meth:`resumable` accepts.
    """

    kernel: Kernel
    schedule: Schedule
    parameters: BaseModel
    out: Path
    seed: int
    resume: bool = False
    executor: ExecutorConfig = ExecutorConfig("serial")
    progress: bool = True
    world: BaseModel | None = None
    claimed_ns: int = 0  # when the run claimed ``out`` (see controlbasis.runner.claim_run)

    @property
    def workers(self) -> int:
        return self.executor.workers

    def resumable(self, path: Path) -> bool:
        """Whether this run may continue from *path*, a file it saves to resume from: with
        ``resume``, *path* exists and was written since the run claimed ``out``. A file an
        earlier run left there (another seed, say, killed in a later phase) is not. Ask this,
        not ``resume and path.exists()``."""
        if not self.resume:
            return False
        try:
            return Path(path).stat().st_mtime_ns >= self.claimed_ns
        except FileNotFoundError:
            return False

    def map(self, function: Callable, items, phase: str, *, on_result: Callable | None = None) -> list:
        """``[function(item) for item in items]`` on ``executor``, each result saved in
        ``out/checkpoints/<phase>/`` as it arrives: a resumed run does not run again the
        tasks that finished before the kill. Results must be JSON data and numpy arrays, and are
        returned as read back from those files (see :func:`~controlbasis.parallel.resumable_map`). The
        runner removes ``out/checkpoints`` once the summary is written."""
        folder = self.out / CHECKPOINTS / phase
        return resumable_map(function, items, folder, self.executor,
                             resume=self.resumable(folder / "tasks.json"), on_result=on_result)


@dataclass(frozen=True)
class ExperimentSpec:
    """An experiment kind: ``run(context) -> summary dict`` and its parameter model.

    ``learners`` names the learners its stages may unlock (``None``: any name). ``world``
    is the model of the schedule's ``[world]`` table, which ``controlbasis check`` and the
    runner validate as they do ``[parameters]`` (``None``: the experiment reads the table
    itself, unchecked). ``check(kernel, schedule, parameters)``, given the validated
    parameters, raises :class:`~controlbasis.errors.ScheduleError` for what the models
    cannot see (a controller name the robot's basis lacks, a robot the experiment cannot
    simulate); ``controlbasis check`` and the runner call it before anything runs.
    """

    name: str
    run: Callable[[RunContext], dict[str, Any]]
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
