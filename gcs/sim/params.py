"""Reduced-plant parameters (eq. 1 plus what real inner loops add)."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator

from gcs.config import ConfigError, load_toml_model

PRESET_DIR = Path(__file__).parent / "presets"


class PlantParams(BaseModel):
    """Outer-loop view of a vehicle: p' = v, tau v' = -v + sat(v_cmd) + d(t).

    All delays are pure transport delays; the observation delay is applied by
    reading a bounded history buffer at a fixed offset, as the paper injects it.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "custom"
    tau_xy_s: float = Field(gt=0, description="horizontal velocity time constant (s)")
    tau_z_s: float = Field(gt=0, description="vertical velocity time constant (s)")
    tau_yaw_s: float = Field(gt=0, description="yaw-rate time constant (s)")
    v_max_xy_mps: float = Field(gt=0, description="horizontal speed limit of the command interface (m/s)")
    v_max_z_mps: float = Field(gt=0, description="vertical speed limit (m/s)")
    yaw_rate_max_radps: float = Field(gt=0, description="yaw-rate limit (rad/s)")
    cmd_delay_s: float = Field(ge=0, description="command-to-motion transport delay (s)")
    obs_delay_s: float = Field(ge=0, description="pose/odometry delay (s)")
    pos_noise_std_m: float = Field(ge=0, description="position measurement noise per axis (m, 1 sigma)")
    vel_noise_std_mps: float = Field(ge=0, description="velocity estimate noise per axis (m/s, 1 sigma)")
    yaw_noise_std_rad: float = Field(ge=0, description="heading noise (rad, 1 sigma)")
    wind_coupling: float = Field(
        ge=0, le=1,
        description="fraction of the wind speed that reaches the outer loop as a velocity bias "
        "after the vehicle's own inner velocity loop (dimensionless)",
    )
    substep_s: float = Field(default=0.01, gt=0, le=0.05, description="integration step (s)")

    @model_validator(mode="after")
    def _substep_resolves_dynamics(self) -> "PlantParams":
        if self.substep_s > min(self.tau_xy_s, self.tau_z_s, self.tau_yaw_s):
            raise ValueError(
                f"substep_s={self.substep_s} must not exceed the smallest time constant "
                f"({min(self.tau_xy_s, self.tau_z_s, self.tau_yaw_s)} s)"
            )
        return self

    def with_extra_obs_delay(self, extra_s: float) -> "PlantParams":
        return self.model_copy(update={"obs_delay_s": self.obs_delay_s + extra_s})


def load_plant_preset(name_or_path: str | Path) -> PlantParams:
    """A named preset (``tello``, ``px4``) or a path to a TOML file with a [plant] table."""
    p = Path(name_or_path)
    if p.suffix != ".toml":
        p = PRESET_DIR / f"{name_or_path}.toml"
        if not p.exists():
            known = ", ".join(sorted(f.stem for f in PRESET_DIR.glob("*.toml")))
            raise ConfigError(f"unknown plant preset {name_or_path!r} (known: {known})")
    return load_toml_model(p, PlantParams, section="plant")
