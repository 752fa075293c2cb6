"""MQTT bridge against a real mosquitto with passwords and an ACL (see mqtt_broker.py)."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import aiomqtt
import pytest

from gcs.telemetry.base import Event, TickRecord
from gcs.telemetry.mqtt_bridge import MqttBridge, MqttBridgeError, MqttSettings
from gcs.telemetry.mqtt_schema import (
    AckMessage,
    CommandError,
    EventMessage,
    StatusMessage,
    TelemetryMessage,
    parse_command,
)
from gcs.telemetry.synthetic import SyntheticMission, synthetic_flight
from mqtt_broker import Broker, free_port, password, start_broker

WAIT_S = 10.0  # generous: conditions are awaited, never timed


def settings(broker: Broker, user: str = "gcs", **kw) -> MqttSettings:
    return MqttSettings(host=broker.host, port=broker.port, username=user, password=password(user), **kw)


def client(broker: Broker, user: str, pw: str | None = None) -> aiomqtt.Client:
    return aiomqtt.Client(broker.host, broker.port, username=user, password=pw or password(user), timeout=WAIT_S)


async def collect(sub: aiomqtt.Client, topic_suffix: str, n: int) -> list[dict]:
    out: list[dict] = []

    async def run() -> None:
        async for m in sub.messages:
            if str(m.topic).endswith(topic_suffix):
                out.append(json.loads(m.payload))
                if len(out) >= n:
                    return

    await asyncio.wait_for(run(), WAIT_S)
    return out


def test_command_parsing_names_the_problem() -> None:
    assert parse_command(b"abort", "v1", "gcs/v1/cmd").kind == "abort"
    cmd = parse_command(b'{"schema_version":1,"kind":"hold","id":"7","reason":"wind"}', "v1", "gcs/v1/cmd")
    assert (cmd.kind, cmd.id, cmd.reason) == ("hold", "7", "wind")
    for payload, fragment in [
        (b"{bad", "neither a command word"),
        (b'"abort"', "must be an object"),
        (b'{"kind":"takeoff"}', "gcs/v1/cmd: kind = 'takeoff'"),
        (b'{"kind":"abort","vehicle":"v2"}', "names vehicle 'v2'"),
        (b'{"kind":"abort","speed":3}', "speed"),
        (b"\xff\xfe", "not UTF-8"),
    ]:
        with pytest.raises(CommandError, match=fragment):
            parse_command(payload, "v1", "gcs/v1/cmd")


@pytest.mark.sockets
def test_telemetry_decimated_and_events_with_documented_schema(mqtt_broker: Broker) -> None:
    stream = list(synthetic_flight("run-a", SyntheticMission(segment_s=1.0, vehicle="v1", waypoints=((1.0, 0.0, 1.0),))))
    ticks = [x for x in stream if isinstance(x, TickRecord)]
    events = [x for x in stream if isinstance(x, Event)]
    assert len(ticks) == 20  # 1 s at 20 Hz → 5 messages at 5 Hz

    # separate subscriptions per topic keep each check independent of interleaving
    async def tel_only() -> list[dict]:
        async with client(mqtt_broker, "viewer") as sub:
            await sub.subscribe("gcs/v1/telemetry", qos=1)
            async with MqttBridge("v1", settings(mqtt_broker, telemetry_hz=5.0), run_id="run-a") as bridge:
                for rec in ticks:
                    bridge.on_tick(rec)
                msgs = await collect(sub, "/telemetry", 5)
                assert bridge.dropped == 0
                return msgs

    async def events_only() -> list[dict]:
        async with client(mqtt_broker, "viewer") as sub:
            await sub.subscribe("gcs/v1/events", qos=1)
            async with MqttBridge("v1", settings(mqtt_broker), run_id="run-a") as bridge:
                for ev in events:
                    bridge.on_event(ev)
                return await collect(sub, "/events", len(events))

    tel = asyncio.run(tel_only())
    assert [round(m["t"], 2) for m in tel] == [0.05, 0.25, 0.45, 0.65, 0.85]
    for m in tel:
        msg = TelemetryMessage.model_validate(m)
        assert msg.schema_version == 1 and msg.vehicle == "v1" and msg.run_id == "run-a"
    first = ticks[0]
    assert tel[0]["position"] == list(first.position) and tel[0]["mode"] == first.mode
    assert tel[0]["speed"] == pytest.approx(sum(v * v for v in first.velocity) ** 0.5)

    evs = asyncio.run(events_only())
    assert [e["kind"] for e in evs] == [e.kind for e in events]
    for e in evs:
        EventMessage.model_validate(e)
    seg_start = next(e for e in evs if e["kind"] == "segment_start")
    assert seg_start["data"]["target"] == [1.0, 0.0, 1.0]


@pytest.mark.sockets
def test_status_retained_online_then_offline(mqtt_broker: Broker) -> None:
    async def main() -> tuple[dict, dict]:
        async with MqttBridge("v9", settings(mqtt_broker), run_id="r9"):
            async with client(mqtt_broker, "viewer") as sub:
                await sub.subscribe("gcs/v9/status", qos=1)
                (online,) = await collect(sub, "/status", 1)  # retained
        async with client(mqtt_broker, "viewer") as sub:
            await sub.subscribe("gcs/v9/status", qos=1)
            (offline,) = await collect(sub, "/status", 1)
        return online, offline

    online, offline = asyncio.run(main())
    assert StatusMessage.model_validate(online).state == "online"
    assert StatusMessage.model_validate(offline).state == "offline" and offline["run_id"] == "r9"


@pytest.mark.sockets
def test_authorised_abort_reaches_callback_and_is_acked(mqtt_broker: Broker) -> None:
    async def main() -> tuple[list, list]:
        got: list[tuple[str, dict]] = []
        arrived = asyncio.Event()

        def on_command(kind: str, payload: dict) -> None:
            got.append((kind, payload))
            arrived.set()

        async with client(mqtt_broker, "viewer") as sub:
            await sub.subscribe("gcs/v1/ack", qos=1)
            async with MqttBridge("v1", settings(mqtt_broker), on_command):
                async with client(mqtt_broker, "operator") as op:
                    await op.publish("gcs/v1/cmd", b"{bad json", qos=1)
                    await op.publish("gcs/v1/cmd", json.dumps({"kind": "abort", "id": "a1", "reason": "test"}), qos=1)
                    await asyncio.wait_for(arrived.wait(), WAIT_S)
                acks = await collect(sub, "/ack", 2)
        return got, acks

    got, acks = asyncio.run(main())
    assert [k for k, _ in got] == ["abort"]
    assert got[0][1]["id"] == "a1" and got[0][1]["reason"] == "test"
    bad, good = (AckMessage.model_validate(a) for a in acks)
    assert not bad.accepted and "neither a command word" in (bad.error or "")
    assert good.accepted and good.id == "a1" and good.kind == "abort"


@pytest.mark.sockets
def test_wrong_password_is_refused_by_the_broker(mqtt_broker: Broker) -> None:
    async def main() -> None:
        async with client(mqtt_broker, "operator", pw="guess"):
            pass

    with pytest.raises(aiomqtt.MqttCodeError, match="[Nn]ot authori[sz]ed|[Bb]ad user name or password"):
        asyncio.run(main())

    async def bridge_main() -> None:
        async with MqttBridge("v1", MqttSettings(host=mqtt_broker.host, port=mqtt_broker.port,
                                                 username="gcs", password="nope", connect_timeout_s=WAIT_S)):
            pass

    with pytest.raises(MqttBridgeError, match="v1.*[Nn]ot authori[sz]ed|v1.*[Bb]ad user name"):
        asyncio.run(bridge_main())


@pytest.mark.sockets
def test_command_from_user_without_acl_rights_never_arrives(mqtt_broker: Broker) -> None:
    async def main() -> list[str]:
        got: list[str] = []
        marker = asyncio.Event()

        def on_command(kind: str, payload: dict) -> None:
            got.append(kind)
            if kind == "hold":
                marker.set()

        async with MqttBridge("v1", settings(mqtt_broker), on_command):
            # viewer holds valid credentials but no write right on gcs/+/cmd: the broker
            # acknowledges the publish (MQTT 3.1.1) and drops it
            async with client(mqtt_broker, "viewer") as intruder:
                await intruder.publish("gcs/v1/cmd", b"abort", qos=1)
            # so does the gcs user itself (it may only read commands)
            async with client(mqtt_broker, "gcs") as self_cmd:
                await self_cmd.publish("gcs/v1/cmd", b"abort", qos=1)
            # the operator's later command arrives; anything routed before it would have, too
            async with client(mqtt_broker, "operator") as op:
                await op.publish("gcs/v1/cmd", b"hold", qos=1)
            await asyncio.wait_for(marker.wait(), WAIT_S)
        return got

    assert asyncio.run(main()) == ["hold"]


@pytest.mark.sockets
def test_bridge_waits_for_a_late_broker_and_reconnects(tmp_path: Path) -> None:
    port = free_port()
    late = None

    async def main() -> tuple[int, dict]:
        nonlocal late
        s = MqttSettings(host="127.0.0.1", port=port, username="gcs", password=password("gcs"),
                         require_connection=False, reconnect_min_s=0.1, reconnect_max_s=0.5)
        async with MqttBridge("v1", s, run_id="late") as bridge:
            assert not bridge.connected
            rec = next(x for x in synthetic_flight("late") if isinstance(x, TickRecord))
            bridge.on_tick(rec)  # nobody to send it to: dropped and counted, never queued
            assert bridge.dropped == 1
            late = await asyncio.to_thread(start_broker, tmp_path / "late", port)
            assert await bridge.wait_connected(WAIT_S)
            # drop the connection under the bridge, restart on the same port: it comes back
            await asyncio.to_thread(late.stop)
            await asyncio.to_thread(late.start)
            async with aiomqtt.Client("127.0.0.1", port, username="viewer", password=password("viewer")) as sub:
                await sub.subscribe("gcs/v1/events", qos=1)
                deadline = asyncio.get_running_loop().time() + WAIT_S
                while bridge.connections < 2 and asyncio.get_running_loop().time() < deadline:
                    await asyncio.sleep(0.05)
                bridge.on_event(Event(1.0, "late", "hold", {"reason": "test"}))
                (ev,) = await collect(sub, "/events", 1)
            return bridge.connections, ev

    try:
        connections, ev = asyncio.run(main())
    finally:
        if late is not None:
            late.stop()
    assert connections == 2 and ev["kind"] == "hold"


@pytest.mark.sockets
def test_tls_with_the_right_ca_only(tmp_path: Path) -> None:
    from gcs.telemetry.mqtt_bridge import MqttTls

    broker = start_broker(tmp_path / "tls", tls=True)
    try:
        assert broker.ca_file is not None

        async def connect(tls: MqttTls) -> int:
            s = MqttSettings(host=broker.host, port=broker.port, username="gcs", password=password("gcs"),
                             tls=tls, connect_timeout_s=WAIT_S)
            async with MqttBridge("v1", s) as bridge:
                return bridge.connections

        assert asyncio.run(connect(MqttTls(ca_certs=broker.ca_file))) == 1
        # the system trust store does not know the test CA: refused at start, with the reason
        with pytest.raises(MqttBridgeError, match="CERTIFICATE_VERIFY_FAILED|certificate verify failed"):
            asyncio.run(connect(MqttTls()))
        with pytest.raises(MqttBridgeError, match="cannot load certificates"):
            asyncio.run(connect(MqttTls(ca_certs=tmp_path / "missing.pem")))
    finally:
        broker.stop()
