"""Network exposure: loopback only by default; TLS and user/password for a car on Wi-Fi.

A launched run opens no socket beyond 127.0.0.1 (TCP or UDP, listening or connected). With the
sessions of bridge.security a peer holding the CA certificate and a user/password of the car's
users file reads the car's frames and steers its wheels; a peer without them (no credentials, a
wrong password, an unknown user, another CA, plain TCP) can do neither. The same holds for a real
body actor process listening on tls/.
"""

from __future__ import annotations

import ipaddress
import json
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest
import zenoh

from bridge import messages as m
from bridge.keys import Keys
from bridge.security import Security, exposure_warning, is_loopback
from bridge.session import Endpoints, free_loopback_endpoint, open_session, zenoh_config
from tests.conftest import MAZE_1, ROOT, wait_for
from tests.reliability.helpers import Pki, WatchedLaunch, make_pki


def _sockets(proc: psutil.Process) -> list:  # type: ignore[type-arg]
    return proc.net_connections(kind="inet") if hasattr(proc, "net_connections") else proc.connections(kind="inet")


def _loopback(address: tuple) -> bool:  # type: ignore[type-arg]
    return not address or ipaddress.ip_address(address[0]).is_loopback


def test_a_launched_run_opens_no_socket_beyond_loopback(tmp_path: Path) -> None:
    run = WatchedLaunch(out=tmp_path / "out", robot=f"net{time.monotonic_ns() % 10**9}")
    try:
        actors = run.wait_mid_run(seq=50)
        processes = {"launch": psutil.Process(run.proc.pid), **actors}
        found = {name: _sockets(proc) for name, proc in processes.items()}
        assert run.finish() == 0, run.stderr
    finally:
        run.close()
    for name, sockets in found.items():
        assert sockets, f"{name} has no socket at all: the check saw nothing"
        listening = [s for s in sockets if s.type == socket.SOCK_STREAM and s.status == psutil.CONN_LISTEN]
        assert listening, f"{name} listens nowhere (every session listens on loopback)"
        exposed = [s for s in sockets if not (_loopback(s.laddr) and _loopback(s.raddr))]
        assert not exposed, f"{name}: sockets beyond loopback {exposed}"
        assert not [s for s in sockets if s.type == socket.SOCK_DGRAM], f"{name} has a UDP socket"


# --- TLS + user/password ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Pki:
    return make_pki(tmp_path_factory.mktemp("pki"))


@pytest.fixture(scope="module")
def secrets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The users file the car admits (and the laptop too), and each peer's credentials file."""
    folder = tmp_path_factory.mktemp("secrets")
    files = {
        "users": "car:car-secret\nlaptop:laptop-secret\n",
        "car": "car:car-secret\n",
        "laptop": "laptop:laptop-secret\n",
        "wrong": "laptop:guessed\n",
        "mallory": "mallory:mallory-secret\n",
        "mallory_users": "mallory:mallory-secret\ncar:car-secret\n",
    }
    paths = {}
    for name, text in files.items():
        paths[name] = folder / f"{name}.txt"
        paths[name].write_text(text)
        paths[name].chmod(0o600)
    return paths


def _peer_securities(pki: Pki, secrets: dict[str, Path]) -> dict[str, Security | None]:
    return {
        "authenticated": Security(tls_ca=pki.ca, credentials=secrets["laptop"], users=secrets["users"]),
        "no credentials": Security(tls_ca=pki.ca),
        "wrong password": Security(tls_ca=pki.ca, credentials=secrets["wrong"], users=secrets["users"]),
        "unknown user": Security(tls_ca=pki.ca, credentials=secrets["mallory"], users=secrets["mallory_users"]),
        "another CA": Security(tls_ca=pki.other_ca, credentials=secrets["laptop"], users=secrets["users"]),
        "plain TCP": None,
    }


@pytest.fixture
def car(pki: Pki, secrets: dict[str, Path]) -> Iterator[tuple[zenoh.Session, str]]:
    """A session standing for the car: listens on tls/ beyond nothing but loopback, admits the users file."""
    port = free_loopback_endpoint().rsplit(":", 1)[1]
    security = Security(tls_certificate=pki.certificate, tls_private_key=pki.private_key,
                        credentials=secrets["car"], users=secrets["users"])
    session = open_session(Endpoints(listen=(f"tls/127.0.0.1:{port}",), security=security))
    yield session, port
    session.close()


def _trial(car: zenoh.Session, keys: Keys, endpoint: str, security: Security | None) -> tuple[int, int]:
    """(frames the peer read, wheel commands of the peer the car received) over 2 s."""
    frames: list[bytes] = []
    wheels: list[bytes] = []
    car_sub = car.declare_subscriber(keys.topic("wheels"), lambda s: wheels.append(s.payload.to_bytes()))
    peer = open_session(Endpoints(listen=(), connect=(endpoint,), security=security))
    peer_sub = peer.declare_subscriber(keys.topic("frame"), lambda s: frames.append(s.payload.to_bytes()))
    deadline = time.monotonic() + 2.0
    seq = 0
    while time.monotonic() < deadline:
        car.put(keys.topic("frame"), m.encode(m.Frame(seq=seq, t_s=seq * 0.05, front_m=0.3, left_m=None,
                                                        right_m=None, yaw_deg=90.0)))
        peer.put(keys.topic("wheels"), m.encode(m.WheelCommand(seq=seq, left_rad_s=8.0, right_rad_s=8.0)))
        seq += 1
        time.sleep(0.05)
    peer_sub.undeclare()
    peer.close()
    car_sub.undeclare()
    return len(frames), len(wheels)


@pytest.mark.parametrize("who", ["authenticated", "no credentials", "wrong password", "unknown user",
                                 "another CA", "plain TCP"])
def test_only_an_authenticated_tls_peer_reads_frames_and_steers(car, pki: Pki, secrets: dict[str, Path], who: str) -> None:
    session, port = car
    keys = Keys(robot=f"car{port}")
    scheme = "tcp" if who == "plain TCP" else "tls"
    frames, wheels = _trial(session, keys, f"{scheme}/localhost:{port}", _peer_securities(pki, secrets)[who])
    if who == "authenticated":
        assert frames > 10 and wheels > 10, (frames, wheels)
    else:
        assert (frames, wheels) == (0, 0), f"{who}: read {frames} frames, sent {wheels} wheel commands"


def test_a_body_actor_on_tls_is_steered_only_by_an_authenticated_peer(spawn, keys: Keys, pki: Pki,
                                                                    secrets: dict[str, Path]) -> None:
    """The real body process (kinematic, lockstep) listening on tls/: it steps only on the
    answers of the authenticated peer; the unauthenticated one never sees a frame."""
    port = free_loopback_endpoint().rsplit(":", 1)[1]
    body = spawn("actors.body", "--kind", "kinematic", "--maze", str(MAZE_1), "--listen", f"tls/127.0.0.1:{port}",
                 "--connect", free_loopback_endpoint(), "--tls-cert", str(pki.certificate),
                 "--tls-key", str(pki.private_key), "--credentials", str(secrets["car"]),
                 "--users", str(secrets["users"]), connect=False)
    bad = open_session(Endpoints(listen=(), connect=(f"tls/localhost:{port}",),
                                 security=Security(tls_ca=pki.ca, credentials=secrets["wrong"], users=secrets["users"])))
    good = open_session(Endpoints(listen=(), connect=(f"tls/localhost:{port}",),
                                  security=Security(tls_ca=pki.ca, credentials=secrets["laptop"], users=secrets["users"])))
    try:
        _steer_only_if_authenticated(body, keys, good=good, bad=bad)
    finally:
        good.close()
        bad.close()


def _steer_only_if_authenticated(body, keys: Keys, *, good: zenoh.Session, bad: zenoh.Session) -> None:  # type: ignore[no-untyped-def]
    seen_bad: list[m.Frame] = []
    seen_good: list[m.Frame] = []
    bad.declare_subscriber(keys.topic("frame"), lambda s: seen_bad.append(m.decode(s.payload.to_bytes(), m.Frame)))
    good.declare_subscriber(keys.topic("frame"), lambda s: seen_good.append(m.decode(s.payload.to_bytes(), m.Frame)))

    def answer(session: zenoh.Session, seq: int) -> None:
        session.put(keys.topic("wheels"), m.encode(m.WheelCommand(seq=seq, left_rad_s=8.0, right_rad_s=8.0)))

    for seq in range(40):  # blind answers of the unauthenticated peer: a body it reached would step
        answer(bad, seq)
    assert wait_for(lambda: seen_good, timeout_s=20), f"no frame from the body: {body.poll()=}"
    first = seen_good[-1].seq
    for _ in range(40):
        answer(bad, seen_good[-1].seq)
        time.sleep(0.01)
    assert seen_good[-1].seq == first, "the body stepped on the answers of an unauthenticated peer"
    for _ in range(20):
        answer(good, seen_good[-1].seq)
        time.sleep(0.02)
    assert wait_for(lambda: seen_good[-1].seq >= first + 5, timeout_s=5), "the authenticated peer cannot steer"
    assert not seen_bad and body.poll() is None


def test_a_launched_run_with_credentials_admits_no_unauthenticated_peer(tmp_path: Path, secrets: dict[str, Path]) -> None:
    """launch with --credentials/--users: the hub and every actor authenticate each other (the run
    is solved), and a peer on this machine without credentials reads nothing from the hub."""
    hub = free_loopback_endpoint()
    robot = f"sec{time.monotonic_ns() % 10**9}"
    proc = subprocess.Popen([sys.executable, "launch.py", "--listen", hub, "--robot", robot, "--body", "kinematic",
                             "--maze", str(MAZE_1), "--out", str(tmp_path), "--credentials", str(secrets["laptop"]),
                             "--users", str(secrets["users"])],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    intruder = open_session(Endpoints(listen=(), connect=(hub,)))
    member = open_session(Endpoints(connect=(hub,), security=Security(credentials=secrets["laptop"],
                                                                      users=secrets["users"])))
    seen: list[bytes] = []
    seen_by_member: list[bytes] = []
    try:
        intruder.declare_subscriber(f"mp/{robot}/**", lambda s: seen.append(s.payload.to_bytes()))
        member.declare_subscriber(f"mp/{robot}/**", lambda s: seen_by_member.append(s.payload.to_bytes()))
        out, err = proc.communicate(timeout=120)
    finally:
        intruder.close()
        member.close()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "SOLVED" in out and seen_by_member and not seen


# --- the configuration itself ----------------------------------------------------------------


def test_the_zenoh_config_carries_tls_and_user_password(pki: Pki, secrets: dict[str, Path]) -> None:
    security = Security(tls_ca=pki.ca, tls_certificate=pki.certificate, tls_private_key=pki.private_key,
                        credentials=secrets["laptop"], users=secrets["users"])
    cfg = zenoh_config(Endpoints(listen=("tls/0.0.0.0:7447",), security=security))
    tls = json.loads(cfg.get_json("transport/link/tls"))
    auth = json.loads(cfg.get_json("transport/auth/usrpwd"))
    assert tls["root_ca_certificate"] == str(pki.ca) and tls["listen_certificate"] == str(pki.certificate)
    assert tls["listen_private_key"] == str(pki.private_key)
    assert auth == {"user": "laptop", "password": "laptop-secret", "dictionary_file": str(secrets["users"])}
    assert exposure_warning(("tls/0.0.0.0:7447",), security) is None
    assert "without TLS and a users file" in exposure_warning(("tcp/0.0.0.0:7447",), security)
    assert "without TLS" in exposure_warning(("tls/0.0.0.0:7447",), Security(tls_certificate=pki.certificate,
                                                                           tls_private_key=pki.private_key))
    assert exposure_warning(("tcp/127.0.0.1:0", "tcp/[::1]:7447", "tls/localhost:1"), None) is None


@pytest.mark.parametrize(("endpoint", "loopback"), [
    ("tcp/127.0.0.1:7447", True), ("tcp/[::1]:7447", True), ("tls/localhost:7447", True),
    ("tcp/127.3.2.1:1", True), ("tcp/0.0.0.0:7447", False), ("tls/192.168.1.20:7447", False),
    ("tcp/car.local:7447", False), ("udp/[::]:7447", False),
])
def test_loopback_endpoints_are_told_apart(endpoint: str, loopback: bool) -> None:
    assert is_loopback(endpoint) is loopback


def test_security_mistakes_are_one_line_errors(pki: Pki, secrets: dict[str, Path], tmp_path: Path) -> None:
    bad_line = tmp_path / "bad.txt"
    bad_line.write_text("laptop laptop-secret\n")
    cases = [
        (dict(tls_ca=tmp_path / "nope.pem"), "no such file"),
        (dict(tls_certificate=pki.certificate), "needs its private key"),
        (dict(credentials=secrets["laptop"]), "needs both --credentials"),
        (dict(credentials=bad_line, users=secrets["users"]), "expected user:password"),
        (dict(credentials=secrets["mallory"], users=secrets["users"]), "does not list 'mallory'"),
    ]
    for kwargs, needle in cases:
        with pytest.raises(ValueError) as err:
            Security(**kwargs)  # type: ignore[arg-type]
        assert needle in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ValueError, match="needs a certificate"):
        Endpoints(listen=("tls/127.0.0.1:0",))
    with pytest.raises(ValueError, match="needs the CA certificate"):
        Endpoints(connect=("tls/localhost:7447",), security=Security(credentials=secrets["laptop"], users=secrets["users"]))
