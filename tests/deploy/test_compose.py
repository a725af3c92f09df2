"""compose.yaml, checked without a Docker engine: the Compose schema, the topology the deployment
relies on, interpolation (the API token is required), and .env.example documenting every variable."""

from __future__ import annotations

import re
from typing import Any

import jsonschema
import pytest

APP_SERVICES = ("server", "robot")
ROUTER_ENDPOINT = "tcp/router:7447"


def schema_errors(schema: dict[str, Any], doc: dict[str, Any]) -> list[str]:
    validator = jsonschema.Draft202012Validator(schema)
    return [f"{e.json_path}: {e.message}" for e in validator.iter_errors(doc)]


def test_schema_is_the_vendored_compose_spec(schema: dict[str, Any]) -> None:
    assert schema["$id"] == "compose_spec.json"
    assert "service" in schema["$defs"]


def test_compose_file_matches_compose_spec(
    schema: dict[str, Any], compose_raw: dict[str, Any], compose: dict[str, Any]
) -> None:
    # As written (interpolation still in place) and as compose sees it after interpolation.
    assert schema_errors(schema, compose_raw) == []
    assert schema_errors(schema, compose) == []


def test_override_files_match_compose_spec(schema: dict[str, Any], deploy: Any) -> None:
    for path in deploy.OVERRIDE_FILES:
        doc = deploy.load_yaml(path)
        assert schema_errors(schema, doc) == [], path
        assert schema_errors(schema, deploy.render(doc, deploy.example_env())) == [], path
        # Every service an override touches exists in compose.yaml.
        base = deploy.load_yaml(deploy.COMPOSE_FILE)["services"]
        assert set(doc["services"]) <= set(base), path


def test_schema_check_catches_mistakes(schema: dict[str, Any], compose: dict[str, Any]) -> None:
    """The validator really rejects a typo and a bad depends_on condition (not a vacuous pass)."""
    import copy

    broken = copy.deepcopy(compose)
    broken["services"]["server"]["helthcheck"] = broken["services"]["server"].pop("healthcheck")
    broken["services"]["robot"]["depends_on"] = {"server": {"condition": "healthy"}}
    errors = schema_errors(schema, broken)
    assert any("helthcheck" in e for e in errors)
    assert any("depends_on" in e for e in errors)


def test_router_service(compose: dict[str, Any], deploy: Any) -> None:
    router = compose["services"]["router"]
    assert re.fullmatch(r"eclipse/zenoh:1\.\d+\.\d+", router["image"]), (
        "pin a zenoh 1.x release tag"
    )
    assert router.get("profiles") is None
    command = router["command"]
    config = command[command.index("-c") + 1]
    assert config.startswith("/etc/zenoh/")
    assert "./deploy/zenoh:/etc/zenoh:ro" in router["volumes"]
    # The default, generated/router-acl.json5, is what make_acl.py writes before `compose up`.
    assert (deploy.zenoh_dir_with_acl() / config.removeprefix("/etc/zenoh/")).is_file()
    assert any(str(p).split(":")[-1] == "7447/tcp" for p in router["ports"])
    # The REST plugin stays off: no --rest-http-port, and no 8000 published by this router.
    assert "--rest-http-port" not in command
    assert not any(":8000" in str(p) for p in router["ports"])


def test_server_service(compose: dict[str, Any], deploy: Any) -> None:
    server = compose["services"]["server"]
    env = deploy.service_environment(server)
    assert server["command"][0] == "serve"
    assert "./checkpoints:/checkpoints" in server["volumes"]
    assert env["DIFFUSELOCO_CHECKPOINT_DIR"] == "/checkpoints"
    assert env["DIFFUSELOCO_CHECKPOINT"] == "go1_walk.onnx"
    assert env["DIFFUSELOCO_HTTP_HOST"] == "0.0.0.0"
    assert env["DIFFUSELOCO_HTTP_PORT"] == "8000"
    assert env["DIFFUSELOCO_API_TOKEN"] == "test-token-0123456789"
    assert "8000:8000" in server["ports"]


def test_every_app_service_joins_the_router_by_endpoint(
    compose: dict[str, Any], deploy: Any
) -> None:
    services = compose["services"]
    ours = [name for name, svc in services.items() if deploy.is_our_image(svc)]
    assert set(APP_SERVICES) <= set(ours)
    for name in ours:
        env = deploy.service_environment(services[name])
        assert env["DIFFUSELOCO_ZENOH_MODE"] == "client", name
        assert env["DIFFUSELOCO_ZENOH_CONNECT"] == ROUTER_ENDPOINT, name
        assert not env.get("DIFFUSELOCO_ZENOH_LISTEN"), name
        assert services[name]["depends_on"]["router"]["condition"] == "service_healthy", name
    for name in ("router", "zenoh-rest"):
        config = services[name]["command"][services[name]["command"].index("-c") + 1]
        assert (deploy.zenoh_dir_with_acl() / config.removeprefix("/etc/zenoh/")).is_file(), name
    for name in ours:  # each logs in to the router with a client file make_acl.py writes
        config = deploy.service_environment(services[name])["DIFFUSELOCO_ZENOH_CONFIG"]
        relative = config.removeprefix("/etc/diffuseloco/zenoh/")
        assert (deploy.zenoh_dir_with_acl() / relative).is_file(), name


def test_restart_healthchecks_and_dependencies(compose: dict[str, Any]) -> None:
    services = compose["services"]
    for name, svc in services.items():
        assert svc.get("restart") in ("unless-stopped", "always", "on-failure"), name
        for dep, spec in (svc.get("depends_on") or {}).items():
            assert dep in services, f"{name} depends on unknown service {dep}"
            if spec.get("condition") == "service_healthy":
                assert "healthcheck" in services[dep], (
                    f"{name} waits for {dep}, which has no healthcheck"
                )
            # A service that starts by default must not wait for one that only a profile starts.
            if not svc.get("profiles"):
                assert not services[dep].get("profiles"), f"{name} depends on profiled {dep}"
    for name in ("router", "server", "robot"):
        assert services[name]["healthcheck"]["test"], name
    assert services["robot"]["depends_on"]["server"]["condition"] == "service_healthy"
    assert services["server"]["depends_on"]["router"]["condition"] == "service_healthy"


def test_healthcheck_scripts_compile(compose: dict[str, Any]) -> None:
    """The `python -c` healthchecks are valid Python (the slim image has no curl)."""
    seen = 0
    for name, svc in compose["services"].items():
        test = (svc.get("healthcheck") or {}).get("test") or []
        if test[:3] == ["CMD", "python", "-c"]:
            compile(test[3], f"<{name} healthcheck>", "exec")
            seen += 1
    assert seen >= 2
    server_check = compose["services"]["server"]["healthcheck"]["test"][3]
    assert "urllib.request" in server_check and "http://127.0.0.1:8000/" in server_check


def test_fleet_profile_names_robots_after_their_hostname(
    compose: dict[str, Any], deploy: Any
) -> None:
    fleet = compose["services"]["fleet"]
    assert fleet["profiles"] == ["fleet"]
    assert deploy.service_environment(fleet)["DIFFUSELOCO_ROBOT_ID"] == "auto"
    assert int(fleet["deploy"]["replicas"]) >= 1
    # The default robot has a fixed id, so the README's curl examples work.
    assert (
        deploy.service_environment(compose["services"]["robot"])["DIFFUSELOCO_ROBOT_ID"] == "go1-0"
    )


def test_rest_api_only_in_its_profile_and_on_localhost(compose: dict[str, Any]) -> None:
    rest = compose["services"]["zenoh-rest"]
    assert rest["profiles"] == ["rest"]
    assert all(str(p).startswith("127.0.0.1:") for p in rest["ports"])


def test_api_token_is_required(render_compose: Any, deploy: Any) -> None:
    env = deploy.example_env()
    for value in (None, ""):
        if value is None:
            env.pop("DIFFUSELOCO_API_TOKEN")
        else:
            env["DIFFUSELOCO_API_TOKEN"] = value
        with pytest.raises(deploy.MissingVariable) as info:
            render_compose(env)
        assert info.value.name == "DIFFUSELOCO_API_TOKEN"
        assert ".env" in info.value.message
    # .env.example alone (copied unchanged) must not start a deployment with a known token.
    with pytest.raises(deploy.MissingVariable):
        render_compose(deploy.read_env_file(deploy.ENV_EXAMPLE))


def test_every_variable_is_documented_in_env_example(
    env_example: dict[str, str], deploy: Any
) -> None:
    used = set()
    for path in (deploy.COMPOSE_FILE, *deploy.OVERRIDE_FILES):
        used |= deploy.variables_in(path.read_text())
    assert "DIFFUSELOCO_API_TOKEN" in used
    assert sorted(used - set(env_example)) == [], "add these to .env.example"
    assert sorted(set(env_example) - used) == [], (
        ".env.example documents variables compose never reads"
    )
    # The defaults in compose.yaml agree with the values .env.example shows.
    pattern = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*):-([^}]*)\}")
    for path in (deploy.COMPOSE_FILE, *deploy.OVERRIDE_FILES):
        for name, default in pattern.findall(path.read_text()):
            assert env_example[name] == default, (
                f"{path.name}: {name} default {default!r} vs .env.example {env_example[name]!r}"
            )


def test_env_example_holds_no_secret(deploy: Any) -> None:
    text = deploy.ENV_EXAMPLE.read_text()
    values = deploy.read_env_file(deploy.ENV_EXAMPLE)
    for key, value in values.items():
        if re.search(r"TOKEN|PASSWORD|SECRET|PRIVATE|CREDENTIAL", key):
            assert value == "" or re.search(
                r"change|replace|example|placeholder|^<.*>$", value, re.I
            ), key
        # Nothing that looks like a generated secret: long runs of mixed letters and digits.
        for run in re.findall(r"[A-Za-z0-9_\-+/=]{24,}", value):
            classes = sum(bool(re.search(p, run)) for p in (r"[a-z]", r"[A-Z]", r"[0-9]"))
            assert classes < 3, f"{key} looks like a real secret"
    assert not re.search(r"-----BEGIN [A-Z ]*PRIVATE KEY-----", text)
    # The zenoh credential template carries a placeholder only (make_acl.py writes real ones
    # into deploy/zenoh/generated/, which git ignores).
    assert "generated/" in (deploy.ZENOH_DIR / ".gitignore").read_text().split()
    assert '"CHANGE_ME"' in (deploy.ZENOH_DIR / "client-usrpwd.json5").read_text()


def test_secrets_stay_out_of_git_and_the_image(deploy: Any) -> None:
    gitignore = (deploy.REPO / ".gitignore").read_text().split()
    assert ".env" in gitignore
    zenoh_ignore = (deploy.ZENOH_DIR / ".gitignore").read_text().split()
    assert {"certs/", "credentials.txt", "*.local.json5"} <= set(zenoh_ignore)
    patterns = [
        p
        for p in (deploy.REPO / ".dockerignore").read_text().splitlines()
        if p and not p.startswith("#")
    ]
    assert patterns[0] == "**", "the build context starts from nothing and re-includes the packages"
    assert not any(
        p.lstrip("!").startswith((".env", "deploy", "checkpoints", "data", "runs"))
        for p in patterns
        if p.startswith("!")
    )
