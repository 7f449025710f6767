"""Robot descriptions: ``robots/NAME/robot.toml``, validated at the boundary.

A robot is data, never code: a URDF and a list of resources. The ``[parameters]`` table
is free-form and read by the plugin that simulates or drives the robot; ``[sources]``
cites where each number comes from.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .errors import RobotError, unknown_name
from .paths import robots_dir
from .resources import Effector, Sensor
from .validation import read_toml, validate

_NAME = r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class EffectorModel(_Strict):
    name: str = Field(pattern=_NAME)
    type: str
    label: str = Field(pattern=_NAME)
    joints: tuple[str, ...] = ()


class SensorModel(_Strict):
    name: str = Field(pattern=_NAME)
    type: str
    label: str = Field(pattern=_NAME)
    effector: str | None = None
    link: str | None = None


class RobotModel(_Strict):
    """The contents of ``robot.toml``."""

    name: str = Field(pattern=_NAME)
    description: str = ""
    urdf: str | None = None
    effectors: tuple[EffectorModel, ...] = ()
    sensors: tuple[SensorModel, ...] = ()
    parameters: dict[str, Any] = Field(default_factory=dict)
    sources: dict[str, str] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _consistent(self) -> "RobotModel":
        for kind, items in (("effector", self.effectors), ("sensor", self.sensors)):
            names = [i.name for i in items]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"duplicate {kind} names {dup}")
        effector_names = [e.name for e in self.effectors]
        for sensor in self.sensors:
            if sensor.effector is not None and sensor.effector not in effector_names:
                raise ValueError(unknown_name("effector", sensor.effector, effector_names,
                                              where=f"sensor {sensor.name!r}"))
        return self


class Robot:
    """A loaded robot: its validated description and the folder it came from."""

    def __init__(self, model: RobotModel, directory: Path | None = None):
        self.model = model
        self.directory = directory
        self.sensors = tuple(Sensor(s.name, s.type, s.label, s.effector, s.link) for s in model.sensors)
        self.effectors = tuple(Effector(e.name, e.type, e.label, tuple(e.joints)) for e in model.effectors)

    @property
    def name(self) -> str:
        return self.model.name

    @property
    def parameters(self) -> dict[str, Any]:
        return dict(self.model.parameters)

    @property
    def urdf_path(self) -> Path | None:
        if self.model.urdf is None or self.directory is None:
            return None
        return self.directory / self.model.urdf

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, sensors={len(self.sensors)}, effectors={len(self.effectors)})"


def available_robots() -> list[str]:
    root = robots_dir()
    return sorted(p.parent.name for p in root.glob("*/robot.toml")) if root.is_dir() else []


def load_robot(name_or_path: str | Path) -> Robot:
    """Load ``robots/NAME/robot.toml`` (or a folder / file path: absolute, with a folder
    part, or starting ``./``) and validate it."""
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" and candidate.is_file():
        path = candidate
    elif (candidate / "robot.toml").is_file() and (candidate.is_absolute() or len(candidate.parts) > 1
                                                   or str(name_or_path).startswith(("./", "../"))):
        path = candidate / "robot.toml"
    else:
        path = robots_dir() / str(name_or_path) / "robot.toml"
        if not path.is_file():
            raise RobotError(unknown_name("robot", str(name_or_path), available_robots(), where=str(robots_dir())))
    data = read_toml(path, RobotError)
    model = validate(RobotModel, data, str(path), RobotError)
    robot = Robot(model, path.parent)
    if robot.urdf_path is not None and not robot.urdf_path.is_file():
        raise RobotError(f"{path}: urdf: file not found (got {model.urdf!r})")
    return robot
