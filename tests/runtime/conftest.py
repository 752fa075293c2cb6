import asyncio

import pytest

from gcs.control import make_controller
from gcs.mission.model import load_mission
from gcs.mission.sequencer import run_mission
from gcs.runtime.clock import VirtualClock
from gcs.runtime.operator import OperatorChannel
from gcs.runtime.recorder import TraceRecorder
from gcs.runtime.sim_vehicle import SimVehicle
from gcs.sim import World, load_plant_preset
from gcs.telemetry.base import SinkBase


class EventLog(SinkBase):
    name = "events"

    def __init__(self):
        self.events, self.ticks = [], []

    def on_tick(self, rec):
        self.ticks.append(rec)

    def on_event(self, ev):
        self.events.append(ev)

    def kinds(self):
        return [e.kind for e in self.events]


def fly_sim(mission, *, seed=0, scenario=None, controller_factory=None, prepare=None, operator=None,
            battery=100.0):
    """Fly a mission on the virtual clock; returns (result, vehicle, events, recorder)."""
    if scenario is not None:
        mission = mission.model_copy(update={"scenario": scenario})
    clock = VirtualClock()
    world = World(load_plant_preset("tello"), mission.scenario, seed=seed, home=mission.start.position)
    veh = SimVehicle(world, clock, battery_pct=battery)
    log, rec = EventLog(), TraceRecorder(mission.scenario, seed)
    operator = operator or OperatorChannel()
    factory = controller_factory or (lambda b: make_controller(b.controller, vehicle="tello"))

    async def main():
        async with veh:
            if prepare:
                prepare(clock, veh, operator)
            return await run_mission(mission, veh, veh.pose, clock, controller_factory=factory, sinks=[log, rec],
                                     operator=operator, run_id="test", vehicle_name="sim", seed=seed,
                                     truth=lambda: world.truth().position)
    return asyncio.run(main()), veh, log, rec


@pytest.fixture
def stage_b():
    return load_mission("stage_b")


@pytest.fixture
def fly():
    return fly_sim
