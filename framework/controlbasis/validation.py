"""Turning pydantic validation errors into one clear controlbasis message."""

from __future__ import annotations

import tomllib
import typing
from pathlib import Path
from typing import Any, TypeVar

import pydantic

from .errors import ControlBasisError, did_you_mean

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


def describe_validation_error(source: str, exc: pydantic.ValidationError,
                              model: type[pydantic.BaseModel] | None = None) -> str:
    """One message: file, key path, what is wrong, the bad value; and how many more. With
    the *model* validated against, an unknown key gets a did-you-mean among the keys its
    table takes."""
    errors = exc.errors(include_url=False)
    # A misspelt key is also a missing one; the unknown key is the one that says why.
    first = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    # Discriminated unions add the tag to the location; it helps nobody in a message.
    loc = tuple(p for p in first["loc"] if not (isinstance(p, str) and p.startswith("function-")))
    message = first["msg"]
    if first["type"] == "extra_forbidden":
        message = "unknown key"
        if model is not None and loc and isinstance(loc[-1], str):
            message += did_you_mean(loc[-1], _keys_at(model, first["loc"][:-1]))
    elif first["type"] == "value_error":  # a validator's own message, without pydantic's prefix
        message = message.removeprefix("Value error, ")
    value = first.get("input")
    shown = "" if isinstance(value, (dict, list)) or first["type"] == "missing" else f" (got {value!r})"
    more = f" [and {len(errors) - 1} more error(s)]" if len(errors) > 1 else ""
    return f"{source}: {key_path(loc)}: {message}{shown}{more}"


def _keys_at(model: type[pydantic.BaseModel], loc: tuple) -> set[str]:
    """The keys of the table at *loc* in data validated by *model*, as far as its
    annotations tell (lists, tuples, optionals, unions and dicts of models followed; a
    union's tag in *loc* skipped); empty where they do not."""
    models: list[type[pydantic.BaseModel]] = [model]
    dict_key_next = False
    for part in loc:
        if isinstance(part, int) or dict_key_next:
            dict_key_next = False
            continue
        found = [annotation for annotation in (_field(m, part) for m in models) if annotation is not None]
        if not found:
            if len(models) > 1 or str(part).startswith("function-"):
                continue  # a union's tag
            return set()
        models, dict_key_next = _models_in(found)
        if not models:
            return set()
    return {field.alias or name for m in models for name, field in m.model_fields.items()}


def _field(model: type[pydantic.BaseModel], key: str) -> Any:
    """The annotation of *model*'s field named or aliased *key*, or None."""
    for name, field in model.model_fields.items():
        if key in (name, field.alias):
            return field.annotation
    return None


def _models_in(annotations: list[Any]) -> tuple[list[type[pydantic.BaseModel]], bool]:
    """The models inside *annotations*, and whether they are a dict's values."""
    models, is_dict = [], False
    pending = list(annotations)
    while pending:
        annotation = pending.pop()
        if isinstance(annotation, type) and issubclass(annotation, pydantic.BaseModel):
            models.append(annotation)
            continue
        args = typing.get_args(annotation)
        if typing.get_origin(annotation) is dict and len(args) == 2:
            is_dict = True
            args = args[1:]
        elif typing.get_origin(annotation) is typing.Annotated:
            args = args[:1]
        pending.extend(args)
    return models, is_dict


def validate(model: type[Model], data: Any, source: str, error: type[ControlBasisError]) -> Model:
    """Validate *data* against *model*, raising *error* with one clear message."""
    try:
        return model.model_validate(data)
    except pydantic.ValidationError as exc:
        raise error(describe_validation_error(source, exc, model)) from None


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
