import asyncio
import math

import pytest

from gcs.types import BodyVelocityCommand



def short(mission, repeats=1):
    return mission.model_copy(update={"blocks": [b.model_copy(update={"repeats": repeats}) for b in mission.blocks]})


def test_stage_b_on_the_virtual_clock_reaches_every_segment(stage_b, fly):
    res, veh, log, rec = fly(stage_b, seed=3)
    assert res.status == "completed", res.reason
    assert res.reached == 30 and len(res.segments) == 30
    assert [k for _, k in veh.executed] == ["takeoff", "land"]
    assert log.kinds()[0] == "run_start" and log.kinds()[-1] == "run_end"
    assert len(rec.traces()) == 5


def test_commands_sent_never_exceed_the_mission_limits(stage_b, fly):
    res, veh, _, _ = fly(short(stage_b), seed=1, scenario="combo_hard")
    lim = stage_b.limits
    for _, c in veh.sent:
        assert math.hypot(c.vx, c.vy) <= lim.max_xy_speed_mps + 1e-9
        assert abs(c.vz) <= lim.max_z_speed_mps + 1e-9
        assert abs(c.yaw_rate) <= lim.max_yaw_rate_radps + 1e-9


def test_stale_pose_hovers_within_two_periods_then_lands(stage_b, fly):
    m = short(stage_b)
    period = 1.0 / m.rate_hz
    t_blackout = 12.0

    def prepare(clock, veh, op):
        veh.pose.blackout(t_blackout, 1e9)

    res, veh, log, _ = fly(m, prepare=prepare)
    assert res.status == "aborted" and "pose stale" in res.reason
    last_sample_t = t_blackout - period  # samples arrive every tick until the blackout
    t_stale = last_sample_t + m.safety.stale_pose_s
    after = [(t, c) for t, c in veh.sent if t > t_stale + 1e-9]
    first_zero = next(t for t, c in after if c == BodyVelocityCommand.zero())
    assert first_zero <= t_stale + 2 * period
    # once stale, nothing but zero is sent until the landing
    assert all(c == BodyVelocityCommand.zero() for t, c in after)
    t_land = next(t for t, k in veh.executed if k == "land")
    assert t_stale + m.safety.stale_land_s <= t_land <= t_stale + m.safety.stale_land_s + 2 * period
    assert "stale_pose" in log.kinds() and "landed" in log.kinds()


def test_a_short_pose_dropout_only_hovers_and_the_mission_goes_on(stage_b, fly):
    m = short(stage_b)

    def prepare(clock, veh, op):
        veh.pose.blackout(10.0, 10.6)  # longer than stale_pose_s, shorter than stale_land_s

    res, veh, log, _ = fly(m, prepare=prepare)
    assert res.status == "completed", res.reason
    assert "stale_pose" in log.kinds() and "pose_recovered" in log.kinds()


def test_operator_abort_lands_and_ends_the_mission(stage_b, fly):
    def prepare(clock, veh, op):
        async def later():
            await asyncio.sleep(0)
            while clock.now() < 15.0:
                await asyncio.sleep(0)
            op.request("abort", {"source": "test"})
        asyncio.get_running_loop().create_task(later())

    res, veh, log, _ = fly(short(stage_b), prepare=prepare)
    assert res.status == "aborted" and res.reason == "operator abort"
    assert res.landed and veh.world.state.value == "landed"
    t_land = next(t for t, k in veh.executed if k == "land")
    assert 15.0 <= t_land <= 15.0 + 0.2


def test_an_exception_in_the_loop_still_lands_and_closes_the_log(stage_b, fly):
    from gcs.control import make_controller

    class Exploding:
        def __init__(self):
            self.inner = make_controller("layered")
            self.name = "exploding"
            self.n = 0

        def reset(self, obs, target):
            self.inner.reset(obs, target)

        def step(self, obs, target, dt):
            self.n += 1
            if self.n == 150:
                raise ZeroDivisionError("controller bug")
            return self.inner.step(obs, target, dt)

        @property
        def state(self):
            return self.inner.state

    with pytest.raises(ZeroDivisionError):
        fly(short(stage_b), controller_factory=lambda b: Exploding())
    # run again capturing the vehicle through prepare to see what it executed
    seen = {}

    def prepare(clock, veh, op):
        seen["veh"] = veh
    with pytest.raises(ZeroDivisionError):
        fly(short(stage_b), controller_factory=lambda b: Exploding(), prepare=prepare)
    assert [k for _, k in seen["veh"].executed] == ["takeoff", "land"]


def test_low_battery_fails_preflight_without_taking_off(stage_b, fly):
    res, veh, log, _ = fly(short(stage_b), battery=20.0)
    assert res.status == "aborted" and "battery 20% below preflight.min_battery_pct=40" in res.reason
    assert veh.executed == [] and not res.took_off
    assert log.kinds()[-1] == "run_end"


def test_geofence_brakes_a_runaway_climb_at_the_ceiling(stage_b, fly):
    class Runaway:
        name = "runaway"

        def reset(self, obs, target):
            pass

        def step(self, obs, target, dt):
            return BodyVelocityCommand(0.0, 0.0, 0.5, 0.0)  # climbs forever

        @property
        def state(self):
            from gcs.types import ControllerState
            return ControllerState("-", 1.0, (0, 0, 0), (0, 0, 0))

    res, veh, log, _ = fly(short(stage_b), controller_factory=lambda b: Runaway(), scenario="none")
    # the fence stops the climb at the ceiling; the segment then times out, never breached
    zs = [c.vz for t, c in veh.sent]
    assert res.landed
    tops = [r.position[2] for r in log.ticks]
    assert max(tops) <= stage_b.geofence.max[2] + 0.05
    assert min(zs) == 0.0
    assert "abort" not in log.kinds()  # braked at the face, never breached


def test_geofence_breach_lands(stage_b, fly):
    def prepare(clock, veh, op):
        async def push():
            while clock.now() < 12.0:
                await asyncio.sleep(0)
            p = veh.world.truth().position
            veh.world.plant.teleport((stage_b.geofence.max[0] + 0.5, p[1], p[2]))  # a gust of 1 m, say
        asyncio.get_running_loop().create_task(push())

    res, veh, log, _ = fly(short(stage_b), prepare=prepare)
    assert res.status == "aborted" and "geofence breached" in res.reason
    assert res.landed
