"""Tello client against the Tello emulator over real UDP sockets on 127.0.0.1."""

from __future__ import annotations

import asyncio
import math

import pytest

from gcs.adapters.tello_udp.client import TelloClientConfig, TelloVehicle
from gcs.adapters.tello_udp.emulator import TelloEmulator, TelloEmulatorConfig
from gcs.runtime.interfaces import Vehicle, VehicleError
from gcs.sim import FlightState
from gcs.types import BodyVelocityCommand
from tello_rig import raw_socket, rig, run, wait_for

pytestmark = pytest.mark.sockets


def test_client_is_a_vehicle_and_binds_ephemeral_ports():
    async def main():
        async with rig() as (emu, cl):
            assert isinstance(cl, Vehicle)
            assert cl.local_port not in (0, 8889) and cl.state_port not in (0, 8890)
            assert emu.executed[0].command == "command"
    run(main())


def test_busy_state_port_is_a_clear_error():
    async def main():
        taken = raw_socket()
        try:
            port = taken.getsockname()[1]
            cl = TelloVehicle(TelloClientConfig(host="127.0.0.1", local_host="127.0.0.1", state_host="127.0.0.1",
                                                state_port=port))
            with pytest.raises(VehicleError, match=f"cannot bind the state port 127.0.0.1:{port}"):
                async with cl:
                    pass
        finally:
            taken.close()
    run(main())


def test_sdk_mode_gating_and_no_reply_to_rc_on_the_wire():
    async def main():
        async with TelloEmulator(config=TelloEmulatorConfig(command_port=0)) as emu:
            s = raw_socket()
            loop = asyncio.get_running_loop()
            try:
                for text in (b"battery?", b"takeoff", b"command", b"rc 0 0 0 0", b"battery?", b"height?", b"sdk?"):
                    s.sendto(text, emu.address)
                replies = [await loop.run_in_executor(None, s.recv, 64) for _ in range(4)]
            finally:
                s.close()
            # nothing before `command` was answered, and rc got no reply: the first reply is `command`'s
            assert replies == [b"ok", b"87", b"0dm", b"20"]
            assert emu.counters["ignored_before_sdk"] == 2
            assert [e.command for e in emu.executed] == ["command"]
    run(main())


def test_read_and_control_commands():
    async def main():
        async with rig() as (emu, cl):
            assert await cl.query("battery?") == "87"
            assert await cl.query("height?") == "0dm"
            assert await cl.query("time?") == "0s"
            assert await cl.query("sdk?") == "20"
            assert await cl.command("speed 50") == "ok"
            assert await cl.query("speed?") == "50.0"
            with pytest.raises(VehicleError, match="out of range"):
                await cl.command("speed 5")
            with pytest.raises(ValueError, match="use the matching method"):
                await cl.command("takeoff")
            await wait_for(lambda: "bat" in cl.state, what="first state datagram")
            st = await cl.status()
            assert st.connected and st.battery_pct == 87.0 and not st.flying
            assert cl.state_age() is not None and cl.state_age() < 1.0
    run(main())


def test_moves_turns_rc_and_land_change_the_world():
    async def main():
        async with rig() as (emu, cl):
            world = emu.world
            await cl.takeoff()
            assert world.state is FlightState.FLYING
            assert world.truth().position[2] == pytest.approx(0.5, abs=0.06)
            p0 = world.truth().position
            await cl.move("forward", 40)
            p1 = world.truth().position
            assert p1[0] - p0[0] == pytest.approx(0.40, abs=0.08) and abs(p1[1] - p0[1]) < 0.05
            await cl.move("up", 30)
            assert world.truth().position[2] - p1[2] == pytest.approx(0.30, abs=0.08)
            yaw0 = world.truth().yaw
            await cl.rotate("cw", 90)  # clockwise from above: our CCW+ yaw goes down by 90 deg
            yaw1 = world.truth().yaw
            assert yaw1 - yaw0 == pytest.approx(-math.pi / 2, abs=math.radians(4))
            await cl.rotate("ccw", 45)
            assert world.truth().yaw - yaw1 == pytest.approx(math.pi / 4, abs=math.radians(4))
            # rc: body forward at yaw about -45 deg moves the drone toward +x and -y in the world
            p2 = world.truth().position
            for _ in range(30):
                cl.send_velocity(BodyVelocityCommand(0.5, 0.0, 0.0, 0.0))
                await asyncio.sleep(0.05)
            p3 = world.truth().position
            assert p3[0] - p2[0] > 0.2 and p2[1] - p3[1] > 0.2
            assert cl.counters["rc_sent"] > 10 and emu.counters["rc"] > 10
            await cl.hold()
            await cl.land()
            assert world.state is FlightState.LANDED and world.truth().position[2] == 0.0
            assert [e.command for e in emu.executed] == [
                "command", "takeoff", "forward 40", "up 30", "cw 90", "ccw 45", "land"]
            with pytest.raises(VehicleError, match="Motor stop"):
                await cl.move("forward", 30)
            assert emu.battery_pct < 87.0  # it drained in flight
    run(main())


def test_rc_stream_is_latest_value_wins_and_decays_to_zero_when_the_loop_stops():
    async def main():
        async with rig(client={"velocity_hold_s": 0.3}) as (emu, cl):
            await cl.takeoff()
            for v in (BodyVelocityCommand(0.5, 0.0, 0.0, 0.0), BodyVelocityCommand(0.0, 0.2, 0.0, 0.0),
                      BodyVelocityCommand(0.1, -0.3, 0.25, 0.5)):
                cl.send_velocity(v)  # three values between two rc ticks: only the last goes out
            await wait_for(lambda: emu.last_rc is not None, what="first rc")
            assert emu.last_rc == (30, 10, 25, -29)
            # nobody refreshes the command: after velocity_hold_s the stream sends zero sticks
            await wait_for(lambda: emu.last_rc == (0, 0, 0, 0), what="rc decays to zero")
            assert emu.world.state is FlightState.FLYING
    run(main())


def test_keepalive_when_the_rc_stream_is_off_and_foreign_datagrams_are_ignored():
    async def main():
        async with rig(client={"keepalive_s": 0.4}) as (emu, cl):
            await wait_for(lambda: sum(1 for _, cmd, _ in emu.replies if cmd == "battery?") >= 2,
                           what="two keep-alives answered")
            assert cl.counters["keepalives"] >= 2
            s = raw_socket()
            try:
                s.sendto(b"ok", ("127.0.0.1", cl.local_port))  # from some other port: not the drone
            finally:
                s.close()
            await wait_for(lambda: cl.counters["foreign_datagrams"] == 1, what="foreign datagram counted")
            assert cl.counters["stray_replies"] == 0
    run(main())


def test_slow_move_that_never_shows_in_vgx_is_accepted_once():
    async def main():
        async with rig() as (emu, cl):
            await cl.takeoff()
            assert await cl.command("speed 10") == "ok"  # 0.1 m/s: vgx stays at 1 dm/s, below the motion threshold
            await cl.move("left", 20)
            assert emu.executed_count("left 20") == 1
            assert [c.command for c in emu.completed][-1] == "left 20"
    run(main())


def test_emergency_stops_motors_even_during_a_manoeuvre():
    async def main():
        async with rig() as (emu, cl):
            await cl.takeoff()
            turn = asyncio.create_task(cl.rotate("cw", 360))
            await wait_for(lambda: emu.executed[-1].command == "cw 360", what="turn started")
            await cl.emergency()
            with pytest.raises(VehicleError, match="emergency"):
                await turn
            await wait_for(lambda: emu.world.state is FlightState.LANDED, what="motors off")
            assert emu.executed_count("emergency") >= 1
            assert emu.world.truth().position[2] == 0.0
    run(main())


def test_stray_ok_never_completes_a_read_or_a_takeoff():
    async def main():
        async with rig(client={"read_timeout_s": 4.0}) as (emu, cl):
            client_addr = ("127.0.0.1", cl.local_port)
            emu.inject(b"ok", client_addr)  # nothing pending
            await wait_for(lambda: cl.counters["stray_replies"] == 1, what="stray counted")
            assert await cl.query("battery?") == "87"

            emu.delay_next_reply("battery?", 1.0)
            read = asyncio.create_task(cl.query("battery?"))
            await wait_for(lambda: emu.replies and emu.replies[-1][1] == "battery?" and len(emu.replies) >= 3,
                           what="second battery? executed")
            emu.inject(b"ok", client_addr)  # wrong shape for a read
            assert await read == "87"
            assert cl.counters["rejected_replies"] == 1

            await wait_for(lambda: "h" in cl.state, what="state")
            take = asyncio.create_task(cl.takeoff())
            await wait_for(lambda: emu.executed[-1].command == "takeoff", what="takeoff started")
            emu.inject(b"ok", client_addr)  # the right shape, but the state says we are still low
            await take
            # the client returned only after the emulator finished the climb and produced its ok
            assert [c.command for c in emu.completed] == ["takeoff"]
            assert emu.world.state is FlightState.FLYING
            assert cl.counters["implausible_replies"] == 1
            assert emu.executed_count("takeoff") == 1
    run(main())


def test_reply_delayed_past_its_timeout_never_completes_the_next_command():
    async def main():
        async with rig(client={"control_timeout_s": 0.3, "attempts": 1}) as (emu, cl):
            loop = asyncio.get_running_loop()
            emu.delay_next_reply("speed 50", 1.0)   # its ok arrives ~0.7 s after the client gave up
            emu.delay_next_reply("speed 60", 2.0)   # speed 60's own ok comes later still
            with pytest.raises(VehicleError, match="no valid reply to 'speed 50'"):
                await cl.command("speed 50")
            second = cl.command("speed 60", timeout=5.0)
            assert await second == "ok"
            t_returned = loop.time() - emu._t0
            t_own_reply = next(t for t, cmd, _ in emu.replies if cmd == "speed 60")
            # the late `ok` of speed 50 was discarded; speed 60 waited for its own reply
            assert t_returned >= t_own_reply
            assert cl.counters["late_replies"] == 1
            assert await cl.query("speed?") == "60.0"
    run(main(), timeout=30)


def test_manoeuvre_refused_as_busy_is_resent_and_runs_once():
    async def main():
        async with rig() as (emu, cl):
            await cl.takeoff()
            other = raw_socket()  # a second controller keeps the drone busy with a turn
            try:
                other.sendto(b"cw 120", emu.address)
                await wait_for(lambda: emu.executed[-1].command == "cw 120", what="turn started")
                await cl.move("left", 30)
            finally:
                other.close()
            assert cl.counters["busy_refusals"] >= 1
            assert emu.executed_count("left 30") == 1
            assert [c.command for c in emu.completed][-2:] == ["cw 120", "left 30"]
    run(main())


def test_slow_start_looks_lost_but_the_busy_refusal_of_the_resend_prevents_a_second_takeoff():
    async def main():
        # the motors spin up for 2.5 s; the client suspects a lost command after 1 s and re-sends
        async with rig(emulator={"takeoff_spinup_s": 2.5}, client={"manoeuvre_start_s": 1.0}) as (emu, cl):
            await wait_for(lambda: "h" in cl.state, what="state")
            await cl.takeoff()
            assert cl.counters["manoeuvre_resends"] == 1
            assert emu.executed_count("takeoff") == 1
            assert [r for _, c, r in emu.replies if c == "takeoff"] == ["error Not joystick", "ok"]
            assert emu.world.state is FlightState.FLYING
    run(main())


def test_duplicated_replies_never_answer_the_next_command():
    async def main():
        async with rig(faults={"duplicate_reply": 1.0}) as (emu, cl):  # every reply arrives twice
            for i in range(5):
                assert await cl.command(f"speed {20 + i}") == "ok"
                assert await cl.command(f"speed {50 + i}") == "ok"
                assert await cl.query("speed?") == f"{50 + i}.0"
            await wait_for(lambda: "h" in cl.state, what="state")
            await cl.takeoff()
            await cl.move("right", 30)
            await cl.land()
            assert [c.command for c in emu.completed] == ["takeoff", "right 30", "land"]
            assert emu.executed_count("right 30") == 1
            # every second copy was seen and set aside (`command`'s own reply was doubled too)
            await wait_for(lambda: cl.counters["stray_replies"] == emu.counters["duplicated_replies"],
                           what="every duplicate set aside as stray")
    run(main())


def test_garbage_first_reply_to_command_is_retried():
    async def main():
        async with rig(client={"control_timeout_s": 0.5}, faults={"garbage_first_command_reply": True}) as (emu, cl):
            assert emu.executed_count("command") == 2
            assert cl.counters["garbage_replies"] == 1 and cl.counters["retries"] == 1
            assert await cl.query("battery?") == "87"
    run(main())


def test_garbage_and_truncated_state_datagrams_do_not_stop_the_reader():
    async def main():
        async with rig() as (emu, cl):
            await wait_for(lambda: cl.counters["state_received"] >= 2, what="state")
            s = raw_socket()
            try:
                for junk in (b"\xff\xfe\x00garbage", b"", b";;;;", b"mid:-1;x:0;y:0;z:0;mpry:0,0", b"\x00" * 300):
                    s.sendto(junk, ("127.0.0.1", cl.state_port))
                s.sendto(b"h:123;bat:5;yaw:1", ("127.0.0.1", cl.state_port))  # truncated, still useful
            finally:
                s.close()
            await wait_for(lambda: cl.counters["state_malformed"] >= 3, what="malformed counted")
            n = cl.counters["state_received"]
            await wait_for(lambda: cl.counters["state_received"] >= n + 3, what="state after garbage")
            assert cl.state["bat"] == 87.0  # the emulator's real datagrams keep flowing
            assert "no key:value pairs" in (cl.last_state_error or "")
    run(main())


def test_auto_land_when_the_client_goes_silent_but_not_while_streaming():
    async def main():
        async with rig(emulator={"autoland_after_s": 1.5}) as (emu, cl):
            await cl.takeoff()
            for _ in range(60):  # 3 s = twice the auto-land time, with the rc stream running
                cl.send_velocity(BodyVelocityCommand.zero())
                await asyncio.sleep(0.05)
            assert emu.world.state is FlightState.FLYING and emu.counters["autolands"] == 0
            await cl.close()  # silent from now on
            await wait_for(lambda: emu.world.state is FlightState.LANDED, timeout=15.0, what="auto-land")
            assert emu.counters["autolands"] == 1
            assert emu.executed[-1].command == "auto-land"
    run(main())


def test_seeded_20_percent_loss_executes_every_manoeuvre_exactly_once():
    plan = [("takeoff",), ("forward", 40), ("up", 30), ("cw", 90), ("back", 40), ("down", 30), ("land",)]

    async def main():
        loss = {"seed": 7, "command_loss": 0.2, "reply_loss": 0.2, "state_loss": 0.2}
        async with rig(faults=loss) as (emu, cl):
            await wait_for(lambda: "h" in cl.state, what="state")
            for step in plan:
                if step[0] == "takeoff":
                    await cl.takeoff()
                elif step[0] == "land":
                    await cl.land()
                elif step[0] in ("cw", "ccw"):
                    await cl.rotate(*step)
                else:
                    await cl.move(*step)
            counts = {" ".join(map(str, s)): emu.executed_count(" ".join(map(str, s))) for s in plan}
            assert counts == {k: 1 for k in counts}, counts
            assert emu.world.state is FlightState.LANDED
            # the faults really hit the manoeuvres: some were re-sent, some replies were inferred from state
            assert emu.counters["dropped_commands"] > 0 and emu.counters["dropped_replies"] > 0
            assert cl.counters["manoeuvre_resends"] + cl.counters["lost_replies_confirmed_by_state"] >= 2
            return dict(cl.counters), dict(emu.counters)

    client_counters, emu_counters = run(main(), timeout=120)
    print(client_counters, emu_counters)
