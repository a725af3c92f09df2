"""Every `command:` of our services in compose.yaml is a real `diffuseloco` subcommand with valid
flags, and the DIFFUSELOCO_* variables compose sets are the ones the CLI and settings really read.

Strict on purpose: a service whose subcommand does not exist fails here (the image's entrypoint is
`diffuseloco`, so `command:` is its argv)."""

from __future__ import annotations

import argparse
import os
import socket
from pathlib import Path
from typing import Any

import pytest

from diffuseloco_cli.main import build_parser
from protocol.settings import from_args

HOSTNAME = "3f2a9c81d0b7"  # what a compose replica's hostname looks like (its container id)


def use_service_env(
    monkeypatch: pytest.MonkeyPatch, service: dict[str, Any], deploy: Any
) -> dict[str, str]:
    """The process environment a container of this service starts with (DIFFUSELOCO_* only);
    the zenoh client file it names under the deploy/zenoh mount is read from a generated copy."""
    for key in list(os.environ):
        if key.startswith("DIFFUSELOCO_"):
            monkeypatch.delenv(key)
    env = deploy.service_environment(service)
    mount = "/etc/diffuseloco/zenoh/"
    for key, value in env.items():
        if value.startswith(mount):
            value = str(deploy.zenoh_dir_with_acl() / value.removeprefix(mount))
        monkeypatch.setenv(key, value)
    return env


def parse(command: list[str]) -> argparse.Namespace:
    parser = build_parser()
    try:
        return parser.parse_args(command)
    except SystemExit as exc:  # argparse reports the bad flag or subcommand on stderr
        pytest.fail(f"`diffuseloco {' '.join(command)}` does not parse (exit {exc.code})")


def our_services(compose: dict[str, Any], deploy: Any) -> list[str]:
    return [name for name, svc in compose["services"].items() if deploy.is_our_image(svc)]


def test_every_service_command_parses(
    compose: dict[str, Any], deploy: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    names = our_services(compose, deploy)
    assert {"server", "robot", "fleet"} <= set(names)
    subcommands = build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    for name in names:
        command = compose["services"][name]["command"]
        assert isinstance(command, list) and command, f"{name}: use the exec (list) form"
        assert command[0] in subcommands, f"{name}: `diffuseloco {command[0]}` does not exist"
        with monkeypatch.context() as m:
            use_service_env(m, compose["services"][name], deploy)
            m.setattr(socket, "gethostname", lambda: HOSTNAME)
            args = parse(command)
            settings = from_args(args)  # what the command builds from its flags and environment
        assert args.command == command[0]
        # The zenoh settings come from the variables compose sets.
        assert settings.zenoh_mode == "client", name
        assert settings.zenoh_connect == "tcp/router:7447", name
        assert settings.zenoh_listen == "", name
        # Access control is on: each service logs in as its own zenoh user.
        user = {"server": "server", "robot": "go1-0", "fleet": "fleet"}[name]
        assert settings.zenoh_config.endswith(f"/generated/client-{user}.json5"), name
        assert settings.zenoh_prefix == "diffuseloco", name


def test_server_settings_come_from_the_compose_environment(
    compose: dict[str, Any], deploy: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    server = compose["services"]["server"]
    use_service_env(monkeypatch, server, deploy)
    settings = from_args(parse(server["command"]))  # what `diffuseloco serve` builds
    assert settings.checkpoint_dir == Path("/checkpoints")
    assert settings.checkpoint == "go1_walk.onnx"
    assert settings.http_host == "0.0.0.0"
    assert settings.http_port == 8000
    assert (
        settings.api_token is not None
        and settings.api_token.get_secret_value() == "test-token-0123456789"
    )
    assert settings.providers == ("cpu",)
    assert settings.threads == 1
    zenoh = settings.zenoh()
    assert zenoh.mode == "client" and zenoh.connect == ("tcp/router:7447",) and zenoh.listen == ()
    assert zenoh.multicast_scouting is False


def test_gpu_override_sets_known_providers(deploy: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    from server.config import ServerSettings

    override = deploy.render(deploy.load_yaml(deploy.OVERRIDE_FILES[0]), deploy.example_env())
    env = deploy.service_environment(override["services"]["server"])
    monkeypatch.setenv("DIFFUSELOCO_API_TOKEN", "test-token-0123456789")
    monkeypatch.setenv("DIFFUSELOCO_PROVIDERS", env["DIFFUSELOCO_PROVIDERS"])
    assert ServerSettings().providers == ("cuda", "cpu")


class _Captured(Exception):
    """Raised by the stand-in RobotClient with the config it was given: nothing else runs."""

    def __init__(self, config: Any) -> None:
        super().__init__("captured")
        self.config = config


def _capture_client(config: Any, *args: Any, **kwargs: Any) -> Any:
    raise _Captured(config)


def robot_config_of(
    compose: dict[str, Any], deploy: Any, service: str, monkeypatch: pytest.MonkeyPatch
) -> Any:
    """The RobotClientConfig `diffuseloco robot` builds inside this service's container
    (robot_client.loop.RobotClient is replaced by a stub that captures it)."""
    import robot_client.loop

    use_service_env(monkeypatch, compose["services"][service], deploy)
    monkeypatch.setattr(socket, "gethostname", lambda: HOSTNAME)
    monkeypatch.setattr(robot_client.loop, "RobotClient", _capture_client)
    monkeypatch.setattr("robot_client.cli.stop_on_signals", lambda: None)
    args = parse(compose["services"][service]["command"])
    with pytest.raises(_Captured) as captured:
        args.func(args)
    return captured.value.config


def test_robot_runs_real_time_as_go1_0(
    compose: dict[str, Any], deploy: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    config = robot_config_of(compose, deploy, "robot", monkeypatch)
    assert config.robot_id == "go1-0"
    assert config.lockstep is False and config.realtime_factor == 1.0
    assert config.zenoh.mode == "client" and config.zenoh.connect == ("tcp/router:7447",)


def test_the_robot_loops_reach_the_robots_from_the_env_file(
    compose: dict[str, Any], render_compose: Any, deploy: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The heading hold (gain 1 unless .env sets it) and the stand hold (1 s unless .env sets it)
    reach the robots from .env."""
    for service in ("robot", "fleet"):
        config = robot_config_of(compose, deploy, service, monkeypatch)
        assert config.heading_gain == 1.0 and config.stand_after == 1.0
        env = deploy.example_env(DIFFUSELOCO_HEADING_GAIN="0", DIFFUSELOCO_STAND_AFTER="1.5")
        config = robot_config_of(render_compose(env), deploy, service, monkeypatch)
        assert config.heading_gain == 0.0 and config.stand_after == 1.5
        env = deploy.example_env(DIFFUSELOCO_STAND_AFTER="0")
        assert robot_config_of(render_compose(env), deploy, service, monkeypatch).stand_after == 0.0


def test_fleet_robots_take_their_hostname_as_id(
    compose: dict[str, Any], deploy: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """DIFFUSELOCO_ROBOT_ID=auto (the fleet profile) must become the container's hostname, the same
    id the fleet healthcheck looks for; otherwise every replica would call itself `auto`."""
    config = robot_config_of(compose, deploy, "fleet", monkeypatch)
    assert config.robot_id == HOSTNAME, (
        "robot_client/cli.py must resolve --robot-id auto to socket.gethostname()"
    )


def test_served_commands_need_no_torch(compose: dict[str, Any], deploy: Any) -> None:
    """The image has only the `serve` extra: the CLI, the server and the robot must import and
    parse without torch or onnx (a subprocess with those imports blocked)."""
    import json
    import subprocess
    import sys

    commands = [compose["services"][name]["command"] for name in our_services(compose, deploy)]
    code = f"""
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "onnx", "onnxscript", "diffusers"):
            raise ModuleNotFoundError(f"No module named {{name!r}} (not in the image)", name=name)
sys.meta_path.insert(0, Block())
from diffuseloco_cli.main import build_parser
from protocol.settings import from_args
for command in {json.dumps(commands)}:
    build_parser().parse_args(command)
import server.runner, server.api, robot_client.loop
"""
    env = {**os.environ, **deploy.service_environment(compose["services"]["server"])}
    result = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr[-3000:]
