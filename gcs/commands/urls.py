"""From the user's vehicle/pose/MQTT URLs to adapters: the only place that picks them."""

from __future__ import annotations

import socket
from urllib.parse import parse_qs, unquote, urlparse

import typer

from gcs.commands.flight import AdapterEvents, FlightSetup
from gcs.mission.model import Mission


def free_udp_port(host: str = "127.0.0.1") -> int:
    """An unused loopback UDP port, for wiring emulators to clients in dry runs."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _host_port(netloc: str, default_host: str, default_port: int, what: str) -> tuple[str, int]:
    host, _, port = netloc.rpartition(":") if ":" in netloc else (netloc, "", "")
    host = host or default_host
    if not port:
        return host, default_port
    try:
        p = int(port)
    except ValueError:
        raise typer.BadParameter(f"{what}: port {port!r} is not a number") from None
    if not 0 < p < 65536:
        raise typer.BadParameter(f"{what}: port {p} out of range 1-65535")
    return host, p


def parse_mqtt_url(url: str):
    from gcs.telemetry.mqtt_bridge import MqttSettings, MqttTls
    u = urlparse(url)
    if u.scheme not in ("mqtt", "mqtts"):
        raise typer.BadParameter(f"--mqtt {url!r}: expected mqtt://[user:pass@]host[:port] or mqtts://...")
    q = {k: v[-1] for k, v in parse_qs(u.query).items()}
    tls = MqttTls(**({"ca_file": q.pop("ca")} if "ca" in q else {})) if u.scheme == "mqtts" else None
    try:
        return MqttSettings(host=u.hostname or "127.0.0.1", port=u.port or (8883 if tls else 1883),
                            username=unquote(u.username) if u.username else None,
                            password=unquote(u.password) if u.password else None, tls=tls, **q)
    except Exception as exc:  # pydantic validation: name the URL
        raise typer.BadParameter(f"--mqtt {url!r}: {exc}") from None


def _sim_setup(mission: Mission, plant: str, seed: int) -> FlightSetup:
    from gcs.runtime.clock import VirtualClock
    from gcs.runtime.sim_vehicle import SimVehicle
    from gcs.sim import World, load_plant_preset
    clock = VirtualClock()
    world = World(load_plant_preset(plant), mission.scenario, seed=seed, home=mission.start.position)
    veh = SimVehicle(world, clock)
    return FlightSetup(mission, veh, veh.pose, clock, vehicle_name=f"sim-{plant}", vehicle_kind=plant,
                       truth=lambda: world.truth().position, meta={"plant": plant}, world=world)


def build_pose(spec: str, *, default_object: str = "tello"):
    """vicon-udp://HOST:PORT/OBJECT (Tracker UDP stream) or vicon://HOST/OBJECT (DataStream SDK)."""
    u = urlparse(spec)
    obj = unquote(u.path.lstrip("/")) or default_object
    if u.scheme == "vicon-udp":
        from gcs.adapters.vicon_stream.client import ViconUdpConfig, ViconUdpPoseSource
        host, port = _host_port(u.netloc, "0.0.0.0", 51001, f"--pose {spec!r}")
        return ViconUdpPoseSource(ViconUdpConfig(host=host, port=port, object_name=obj))
    if u.scheme in ("vicon", "mocap"):
        from gcs.adapters.vicon_stream.client import MotionCaptureConfig, MotionCapturePoseSource
        kind = "vicon" if u.scheme == "vicon" else (u.username or "vicon")
        return MotionCapturePoseSource(MotionCaptureConfig(system=kind, hostname=u.hostname or "", object_name=obj))
    raise typer.BadParameter(f"--pose {spec!r}: expected vicon-udp://HOST:PORT/OBJECT, vicon://HOST/OBJECT, vehicle or sim")


def build_fly_setup(mission: Mission, vehicle: str, pose: str, seed: int) -> FlightSetup:
    u = urlparse(vehicle)
    scheme = u.scheme or vehicle
    if scheme.startswith("sim"):
        plant = vehicle.split(":", 1)[1] if ":" in vehicle else "tello"
        if plant not in ("tello", "px4"):
            raise typer.BadParameter(f"--vehicle {vehicle!r}: sim plant must be tello or px4")
        if pose not in ("auto", "sim"):
            raise typer.BadParameter(f"--pose {pose!r}: a simulated vehicle has its own simulated pose (use --pose sim)")
        return _sim_setup(mission, plant, seed)
    if scheme == "tello":
        from gcs.adapters.tello_udp.client import TelloClientConfig, TelloVehicle
        host, port = _host_port(u.netloc, "192.168.10.1", 8889, f"--vehicle {vehicle!r}")
        q = {k: v[-1] for k, v in parse_qs(u.query).items()}
        veh = TelloVehicle(TelloClientConfig(host=host, command_port=port, **q))
        if pose in ("auto", "vehicle", "sim"):
            raise typer.BadParameter("--pose: a Tello needs an external pose source, e.g. --pose vicon-udp://0.0.0.0:51001/Tello1")
        return FlightSetup(mission, veh, build_pose(pose), veh.clock if hasattr(veh, "clock") else _wall(),
                           vehicle_name="tello", vehicle_kind="tello")
    if scheme in ("mavlink", "udpin", "udpout", "tcpin", "tcpout", "serial"):
        from gcs.adapters.mavlink_sitl.client import MavsdkVehicle
        url = vehicle[len("mavlink://"):] if vehicle.startswith("mavlink://") else (
            "udpin://0.0.0.0:14540" if vehicle == "mavlink" else vehicle)
        events = AdapterEvents()
        veh = MavsdkVehicle(_mavsdk_config(mission, url), on_event=events)
        if pose in ("auto", "vehicle"):
            return FlightSetup(mission, veh, veh.pose_source, veh.clock, vehicle_name="px4", vehicle_kind="px4",
                               pose_is_vehicle=True, adapter_events=events)
        return FlightSetup(mission, veh, build_pose(pose), veh.clock, vehicle_name="px4", vehicle_kind="px4",
                           adapter_events=events)
    raise typer.BadParameter(f"--vehicle {vehicle!r}: expected tello[://HOST[:PORT]], mavlink[://URL] or sim[:tello|px4]")


def _mavsdk_config(mission: Mission, url: str):
    """The adapter's last-line limits are the mission's own (the loop clamps first)."""
    from gcs.adapters.mavlink_sitl.client import MavsdkVehicleConfig
    lim = mission.limits
    return MavsdkVehicleConfig(url=url, takeoff_alt_m=mission.takeoff_height_m, max_xy_mps=lim.max_xy_speed_mps,
                               max_z_mps=lim.max_z_speed_mps, max_yaw_rate_radps=lim.max_yaw_rate_radps)


def _wall():
    from gcs.runtime.clock import WallClock
    return WallClock()


async def build_dry_run_setup(mission: Mission, vehicle: str, seed: int) -> FlightSetup:
    """Emulators on 127.0.0.1 wired to the real clients; the same code path as ``fly``."""
    if vehicle in ("sim", "sim-tello", "sim-px4"):
        return _sim_setup(mission, "px4" if vehicle == "sim-px4" else "tello", seed)
    if vehicle == "tello":
        from gcs.adapters.tello_udp.client import TelloClientConfig, TelloVehicle
        from gcs.adapters.tello_udp.emulator import TelloEmulator, TelloEmulatorConfig, make_tello_world
        from gcs.adapters.vicon_stream.client import ViconUdpConfig, ViconUdpPoseSource
        from gcs.adapters.vicon_stream.emulator import ViconEmulator, ViconEmulatorConfig
        world = make_tello_world(mission.scenario, seed)
        cmd_port, state_port, vicon_port = free_udp_port(), free_udp_port(), free_udp_port()
        emu = TelloEmulator(world, TelloEmulatorConfig(host="127.0.0.1", command_port=cmd_port, state_port=state_port))
        vicon = ViconEmulator(world, ViconEmulatorConfig(target_host="127.0.0.1", target_port=vicon_port,
                                                         object_name="tello"))
        veh = TelloVehicle(TelloClientConfig(host="127.0.0.1", command_port=cmd_port, local_host="127.0.0.1",
                                             state_host="127.0.0.1", state_port=state_port))
        pose = ViconUdpPoseSource(ViconUdpConfig(host="127.0.0.1", port=vicon_port, object_name="tello"))
        return FlightSetup(mission, veh, pose, _wall(), vehicle_name="tello-emu", vehicle_kind="tello",
                           truth=lambda: world.truth().position, services=[emu, vicon], meta={"emulated": True},
                           world=world)
    if vehicle == "px4":
        from gcs.adapters.mavlink_sitl.client import MavsdkVehicle
        from gcs.adapters.mavlink_sitl.emulator import Px4Emulator, Px4EmulatorConfig
        gcs_port = free_udp_port()
        emu = Px4Emulator(Px4EmulatorConfig(gcs_port=gcs_port, scenario=mission.scenario, seed=seed,
                                            takeoff_alt_m=mission.takeoff_height_m))
        events = AdapterEvents()
        veh = MavsdkVehicle(_mavsdk_config(mission, f"udpin://127.0.0.1:{gcs_port}"), on_event=events)
        return FlightSetup(mission, veh, veh.pose_source, veh.clock, vehicle_name="px4-emu", vehicle_kind="px4",
                           truth=lambda: emu.world.truth().position, services=[emu], pose_is_vehicle=True,
                           meta={"emulated": True}, world=emu.world, adapter_events=events)
    raise typer.BadParameter(f"--vehicle {vehicle!r}: expected tello, px4 or sim")
