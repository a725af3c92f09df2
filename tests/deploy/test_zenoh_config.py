"""deploy/zenoh/*.json5, loaded by zenoh itself (its parser rejects unknown keys), and the security
variants exercised for real on loopback: user/password + access control with the deployment's roles,
and mutual TLS with certificates from make-dev-certs.sh."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from protocol.keys import KeySpace
from tests.support.waiting import wait_until

REPO = Path(__file__).resolve().parents[2]
ZENOH_DIR = REPO / "deploy" / "zenoh"
CONFIGS = sorted(ZENOH_DIR.glob("*.json5"))
KEYS = KeySpace()


def load(path: Path) -> tuple[zenoh.Config, dict[str, Any]]:
    config = zenoh.Config.from_file(str(path))
    return config, json.loads(str(config))


def all_keys(node: Any) -> set[str]:
    if isinstance(node, dict):
        return set(node) | {k for v in node.values() for k in all_keys(v)}
    if isinstance(node, list):
        return {k for v in node for k in all_keys(v)}
    return set()


def test_the_expected_files_exist() -> None:
    names = {p.name for p in CONFIGS}
    assert {
        "router.json5",
        "router-tls.json5",
        "router-rest.json5",
        "client-tls.json5",
        "client-usrpwd.json5",
    } <= names
    assert (ZENOH_DIR / "make_acl.py").is_file()  # writes generated/router-acl.json5 and users


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_zenoh_parses_every_config(path: Path) -> None:
    _, doc = load(path)
    assert doc["scouting"]["multicast"]["enabled"] is False, "multicast scouting must stay off"
    mode = doc["mode"]
    if path.name.startswith("router"):
        assert mode == "router"
    else:
        assert mode == "client"
        assert doc["connect"]["endpoints"], "clients connect by endpoint"


def test_router_config() -> None:
    _, doc = load(ZENOH_DIR / "router.json5")
    assert doc["mode"] == "router"
    assert doc["listen"]["endpoints"] == ["tcp/[::]:7447"]
    assert doc["plugins"] == {}, "the REST plugin stays off in the main router"
    assert doc["access_control"]["enabled"] is False
    assert doc["transport"]["auth"]["usrpwd"]["dictionary_file"] is None


def test_commented_examples_use_real_key_names(deploy: Any) -> None:
    """Every `key:` in the commented blocks of router.json5 is a key zenoh 1.x knows."""
    known = all_keys(json.loads(str(zenoh.Config())))
    for path in [*CONFIGS, deploy.zenoh_dir_with_acl() / "generated" / "router-acl.json5"]:
        known |= all_keys(load(path)[1])
    commented = set()
    for line in (ZENOH_DIR / "router.json5").read_text().splitlines():
        stripped = line.strip()
        if stripped.startswith("//") and not stripped.startswith("///"):
            # `key: value` with a JSON5 value, not prose that happens to contain a colon.
            value = r"""(?:[\[{"\d-]|true\b|false\b|null\b)"""
            commented |= set(
                re.findall(rf"(?:^|[{{,\s])([a-z_]+):\s*{value}", stripped.lstrip("/ "))
            )
    assert {
        "tls",
        "listen_certificate",
        "enable_mtls",
        "usrpwd",
        "dictionary_file",
        "access_control",
    } <= commented
    assert sorted(commented - known) == []


def test_tls_configs() -> None:
    _, router = load(ZENOH_DIR / "router-tls.json5")
    assert all(e.startswith("tls/") for e in router["listen"]["endpoints"])
    tls = router["transport"]["link"]["tls"]
    assert tls["listen_certificate"] and tls["listen_private_key"] and tls["root_ca_certificate"]
    assert tls["enable_mtls"] is True
    _, client = load(ZENOH_DIR / "client-tls.json5")
    assert client["connect"]["endpoints"] == ["tls/router:7447"]
    ctls = client["transport"]["link"]["tls"]
    assert ctls["root_ca_certificate"] and ctls["enable_mtls"] is True
    assert ctls["connect_certificate"] and ctls["connect_private_key"]


def _ingress(rules: list[dict[str, Any]]) -> set[tuple[str, str]]:
    """(message, key expression) pairs these rules let into the router."""
    return {
        (m, e)
        for r in rules
        if "ingress" in r["flows"]
        for m in r["messages"]
        for e in r["key_exprs"]
    }


def test_generated_acl_gives_each_robot_only_its_own_keys(deploy: Any) -> None:
    generated = deploy.zenoh_dir_with_acl() / "generated"
    _, doc = load(generated / "router-acl.json5")
    acl = doc["access_control"]
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert doc["transport"]["auth"]["usrpwd"]["dictionary_file"]
    rules = {r["id"]: r for r in acl["rules"]}
    subjects = {s["id"]: s["usernames"] for s in acl["subjects"]}
    by_user = {
        user: [rules[r] for r in policy["rules"]]
        for policy in acl["policies"]
        for subject in policy["subjects"]
        for user in subjects[subject]
    }
    assert set(by_user) == {"server", "observer", "go1-0", "fleet"}
    p = KEYS.prefix
    own = {
        f"{p}/policy/infer/*",  # egress declare_queryable only: seeing that a server exists
        f"{p}/robot/*/state",  # egress declare_subscriber only: seeing that someone listens
        f"{p}/robot/*/telemetry",
        f"{p}/policy/infer/go1-0",
        f"{p}/policy/checkpoint",
        f"{p}/robot/go1-0/state",
        f"{p}/robot/go1-0/telemetry",
        f"{p}/robot/go1-0/goal",
        f"{p}/alive/robot/go1-0",
        f"{p}/alive/server/*",
    }
    assert {e for r in by_user["go1-0"] for e in r["key_exprs"]} == own
    robot_ingress = _ingress(by_user["go1-0"])
    wide = {e for r in by_user["go1-0"] for e in r["key_exprs"] if "*" in e}
    for rule in by_user["go1-0"]:  # wildcards only where the robot learns of declarations
        if set(rule["key_exprs"]) & wide - {f"{p}/alive/server/*"}:
            assert rule["flows"] == ["egress"], rule
            assert set(rule["messages"]) <= {"declare_queryable", "declare_subscriber"}, rule
    assert ("put", f"{p}/robot/go1-0/goal") not in robot_ingress  # only the server sets goals
    assert not any(m == "declare_queryable" for m, _ in robot_ingress)  # never a server
    assert ("liveliness_token", f"{p}/alive/server/*") not in robot_ingress
    server_ingress = _ingress(by_user["server"])
    assert ("put", f"{p}/robot/*/goal") in server_ingress
    assert ("declare_queryable", KEYS.infer_all()) in server_ingress
    credentials = (generated / "credentials.txt").read_text().split()
    assert {line.split(":")[0] for line in credentials} == set(by_user)
    assert all(len(line.split(":", 1)[1]) >= 24 for line in credentials)
    assert (generated / "credentials.txt").stat().st_mode & 0o077 == 0


def test_make_acl_keeps_passwords_and_refuses_bad_ids(deploy: Any, tmp_path: Path) -> None:
    make_acl = deploy.load_make_acl()
    first = make_acl.generate(tmp_path, ["go1-0"])
    again = make_acl.generate(tmp_path, ["go1-0", "go1-1"])
    assert again["go1-0"] == first["go1-0"] and again["server"] == first["server"]
    for bad in (["server"], ["go1/0"], ["*"], ["a", "a"], ["go1-0\n"]):
        with pytest.raises(ValueError):
            make_acl.generate(tmp_path / "bad", bad)
    assert make_acl.main(["--robots", "go1-0", "--out", str(tmp_path / "cli")]) == 0


# --- live checks on loopback ---------------------------------------------------------------------


def _client(endpoint: str, config_file: Path | None = None, **overrides: Any) -> zenoh.Session:
    config = zenoh.Config.from_file(str(config_file)) if config_file else zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    for key, value in overrides.items():
        config.insert_json5(key.replace("__", "/"), json.dumps(value))
    return zenoh.open(config)


@pytest.fixture
def acl_router(tmp_path: Path, zenoh_endpoint: str, deploy: Any) -> Iterator[tuple[str, Path]]:
    """A router from make_acl.py's output for robots go1-0 and go1-1; yields the endpoint and
    the directory of client files."""
    out = tmp_path / "generated"
    deploy.load_make_acl().generate(out, ["go1-0", "go1-1"], connect=zenoh_endpoint)
    config = zenoh.Config.from_file(str(out / "router-acl.json5"))
    config.insert_json5("listen/endpoints", json.dumps([zenoh_endpoint]))
    session = zenoh.open(config)
    try:
        yield zenoh_endpoint, out
    finally:
        session.close()


def test_acl_lets_each_robot_speak_only_for_itself(acl_router: tuple[str, Path]) -> None:
    endpoint, out = acl_router
    with pytest.raises(zenoh.ZError):
        _client(endpoint, out / "client-go1-0.json5", transport__auth__usrpwd__password="wrong")
    server = _client(endpoint, out / "client-server.json5")
    robot = _client(endpoint, out / "client-go1-0.json5")
    other = _client(endpoint, out / "client-go1-1.json5")
    got: dict[str, list[bytes]] = {}
    lock = threading.Lock()

    def recorder(name: str) -> Any:
        def record(sample: Any) -> None:
            with lock:
                got.setdefault(name, []).append(sample.payload.to_bytes())

        return record

    try:
        declared = [
            server.declare_queryable(KEYS.infer_all(), lambda q: q.reply(q.key_expr, b"plan")),
            server.declare_subscriber(KEYS.telemetry_all(), recorder("telemetry")),
            other.declare_subscriber(KEYS.goal("go1-1"), recorder("goal-1")),
            robot.declare_subscriber(KEYS.goal("go1-0"), recorder("goal-0")),
            robot.liveliness().declare_token(KEYS.robot_alive("go1-0")),
            # go1-0 posing as go1-1 and as a server: the router must drop all of it.
            robot.liveliness().declare_token(KEYS.robot_alive("go1-1")),
            robot.liveliness().declare_token(KEYS.server_alive("fake")),
            robot.declare_queryable(KEYS.infer_all(), lambda q: q.reply(q.key_expr, b"forged")),
        ]

        def ask(session: Any, robot_id: str) -> list[bytes]:
            replies = session.get(KEYS.infer(robot_id), timeout=1.0)
            return [r.ok.payload.to_bytes() for r in replies if r.ok]

        # go1-0's own queryable may answer go1-0's queries inside its session (zenoh delivers
        # session-local queries without the router), so the router's part is seen from go1-1:
        # it hears the server and never go1-0's forged queryable.
        replies: list[bytes] = []
        assert wait_until(lambda: b"plan" in (replies.extend(ask(robot, "go1-0")) or replies)), (
            "robot got no inference reply"
        )
        other_replies: list[bytes] = []
        assert wait_until(lambda: bool(other_replies.extend(ask(other, "go1-1")) or other_replies))
        for _ in range(3):
            other_replies.extend(ask(other, "go1-1"))
        assert set(other_replies) == {b"plan"}
        assert b"plan" not in ask(robot, "go1-1")  # another robot's key: the router drops it
        server.put(KEYS.goal("go1-0"), b"from-server")
        robot.put(KEYS.goal("go1-1"), b"from-robot")  # robots may not set goals
        robot.put(KEYS.telemetry("go1-1"), b"forged")  # speaking for another robot
        robot.put(KEYS.telemetry("go1-0"), b"telemetry")
        assert wait_until(lambda: got.get("goal-0") and got.get("telemetry"))
        time.sleep(0.3)
        assert got["goal-0"] == [b"from-server"]
        assert "goal-1" not in got
        assert got["telemetry"] == [b"telemetry"]

        def alive(key: str) -> list[str]:
            return [str(r.ok.key_expr) for r in server.liveliness().get(key, timeout=2.0) if r.ok]

        assert alive(KEYS.robots_alive()) == [KEYS.robot_alive("go1-0")]
        assert alive(KEYS.servers_alive()) == []
        del declared
    finally:
        for session in (other, robot, server):
            session.close()


@pytest.fixture(scope="module")
def dev_certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed: cannot make test certificates")
    out = tmp_path_factory.mktemp("certs")
    subprocess.run(
        ["bash", str(ZENOH_DIR / "make-dev-certs.sh"), str(out)],
        check=True,
        capture_output=True,
        timeout=60,
    )
    return out


def test_mutual_tls_with_the_example_configs(dev_certs: Path, zenoh_endpoint: str) -> None:
    port = zenoh_endpoint.rsplit(":", 1)[1]
    router_config = zenoh.Config.from_file(str(ZENOH_DIR / "router-tls.json5"))
    router_config.insert_json5("listen/endpoints", json.dumps([f"tls/127.0.0.1:{port}"]))
    for key, name in (
        ("listen_certificate", "router.pem"),
        ("listen_private_key", "router-key.pem"),
        ("root_ca_certificate", "ca.pem"),
    ):
        router_config.insert_json5(f"transport/link/tls/{key}", json.dumps(str(dev_certs / name)))
    router = zenoh.open(router_config)
    client_tls = {
        "transport__link__tls__root_ca_certificate": str(dev_certs / "ca.pem"),
        "transport__link__tls__connect_certificate": str(dev_certs / "client.pem"),
        "transport__link__tls__connect_private_key": str(dev_certs / "client-key.pem"),
    }
    sessions = []
    try:
        # `localhost` is one of the names in the router certificate, like `router` in compose.
        endpoint = f"tls/localhost:{port}"
        sessions += [
            _client(endpoint, ZENOH_DIR / "client-tls.json5", **client_tls) for _ in range(2)
        ]
        got: list[bytes] = []
        sub = sessions[1].declare_subscriber(
            KEYS.telemetry("go1-0"), lambda s: got.append(s.payload.to_bytes())
        )
        assert wait_until(lambda: sessions[0].put(KEYS.telemetry("go1-0"), b"t") or bool(got))
        del sub
        # Without a client certificate (mTLS), and over plain TCP, the router refuses.
        with pytest.raises(zenoh.ZError):
            _client(
                endpoint,
                ZENOH_DIR / "client-tls.json5",
                **{
                    **client_tls,
                    "transport__link__tls__enable_mtls": False,
                    "transport__link__tls__connect_certificate": None,
                    "transport__link__tls__connect_private_key": None,
                },
            )
        with pytest.raises(zenoh.ZError):
            _client(f"tcp/127.0.0.1:{port}")
    finally:
        for session in sessions:
            session.close()
        router.close()
