"""Turning pydantic validation errors into one clear controlbasis message."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, TypeVar

import pydantic

from .errors import ControlBasisError

Model = TypeVar("Model", bound=pydantic.BaseModel)


def key_path(loc: tuple) -> str:
    """``("stages", 0, "until")`` -> ``stages[0].until``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def describe_validation_error(source: str, exc: pydantic.ValidationError) -> str:
    """One message: file, key path, what is wrong, the bad value; and how many more."""
    errors = exc.errors(include_url=False)
    first = errors[0]
    # Discriminated unions add the tag to the location; it helps nobody in a message.
    loc = tuple(p for p in first["loc"] if not (isinstance(p, str) and p.startswith("function-")))
    message = first["msg"]
    if first["type"] == "extra_forbidden":
        message = "unknown key"
    elif first["type"] == "value_error":  # a validator's own message, without pydantic's prefix
        message = message.removeprefix("Value error, ")
    value = first.get("input")
    shown = "" if isinstance(value, (dict, list)) or first["type"] == "missing" else f" (got {value!r})"
    more = f" [and {len(errors) - 1} more error(s)]" if len(errors) > 1 else ""
    return f"{source}: {key_path(loc)}: {message}{shown}{more}"


def validate(model: type[Model], data: Any, source: str, error: type[ControlBasisError]) -> Model:
    """Validate *data* against *model*, raising *error* with one clear message."""
    try:
        return model.model_validate(data)
    except pydantic.ValidationError as exc:
        raise error(describe_validation_error(source, exc)) from None


def read_toml(path: Path, error: type[ControlBasisError]) -> dict[str, Any]:
    """Parse a TOML file, raising *error* naming the file for any read or parse failure."""
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise error(f"{path}: cannot read file: {reason}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from None
