"""Outer-loop controllers behind one interface (:class:`gcs.control.base.Controller`).

Build by name with :func:`make_controller`; parameters come from the preset
files in ``gcs/control/presets/`` (``<kind>_<vehicle>.toml``), with keyword
overrides validated by the same pydantic model.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gcs.config import ConfigError
from gcs.control.aggressive import AggressiveController
from gcs.control.base import Controller
from gcs.control.compact import CompactController
from gcs.control.layered import LayeredController
from gcs.control.params import AggressiveParams, CompactParams, LayeredParams, load_params

_CONTROLLERS = ("layered", "compact", "aggressive", "layered+map")


def available_controllers() -> tuple[str, ...]:
    """Controller names accepted by :func:`make_controller` (``layered+map`` is benchmark-only)."""
    return _CONTROLLERS


def make_controller(
    name: str, preset: str | Path | None = None, vehicle: str = "tello", *,
    bias_map: str | Path | None = None, **overrides: Any,
) -> Controller:
    """A fresh controller by name.

    ``preset`` is a preset name (``layered_px4``) or a .toml path; by default
    ``<kind>_<vehicle>``. ``overrides`` replace single fields (validated).
    ``layered+map`` needs ``bias_map=<path to .npz>``. Errors are ``ConfigError``.
    """
    if name not in _CONTROLLERS:
        raise ConfigError(f"unknown controller {name!r} (known: {', '.join(_CONTROLLERS)})")
    kind = "layered" if name == "layered+map" else name
    params = load_params(kind, preset, vehicle, **overrides)
    if name == "layered+map":
        if bias_map is None:
            raise ConfigError("controller 'layered+map' needs bias_map=<path to .npz> (benchmark-only extension)")
        from gcs.control.bias_map import TargetBiasMap

        return LayeredController(params, bias_map=TargetBiasMap.load(bias_map))  # type: ignore[arg-type]
    if bias_map is not None:
        raise ConfigError(f"bias_map is only used by 'layered+map', not {name!r}")
    if kind == "layered":
        return LayeredController(params)  # type: ignore[arg-type]
    if kind == "compact":
        return CompactController(params)  # type: ignore[arg-type]
    return AggressiveController(params)  # type: ignore[arg-type]


__all__ = [
    "Controller", "LayeredController", "CompactController", "AggressiveController",
    "LayeredParams", "CompactParams", "AggressiveParams",
    "make_controller", "available_controllers", "load_params",
]
