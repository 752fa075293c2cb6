"""A simulated world for the emulators: one plant plus a flight state.

The Tello and Vicon emulators share one ``World``: the Tello emulator feeds it
commands, the Vicon emulator streams its true pose. Time is the world's own
(seconds since it was created); emulators map the wall clock onto it.
"""

from __future__ import annotations

from enum import Enum

from gcs.sim.disturbance import Scenario, make_disturbance
from gcs.sim.params import PlantParams
from gcs.sim.plant import Plant, TrueState
from gcs.types import BodyVelocityCommand, Observation, Vec3


class FlightState(str, Enum):
    LANDED = "landed"
    TAKING_OFF = "taking_off"
    FLYING = "flying"
    LANDING = "landing"


class World:
    takeoff_speed_mps = 0.6
    land_speed_mps = 0.5

    def __init__(
        self,
        params: PlantParams,
        scenario: Scenario | str = "none",
        seed: int = 0,
        home: Vec3 = (0.0, 0.0, 0.0),
        yaw: float = 0.0,
    ) -> None:
        if isinstance(scenario, str):
            scenario = make_disturbance(scenario, seed)
        self.params = params
        self.scenario = scenario
        self.plant = Plant(params, scenario, seed=seed, position=(home[0], home[1], 0.0), yaw=yaw)
        self.plant.grounded = True
        self.state = FlightState.LANDED
        self._takeoff_height = 0.0
        self._cmd = BodyVelocityCommand.zero()

    @property
    def t(self) -> float:
        return self.plant.t

    @property
    def airborne(self) -> bool:
        return self.state in (FlightState.TAKING_OFF, FlightState.FLYING, FlightState.LANDING)

    def takeoff(self, height_m: float = 1.0) -> bool:
        """Start a climb to ``height_m``; False if not on the ground."""
        if self.state is not FlightState.LANDED:
            return False
        self.plant.grounded = False
        self._takeoff_height = height_m
        self.state = FlightState.TAKING_OFF
        return True

    def land(self) -> bool:
        if self.state not in (FlightState.FLYING, FlightState.TAKING_OFF):
            return self.state is FlightState.LANDING
        self.state = FlightState.LANDING
        return True

    def emergency(self) -> None:
        """Motors off: the vehicle drops where it is."""
        p = self.plant.truth().position
        self.plant.teleport((p[0], p[1], 0.0))
        self.plant.grounded = True
        self.state = FlightState.LANDED
        self._cmd = BodyVelocityCommand.zero()

    def set_command(self, cmd: BodyVelocityCommand) -> None:
        """Velocity command from the vehicle's client; honoured only while flying."""
        self._cmd = cmd

    def advance_to(self, t: float) -> None:
        """Integrate to world time ``t``; the flight logic runs every 20 ms at most."""
        step = 0.02
        while self.plant.t + step < t:
            self._advance_chunk(self.plant.t + step)
        self._advance_chunk(t)

    def _advance_chunk(self, t: float) -> None:
        plant = self.plant
        z = plant.truth().position[2]
        if self.state is FlightState.TAKING_OFF:
            err = self._takeoff_height - z
            plant.set_command(BodyVelocityCommand(0.0, 0.0, max(-0.3, min(self.takeoff_speed_mps, 1.2 * err)), 0.0))
            if abs(err) < 0.05 and abs(plant.truth().velocity[2]) < 0.1:
                self.state = FlightState.FLYING
                self._cmd = BodyVelocityCommand.zero()
        elif self.state is FlightState.LANDING:
            plant.set_command(BodyVelocityCommand(0.0, 0.0, -self.land_speed_mps, 0.0))
            if z <= 0.01:
                p = plant.truth().position
                plant.teleport((p[0], p[1], 0.0))
                plant.grounded = True
                self.state = FlightState.LANDED
        elif self.state is FlightState.FLYING:
            plant.set_command(self._cmd)
        plant.advance_to(t)

    def restart_disturbance(self, scenario: Scenario | str | None = None, seed: int = 0) -> None:
        """Restart the wind (optionally a new scenario/seed) from the current time."""
        if isinstance(scenario, str):
            scenario = make_disturbance(scenario, seed)
        if scenario is not None:
            self.scenario = scenario
        self.plant.restart_disturbance(scenario)

    def truth(self) -> TrueState:
        return self.plant.truth()

    def observe(self) -> Observation:
        return self.plant.observe()
