"""The resource model and the composition of the control basis.

A robot has *sensors* and *effectors* (from its ``robot.toml``); plugins contribute
*potentials*. A controller is a consistent triple (potential, sensors, effectors); the
control basis is the set of all of them. Controllers are identified by a stable, readable
name: the potential's ``prefix`` and the labels of the resources it binds, e.g.
``grasp(T,1)``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from .control import ControlLaw

from .errors import RobotError


@dataclass(frozen=True)
class ResourceType:
    """A kind of sensor or effector a plugin can provide (e.g. ``contact``, ``finger``).

    ``build`` binds a sensor of this type to a world: for contact sensors,
    ``build(sensor, rng, *, position_noise, normal_noise)`` returns the
    :class:`~controlbasis.contact.ContactSensor` a world reads that sensor's contacts
    through. ``None``: the world that simulates the type reads it itself (a camera, say).
    ``provides`` names a type this one can stand in for (a taxel sensor reports what a
    ``contact`` sensor does): potentials needing that type bind this one too.
    """

    name: str
    kind: Literal["sensor", "effector"]
    description: str = ""
    build: Callable[..., Any] | None = None
    provides: str | None = None


@dataclass(frozen=True)
class Sensor:
    """One sensor of a robot; ``effector`` names the effector it rides on, if any;
    ``parameters`` are its own keys in ``robot.toml`` (a noise model's, say)."""

    name: str
    type: str
    label: str
    effector: str | None = None
    link: str | None = None
    parameters: Mapping[str, Any] = field(default_factory=dict, hash=False, compare=False)


@dataclass(frozen=True)
class Effector:
    """One effector of a robot (a finger, an arm) and the joints it moves."""

    name: str
    type: str
    label: str
    joints: tuple[str, ...] = ()


@dataclass(frozen=True)
class PotentialSpec:
    """An artificial potential and the resources a controller built on it binds.

    If ``paired``, a controller binds a set of *channels* — sensors of ``sensor_type``
    each riding on its own effector of ``effector_type`` — of size ``min_count`` to
    ``max_count`` (``None``: all available). Otherwise it binds a set of sensors of that
    size and one effector of ``effector_type``.

    ``control_law(controller_spec, params)`` builds the runnable controller of one composed
    triple (:class:`~controlbasis.control.Controller`); ``None`` for a potential that only
    names controllers for the supervisor (a plant run elsewhere reports their events).
    """

    name: str
    prefix: str
    sensor_type: str
    effector_type: str
    min_count: int = 1
    max_count: int | None = None
    paired: bool = True
    description: str = ""
    control_law: ControlLaw | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.min_count < 1 or (self.max_count is not None and self.max_count < self.min_count):
            raise ValueError(f"potential {self.name!r}: bad counts {self.min_count}..{self.max_count}")


@dataclass(frozen=True)
class ControllerSpec:
    """A closed-loop controller of the basis: a potential bound to resources."""

    name: str
    potential: str
    sensors: tuple[str, ...]
    effectors: tuple[str, ...]
    labels: tuple[str, ...]

    @property
    def start_event(self) -> str:
        """The controllable event that activates this controller."""
        return f"start:{self.name}"

    @property
    def stop_event(self) -> str:
        """The controllable event that deactivates it."""
        return f"stop:{self.name}"

    @property
    def converged_event(self) -> str:
        """The uncontrollable event raised when it reaches an attractor."""
        return f"converged:{self.name}"

    @property
    def failed_event(self) -> str:
        """The uncontrollable event raised when it cannot proceed."""
        return f"failed:{self.name}"

    @property
    def events(self) -> tuple[str, ...]:
        return (self.start_event, self.stop_event, self.converged_event, self.failed_event)


@dataclass(frozen=True)
class ControlBasis:
    """The controllers composed for one robot, in a stable order."""

    robot: str
    controllers: tuple[ControllerSpec, ...] = field(default_factory=tuple)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.controllers)

    def __getitem__(self, name: str) -> ControllerSpec:
        for controller in self.controllers:
            if controller.name == name:
                return controller
        from .errors import ControlBasisError, unknown_name

        raise ControlBasisError(unknown_name("controller", name, self.names, where=self.robot))

    def with_labels(self, labels: tuple[str, ...] | list[str], potential: str | None = None) -> ControllerSpec:
        """The controller binding exactly the resources labelled *labels* (in order), of
        *potential* if given; ControlBasisError if none or several."""
        labels = tuple(labels)
        found = [c for c in self.controllers if c.labels == labels and potential in (None, c.potential)]
        if len(found) != 1:
            from .errors import ControlBasisError

            what = "no controller" if not found else f"{len(found)} controllers ({', '.join(c.name for c in found)})"
            raise ControlBasisError(f"{self.robot}: {what} binds {', '.join(labels)}"
                                    + (f" with potential {potential!r}" if potential else ""))
        return found[0]

    def __iter__(self):
        return iter(self.controllers)

    def __len__(self) -> int:
        return len(self.controllers)


def _subsets(items: list, low: int, high: int | None):
    high = len(items) if high is None else min(high, len(items))
    # Order by size, then lexicographically by position: (T,1), (T,2), (1,2), (T,1,2).
    for size in range(low, high + 1):
        yield from itertools.combinations(items, size)


def compose_basis(
    robot: str,
    sensors: tuple[Sensor, ...],
    effectors: tuple[Effector, ...],
    potentials: list[PotentialSpec],
    types: Mapping[str, ResourceType] | None = None,
) -> ControlBasis:
    """Every consistent (potential, sensors, effectors) triple, as a :class:`ControlBasis`.
    A resource is of the type a potential needs if its type is that type or, in *types*,
    ``provides`` it."""
    types = types or {}

    def is_a(resource, needed: str) -> bool:
        return resource.type == needed or getattr(types.get(resource.type), "provides", None) == needed

    by_name = {e.name: e for e in effectors}
    controllers: list[ControllerSpec] = []
    for potential in potentials:
        matching = [s for s in sensors if is_a(s, potential.sensor_type)]
        if potential.paired:
            channels = [
                (s, by_name[s.effector])
                for s in matching
                if s.effector in by_name and is_a(by_name[s.effector], potential.effector_type)
            ]
            for subset in _subsets(channels, potential.min_count, potential.max_count):
                if len({e.name for _, e in subset}) < len(subset):
                    continue  # two sensors on one effector: a controller binds an effector once
                labels = tuple(e.label for _, e in subset)
                controllers.append(
                    ControllerSpec(
                        name=f"{potential.prefix}({','.join(labels)})",
                        potential=potential.name,
                        sensors=tuple(s.name for s, _ in subset),
                        effectors=tuple(e.name for _, e in subset),
                        labels=labels,
                    )
                )
        else:
            targets = [e for e in effectors if is_a(e, potential.effector_type)]
            for subset in _subsets(matching, potential.min_count, potential.max_count):
                for effector in targets:
                    labels = tuple(s.label for s in subset) + (effector.label,)
                    sensed = ",".join(s.label for s in subset)
                    controllers.append(
                        ControllerSpec(
                            name=f"{potential.prefix}({sensed}->{effector.label})",
                            potential=potential.name,
                            sensors=tuple(s.name for s in subset),
                            effectors=(effector.name,),
                            labels=labels,
                        )
                    )
    _refuse_duplicate_names(robot, controllers)
    return ControlBasis(robot=robot, controllers=tuple(controllers))


def _refuse_duplicate_names(robot: str, controllers: list[ControllerSpec]) -> None:
    """Controller names identify controllers: two with one name is a :class:`RobotError`
    naming the potentials and the resources of both."""
    first: dict[str, ControllerSpec] = {}
    for c in controllers:
        other = first.setdefault(c.name, c)
        if other is c:
            continue
        if other.potential != c.potential:
            why = f"potentials {other.potential!r} and {c.potential!r} share the prefix of the name"
        elif set(other.effectors) == set(c.effectors):
            why = (f"potential {c.potential!r} binds one sensor per effector, and an effector carries "
                   f"two of its sensors")
        else:
            why = f"potential {c.potential!r} gives both the same labels"
        raise RobotError(
            f"{robot}: controller {c.name!r} is composed twice: by potential {other.potential!r} from sensors "
            f"{', '.join(other.sensors)} and effectors {', '.join(other.effectors)}, and by potential "
            f"{c.potential!r} from sensors {', '.join(c.sensors)} and effectors {', '.join(c.effectors)} ({why})"
        )
