"""Evaluation protocols: every threshold and window the metrics use.

A protocol is a TOML file under ``protocols/`` validated by :class:`Protocol`.
Nothing in ``gcs.eval`` carries a threshold literal: the reach tolerance, the
late-stage / terminal / hold windows, the Strict (eq. 8) and Grace (eq. 9)
thresholds and windows are all read from here, so the numbers behind a table
are always the numbers in a file under version control.

Times called ``*_window_s`` are "the last N seconds of each segment".
Strict's ``t1_s``/``t2_s`` are seconds since the segment started (the active
waypoint switched), fixed by the protocol before any trial is run.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator

from gcs.config import load_toml_model

_FROZEN = ConfigDict(extra="forbid", frozen=True)


class StrictSpec(BaseModel):
    """Strict completion, eq. (8): bounds that must hold at every sample in [T1, T2]."""

    model_config = _FROZEN

    eps_p_m: float = Field(gt=0, description="position error bound epsilon_p (m)")
    eps_yaw_rad: float = Field(gt=0, description="wrapped yaw error bound epsilon_psi (rad)")
    eps_v_mps: float = Field(gt=0, description="speed bound epsilon_v (m/s)")
    t1_s: float = Field(ge=0, description="window start T1, s after segment start")
    t2_s: float = Field(gt=0, description="window end T2, s after segment start")

    @model_validator(mode="after")
    def _window_ordered(self) -> "StrictSpec":
        if self.t2_s <= self.t1_s:
            raise ValueError(f"t2_s = {self.t2_s} must be greater than t1_s = {self.t1_s}")
        return self


class GraceSpec(BaseModel):
    """Grace completion, eq. (9): some T_g with the tube held for the dwell T_d."""

    model_config = _FROZEN

    r_p_m: float = Field(gt=0, description="tube radius R_p (m)")
    r_yaw_rad: float = Field(gt=0, description="tube yaw half-width R_psi (rad)")
    dwell_s: float = Field(gt=0, description="dwell T_d (s)")


class Protocol(BaseModel):
    """One evaluation protocol (a ``protocols/*.toml`` file)."""

    model_config = _FROZEN

    name: str = Field(min_length=1)
    description: str = ""
    reach_tolerance_m: float = Field(gt=0, description="a segment is reached once e_p <= this (m)")
    late_window_s: float = Field(gt=0, description="late-stage statistics: last N s of each segment")
    terminal_window_s: float = Field(
        gt=0, description="terminal position/yaw error: mean over the last N s of each segment"
    )
    hold_window_s: float = Field(gt=0, description="hold quality (RMS speed): last N s of each segment")
    max_sample_gap_s: float = Field(
        gt=0,
        description="largest gap between samples (s) for a window to count as covered by data",
    )
    segment_s: float | None = Field(
        default=None,
        gt=0,
        description="segment length (s) for headless runs (gcs bench); None = decided by the mission",
    )
    strict: StrictSpec
    grace: GraceSpec

    @model_validator(mode="after")
    def _windows_fit_segment(self) -> "Protocol":
        if self.segment_s is None:
            return self
        for field in ("late_window_s", "terminal_window_s", "hold_window_s"):
            value = getattr(self, field)
            if value > self.segment_s:
                raise ValueError(f"{field} = {value} is longer than segment_s = {self.segment_s}")
        if self.strict.t2_s > self.segment_s:
            raise ValueError(
                f"strict.t2_s = {self.strict.t2_s} lies beyond segment_s = {self.segment_s}"
            )
        return self


PROTOCOLS_DIR = Path(__file__).resolve().parents[2] / "protocols"


def load_protocol(path: str | Path) -> Protocol:
    """Read a protocol TOML file; raises gcs.config.ConfigError naming file, field and value.

    A bare name such as ``"phase1"`` is looked up in the shipped ``protocols/`` folder.
    """
    return load_toml_model(resolve_protocol_path(path), Protocol)


def resolve_protocol_path(path: str | Path) -> Path:
    p = Path(path)
    if p.suffix == "" and not p.exists() and p.parent == Path("."):
        return PROTOCOLS_DIR / f"{p.name}.toml"
    return p
