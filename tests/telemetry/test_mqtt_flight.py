"""MQTT operator commands reaching a flight over real sockets (Tello + Vicon emulators):
an authorised `abort` lands the emulated drone within 1 s; the same from clients without
the right credentials never reaches the vehicle and the flight goes on."""

from __future__ import annotations

import asyncio
import json

import aiomqtt
import pytest

from gcs.commands.flight import FlightOptions, execute
from gcs.commands.urls import build_dry_run_setup
from gcs.config import validate_model
from gcs.mission.model import Mission
from gcs.telemetry.base import SinkBase
from gcs.telemetry.mqtt_bridge import MqttSettings
from mqtt_broker import password

pytestmark = pytest.mark.sockets

MISSION = {
    "name": "mqtt-check", "kind": "custom", "scenario": "none", "rate_hz": 20.0,
    "completion": {"tolerance_m": 0.5, "hold_tolerance_m": 0.15, "hold_s": 1.0, "timeout_s": 12.0},
    "start": {"position": [0.0, 0.0, 1.0]},
    "blocks": [{"controller": "layered", "waypoints": [{"position": [1.0, 0.0, 1.0]}]}],
}


class OnSegmentStart(SinkBase):
    name = "hook"

    def __init__(self, action):
        self.action, self.fired = action, False

    def on_event(self, ev):
        if ev.kind == "segment_start" and not self.fired:
            self.fired = True
            asyncio.get_running_loop().create_task(self.action())


async def publish(broker, user, pw, topic, payload):
    async with aiomqtt.Client(broker.host, broker.port, username=user, password=pw, identifier=f"t-{user}") as c:
        await c.publish(topic, payload, qos=1)


def fly(tmp_path, broker, attack):
    mission = validate_model(Mission, MISSION, "test mission")
    marks: dict = {}

    async def main():
        setup = await build_dry_run_setup(mission, "tello", seed=2)
        emu = setup.services[0]
        topic = f"gcs/{setup.vehicle_name}/cmd"

        async def act():
            await asyncio.sleep(0.5)
            marks["t_publish"] = emu.now()
            await attack(topic)
            marks["t_published"] = emu.now()
        setup.extra_sinks.append(OnSegmentStart(act))
        opts = FlightOptions(runs_dir=tmp_path, quiet=True, mqtt=MqttSettings(
            host=broker.host, port=broker.port, username="gcs", password=password("gcs")))
        result, run_dir, _ = await execute(setup, opts)
        return setup, emu, result

    setup, emu, result = asyncio.run(main())
    return setup, emu, result, marks


def test_authorised_abort_lands_the_emulated_drone_within_a_second(tmp_path, mqtt_broker):
    async def attack(topic):
        await publish(mqtt_broker, "operator", password("operator"), topic,
                      json.dumps({"schema_version": 1, "kind": "abort", "reason": "test"}))

    setup, emu, result, marks = fly(tmp_path, mqtt_broker, attack)
    assert result.status == "aborted" and result.reason == "operator abort"
    land = [e for e in emu.executed if e.command == "land"]
    assert len(land) == 1
    assert 0.0 <= land[0].t - marks["t_publish"] <= 1.0
    assert result.landed


def test_unauthorised_clients_cannot_stop_the_flight(tmp_path, mqtt_broker):
    outcomes = {}

    async def attack(topic):
        payload = json.dumps({"schema_version": 1, "kind": "abort"})
        try:  # wrong password: the broker refuses the connection
            await publish(mqtt_broker, "operator", "guess", topic, payload)
            outcomes["bad_password"] = "connected"
        except aiomqtt.MqttError as exc:
            outcomes["bad_password"] = f"refused: {exc}"
        # a real user without the ACL right to command: the broker drops the publish
        await publish(mqtt_broker, "viewer", password("viewer"), topic, payload)
        outcomes["viewer"] = "published"

    setup, emu, result, marks = fly(tmp_path, mqtt_broker, attack)
    assert outcomes["bad_password"].startswith("refused")
    assert outcomes["viewer"] == "published"
    assert result.status == "completed", result.reason
    assert result.reached == 1
    lands = [e for e in emu.executed if e.command == "land"]
    assert len(lands) == 1 and lands[0].t > marks["t_published"] + 1.0  # the normal landing at the end
