"""`gcs emulate tello|vicon` command functions: they start, serve, stop, and reject bad options clearly."""

import pytest
import typer
from typer.testing import CliRunner

from gcs.commands.emulate_tello import emulate_tello
from gcs.commands.emulate_vicon import emulate_vicon

pytestmark = pytest.mark.sockets


def _app(fn):
    app = typer.Typer()
    app.command()(fn)
    return app


def test_emulate_tello_runs_with_vicon_and_stops():
    r = CliRunner().invoke(_app(emulate_tello), ["--port", "0", "--duration", "0.5", "--vicon-port", "51997", "--seed", "4"])
    assert r.exit_code == 0, r.output
    assert "Tello emulator on udp 127.0.0.1:" in r.output and "Vicon 'tello' -> 127.0.0.1:51997" in r.output
    assert "counters:" in r.output


def test_emulate_tello_rejects_bad_knobs_and_scenarios():
    r = CliRunner().invoke(_app(emulate_tello), ["--port", "0", "--reply-loss", "1.5", "--duration", "0.1"])
    assert r.exit_code != 0 and "reply_loss = 1.5" in r.output
    r = CliRunner().invoke(_app(emulate_tello), ["--port", "0", "--scenario", "hurricane", "--duration", "0.1"])
    assert r.exit_code != 0 and "hurricane" in r.output


def test_emulate_vicon_streams_and_validates():
    r = CliRunner().invoke(_app(emulate_vicon), ["--port", "51996", "--duration", "0.5", "--pad", "256",
                                                 "--decoy", "wand:1,2,0.5"])
    assert r.exit_code == 0, r.output
    assert "frames:" in r.output
    r = CliRunner().invoke(_app(emulate_vicon), ["--pad", "300", "--duration", "0.1"])
    assert r.exit_code != 0 and "pad_to" in r.output
    r = CliRunner().invoke(_app(emulate_vicon), ["--object", "X" * 25, "--duration", "0.1"])
    assert r.exit_code != 0 and "object_name" in r.output
