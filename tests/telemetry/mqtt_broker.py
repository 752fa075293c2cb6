"""A throwaway mosquitto broker on 127.0.0.1 for tests: passwords and an ACL.

Users (password = name + "-pw"):
  gcs       may publish telemetry/events/status/ack of any vehicle, read commands
  operator  may publish commands (``gcs/+/cmd``) and read everything
  viewer    may only read

When the mosquitto binary is missing the caller skips, unless CI is set.
"""

from __future__ import annotations

import getpass
import os
import shutil
import socket
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

USERS = ("gcs", "operator", "viewer")

ACL = """\
user gcs
topic write gcs/+/telemetry
topic write gcs/+/events
topic write gcs/+/status
topic write gcs/+/ack
topic read gcs/+/cmd

user operator
topic write gcs/+/cmd
topic read gcs/#

user viewer
topic read gcs/#
"""


def password(user: str) -> str:
    return f"{user}-pw"


def find_mosquitto() -> str:
    for cand in (shutil.which("mosquitto"), "/usr/sbin/mosquitto"):
        if cand and os.access(cand, os.X_OK):
            return cand
    msg = "mosquitto broker not installed (apt-get install -y mosquitto)"
    if os.environ.get("CI"):
        pytest.fail(msg + " — required in CI")
    pytest.skip(msg)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Broker:
    host: str
    port: int
    workdir: Path
    proc: subprocess.Popen | None = None
    tls: bool = False
    ca_file: Path | None = None
    log: Path = field(init=False)

    def __post_init__(self) -> None:
        self.log = self.workdir / "mosquitto.log"

    def start(self, timeout_s: float = 10.0) -> None:
        binary = find_mosquitto()
        passwd = shutil.which("mosquitto_passwd") or "/usr/bin/mosquitto_passwd"
        pw_file = self.workdir / "passwd"
        for i, user in enumerate(USERS):
            flags = ["-b", "-c"] if i == 0 else ["-b"]
            subprocess.run([passwd, *flags, str(pw_file), user, password(user)], check=True, capture_output=True)
        (self.workdir / "acl").write_text(ACL)
        conf = self.workdir / "mosquitto.conf"
        tls_lines = ""
        if self.tls:
            self.ca_file, cert, key = make_test_certificates(self.workdir)
            tls_lines = f"cafile {self.ca_file}\ncertfile {cert}\nkeyfile {key}\n"
        conf.write_text(
            f"listener {self.port} {self.host}\n"
            f"{tls_lines}"
            "allow_anonymous false\n"
            f"password_file {pw_file}\n"
            f"acl_file {self.workdir / 'acl'}\n"
            "persistence false\n"
            f"user {getpass.getuser()}\n"
            f"log_dest file {self.log}\n"
            "log_type all\n"
        )
        self.proc = subprocess.Popen([binary, "-c", str(conf)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                err = self.proc.stderr.read().decode(errors="replace") if self.proc.stderr else ""
                raise RuntimeError(f"mosquitto exited with {self.proc.returncode}: {err.strip()} (log {self.log})")
            try:
                with socket.create_connection((self.host, self.port), timeout=0.5):
                    return
            except OSError:
                time.sleep(0.05)
        self.stop()
        raise RuntimeError(f"mosquitto did not listen on {self.host}:{self.port} within {timeout_s} s")

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self.proc = None


def make_test_certificates(workdir: Path) -> tuple[Path, Path, Path]:
    """A throwaway CA and a server certificate for 127.0.0.1/localhost (openssl CLI)."""
    openssl = shutil.which("openssl")
    if openssl is None:
        pytest.skip("openssl not installed: cannot make test certificates")
    ca_key, ca, key, csr, cert = (workdir / n for n in ("ca.key", "ca.crt", "server.key", "server.csr", "server.crt"))
    ext = workdir / "san.ext"
    ext.write_text("subjectAltName=IP:127.0.0.1,DNS:localhost\n")
    run = lambda *a: subprocess.run([openssl, *a], check=True, capture_output=True)  # noqa: E731
    run("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=gcs-test-ca",
        "-keyout", str(ca_key), "-out", str(ca))
    run("req", "-newkey", "rsa:2048", "-nodes", "-subj", "/CN=localhost", "-keyout", str(key), "-out", str(csr))
    run("x509", "-req", "-in", str(csr), "-CA", str(ca), "-CAkey", str(ca_key), "-CAcreateserial", "-days", "2",
        "-extfile", str(ext), "-out", str(cert))
    for p in (key, cert, ca):
        p.chmod(0o644)
    return ca, cert, key


def start_broker(workdir: Path, port: int | None = None, *, tls: bool = False) -> Broker:
    """Start a broker (on a free port unless given); retries once if the port got taken."""
    workdir.mkdir(parents=True, exist_ok=True)
    last: Exception | None = None
    for _ in range(3):
        broker = Broker("127.0.0.1", port or free_port(), workdir, tls=tls)
        try:
            broker.start()
            return broker
        except RuntimeError as exc:
            last = exc
            if port is not None:
                break
    raise RuntimeError(f"could not start mosquitto: {last}")
