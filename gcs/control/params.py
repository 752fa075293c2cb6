"""Every controller parameter, with units in the field names, in one place.

The models are the single source of truth; numbers live in the preset files
under ``gcs/control/presets/`` (``<controller>_<vehicle>.toml``, one table named
after the controller kind). Controllers copy these values into plain
attributes at construction so the hot path never touches pydantic.

Conventions: ``*_per_s`` gains multiply a position error (m) and give a
velocity (m/s); dimensionless ``kd_*`` / ``k_*_v`` gains multiply a velocity.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from gcs.config import ConfigError, read_toml, validate_model

PRESET_DIR = Path(__file__).parent / "presets"


class CommandLimits(BaseModel):
    """Saturation of the bounded body-velocity interface (shared by all controllers)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    v_max_xy_mps: float = Field(gt=0, description="horizontal command norm limit (m/s)")
    v_max_z_mps: float = Field(gt=0, description="vertical command limit (m/s)")
    yaw_rate_max_radps: float = Field(gt=0, description="yaw-rate command limit (rad/s)")
    max_dt_s: float = Field(
        default=0.5, gt=0,
        description="longest step integrated at once (s); a larger dt (a stalled loop) is clipped to this",
    )


class LayeredParams(CommandLimits):
    """Section III of the paper: approach (eq. 2), law (eq. 3), bias (eq. 3b),
    terminal terms (eq. 4), supervisor (eqs. 5-6), yaw channel, blending."""

    # --- approach generator: minimum-jerk reference + fade-out (eq. 2)
    v_approach_xy_mps: float = Field(gt=0, description="peak horizontal speed of the min-jerk reference (m/s)")
    v_approach_z_mps: float = Field(gt=0, description="peak vertical speed of the reference (m/s)")
    a_approach_mps2: float = Field(gt=0, description="peak acceleration of the reference (m/s^2)")
    T_approach_min_s: float = Field(ge=0, description="shortest reference duration (s)")
    r_term_m: float = Field(ge=0, description="alpha(rho) = 0 for rho <= r_term (m)")
    r_fade_m: float = Field(gt=0, description="alpha(rho) = 1 for rho >= r_fade (m)")

    # --- translational law (eq. 3), per mode
    kp_transit_per_s: float = Field(ge=0, description="reference-tracking gain in T (1/s)")
    kd_transit: float = Field(ge=0, description="velocity damping in T (-)")
    kp_capture_per_s: float = Field(ge=0, description="reference-tracking gain in C (1/s)")
    kd_capture: float = Field(ge=0, description="velocity damping in C (-)")
    kp_settle_per_s: float = Field(ge=0, description="reference-tracking gain in S (1/s)")
    kd_settle: float = Field(ge=0, description="velocity damping in S (-)")

    # --- terminal capture / settle corrections (eq. 4), on e_t = p_t - p
    k_capture_per_s: float = Field(ge=0, description="capture correction K_C (1/s)")
    k_capture_v: float = Field(ge=0, description="capture damping K_C,v (-)")
    k_settle_per_s: float = Field(ge=0, description="settle correction K_S (1/s)")
    k_settle_v: float = Field(ge=0, description="settle damping K_S,v (-)")

    # --- persistent-bias state (eq. 3b)
    lambda_bias_per_s: float = Field(ge=0, description="leak rate Lambda_d (1/s)")
    gamma_bias_per_s2: float = Field(ge=0, description="integration gain Gamma_d (1/s^2)")
    bias_max_mps: float = Field(ge=0, description="norm bound of the bias estimate (m/s)")
    bias_transit_scale: float = Field(
        ge=0, le=1, description="fraction of Gamma_d used in T (0 = frozen during transit)"
    )
    bias_keep_on_reset: bool = Field(
        default=True, description="carry the bias estimate across waypoint switches (wind persists)"
    )

    # --- supervisor (eqs. 5-6)
    r_in_m: float = Field(gt=0, description="T -> C entry radius (m)")
    r_settle_m: float = Field(gt=0, description="settle candidate radius r_s (m)")
    s_settle_mps: float = Field(gt=0, description="settle candidate speed s_s (m/s)")
    T_settle_s: float = Field(ge=0, description="dwell time in the candidate region before S (s)")
    r_out_m: float = Field(gt=0, description="S -> C exit radius (m), > r_settle")
    s_out_mps: float = Field(gt=0, description="S -> C exit speed (m/s), > s_settle")
    r_far_m: float = Field(gt=0, description="C -> T exit radius (m), > r_in")
    blend_time_s: float = Field(ge=0, description="time for a mode weight to ramp 0 -> 1 (s)")
    max_cmd_jump_mps: float = Field(gt=0, description="bound on the change of the body velocity command per step (m/s)")

    # --- yaw channel
    kp_yaw_per_s: float = Field(ge=0, description="yaw error gain (1/s)")
    kd_yaw: float = Field(ge=0, description="yaw-rate damping (-)")
    yaw_capture_scale: float = Field(
        ge=0, le=1, description="yaw authority kept while capture (C) is active (-)"
    )

    @model_validator(mode="after")
    def _consistent(self) -> "LayeredParams":
        _require(self.r_fade_m > self.r_term_m, "r_fade_m", self.r_fade_m, f"must be > r_term_m ({self.r_term_m})")
        _require(self.r_out_m > self.r_settle_m, "r_out_m", self.r_out_m, f"must be > r_settle_m ({self.r_settle_m})")
        _require(self.s_out_mps > self.s_settle_mps, "s_out_mps", self.s_out_mps,
                 f"must be > s_settle_mps ({self.s_settle_mps})")
        _require(self.r_settle_m < self.r_in_m, "r_settle_m", self.r_settle_m, f"must be < r_in_m ({self.r_in_m})")
        _require(self.r_far_m > self.r_in_m, "r_far_m", self.r_far_m, f"must be > r_in_m ({self.r_in_m})")
        _require(self.v_approach_xy_mps <= self.v_max_xy_mps, "v_approach_xy_mps", self.v_approach_xy_mps,
                 f"must be <= v_max_xy_mps ({self.v_max_xy_mps})")
        _require(self.v_approach_z_mps <= self.v_max_z_mps, "v_approach_z_mps", self.v_approach_z_mps,
                 f"must be <= v_max_z_mps ({self.v_max_z_mps})")
        _require(self.bias_max_mps <= self.v_max_xy_mps, "bias_max_mps", self.bias_max_mps,
                 f"must be <= v_max_xy_mps ({self.v_max_xy_mps})")
        return self


class CompactParams(CommandLimits):
    """Compact classical baseline: PID on e_t = p_t - p with velocity damping."""

    kp_per_s: float = Field(ge=0, description="proportional gain (1/s)")
    ki_per_s2: float = Field(ge=0, description="integral gain (1/s^2)")
    kd: float = Field(ge=0, description="velocity damping (-)")
    i_max_mps: float = Field(ge=0, description="norm clamp of the integral term (m/s)")
    i_zone_m: float = Field(gt=0, description="integrate while |e_t| <= i_zone (m) ...")
    i_speed_mps: float = Field(ge=0, description="... or while the speed |v| <= i_speed (m/s)")
    k_aw_per_s: float = Field(ge=0, description="bleed rate of the integral while the command saturates (1/s)")
    kp_yaw_per_s: float = Field(ge=0, description="yaw error gain (1/s)")
    kd_yaw: float = Field(ge=0, description="yaw-rate damping (-)")

    @model_validator(mode="after")
    def _consistent(self) -> "CompactParams":
        _require(self.i_max_mps <= self.v_max_xy_mps, "i_max_mps", self.i_max_mps,
                 f"must be <= v_max_xy_mps ({self.v_max_xy_mps})")
        return self


class AggressiveParams(CommandLimits):
    """Aggressive fast-approach baseline: high P straight at the target, no terminal logic."""

    kp_per_s: float = Field(gt=0, description="proportional gain (1/s)")
    kd: float = Field(ge=0, description="(small) velocity damping (-)")
    kp_yaw_per_s: float = Field(ge=0, description="yaw error gain (1/s)")
    kd_yaw: float = Field(ge=0, description="yaw-rate damping (-)")


PARAMS_BY_KIND: dict[str, type[CommandLimits]] = {
    "layered": LayeredParams,
    "compact": CompactParams,
    "aggressive": AggressiveParams,
}


def _require(ok: bool, field: str, value: object, why: str) -> None:
    if not ok:
        raise ValueError(f"{field} = {value!r}: {why}")


def preset_path(kind: str, preset: str | Path | None, vehicle: str) -> Path:
    """Resolve a preset: a path to a .toml file, a preset name, or ``<kind>_<vehicle>``."""
    if preset is not None and (isinstance(preset, Path) or str(preset).endswith(".toml")):
        return Path(preset)
    name = str(preset) if preset is not None else f"{kind}_{vehicle}"
    p = PRESET_DIR / f"{name}.toml"
    if not p.exists():
        known = ", ".join(sorted(f.stem for f in PRESET_DIR.glob("*.toml")))
        raise ConfigError(f"unknown controller preset {name!r} (known: {known})")
    return p


def load_params(
    kind: str, preset: str | Path | None = None, vehicle: str = "tello", **overrides: Any
) -> CommandLimits:
    """Load the ``[kind]`` table of a preset file, apply overrides, validate.

    Raises ``ConfigError`` with a one-line message naming file, field and value.
    """
    if kind not in PARAMS_BY_KIND:
        raise ConfigError(f"unknown controller kind {kind!r} (known: {', '.join(PARAMS_BY_KIND)})")
    path = preset_path(kind, preset, vehicle)
    data = read_toml(path)
    if kind not in data:
        raise ConfigError(f"{path}: missing table [{kind}]")
    table = dict(data[kind])
    source = f"{path} [{kind}]"
    if overrides:
        table.update(overrides)
        source += f" (overrides: {', '.join(sorted(overrides))})"
    return validate_model(PARAMS_BY_KIND[kind], table, source)
