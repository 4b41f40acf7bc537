"""Bad security files and options through the real console tools: one line, exit status 2.

``mp-echo``, ``mp-hz`` and ``mp-actors`` run as the installed scripts, as a user types them. A
missing or malformed TLS certificate, key or CA, a key that is not the certificate's, a bad
credentials or users file, a tls/ endpoint without its files, a bad endpoint or key expression:
each is one line on stderr naming the tool, the file (or option) and what is wrong, and no
traceback. Good files are not refused. ``launch.py``, ``mp-record``, ``mp-replay`` and an actor
run alone get the same check from the shared command line (bridge.cli): a bad TLS file stops them
at once, before any results folder or recording is written.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from bridge.recording import McapRecorder
from bridge.security import Security, check_tls_files
from bridge.session import Endpoints, free_loopback_endpoint, open_session
from tests.conftest import ROOT
from tests.reliability.helpers import make_pki

TOOLS = ("mp-echo", "mp-hz", "mp-actors")
BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A test PKI, a second one (its key matches no certificate of the first), and bad files."""
    folder = tmp_path_factory.mktemp("files")
    pki, other = make_pki(folder / "pki"), make_pki(folder / "other")
    cert_pem = pki.certificate.read_text()
    bad = {
        "garbage.pem": "this is not a certificate\n",
        "empty.pem": "",
        "truncated.pem": cert_pem[:len(cert_pem) // 2],
        "not_base64.pem": "-----BEGIN CERTIFICATE-----\n!!! not base64 !!!\n-----END CERTIFICATE-----\n",
        "not_der.pem": "-----BEGIN CERTIFICATE-----\naGVsbG8gd29ybGQ=\n-----END CERTIFICATE-----\n",
        "not_x509.pem": "-----BEGIN CERTIFICATE-----\nMAMCAQA=\n-----END CERTIFICATE-----\n",
        "not_a_key.key": "-----BEGIN PRIVATE KEY-----\nMAMCAQA=\n-----END PRIVATE KEY-----\n",
        "encrypted.key": "-----BEGIN ENCRYPTED PRIVATE KEY-----\nMAMCAQA=\n-----END ENCRYPTED PRIVATE KEY-----\n",
        "cred": "robot:secret\n",
        "cred_two_lines": "robot:secret\nother:secret\n",
        "cred_spaces": "robot: secret\n",
        "users": "robot:secret\nlaptop:pass\n",
        "users_empty": "",
        "users_comment": "# users\nrobot:secret\n",
        "users_other": "laptop:pass\n",
    }
    paths = {"ca": pki.ca, "cert": pki.certificate, "key": pki.private_key, "other_key": other.private_key}
    for name, text in bad.items():
        paths[name] = folder / name
        paths[name].write_text(text)
    paths["binary"] = folder / "binary"
    paths["binary"].write_bytes(b"\xff\xfe\x00\x01")
    paths["legacy_encrypted.key"] = folder / "legacy_encrypted.key"
    paths["legacy_encrypted.key"].write_bytes(_legacy_encrypted(pki.private_key))
    return paths


def _legacy_encrypted(key_file: Path) -> bytes:
    """key_file re-encoded as OpenSSL's old encrypted PEM (a Proc-Type: 4,ENCRYPTED header)."""
    from cryptography.hazmat.primitives import serialization as s

    key = s.load_pem_private_key(key_file.read_bytes(), password=None)
    return key.private_bytes(s.Encoding.PEM, s.PrivateFormat.TraditionalOpenSSL, s.BestAvailableEncryption(b"pw"))


def _tool(tool: str, *args: str) -> subprocess.CompletedProcess[str]:
    extra = ["--duration", "5"] if tool != "mp-actors" else ["--wait", "0.2"]
    return subprocess.run([str(BIN / tool), *extra, *args], capture_output=True, text=True, timeout=30)


def _one_line(tool: str, done: subprocess.CompletedProcess[str]) -> str:
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"{tool}: "), lines[0]
    assert ".rs:" not in lines[0], lines[0]  # no Rust source locations
    return lines[0]


Case = Callable[[dict[str, Path]], tuple[list[str], list[str]]]
"""files -> (the tool's options, what its error line must contain)."""

CASES: dict[str, Case] = {
    "missing CA": lambda f: (["--tls-ca", str(f["ca"]) + ".gone"], [str(f["ca"]) + ".gone", "no such file"]),
    "garbage CA": lambda f: (["--tls-ca", str(f["garbage.pem"])], [str(f["garbage.pem"]), "not a PEM certificate"]),
    "empty CA": lambda f: (["--tls-ca", str(f["empty.pem"])], [str(f["empty.pem"]), "not a PEM certificate"]),
    "truncated CA": lambda f: (["--tls-ca", str(f["truncated.pem"])], [str(f["truncated.pem"]), "truncated"]),
    "a key as CA": lambda f: (["--tls-ca", str(f["key"])], [str(f["key"]), "not a PEM certificate"]),
    "CA not base64": lambda f: (["--tls-ca", str(f["not_base64.pem"])], [str(f["not_base64.pem"]), "base64"]),
    "CA not DER": lambda f: (["--tls-ca", str(f["not_der.pem"])], [str(f["not_der.pem"]), "DER"]),
    "CA of DER that is no certificate": lambda f: (
        ["--tls-ca", str(f["not_x509.pem"])], ["--tls-ca", str(f["not_x509.pem"]), "not a valid X.509 certificate"]),
    "a folder as CA": lambda f: (["--tls-ca", str(f["ca"].parent)], [str(f["ca"].parent), "no such file"]),
    "garbage certificate": lambda f: (
        ["--tls-cert", str(f["garbage.pem"]), "--tls-key", str(f["key"])], ["--tls-cert", str(f["garbage.pem"])]),
    "missing key": lambda f: (
        ["--tls-cert", str(f["cert"]), "--tls-key", str(f["key"]) + ".gone"], [str(f["key"]) + ".gone", "no such file"]),
    "a certificate as key": lambda f: (
        ["--tls-cert", str(f["cert"]), "--tls-key", str(f["cert"])], ["--tls-key", str(f["cert"]), "not a PEM private key"]),
    "encrypted key": lambda f: (
        ["--tls-cert", str(f["cert"]), "--tls-key", str(f["encrypted.key"])], [str(f["encrypted.key"]), "encrypted"]),
    "legacy encrypted key": lambda f: (
        ["--tls-cert", str(f["cert"]), "--tls-key", str(f["legacy_encrypted.key"])],
        ["--tls-key", str(f["legacy_encrypted.key"]), "encrypted"]),
    "key of DER that is no key": lambda f: (
        ["--tls-cert", str(f["cert"]), "--tls-key", str(f["not_a_key.key"])],
        ["--tls-key", str(f["not_a_key.key"]), "not a valid private key"]),
    "key of another certificate, not listening on tls/": lambda f: (
        ["--tls-cert", str(f["cert"]), "--tls-key", str(f["other_key"])],
        ["--tls-key", str(f["other_key"]), "not the private key of", str(f["cert"])]),
    "key of another certificate": lambda f: (
        ["--tls-cert", str(f["cert"]), "--tls-key", str(f["other_key"]), "--listen", "tls/127.0.0.1:0"],
        [str(f["other_key"]), "not the private key of", str(f["cert"])]),
    "certificate without key": lambda f: (["--tls-cert", str(f["cert"])], ["--tls-key"]),
    "tls listen without certificate": lambda f: (["--listen", "tls/127.0.0.1:0"], ["--tls-cert", "--tls-key"]),
    "tls connect without CA": lambda f: (["--connect", "tls/127.0.0.1:7447"], ["--tls-ca"]),
    "missing credentials": lambda f: (
        ["--credentials", str(f["cred"]) + ".gone", "--users", str(f["users"])], [str(f["cred"]) + ".gone", "no such file"]),
    "credentials of two lines": lambda f: (
        ["--credentials", str(f["cred_two_lines"]), "--users", str(f["users"])], [str(f["cred_two_lines"]), "2 lines"]),
    "credentials with a space": lambda f: (
        ["--credentials", str(f["cred_spaces"]), "--users", str(f["users"])], [f"{f['cred_spaces']}:1", "user:password"]),
    "binary credentials": lambda f: (
        ["--credentials", str(f["binary"]), "--users", str(f["users"])], [str(f["binary"]), "cannot read"]),
    "credentials without users": lambda f: (["--credentials", str(f["cred"])], ["--users"]),
    "empty users file": lambda f: (
        ["--credentials", str(f["cred"]), "--users", str(f["users_empty"])], [str(f["users_empty"]), "no user:password"]),
    "users file with a comment": lambda f: (
        ["--credentials", str(f["cred"]), "--users", str(f["users_comment"])], [f"{f['users_comment']}:1", "comment"]),
    "users file without our user": lambda f: (
        ["--credentials", str(f["cred"]), "--users", str(f["users_other"])], [str(f["users_other"]), "'robot'"]),
    "endpoint without protocol": lambda f: (["--connect", "127.0.0.1:7447"], ["'127.0.0.1:7447'", "tcp/HOST:PORT"]),
}


@pytest.mark.parametrize("tool", TOOLS)
@pytest.mark.parametrize("case", list(CASES))
def test_a_bad_security_file_or_option_is_one_line_naming_it(files: dict[str, Path], tool: str, case: str) -> None:
    args, needles = CASES[case](files)
    line = _one_line(tool, _tool(tool, *args))
    for needle in needles:
        assert needle in line, (needle, line)


@pytest.mark.parametrize("tool", ("mp-echo", "mp-hz"))
def test_a_bad_key_expression_is_one_line_naming_it(tool: str) -> None:
    line = _one_line(tool, _tool(tool, "mp//robot1", "--listen", free_loopback_endpoint(), "--connect",
                                 free_loopback_endpoint()))
    assert "'mp//robot1'" in line and "empty chunks" in line, line


def test_a_bad_robot_name_is_one_line_naming_it() -> None:
    line = _one_line("mp-actors", _tool("mp-actors", "--robot", "robot/1"))
    assert "robot 'robot/1'" in line, line


def test_good_tls_files_pass_the_check_and_the_tool_runs(files: dict[str, Path]) -> None:
    check_tls_files(Security(tls_ca=files["ca"], tls_certificate=files["cert"], tls_private_key=files["key"],
                             credentials=files["cred"], users=files["users"]))
    hub_endpoint = free_loopback_endpoint().replace("tcp/", "tls/")
    hub = open_session(Endpoints(mode="router", listen=(hub_endpoint,), security=Security(
        tls_ca=files["ca"], tls_certificate=files["cert"], tls_private_key=files["key"], credentials=files["cred"],
        users=files["users"])))
    try:
        done = subprocess.run(
            [str(BIN / "mp-hz"), "--duration", "1", "--listen", "tls/127.0.0.1:0", "--connect", hub_endpoint,
             "--tls-ca", str(files["ca"]), "--tls-cert", str(files["cert"]), "--tls-key", str(files["key"]),
             "--credentials", str(files["cred"]), "--users", str(files["users"])],
            capture_output=True, text=True, timeout=30)
    finally:
        hub.close()
    assert done.returncode == 0 and not done.stderr.strip(), done.stderr  # it joined the tls/ hub


def test_a_ca_file_with_several_certificates_is_accepted(files: dict[str, Path], tmp_path: Path) -> None:
    bundle = tmp_path / "bundle.pem"
    bundle.write_text(files["ca"].read_text() + files["cert"].read_text())
    check_tls_files(Security(tls_ca=bundle))



# --- launch.py, mp-record, mp-replay and an actor: the same check from bridge.cli ---------------

ENTRY_TIMEOUT_S = 10.0
"""A hang guard only: a bad file must stop the program at once, not after Zenoh's retries."""

TLS_CASES: dict[str, Case] = {
    "garbage CA": lambda f: (
        ["--tls-ca", str(f["garbage.pem"])], ["--tls-ca", str(f["garbage.pem"]), "not a PEM certificate"]),
    "missing key": lambda f: (
        ["--tls-cert", str(f["cert"]), "--tls-key", str(f["key"]) + ".gone"],
        ["--tls-key", str(f["key"]) + ".gone", "no such file"]),
    "key of another certificate": lambda f: (
        ["--tls-cert", str(f["cert"]), "--tls-key", str(f["other_key"])],
        ["--tls-key", str(f["other_key"]), "not the private key of --tls-cert", str(f["cert"])]),
}


def _recording(path: Path) -> Path:
    """A valid one-message MCAP recording (mp-replay reads its file before it joins)."""
    with open(path, "wb") as stream:
        recorder = McapRecorder(stream=stream)
        recorder.add(key="mp/robot1/test", encoding="application/json", payload=b"{}", log_time_ns=1)
        recorder.finish()
    return path


def _entry_point(name: str, tmp_path: Path) -> tuple[list[str], str, Path | None]:
    """(command line, the prefix of its error line, a file or folder it must not have written)."""
    if name == "launch.py":
        out = tmp_path / "run"
        return [sys.executable, str(ROOT / "launch.py"), "--body", "kinematic", "--out", str(out)], "launch: ", out
    if name == "mp-record":
        out = tmp_path / "rec.mcap"
        return [str(BIN / "mp-record"), "--duration", "5", "--out", str(out)], "mp-record: ", out
    if name == "mp-replay":
        return [str(BIN / "mp-replay"), str(_recording(tmp_path / "in.mcap"))], "mp-replay: ", None
    return [sys.executable, "-m", "actors.controller"], "python -m actors.controller: ", None


@pytest.mark.parametrize("entry", ("launch.py", "mp-record", "mp-replay", "controller actor"))
@pytest.mark.parametrize("case", list(TLS_CASES))
def test_a_bad_tls_file_stops_every_entry_point_in_one_line(
        files: dict[str, Path], tmp_path: Path, entry: str, case: str) -> None:
    argv, prefix, product = _entry_point(entry, tmp_path)
    args, needles = TLS_CASES[case](files)
    done = subprocess.run([*argv, *args], capture_output=True, text=True, timeout=ENTRY_TIMEOUT_S, cwd=tmp_path)
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(prefix) and ".rs:" not in lines[0], lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert not done.stdout.strip(), done.stdout
    assert product is None or not product.exists(), f"{product} written despite the bad file"
