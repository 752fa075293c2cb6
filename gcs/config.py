"""Loading TOML files into pydantic models with errors a user can act on."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

M = TypeVar("M", bound=BaseModel)


class ConfigError(ValueError):
    """A config, preset, mission or protocol file is wrong; the message says where and why."""


def describe_validation_error(source: str, err: ValidationError) -> str:
    """One line per problem: ``file: field.path = value: reason``."""
    parts = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e.get("loc", ())) or "(top level)"
        msg = e.get("msg", "invalid")
        if "input" in e and e.get("type") != "missing":
            value = e["input"]
            shown = repr(value) if not isinstance(value, dict) else "{...}"
            if len(shown) > 60:
                shown = shown[:57] + "..."
            parts.append(f"{source}: {loc} = {shown}: {msg}")
        else:
            parts.append(f"{source}: {loc}: {msg}")
    return "; ".join(parts)


def read_toml(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{p}: file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{p}: is a directory, expected a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None


def validate_model(model: type[M], data: dict[str, Any], source: str) -> M:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(describe_validation_error(source, exc)) from None


def load_toml_model(path: str | Path, model: type[M], section: str | None = None) -> M:
    """Read ``path`` (optionally one top-level table of it) into ``model``."""
    data = read_toml(path)
    source = str(path)
    if section is not None:
        if section not in data:
            raise ConfigError(f"{path}: missing table [{section}]")
        data = data[section]
        source = f"{path} [{section}]"
    return validate_model(model, data, source)
