"""Mission files: pydantic models for the TOML files in ``missions/``.

A mission is one takeoff, a list of blocks, one landing. A block flies one
controller through a waypoint list ``repeats`` times (each repetition is a
*trial*); before every trial the vehicle is brought back to ``start`` with
the same controller (an unscored reposition segment).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from gcs.config import ConfigError, load_toml_model
from gcs.types import Target

MissionKind = Literal["stage_a", "stage_b", "phase2", "custom"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Completion(_Strict):
    """When a segment ends (the GCS's own completion rule, used to advance)."""

    tolerance_m: float = Field(0.5, gt=0, description="reach tolerance: a segment counts as reached inside it (m)")
    hold_tolerance_m: float | None = Field(
        None, gt=0, description="radius to hold within for hold_s before advancing (m); default tolerance_m")
    yaw_tolerance_rad: float = Field(math.pi, gt=0, description="heading tolerance for the hold (rad)")
    hold_s: float = Field(1.0, ge=0, description="time to stay within tolerance before advancing (s)")
    timeout_s: float = Field(20.0, gt=0, description="segment ends unreached after this (s)")
    advance: Literal["on_hold", "fixed"] = Field(
        "on_hold", description="on_hold: advance once held; fixed: every segment lasts segment_s")
    segment_s: float = Field(12.0, gt=0, description="segment length when advance = 'fixed' (s)")

    @property
    def hold_radius_m(self) -> float:
        return self.tolerance_m if self.hold_tolerance_m is None else self.hold_tolerance_m

    @model_validator(mode="after")
    def _fits(self) -> "Completion":
        if self.hold_tolerance_m is not None and self.hold_tolerance_m > self.tolerance_m:
            raise ValueError(f"hold_tolerance_m={self.hold_tolerance_m} must not exceed tolerance_m={self.tolerance_m}")
        if self.advance == "on_hold" and self.hold_s >= self.timeout_s:
            raise ValueError(f"hold_s={self.hold_s} must be shorter than timeout_s={self.timeout_s}")
        return self


class Waypoint(_Strict):
    position: tuple[float, float, float] = Field(description="world x, y, z (m)")
    yaw_deg: float = Field(0.0, ge=-360, le=360, description="heading, CCW positive (deg)")
    name: str = ""
    tolerance_m: float | None = Field(None, gt=0)
    hold_s: float | None = Field(None, ge=0)
    timeout_s: float | None = Field(None, gt=0)

    @property
    def target(self) -> Target:
        return Target(tuple(float(v) for v in self.position), math.radians(self.yaw_deg))  # type: ignore[arg-type]

    def completion(self, defaults: Completion) -> Completion:
        upd = {k: v for k, v in (("tolerance_m", self.tolerance_m), ("hold_s", self.hold_s),
                                  ("timeout_s", self.timeout_s)) if v is not None}
        return defaults.model_copy(update=upd)


class Block(_Strict):
    controller: str = Field(description="layered | compact | aggressive")
    preset: str | None = Field(None, description="controller preset name or path; default per vehicle")
    repeats: int = Field(1, ge=1, le=1000)
    label: str = Field("", description="e.g. SW (single waypoint) or MW (multi-waypoint)")
    waypoints: list[Waypoint] = Field(min_length=1)


class Limits(_Strict):
    """Applied by the GCS to every command before it is sent."""

    max_xy_speed_mps: float = Field(1.0, gt=0)
    max_z_speed_mps: float = Field(0.5, gt=0)
    max_yaw_rate_radps: float = Field(1.0, gt=0)


class Geofence(_Strict):
    min: tuple[float, float, float] = (-3.0, -3.0, 0.0)
    max: tuple[float, float, float] = (3.0, 3.0, 2.5)
    breach_margin_m: float = Field(0.3, ge=0, description="land when this far outside the fence (m)")
    brake_time_s: float = Field(
        1.0, gt=0, description="outward speed is capped at (distance to the face) / brake_time_s, so the "
        "vehicle can stop at the face despite its response time and command delay (s)")

    @model_validator(mode="after")
    def _ordered(self) -> "Geofence":
        for axis, lo, hi in zip("xyz", self.min, self.max):
            if hi <= lo:
                raise ValueError(f"geofence max.{axis}={hi} must be greater than min.{axis}={lo}")
        return self

    def contains(self, p: tuple[float, float, float], margin: float = 0.0) -> bool:
        return all(lo - margin <= v <= hi + margin for v, lo, hi in zip(p, self.min, self.max))


class Preflight(_Strict):
    min_battery_pct: float = Field(30.0, ge=0, le=100)
    max_pose_age_s: float = Field(0.5, gt=0)
    pose_wait_s: float = Field(5.0, gt=0, description="how long to wait for a first pose (s)")


class Safety(_Strict):
    stale_pose_s: float = Field(0.25, gt=0, description="pose older than this: hover (zero command)")
    stale_land_s: float = Field(2.0, gt=0, description="still stale after this long: land")
    link_timeout_s: float = Field(3.0, gt=0, description="vehicle unheard for this long: land")
    min_battery_pct: float = Field(15.0, ge=0, le=100, description="land when the battery drops below")

    @model_validator(mode="after")
    def _order(self) -> "Safety":
        if self.stale_land_s <= self.stale_pose_s:
            raise ValueError(f"stale_land_s={self.stale_land_s} must exceed stale_pose_s={self.stale_pose_s}")
        return self


class Start(_Strict):
    position: tuple[float, float, float] = (0.0, 0.0, 1.0)
    yaw_deg: float = 0.0
    completion: Completion = Completion(tolerance_m=0.15, hold_s=1.0, timeout_s=20.0)

    @property
    def target(self) -> Target:
        return Target(tuple(float(v) for v in self.position), math.radians(self.yaw_deg))  # type: ignore[arg-type]


class Mission(_Strict):
    name: str
    kind: MissionKind = "custom"
    description: str = ""
    protocol: str | None = Field(None, description="evaluation protocol file, relative to the mission file")
    scenario: str = Field("none", description="disturbance scenario for simulated/emulated vehicles")
    rate_hz: float = Field(20.0, ge=1, le=500, description="control loop rate (Hz)")
    pose_delay_samples: int = Field(0, ge=0, le=100, description="read the pose buffer this many samples back")
    takeoff_height_m: float = Field(1.0, gt=0, le=10)
    completion: Completion = Completion()
    limits: Limits = Limits()
    geofence: Geofence = Geofence()
    preflight: Preflight = Preflight()
    safety: Safety = Safety()
    start: Start = Start()
    blocks: list[Block] = Field(min_length=1)

    source: Path | None = Field(None, exclude=True, description="file this mission was read from")

    @field_validator("scenario")
    @classmethod
    def _known_scenario(cls, v: str) -> str:
        from gcs.sim.disturbance import SCENARIOS
        if v not in SCENARIOS:
            raise ValueError(f"unknown scenario {v!r} (known: {', '.join(SCENARIOS)})")
        return v

    @model_validator(mode="after")
    def _inside_fence(self) -> "Mission":
        pts = [("start.position", self.start.position)]
        for bi, b in enumerate(self.blocks):
            for wi, w in enumerate(b.waypoints):
                pts.append((f"blocks.{bi}.waypoints.{wi}.position", w.position))
        for where, p in pts:
            if not self.geofence.contains(p):
                raise ValueError(f"{where} = {list(p)} lies outside the geofence {list(self.geofence.min)}..{list(self.geofence.max)}")
            if p[2] <= 0:
                raise ValueError(f"{where} = {list(p)} is not above the floor (z must be > 0)")
        return self

    @property
    def protocol_path(self) -> Path | None:
        if self.protocol is None:
            return None
        p = Path(self.protocol)
        if not p.is_absolute() and self.source is not None:
            p = self.source.parent / p
        return p

    def segment_count(self) -> int:
        return sum(b.repeats * len(b.waypoints) for b in self.blocks)


MISSION_DIR = Path(__file__).resolve().parents[2] / "missions"


def resolve_mission_path(name_or_path: str | Path) -> Path:
    """A path, or the name of a shipped mission (``stage_a``, ``stage_b``, ...)."""
    p = Path(name_or_path)
    if p.exists():
        return p
    for cand in (MISSION_DIR / f"{name_or_path}.toml", MISSION_DIR / str(name_or_path)):
        if cand.exists():
            return cand
    known = ", ".join(sorted(f.stem for f in MISSION_DIR.glob("*.toml"))) if MISSION_DIR.exists() else ""
    raise ConfigError(f"{name_or_path}: no such mission file (shipped missions: {known})")


def load_mission(name_or_path: str | Path) -> Mission:
    path = resolve_mission_path(name_or_path)
    m = load_toml_model(path, Mission, section="mission")
    m.source = path.resolve()
    if m.protocol_path is not None and not m.protocol_path.exists():
        raise ConfigError(f"{path}: mission.protocol = {m.protocol!r}: file not found ({m.protocol_path})")
    return m
