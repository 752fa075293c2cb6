"""The whole stack over real UDP sockets on 127.0.0.1: Tello SDK client ↔ Tello emulator,
Vicon Tracker stream ↔ Vicon emulator, one shared simulated world, the real sequencer
and control loop on the wall clock. Few, short, seeded; waits on conditions."""

import asyncio

import pytest

from gcs.commands.flight import FlightOptions, execute
from gcs.commands.urls import build_dry_run_setup
from gcs.config import validate_model
from gcs.mission.model import Mission
from gcs.telemetry.base import SinkBase
from gcs.telemetry.runlog import read_run
from gcs.types import BodyVelocityCommand

pytestmark = pytest.mark.sockets

MISSION = {
    "name": "socket-check", "kind": "stage_b", "protocol": None, "scenario": "stochastic_wind",
    "rate_hz": 20.0,
    "completion": {"tolerance_m": 0.5, "hold_tolerance_m": 0.15, "hold_s": 1.0, "timeout_s": 12.0},
    "safety": {"stale_pose_s": 0.25, "stale_land_s": 1.0},
    "preflight": {"min_battery_pct": 30.0},
    "start": {"position": [0.0, 0.0, 1.0]},
    "blocks": [{"controller": "layered", "repeats": 1,
                "waypoints": [{"position": [1.0, 0.0, 1.0]}, {"position": [1.0, 1.0, 1.2], "yaw_deg": 90}]}],
}


class Watch(SinkBase):
    """A sink that runs a callback on events (test hook)."""

    name = "watch"

    def __init__(self, on_event):
        self._on_event = on_event

    def on_event(self, ev):
        self._on_event(ev)


def fly(tmp_path, mission_data, prepare=None):
    mission = validate_model(Mission, mission_data, "test mission")

    async def main():
        setup = await build_dry_run_setup(mission, "tello", seed=5)
        sent = []
        inner = setup.vehicle.send_velocity

        def recording(cmd):  # what the loop handed to the Tello client, on the loop clock
            sent.append((asyncio.get_running_loop().time(), cmd))
            inner(cmd)
        setup.vehicle.send_velocity = recording
        if prepare:
            prepare(setup)
        result, run_dir, rec = await execute(setup, FlightOptions(runs_dir=tmp_path, seed=5, quiet=True))
        return setup, result, run_dir, sent

    return asyncio.run(main())


def test_a_mission_flies_over_udp_and_the_drone_never_auto_lands(tmp_path):
    setup, result, run_dir, sent = fly(tmp_path, MISSION)
    emu, vicon = setup.services
    assert result.status == "completed", result.reason
    assert result.reached == 2 and result.landed
    assert emu.counters["autolands"] == 0
    assert [e.command for e in emu.executed if e.command in ("takeoff", "land")] == ["takeoff", "land"]
    assert emu.counters["rc"] > 100  # the rc stream carried the mission
    assert setup.pose.counters["received"] > 500  # 100 Hz Vicon stream for the whole flight
    run = read_run(run_dir)
    assert {e["kind"] for e in run.events} >= {"run_start", "takeoff", "segment_end", "land", "run_end"}


def test_stale_vicon_pose_hovers_within_two_periods_then_lands(tmp_path):
    period = 1.0 / MISSION["rate_hz"]
    marks = {}

    def prepare(setup):
        emu, vicon = setup.services

        def on_event(ev):
            if ev.kind == "segment_start" and "occluded_from" not in marks:
                t0 = vicon.now() + 0.5  # the drone disappears from the Vicon stream half a second in
                vicon.config.faults.occlusions.append((t0, 1e9))
                marks["occluded_from"] = t0
        setup.extra_sinks.append(Watch(on_event))

    setup, result, run_dir, sent = fly(tmp_path, MISSION, prepare)
    emu, vicon = setup.services
    assert result.status == "aborted" and "pose stale" in result.reason
    # the last sample the pose source accepted, on the loop clock
    last = setup.pose.latest()
    t_stale = last.t_arrival + MISSION["safety"]["stale_pose_s"]
    after = [(t, c) for t, c in sent if t > t_stale]
    assert after, "the loop stopped sending after the pose went stale"
    # The very first tick after the pose went stale sends zero (so within one period of loop time;
    # judged in ticks, not wall seconds, so a scheduler stall on a busy machine cannot fail it) ...
    assert after[0][1] == BodyVelocityCommand.zero()
    # ... and the tick before it was still a normal one: nothing else sat in between.
    before = [c for t, c in sent if t <= t_stale]
    assert before and before[-1] != BodyVelocityCommand.zero()
    assert all(c == BodyVelocityCommand.zero() for _, c in after)
    # ... and the drone was landed, by command, not by its own 15 s timer
    lands = [e for e in emu.executed if e.command == "land"]
    assert len(lands) == 1 and emu.counters["autolands"] == 0
    run = read_run(run_dir)
    kinds = [e["kind"] for e in run.events]
    assert "stale_pose" in kinds and kinds.index("stale_pose") < kinds.index("land")
    stale_t = next(e["t"] for e in run.events if e["kind"] == "stale_pose")
    land_t = next(e["t"] for e in run.events if e["kind"] == "land")
    assert land_t - stale_t >= MISSION["safety"]["stale_land_s"]  # never early
    # and not late: it lands on the first tick past stale_land_s. Counted in commands, not seconds
    # (a stall only drops ticks): the stale ticks, the boundary tick and the landing's own hover.
    assert len(after) <= MISSION["safety"]["stale_land_s"] / period + 3
