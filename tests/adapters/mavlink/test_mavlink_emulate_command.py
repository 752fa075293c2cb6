"""``gcs emulate px4`` as a typer command: runs, reports, and rejects bad options by name."""

import socket

import pytest
import typer
from typer.testing import CliRunner

from gcs.commands.emulate_px4 import emulate_px4


def _app() -> typer.Typer:
    app = typer.Typer()
    app.command()(emulate_px4)
    return app


@pytest.mark.sockets
def test_emulate_px4_runs_for_a_duration_and_prints_counters():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:
        gcs.bind(("127.0.0.1", 0))
        gcs.settimeout(5.0)
        port = gcs.getsockname()[1]
        result = CliRunner().invoke(_app(), ["--gcs-port", str(port), "--duration", "0.5", "--scenario", "gust_step_y"])
        assert result.exit_code == 0, result.output
        assert "PX4 emulator on udp 127.0.0.1:" in result.output and "counters:" in result.output
        data, _ = gcs.recvfrom(65535)  # its telemetry really went to the GCS port
        assert data[0] == 0xFD  # MAVLink 2


@pytest.mark.parametrize("args,needle", [
    (["--link-down", "5"], "--link-down '5'"),
    (["--loss-up", "1.5"], "loss_up"),
    (["--scenario", "hurricane"], "hurricane"),
])
def test_emulate_px4_bad_options_are_named(args, needle):
    result = CliRunner().invoke(_app(), args + ["--duration", "0.1"])
    assert result.exit_code != 0
    assert needle in result.output
