"""An in-process simulated vehicle and pose source on a virtual clock (``--vehicle sim``)."""

from __future__ import annotations

from gcs.runtime.clock import VirtualClock
from gcs.runtime.interfaces import PoseCallback, PoseSample, VehicleError, VehicleStatus
from gcs.sim.world import FlightState, World
from gcs.types import BodyVelocityCommand


class SimVehicle:
    """Implements ``Vehicle`` over a ``World``; time advances with the virtual clock."""

    name = "sim"

    def __init__(self, world: World, clock: VirtualClock, battery_pct: float = 100.0,
                 drain_pct_per_min: float = 6.0) -> None:
        self.world = world
        self.clock = clock
        self.battery_pct = battery_pct
        self.drain_pct_per_min = drain_pct_per_min
        self.pose = SimPoseSource(self)
        self.sent: list[tuple[float, BodyVelocityCommand]] = []  # what the vehicle received
        self.executed: list[tuple[float, str]] = []
        self._t0 = clock.now()
        self._connected = False

    async def __aenter__(self) -> "SimVehicle":
        self.clock.on_advance(self._advance)
        self._connected = True
        return self

    async def __aexit__(self, *exc: object) -> None:
        self._connected = False

    def _advance(self, t: float) -> None:
        dt = t - (self._t0 + self.world.t)
        if self.world.airborne:
            self.battery_pct = max(0.0, self.battery_pct - self.drain_pct_per_min * dt / 60.0)
        self.world.advance_to(t - self._t0)
        self.pose._emit(t)

    async def status(self) -> VehicleStatus:
        return VehicleStatus(connected=self._connected, battery_pct=self.battery_pct,
                             flying=self.world.airborne, armed=self.world.airborne,
                             link_age_s=0.0, mode=self.world.state.value)

    async def takeoff(self) -> None:
        self.executed.append((self.clock.now(), "takeoff"))
        if not self.world.takeoff(1.0):
            raise VehicleError(f"takeoff refused: vehicle is {self.world.state.value}")
        deadline = self.clock.now() + 15.0
        while self.world.state is not FlightState.FLYING:
            if self.clock.now() > deadline:
                raise VehicleError("takeoff did not complete within 15 s")
            await self.clock.sleep(0.05)

    def send_velocity(self, cmd: BodyVelocityCommand) -> None:
        self.sent.append((self.clock.now(), cmd))
        self.world.set_command(cmd)

    async def hold(self) -> None:
        self.send_velocity(BodyVelocityCommand.zero())

    async def land(self) -> None:
        self.executed.append((self.clock.now(), "land"))
        self.world.land()
        deadline = self.clock.now() + 30.0
        while self.world.state is not FlightState.LANDED and self.clock.now() < deadline:
            await self.clock.sleep(0.05)

    async def emergency(self) -> None:
        self.executed.append((self.clock.now(), "emergency"))
        self.world.emergency()


class SimPoseSource:
    """Pose of the simulated vehicle as a sensor sees it (the plant's delay and noise)."""

    name = "sim-pose"

    def __init__(self, vehicle: SimVehicle) -> None:
        self._vehicle = vehicle
        self._latest: PoseSample | None = None
        self._subs: list[PoseCallback] = []
        self._blackouts: list[tuple[float, float]] = []
        self._counters = {"received": 0, "dropped_blackout": 0}

    async def __aenter__(self) -> "SimPoseSource":
        return self

    async def __aexit__(self, *exc: object) -> None:
        pass

    def blackout(self, t_from: float, t_to: float) -> None:
        """Deliver no samples between these clock times (stale-pose injection)."""
        self._blackouts.append((t_from, t_to))

    def _emit(self, t: float) -> None:
        if any(a <= t < b for a, b in self._blackouts):
            self._counters["dropped_blackout"] += 1
            return
        obs = self._vehicle.world.observe()
        s = PoseSample(t_arrival=t, position=obs.position, yaw=obs.yaw, velocity=obs.velocity, t_source=t)
        self._latest = s
        self._counters["received"] += 1
        for cb in self._subs:
            cb(s)

    def latest(self) -> PoseSample | None:
        return self._latest

    def subscribe(self, callback: PoseCallback) -> None:
        self._subs.append(callback)

    @property
    def counters(self) -> dict[str, int]:
        return dict(self._counters)
