"""The controller interface (pure: no sockets, asyncio or clock reads)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from gcs.types import BodyVelocityCommand, ControllerState, Observation, Target


@runtime_checkable
class Controller(Protocol):
    """An outer-loop position controller behind the bounded body-velocity interface."""

    name: str

    def reset(self, obs: Observation, target: Target) -> None:
        """Called when a new target becomes active (waypoint switch)."""

    def step(self, obs: Observation, target: Target, dt: float) -> BodyVelocityCommand:
        """One control step of length dt (s); returns a saturated body-frame command."""

    @property
    def state(self) -> ControllerState:
        """Internals for logging; must not be mutated by the caller."""
