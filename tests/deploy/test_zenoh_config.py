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
        "router-acl.json5",
        "router-rest.json5",
        "client-tls.json5",
        "client-usrpwd.json5",
    } <= names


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


def test_commented_examples_use_real_key_names() -> None:
    """Every `key:` in the commented blocks of router.json5 is a key zenoh 1.x knows."""
    known = all_keys(json.loads(str(zenoh.Config())))
    for path in CONFIGS:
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


def test_acl_config_covers_every_channel() -> None:
    _, doc = load(ZENOH_DIR / "router-acl.json5")
    acl = doc["access_control"]
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert doc["transport"]["auth"]["usrpwd"]["dictionary_file"]
    rule_ids = {r["id"] for r in acl["rules"]}
    for policy in acl["policies"]:
        assert set(policy["rules"]) <= rule_ids
        assert set(policy["subjects"]) <= {s["id"] for s in acl["subjects"]}
    exprs = {e for r in acl["rules"] for e in r["key_exprs"]}
    for key in (
        KEYS.infer_all(),
        KEYS.state_all(),
        KEYS.telemetry_all(),
        f"{KEYS.prefix}/robot/*/goal",
        f"{KEYS.prefix}/alive/**",
    ):
        assert key in exprs, key


# --- live checks on loopback ---------------------------------------------------------------------


def _client(endpoint: str, config_file: Path | None = None, **overrides: Any) -> zenoh.Session:
    config = zenoh.Config.from_file(str(config_file)) if config_file else zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    for key, value in overrides.items():
        config.insert_json5(key.replace("__", "/"), json.dumps(value))
    return zenoh.open(config)


def _wait_for(predicate: Any, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


@pytest.fixture
def acl_router(tmp_path: Path, zenoh_endpoint: str) -> Iterator[str]:
    credentials = tmp_path / "credentials.txt"
    credentials.write_text("server:server-test-pw\nrobot:robot-test-pw\n")
    config = zenoh.Config.from_file(str(ZENOH_DIR / "router-acl.json5"))
    config.insert_json5("listen/endpoints", json.dumps([zenoh_endpoint]))
    config.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(credentials)))
    session = zenoh.open(config)
    try:
        yield zenoh_endpoint
    finally:
        session.close()


def test_acl_lets_the_protocol_through_and_nothing_else(acl_router: str) -> None:
    template = ZENOH_DIR / "client-usrpwd.json5"
    with pytest.raises(zenoh.ZError):
        _client(
            acl_router,
            template,
            transport__auth__usrpwd__user="robot",
            transport__auth__usrpwd__password="wrong",
        )
    server = _client(
        acl_router,
        template,
        transport__auth__usrpwd__user="server",
        transport__auth__usrpwd__password="server-test-pw",
    )
    robot = _client(
        acl_router,
        template,
        transport__auth__usrpwd__user="robot",
        transport__auth__usrpwd__password="robot-test-pw",
    )
    other_robot = _client(
        acl_router,
        template,
        transport__auth__usrpwd__user="robot",
        transport__auth__usrpwd__password="robot-test-pw",
    )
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
            other_robot.declare_subscriber(KEYS.goal("go1-0"), recorder("goal")),
            robot.liveliness().declare_token(KEYS.robot_alive("go1-0")),
            # A robot posing as a server: the router must not route queries to it.
            robot.declare_queryable(KEYS.infer_all(), lambda q: q.reply(q.key_expr, b"forged")),
        ]

        def ask() -> list[bytes]:
            return [
                r.ok.payload.to_bytes() for r in robot.get(KEYS.infer("go1-0"), timeout=1.0) if r.ok
            ]

        replies: list[bytes] = []
        assert _wait_for(lambda: bool(replies.extend(ask()) or replies)), (
            "robot got no inference reply"
        )
        assert set(replies) == {b"plan"}
        server.put(KEYS.goal("go1-0"), b"from-server")
        robot.put(KEYS.goal("go1-0"), b"from-robot")  # robots may not set goals
        robot.put(KEYS.telemetry("go1-0"), b"telemetry")
        assert _wait_for(lambda: got.get("goal") and got.get("telemetry"))
        time.sleep(0.3)
        assert got["goal"] == [b"from-server"]
        assert got["telemetry"] == [b"telemetry"]
        alive = [
            str(r.ok.key_expr)
            for r in server.liveliness().get(KEYS.robots_alive(), timeout=2.0)
            if r.ok
        ]
        assert alive == [KEYS.robot_alive("go1-0")]
        del declared
    finally:
        for session in (other_robot, robot, server):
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
        assert _wait_for(lambda: sessions[0].put(KEYS.telemetry("go1-0"), b"t") or bool(got))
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
