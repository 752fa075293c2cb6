"""The PX4-like emulator's protocol and offboard rules, driven by a bare pymavlink GCS."""

import asyncio
import contextlib
import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from _mavlink_raw import RawGcs
from gcs.adapters.mavlink_sitl.emulator import FailsafeAction, Px4Emulator, Px4EmulatorConfig
from gcs.adapters.mavlink_sitl.px4_modes import Px4Mode
from gcs.sim import FlightState

M = mavlink


def heartbeat_in(mode: Px4Mode, armed: bool | None = None):
    def pred(m):
        if m.get_type() != "HEARTBEAT" or m.custom_mode != mode.custom_mode:
            return False
        return armed is None or bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED) == armed
    return pred


def test_config_rejects_unknown_stream_and_bad_window():
    with pytest.raises(ValueError, match="ODOMETRYX"):
        Px4EmulatorConfig(stream_hz={"ODOMETRYX": 5.0})
    with pytest.raises(ValueError, match="end > start"):
        Px4EmulatorConfig(link_down=[(3.0, 2.0)])
    with pytest.raises(ValueError):
        Px4EmulatorConfig(unknown_knob=1)


@pytest.mark.sockets
def test_handshake_answers_what_mavsdk_asks_and_survives_garbage():
    async def main():
        async with RawGcs() as gcs, Px4Emulator(Px4EmulatorConfig(gcs_port=gcs.port)) as emu:
            hb = await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT")
            assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
            assert hb.type == M.MAV_TYPE_QUADROTOR and hb.autopilot == M.MAV_AUTOPILOT_PX4
            assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
            assert Px4Mode.from_custom_mode(hb.custom_mode) is Px4Mode.AUTO_LOITER

            # garbage first: it must be counted and must not stop the vehicle answering
            gcs.send_raw(b"\xfd\x09garbage that is not mavlink" * 3)
            gcs.send_raw(b"")
            mark = gcs.mark()
            assert await gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED
            ver = await gcs.wait_for(lambda m: m.get_type() == "AUTOPILOT_VERSION", since=mark)
            assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            mark = gcs.mark()
            assert await gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
            home = await gcs.wait_for(lambda m: m.get_type() == "HOME_POSITION", since=mark)
            assert home.latitude == round(emu.config.home_lat_deg * 1e7)
            assert await gcs.command(M.MAV_CMD_USER_1) == M.MAV_RESULT_UNSUPPORTED
            assert emu.counters["rx_bad"] >= 1

            mark = gcs.mark()
            gcs.send(M.MAVLink_ping_message(123456, 7, 0, 0))
            pong = await gcs.wait_for(lambda m: m.get_type() == "PING", since=mark)
            assert (pong.time_usec, pong.seq, pong.target_system) == (123456, 7, 255)

            # SET_MESSAGE_INTERVAL turns a stream off; MAVSDK's telemetry relies on this working
            assert await gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ALTITUDE, -1) == M.MAV_RESULT_ACCEPTED
            n_alt = sum(m.get_type() == "ALTITUDE" for m in gcs.received)
            await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout=3.0)
            await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout=3.0)
            assert sum(m.get_type() == "ALTITUDE" for m in gcs.received) == n_alt

            # PARAM_SET is echoed with PARAM_VALUE and changes the takeoff height
            mark = gcs.mark()
            gcs.send(M.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 1.25, M.MAV_PARAM_TYPE_REAL32))
            pv = await gcs.wait_for(lambda m: m.get_type() == "PARAM_VALUE", since=mark)
            assert pv.param_id == "MIS_TAKEOFF_ALT" and pv.param_value == pytest.approx(1.25)
            kinds = {m.get_type() for m in gcs.received}
            assert {"SYS_STATUS", "LOCAL_POSITION_NED", "ATTITUDE", "ATTITUDE_QUATERNION", "ODOMETRY",
                    "GLOBAL_POSITION_INT", "EXTENDED_SYS_STATE"} <= kinds
            sys_status = next(m for m in gcs.received if m.get_type() == "SYS_STATUS")
            assert sys_status.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK

    asyncio.run(main())


async def _stream_setpoints(gcs: RawGcs, forward: float = 0.0):
    while True:
        gcs.velocity_setpoint(forward, 0.0, 0.0, 0.0)
        await asyncio.sleep(0.05)


@pytest.mark.sockets
@pytest.mark.parametrize("action,failsafe_mode", [(FailsafeAction.LAND, Px4Mode.AUTO_LAND),
                                                  (FailsafeAction.HOLD, Px4Mode.AUTO_LOITER)])
def test_offboard_needs_a_setpoint_stream_and_fails_safe_when_it_stops(action, failsafe_mode):
    async def main():
        async with RawGcs() as gcs:
            # in steady 2 m/s wind, so that Hold has to hold
            cfg = Px4EmulatorConfig(gcs_port=gcs.port, offboard_loss_action=action, seed=3, scenario="steady_wind_2ms")
            async with Px4Emulator(cfg) as emu:
                await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT")
                # PX4 refuses to disarm in the air, and to take off disarmed
                assert await gcs.command(M.MAV_CMD_NAV_TAKEOFF) == M.MAV_RESULT_DENIED
                mark = gcs.mark()
                assert await gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
                await gcs.wait_for(heartbeat_in(Px4Mode.AUTO_LOITER, armed=True), since=mark)
                # param7 is AMSL on PX4: home + 0.6 m
                alt = cfg.home_alt_m + 0.6
                assert await gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), float("nan"), float("nan"), alt) \
                    == M.MAV_RESULT_ACCEPTED
                # no setpoint yet: PX4 rejects the switch (MAVSDK reports COMMAND_DENIED)
                assert await gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0) == M.MAV_RESULT_TEMPORARILY_REJECTED
                await gcs.wait_for(heartbeat_in(Px4Mode.AUTO_LOITER, armed=True), timeout=15.0)  # takeoff done
                assert emu.world.truth().position[2] == pytest.approx(0.6, abs=0.1)
                assert await gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_DENIED

                sender = asyncio.create_task(_stream_setpoints(gcs, forward=0.3))
                await gcs.wait_for(lambda m: emu.counters["setpoints"] >= 3)
                mark = gcs.mark()
                assert await gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0) == M.MAV_RESULT_ACCEPTED
                # PX4 shows the new mode promptly; MAVSDK's offboard watchdog gives up after 3 s
                await gcs.wait_for(heartbeat_in(Px4Mode.OFFBOARD, armed=True), timeout=3.0, since=mark)
                mark = gcs.mark()
                sender.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await sender
                await gcs.wait_for(heartbeat_in(failsafe_mode), timeout=10.0, since=mark)
                fs = emu.events_of("failsafe_offboard_loss")
                assert len(fs) == 1 and fs[0].data["action"] == action.value
                assert fs[0].data["setpoint_age_s"] >= cfg.offboard_loss_timeout_s
                if action is FailsafeAction.LAND:
                    await gcs.wait_for(heartbeat_in(Px4Mode.AUTO_LAND, armed=False), timeout=20.0, since=mark)
                    assert emu.world.state is FlightState.LANDED
                    assert [e.data["reason"] for e in emu.events_of("disarmed")] == ["landed"]
                else:
                    assert emu.world.state is FlightState.FLYING
                    p_fs = emu.world.truth().position
                    t_fs = emu.now()
                    while emu.now() < t_fs + 6.0:  # without Hold, 6 s of this wind is metres of drift
                        await asyncio.sleep(0.1)
                    assert math.dist(emu.world.truth().position, p_fs) < 0.3
                    assert await gcs.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED

    asyncio.run(main())


def test_link_down_windows_are_on_emulator_time():
    emu = Px4Emulator(Px4EmulatorConfig(link_down=[(0.5, 1.5), (4.0, 4.25)]))
    assert [emu.link_is_up(t) for t in (0.0, 0.49, 0.5, 1.49, 1.5, 4.1, 4.25)] == \
        [True, True, False, False, True, False, True]


@pytest.mark.sockets
def test_cut_link_drops_traffic_both_ways_and_logs_the_gcs_loss():
    async def main():
        async with RawGcs() as gcs:
            async with Px4Emulator(Px4EmulatorConfig(gcs_port=gcs.port, gcs_timeout_s=0.5)) as emu:
                gcs.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
                         to=("127.0.0.1", emu.port))
                await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT")
                emu.set_link_up(False)
                await asyncio.sleep(0.1)  # let datagrams already in flight arrive
                n = gcs.mark()
                gcs.velocity_setpoint(0, 0, 0, 0)
                while not emu.events_of("gcs_link_lost"):
                    await asyncio.sleep(0.05)
                assert gcs.mark() == n, "the vehicle kept talking with the link cut"
                assert emu.counters["setpoints"] == 0 and emu.counters["rx_dropped"] >= 1
                assert emu.counters["tx_dropped"] > 0
                emu.set_link_up(True)
                gcs.velocity_setpoint(0, 0, 0, 0)
                await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout=5.0, since=n)
                await gcs.wait_for(lambda m: emu.counters["setpoints"] == 1, timeout=5.0, since=n)
                kinds = [e.kind for e in emu.events]
                assert kinds.index("link_forced_down") < kinds.index("gcs_link_lost") < kinds.index("link_forced_up")

    asyncio.run(main())


@pytest.mark.sockets
def test_seeded_downlink_loss_drops_about_the_configured_share():
    async def main():
        async with RawGcs() as gcs:
            async with Px4Emulator(Px4EmulatorConfig(gcs_port=gcs.port, loss_down=0.3, seed=7)) as emu:
                await gcs.wait_for(lambda m: emu.counters["tx_messages"] >= 400, timeout=20.0)
                share = emu.counters["tx_dropped"] / emu.counters["tx_messages"]
                assert 0.22 < share < 0.38
                # what was not dropped arrived (minus what is still in flight)
                await asyncio.sleep(0.1)
                assert len(gcs.received) >= 0.9 * (emu.counters["tx_messages"] - emu.counters["tx_dropped"]) - 50

    asyncio.run(main())
