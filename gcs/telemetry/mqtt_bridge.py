"""MQTT bridge: decimated telemetry and every event out, operator commands in.

Topic layout and payloads: ``gcs.telemetry.mqtt_schema`` and docs/telemetry.md.

The control loop only calls ``on_tick``/``on_event``, which put a record in a
small asyncio queue (drop-and-count when full; ticks are also dropped while
disconnected, since stale telemetry is worthless). A background task owns the
connection: it connects, subscribes to ``<prefix>/<vehicle>/cmd``, publishes
what is queued, and after a lost connection retries with exponential backoff.
Commands reach ``on_command(kind, payload)`` on the event loop; a malformed
one is answered on ``.../ack`` with the reason and never reaches the callback.
Who may publish commands is the broker's decision (its ACL): the bridge
cannot tell an operator from anyone else holding valid credentials.
"""

from __future__ import annotations

import asyncio
import logging
import ssl
from collections.abc import Callable
from pathlib import Path
from typing import Any

import aiomqtt
from pydantic import AliasChoices, BaseModel, ConfigDict, Field, SecretStr

from gcs.runtime.tasks import cancel_and_wait
from gcs.telemetry.base import Event, TickRecord
from gcs.telemetry.mqtt_schema import (
    CommandError,
    Topics,
    ack_payload,
    event_payload,
    parse_command,
    status_payload,
    telemetry_payload,
)

log = logging.getLogger(__name__)

CommandCallback = Callable[[str, dict[str, Any]], None]


class MqttTls(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    ca_certs: Path | None = Field(
        default=None, validation_alias=AliasChoices("ca_certs", "ca_file"),
        description="CA bundle to verify the broker; None = system store (also accepted as ca_file)",
    )
    certfile: Path | None = Field(default=None, description="client certificate (mutual TLS)")
    keyfile: Path | None = None
    insecure: bool = Field(default=False, description="skip hostname verification (test brokers only)")


class MqttSettings(BaseModel):
    """``[mqtt]`` table of the GCS config."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    host: str = "127.0.0.1"
    port: int = Field(default=1883, ge=1, le=65535)
    username: str | None = None
    password: SecretStr | None = None
    client_id: str | None = Field(default=None, description="None = gcs-<vehicle>-<random>")
    tls: MqttTls | None = None
    topic_prefix: str = "gcs"
    telemetry_hz: float = Field(default=5.0, gt=0, description="ticks are decimated to this rate (runtime clock)")
    telemetry_qos: int = Field(default=0, ge=0, le=2)
    event_qos: int = Field(default=1, ge=0, le=2)
    command_qos: int = Field(default=1, ge=0, le=2)
    accept_commands: bool = True
    keepalive_s: int = Field(default=15, ge=5)
    connect_timeout_s: float = Field(default=5.0, gt=0, description="how long __aenter__ waits for the first connection")
    require_connection: bool = Field(
        default=True, description="fail at start when the broker refuses or cannot be reached in connect_timeout_s"
    )
    reconnect_min_s: float = Field(default=0.5, gt=0)
    reconnect_max_s: float = Field(default=30.0, gt=0)
    telemetry_queue: int = Field(default=32, ge=1)
    event_queue: int = Field(default=1024, ge=1)


class MqttBridgeError(RuntimeError):
    """The bridge could not start (refused credentials, unreachable broker, bad TLS files)."""


class MqttBridge:
    """Telemetry sink and command source over MQTT. Nothing happens until ``async with``."""

    name = "mqtt"

    def __init__(
        self,
        vehicle: str,
        settings: MqttSettings | None = None,
        on_command: CommandCallback | None = None,
        *,
        run_id: str = "",
    ) -> None:
        self.settings = settings or MqttSettings()
        self.vehicle = vehicle
        self.topics = Topics(self.settings.topic_prefix, vehicle)
        self.run_id = run_id
        self._on_command = on_command
        self._period = 1.0 / self.settings.telemetry_hz
        self._next_tick_t: float | None = None
        self._telemetry: asyncio.Queue[TickRecord] | None = None
        self._events: asyncio.Queue[Event] | None = None
        self._wake: asyncio.Event | None = None
        self._connected: asyncio.Event | None = None
        self._stopping = False
        self._task: asyncio.Task[None] | None = None
        self._dropped = 0
        self.published = 0
        self.commands_received = 0
        self.commands_rejected = 0
        self.connections = 0
        self.last_error: str | None = None

    # --- TelemetrySink ---------------------------------------------------------
    @property
    def dropped(self) -> int:
        return self._dropped

    @property
    def connected(self) -> bool:
        return self._connected is not None and self._connected.is_set()

    def on_tick(self, rec: TickRecord) -> None:
        if self._telemetry is None:
            return
        if self._next_tick_t is not None and rec.t < self._next_tick_t - 1e-6 * self._period:
            return  # decimated away (not a drop); the slack absorbs float drift of a t = k*dt grid
        self._next_tick_t = (rec.t if self._next_tick_t is None else self._next_tick_t) + self._period
        if self._next_tick_t <= rec.t:  # a gap in ticks: restart the grid at this one
            self._next_tick_t = rec.t + self._period
        if not self.connected:
            self._dropped += 1
            return
        try:
            self._telemetry.put_nowait(rec)
            self._wake.set()  # type: ignore[union-attr]
        except asyncio.QueueFull:
            self._dropped += 1

    def on_event(self, ev: Event) -> None:
        if self._events is None:
            return
        if not self.run_id:
            self.run_id = ev.run_id
        try:
            self._events.put_nowait(ev)
            self._wake.set()  # type: ignore[union-attr]
        except asyncio.QueueFull:
            self._dropped += 1

    async def __aenter__(self) -> "MqttBridge":
        s = self.settings
        self._telemetry = asyncio.Queue(maxsize=s.telemetry_queue)
        self._events = asyncio.Queue(maxsize=s.event_queue)
        self._wake = asyncio.Event()
        self._connected = asyncio.Event()
        self._stopping = False
        tls_context = await asyncio.to_thread(self._tls_context)  # reading cert files may block
        self._first_attempt: asyncio.Future[str | None] = asyncio.get_running_loop().create_future()
        self._task = asyncio.create_task(self._run(tls_context), name=f"mqtt-{self.vehicle}")
        if s.require_connection:
            try:
                error = await asyncio.wait_for(asyncio.shield(self._first_attempt), s.connect_timeout_s)
            except asyncio.TimeoutError:
                error = f"no connection to {s.host}:{s.port} within {s.connect_timeout_s} s"
            if error is not None:
                await self._stop()
                raise MqttBridgeError(f"MQTT bridge for {self.vehicle!r}: {error}")
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self._stop()

    async def wait_connected(self, timeout: float) -> bool:
        assert self._connected is not None, "use inside `async with`"
        try:
            await asyncio.wait_for(self._connected.wait(), timeout)
            return True
        except asyncio.TimeoutError:
            return False

    # --- connection task --------------------------------------------------------
    def _tls_context(self) -> ssl.SSLContext | None:
        tls = self.settings.tls
        if tls is None:
            return None
        try:
            ctx = ssl.create_default_context(cafile=str(tls.ca_certs) if tls.ca_certs else None)
            if tls.certfile is not None:
                ctx.load_cert_chain(str(tls.certfile), str(tls.keyfile) if tls.keyfile else None)
        except (OSError, ssl.SSLError) as exc:
            raise MqttBridgeError(f"MQTT TLS settings: cannot load certificates: {exc}") from None
        if tls.insecure:
            ctx.check_hostname = False
        return ctx

    def _client(self, tls_context: ssl.SSLContext | None) -> aiomqtt.Client:
        s = self.settings
        status_offline = status_payload(self.vehicle, "offline", self.run_id)
        return aiomqtt.Client(
            s.host,
            s.port,
            username=s.username,
            password=s.password.get_secret_value() if s.password is not None else None,
            identifier=s.client_id,
            keepalive=s.keepalive_s,
            timeout=s.connect_timeout_s,
            tls_context=tls_context,
            will=aiomqtt.Will(self.topics.status, status_offline, qos=1, retain=True),
            max_queued_incoming_messages=64,
        )

    def _first_result(self, error: str | None) -> None:
        if not self._first_attempt.done():
            self._first_attempt.set_result(error)

    async def _run(self, tls_context: ssl.SSLContext | None) -> None:
        s = self.settings
        backoff = s.reconnect_min_s
        while not self._stopping:
            try:
                async with self._client(tls_context) as client:
                    if s.accept_commands:
                        await client.subscribe(self.topics.cmd, qos=s.command_qos)
                    await client.publish(
                        self.topics.status, status_payload(self.vehicle, "online", self.run_id), qos=1, retain=True
                    )
                    self.connections += 1
                    self.last_error = None
                    backoff = s.reconnect_min_s
                    self._connected.set()  # type: ignore[union-attr]
                    self._first_result(None)
                    await self._serve(client)
            except aiomqtt.MqttError as exc:
                self.last_error = f"{type(exc).__name__}: {exc}"
                log.warning("MQTT %s:%d: %s; retrying in %.1f s", s.host, s.port, self.last_error, backoff)
                self._first_result(self.last_error)
            except asyncio.CancelledError:
                raise
            except Exception as exc:  # a bug must not take the flight down with it
                self.last_error = f"{type(exc).__name__}: {exc}"
                log.exception("MQTT bridge failed; retrying")
                self._first_result(self.last_error)
            finally:
                self._connected.clear()  # type: ignore[union-attr]
            if self._stopping:
                break
            await asyncio.sleep(backoff)
            backoff = min(backoff * 2.0, s.reconnect_max_s)

    async def _serve(self, client: aiomqtt.Client) -> None:
        reader = asyncio.create_task(self._read_commands(client))
        try:
            while not self._stopping:
                await self._publish_pending(client)
                if reader.done():
                    reader.result()  # raises the MqttError that ended it
                    return
                wake = asyncio.create_task(self._wake.wait())  # type: ignore[union-attr]
                await asyncio.wait({wake, reader}, return_when=asyncio.FIRST_COMPLETED)
                wake.cancel()
            await self._publish_pending(client)  # last events (run_end) before leaving
            await client.publish(
                self.topics.status, status_payload(self.vehicle, "offline", self.run_id), qos=1, retain=True
            )
        finally:
            reader.cancel()
            try:
                await reader
            except (asyncio.CancelledError, aiomqtt.MqttError):
                pass

    async def _publish_pending(self, client: aiomqtt.Client) -> None:
        s = self.settings
        self._wake.clear()  # type: ignore[union-attr]
        while not self._events.empty():  # type: ignore[union-attr]
            ev = self._events.get_nowait()  # type: ignore[union-attr]
            await client.publish(self.topics.events, event_payload(ev, self.vehicle), qos=s.event_qos)
            self.published += 1
        while not self._telemetry.empty():  # type: ignore[union-attr]
            rec = self._telemetry.get_nowait()  # type: ignore[union-attr]
            await client.publish(self.topics.telemetry, telemetry_payload(rec), qos=s.telemetry_qos)
            self.published += 1

    async def _read_commands(self, client: aiomqtt.Client) -> None:
        async for message in client.messages:
            topic = str(message.topic)
            payload = message.payload if isinstance(message.payload, bytes) else str(message.payload).encode()
            try:
                cmd = parse_command(payload, self.vehicle, topic)
            except CommandError as exc:
                self.commands_rejected += 1
                log.warning("rejected command: %s", exc)
                await self._ack(client, None, None, str(exc))
                continue
            self.commands_received += 1
            error = None
            if self._on_command is not None:
                try:
                    self._on_command(cmd.kind, cmd.model_dump())
                except Exception as exc:  # the callback's bug must not stop command intake
                    error = f"command handler failed: {type(exc).__name__}: {exc}"
                    log.exception("on_command(%s) failed", cmd.kind)
            await self._ack(client, cmd.id, cmd.kind, error)

    async def _ack(self, client: aiomqtt.Client, cmd_id: str | None, kind: str | None, error: str | None) -> None:
        await client.publish(self.topics.ack, ack_payload(self.vehicle, cmd_id, kind, error), qos=1)

    async def _stop(self) -> None:
        self._stopping = True
        if self._wake is not None:
            self._wake.set()
        task, self._task = self._task, None
        if task is None:
            return
        try:
            if not self.connected:
                raise asyncio.TimeoutError  # nothing to flush: don't wait out a backoff sleep
            # a connected bridge flushes its queue and says offline; give it a moment, then cut
            await asyncio.wait_for(asyncio.shield(task), timeout=2.0)
        except asyncio.TimeoutError:
            await cancel_and_wait([task])
        except Exception:
            pass
