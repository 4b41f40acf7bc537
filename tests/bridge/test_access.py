"""Per-launch credentials and access control (bridge.access): the files, and rules from the keys."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import zenoh

from bridge.access import ACTOR_ROLES, PUTS, ROLES, make_secrets, read_access
from bridge.keys import TOPICS, Keys
from bridge.security import Security, read_credentials
from bridge.session import Endpoints, free_loopback_endpoint, open_session
from tests.conftest import wait_for


def test_a_launch_folder_holds_one_private_file_per_role_and_a_dictionary_of_them_all(tmp_path: Path) -> None:
    secrets = make_secrets(parent=tmp_path, keys=Keys())
    assert secrets.folder.stat().st_mode & 0o777 == 0o700
    assert {p.stat().st_mode & 0o777 for p in secrets.folder.iterdir()} == {0o600}
    users = dict(line.split(":", 1) for line in secrets.users.read_text().splitlines())
    assert sorted(users) == sorted(ROLES)
    for role in ROLES:
        assert read_credentials(secrets.credentials(role)) == (role, users[role])
    assert len(set(users.values())) == len(ROLES)
    secrets.remove()
    assert not secrets.folder.exists()


def test_every_topic_is_put_by_the_roles_the_keys_name_and_every_actor_owns_its_keys(tmp_path: Path) -> None:
    keys = Keys(robot="r")
    secrets = make_secrets(parent=tmp_path, keys=keys)
    access = read_access(secrets.access, user="body")
    assert access.zid is not None and read_access(secrets.access, user="tools").zid is None
    acl = access.access_control
    rules = {rule["id"]: rule for rule in acl["rules"]}
    policies = {policy["id"]: policy for policy in acl["policies"]}
    assert acl["default_permission"] == "deny"
    for role in ROLES:
        allowed = {key for rule_id in policies.get(role, {"rules": []})["rules"] for key in rules[rule_id]["key_exprs"]
                   if "put" in rules[rule_id]["messages"]}
        expected = {keys.topic(topic) for topic in PUTS.get(role, ())}
        if role in ACTOR_ROLES:
            expected |= {keys.log(role), keys.heartbeat(role)}
        if role == "launch":  # the hub forwards what every role may put, and puts its own
            expected |= {key for other in policies.values() if other["id"] not in ("everyone", "launch")
                         for rule_id in other["rules"] for key in rules[rule_id]["key_exprs"]
                         if "put" in rules[rule_id]["messages"]}
        assert allowed == expected, role
    assert all(topic in {t for puts in PUTS.values() for t in puts} for topic in TOPICS)


def test_a_bad_access_file_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "access.json"
    bad.write_text("{not json")
    secrets = make_secrets(parent=tmp_path, keys=Keys())
    with pytest.raises(ValueError, match=r"^access file .*access.json: not a MetalPhoenix access file"):
        Security(credentials=secrets.credentials("body"), users=secrets.users, access=bad)


def test_a_session_without_the_password_never_links_to_a_launch_session(tmp_path: Path) -> None:
    secrets = make_secrets(parent=tmp_path, keys=Keys())
    endpoint = free_loopback_endpoint()
    hub = open_session(Endpoints(mode="router", listen=(endpoint,), security=Security(
        credentials=secrets.credentials("launch"), users=secrets.users, access=secrets.access)))
    wrong = tmp_path / "wrong.txt"
    wrong.write_text("tools:not-the-password\n")
    try:
        member = open_session(Endpoints(connect=(endpoint,), security=Security(
            credentials=secrets.credentials("tools"), users=secrets.users)))
        assert wait_for(lambda: list(member.info.routers_zid()), timeout_s=10)
        for security in (None, Security(credentials=wrong, users=wrong)):
            stranger = open_session(Endpoints(connect=(endpoint,), security=security))
            got: list[zenoh.Sample] = []
            stranger.declare_subscriber("**", got.append)
            hub.put("mp/robot1/body/frame", b"{}")
            assert not wait_for(lambda: list(stranger.info.routers_zid()), timeout_s=2)
            assert got == []
            stranger.close()
        member.close()
    finally:
        hub.close()


def test_every_zenoh_id_drawn_is_one_zenoh_takes() -> None:
    from bridge.access import new_zid

    for _ in range(200):  # one in sixteen would start with a 0, which Zenoh refuses
        cfg = zenoh.Config()
        cfg.insert_json5("id", json.dumps(new_zid()))
