"""Helpers of the reliability tests: a watched launch.py run, actor processes, log files, a PKI.

``WatchedLaunch`` starts ``launch.py --body kinematic``, connects a Zenoh session of the test to
its hub as soon as the launch is registered (with the launch's ``tools`` credentials, or those of
another role, read from the registry as a tool does; the actors are still starting then, so it
sees the run from its first frame) and records, with arrival times, every log record, ground
truth, wheel command, stop request and liveliness change of the robot. Imported by package path
(``tests.reliability.helpers``).
"""

from __future__ import annotations

import dataclasses
import datetime
import ipaddress
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import psutil
import zenoh

from actors.logger.format import format_line
from bridge import messages as m
from bridge.cli import launch_security
from bridge.keys import Keys
from bridge.launches import LaunchEntry, live_launches
from bridge.session import Endpoints, free_loopback_endpoint, open_session
from tests.conftest import MAZE_1, ROOT, wait_for

ACTORS = ("logger", "body", "controller", "agent")


def actor_processes(parent_pid: int) -> dict[str, psutil.Process]:
    """The actor children of a launch (or any) process, by the module they run (``-m actors.<name>``)."""
    found: dict[str, psutil.Process] = {}
    try:
        children = psutil.Process(parent_pid).children()
    except psutil.NoSuchProcess:
        return found
    for child in children:
        try:
            argv = child.cmdline()
        except (psutil.NoSuchProcess, psutil.ZombieProcess):
            continue
        for k, arg in enumerate(argv[:-1]):
            if arg == "-m" and argv[k + 1].startswith("actors."):
                found[argv[k + 1].split(".", 1)[1]] = child
    return found


def registered(proc: subprocess.Popen[str], *, timeout_s: float = 30.0) -> LaunchEntry:
    """The registry entry of a launch process, once it has written it."""
    found: list[LaunchEntry] = []

    def entry() -> bool:
        found[:] = [e for e in live_launches() if e.pid == proc.pid]
        return bool(found) or proc.poll() is not None

    wait_for(entry, timeout_s=timeout_s, period_s=0.005)
    if not found:
        proc.kill()
        _, err = proc.communicate()
        raise AssertionError(f"launch never registered (exit {proc.returncode}): {err}")
    return found[0]


def gone(proc: psutil.Process) -> bool:
    """Whether a process has exited (a zombie waiting for its parent counts as gone)."""
    try:
        return proc.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


class WatchedLaunch:
    """One launch.py run of the kinematic body, and everything the robot published during it."""

    def __init__(self, *, out: Path, robot: str, extra: tuple[str, ...] = (), maze: Path = MAZE_1,
                 role: str = "tools", zid: str | None = None) -> None:
        self.out = out
        self.keys = Keys(robot=robot)
        self.logs: list[tuple[float, m.LogRecord]] = []
        """(wall-clock arrival, record)."""
        self.truths: list[tuple[float, m.Truth]] = []
        """(monotonic arrival, truth)."""
        self.wheels: list[tuple[float, bytes]] = []
        self.stops: list[tuple[float, m.Abort]] = []
        self.alive: list[tuple[float, str, bool]] = []
        self._lock = threading.Lock()
        self.hub = free_loopback_endpoint()
        """Where launch's hub listens."""
        self.proc = subprocess.Popen(
            [sys.executable, "launch.py", "--listen", self.hub, "--robot", robot, "--body", "kinematic",
             "--maze", str(maze), "--out", str(out), *extra],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.stdout = ""
        self.stderr = ""
        self.entry = registered(self.proc)
        security = launch_security(self.entry, role=role)
        self.security = dataclasses.replace(security, zid=zid) if security is not None and zid else security
        """The files the test's session joins with (None: the launch runs --insecure)."""
        self.session = open_session(Endpoints(mode="peer", connect=(self.hub,), security=self.security))
        keys = self.keys
        self._subs = [
            self.session.declare_subscriber(keys.logs, self._on_log),
            self.session.declare_subscriber(keys.topic("truth"), self._on_truth),
            self.session.declare_subscriber(keys.topic("wheels"), self._on_wheels),
            self.session.declare_subscriber(keys.topic("stop"), self._on_stop),
            self.session.liveliness().declare_subscriber(keys.alive_all, self._on_alive, history=True),
        ]

    # --- zenoh callbacks (Zenoh's threads) ----------------------------------------------

    def _on_log(self, sample: zenoh.Sample) -> None:
        try:
            rec = m.decode(sample.payload.to_bytes(), m.LogRecord)
        except m.SchemaError:
            return  # a hostile test's junk
        self.logs.append((time.time(), rec))  # type: ignore[arg-type]

    def _on_truth(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        try:
            batch = m.decode(sample.payload.to_bytes(), m.TruthBatch)
        except m.SchemaError:
            return
        self.truths.extend((now, truth) for truth in batch.truths)  # type: ignore[attr-defined]

    def _on_wheels(self, sample: zenoh.Sample) -> None:
        self.wheels.append((time.monotonic(), sample.payload.to_bytes()))

    def _on_stop(self, sample: zenoh.Sample) -> None:
        try:
            self.stops.append((time.monotonic(), m.decode(sample.payload.to_bytes(), m.Abort)))  # type: ignore[arg-type]
        except m.SchemaError:
            pass

    def _on_alive(self, sample: zenoh.Sample) -> None:
        actor = str(sample.key_expr).rsplit("/", 1)[-1]
        self.alive.append((time.monotonic(), actor, sample.kind == zenoh.SampleKind.PUT))

    # --- driving the run ----------------------------------------------------------------

    def actors(self) -> dict[str, psutil.Process]:
        return actor_processes(self.proc.pid)

    def wait_mid_run(self, *, seq: int = 400, timeout_s: float = 60.0) -> dict[str, psutil.Process]:
        """Wait until the body stepped ``seq`` frames (20 s of robot time by default) with every
        actor running; return the actor processes."""
        ok = wait_for(lambda: self.truths and self.truths[-1][1].seq >= seq and len(self.actors()) == 4,
                      timeout_s=timeout_s, period_s=0.005)
        assert ok, f"the run did not get to frame {seq}: {self.proc.poll()=} {self.stderr_so_far()}"
        return self.actors()

    def stderr_so_far(self) -> str:
        return "" if self.proc.poll() is None else (self.proc.stderr.read() if self.proc.stderr else "")  # type: ignore[union-attr]

    def finish(self, *, timeout_s: float = 60.0) -> int:
        """Wait for launch to exit; its status (stdout/stderr are kept)."""
        try:
            self.stdout, self.stderr = self.proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.send_signal(signal.SIGINT)
            self.stdout, self.stderr = self.proc.communicate(timeout=10)
            raise AssertionError(f"launch did not end within {timeout_s:.0f} s: {self.stderr}") from None
        return self.proc.returncode

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()
        for sub in self._subs:
            sub.undeclare()
        self.session.close()

    # --- what happened ------------------------------------------------------------------

    def first_stop_after(self, t_mono: float) -> float | None:
        """Seconds from t_mono to the first stop request launch published after it."""
        later = [t for t, _ in self.stops if t >= t_mono]
        return later[0] - t_mono if later else None

    def pose_settled_after(self, t_mono: float) -> float:
        """Seconds from t_mono to the last change of the robot's ground-truth pose (0 if none)."""
        last_change = t_mono
        previous = None
        for t, truth in self.truths:
            pose = (truth.x_m, truth.y_m, truth.yaw_deg)
            if previous is not None and pose != previous and t > t_mono:
                last_change = t
            previous = pose
        return last_change - t_mono


@dataclass(frozen=True, kw_only=True)
class LogCheck:
    """How the log files compare with the records seen on the wire, per component."""

    seen: dict[str, int]
    on_disk: dict[str, int]
    missing: dict[str, list[str]]


def check_log_files(folder: Path, records: list[tuple[float, m.LogRecord]], *,
                    until: Callable[[str], float]) -> LogCheck:
    """Whether every record seen (arrived before until(component), wall clock) is in its
    component's file, in order; a file line is the logger's format_line of the record."""
    seen: dict[str, int] = {}
    on_disk: dict[str, int] = {}
    missing: dict[str, list[str]] = {}
    by_component: dict[str, list[m.LogRecord]] = {}
    for arrived, rec in records:
        if arrived < until(rec.component):
            by_component.setdefault(rec.component, []).append(rec)
    for component, recs in by_component.items():
        path = folder / f"{component}.log"
        text = path.read_text(encoding="utf-8") if path.exists() else ""
        pos = 0
        lost = []
        for rec in recs:
            line = format_line(rec) + "\n"
            found = text.find(line, pos)
            if found < 0:
                lost.append(line.strip())
            else:
                pos = found + len(line)
        seen[component] = len(recs)
        on_disk[component] = len(recs) - len(lost)
        if lost:
            missing[component] = lost
    return LogCheck(seen=seen, on_disk=on_disk, missing=missing)


# --- a test PKI --------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Pki:
    """A CA and a server certificate for localhost / 127.0.0.1, as PEM files."""

    ca: Path
    certificate: Path
    private_key: Path
    other_ca: Path
    """A second, unrelated CA (a peer trusting it must refuse the server)."""


def make_pki(folder: Path, *, addresses: tuple[str, ...] = ("127.0.0.1",)) -> Pki:
    """Write a test CA, a server certificate it signed (SAN localhost and addresses) and its key."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.timezone.utc)

    def name(common: str) -> x509.Name:
        return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common)])

    def builder(subject: str, issuer: str, key: ec.EllipticCurvePrivateKey) -> x509.CertificateBuilder:
        return (x509.CertificateBuilder().subject_name(name(subject)).issuer_name(name(issuer))
                .public_key(key.public_key()).serial_number(x509.random_serial_number())
                .not_valid_before(now - datetime.timedelta(minutes=5))
                .not_valid_after(now + datetime.timedelta(days=1)))

    def ca_cert(common: str) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (builder(common, common, key)
                .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
                .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                             content_commitment=False, key_encipherment=False,
                                             data_encipherment=False, key_agreement=False,
                                             encipher_only=False, decipher_only=False), critical=True)
                .sign(key, hashes.SHA256()))
        return cert, key

    ca, ca_key = ca_cert("MetalPhoenix test CA")
    other, _ = ca_cert("Somebody else's CA")
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (builder("localhost", "MetalPhoenix test CA", key)
            .add_extension(x509.SubjectAlternativeName(
                [x509.DNSName("localhost"), *(x509.IPAddress(ipaddress.ip_address(a)) for a in addresses)]),
                critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .sign(ca_key, hashes.SHA256()))
    folder.mkdir(parents=True, exist_ok=True)
    pki = Pki(ca=folder / "ca.pem", certificate=folder / "car.pem", private_key=folder / "car.key",
              other_ca=folder / "other_ca.pem")
    pem = serialization.Encoding.PEM
    pki.ca.write_bytes(ca.public_bytes(pem))
    pki.other_ca.write_bytes(other.public_bytes(pem))
    pki.certificate.write_bytes(cert.public_bytes(pem))
    pki.private_key.write_bytes(key.private_bytes(pem, serialization.PrivateFormat.PKCS8,
                                                  serialization.NoEncryption()))
    pki.private_key.chmod(0o600)
    return pki
