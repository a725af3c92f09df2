"""Helpers for the deployment tests: read compose.yaml and .env.example the way Compose does.

CI has no Docker engine, so compose.yaml is checked offline: against the Compose specification's
JSON schema (vendored by check-jsonschema), with Compose's variable interpolation reimplemented
here for the forms the file uses (`${VAR}`, `${VAR:-default}`, `${VAR-default}`, `${VAR:?error}`,
`${VAR?error}`, `${VAR:+alt}`, `$VAR`, `$$`).
"""

from __future__ import annotations

import functools
import importlib.resources
import json
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.support.zenoh_acl import load_make_acl

REPO = Path(__file__).resolve().parents[2]
COMPOSE_FILE = REPO / "compose.yaml"
OVERRIDE_FILES = (REPO / "deploy" / "compose.gpu.yaml",)
ENV_EXAMPLE = REPO / ".env.example"
ZENOH_DIR = REPO / "deploy" / "zenoh"
OUR_IMAGE_PREFIX = "diffuseloco"

_VAR = re.compile(r"\$(?:(?P<escaped>\$)|\{(?P<braced>[^}]*)\}|(?P<named>[A-Za-z_][A-Za-z0-9_]*))")
_BRACED = re.compile(r"(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?:(?P<op>:?[-?+])(?P<arg>.*))?", re.S)


class MissingVariable(ValueError):
    """What `docker compose` refuses to start on: a `${VAR:?message}` with VAR unset or empty."""

    def __init__(self, name: str, message: str) -> None:
        super().__init__(f"required variable {name} is missing a value: {message}")
        self.name = name
        self.message = message


def variables_in(text: str) -> set[str]:
    """Names of the variables a compose file interpolates."""
    names = set()
    for match in _VAR.finditer(text):
        if match["named"]:
            names.add(match["named"])
        elif match["braced"] is not None:
            braced = _BRACED.fullmatch(match["braced"])
            if braced is None:
                raise ValueError(f"unsupported interpolation ${{{match['braced']}}}")
            names.add(braced["name"])
    return names


def interpolate(value: str, env: Mapping[str, str]) -> str:
    def substitute(match: re.Match[str]) -> str:
        if match["escaped"]:
            return "$"
        if match["named"]:
            return env.get(match["named"], "")
        braced = _BRACED.fullmatch(match["braced"])
        if braced is None or "${" in (braced["arg"] or ""):
            raise ValueError(f"unsupported interpolation ${{{match['braced']}}}")
        name, op, arg = braced["name"], braced["op"], braced["arg"] or ""
        current = env.get(name)
        missing = current is None or (op is not None and op.startswith(":") and current == "")
        if op is None:
            return current or ""
        if op.endswith("-"):
            return arg if missing else current
        if op.endswith("?"):
            if missing:
                raise MissingVariable(name, arg)
            return current
        return "" if missing else arg  # `+`

    return _VAR.sub(substitute, value)


def render(node: Any, env: Mapping[str, str]) -> Any:
    """Interpolate every string value of a loaded compose document (keys are left alone)."""
    if isinstance(node, str):
        return interpolate(node, env)
    if isinstance(node, list):
        return [render(item, env) for item in node]
    if isinstance(node, dict):
        return {key: render(value, env) for key, value in node.items()}
    return node


def read_env_file(path: Path) -> dict[str, str]:
    """KEY=VALUE lines of a dotenv file (comments and blank lines skipped, no quoting used)."""
    values = {}
    for number, line in enumerate(path.read_text().splitlines(), 1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        key, sep, value = stripped.partition("=")
        if not sep or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise ValueError(f"{path.name}:{number}: not KEY=VALUE: {line!r}")
        values[key] = value
    return values


def load_yaml(path: Path) -> dict[str, Any]:
    doc = yaml.safe_load(path.read_text())
    assert isinstance(doc, dict), f"{path} is not a mapping"
    return doc


def compose_schema() -> dict[str, Any]:
    """The Compose specification's JSON schema as vendored by check-jsonschema (no network)."""
    resource = (
        importlib.resources.files("check_jsonschema")
        / "builtin_schemas"
        / "vendor"
        / "compose-spec.json"
    )
    return json.loads(resource.read_text())


def service_environment(service: Mapping[str, Any]) -> dict[str, str]:
    """A service's `environment:` as a dict of strings (Compose accepts a map or a list)."""
    env = service.get("environment") or {}
    if isinstance(env, list):
        env = dict(item.split("=", 1) if "=" in item else (item, "") for item in env)
    return {str(k): "" if v is None else str(v) for k, v in env.items()}


@functools.cache
def zenoh_dir_with_acl() -> Path:
    """A copy of deploy/zenoh with generated/ filled in as a deployment's first step does
    (`make_acl.py --robots go1-0 --fleet`), the credentials path pointing into the copy."""
    import shutil
    import tempfile

    root = Path(tempfile.mkdtemp(prefix="zenoh-dir-")) / "zenoh"
    shutil.copytree(ZENOH_DIR, root, ignore=shutil.ignore_patterns("generated", "certs"))
    generated = root / "generated"
    load_make_acl().generate(
        generated, ["go1-0"], fleet=True, dictionary_file=str(generated / "credentials.txt")
    )
    return root


def is_our_image(service: Mapping[str, Any]) -> bool:
    return "build" in service or str(service.get("image", "")).startswith(OUR_IMAGE_PREFIX)


def example_env(**overrides: str) -> dict[str, str]:
    """The variables of .env.example with a test token: what a filled-in .env looks like."""
    env = read_env_file(ENV_EXAMPLE)
    env["DIFFUSELOCO_API_TOKEN"] = "test-token-0123456789"
    env.update(overrides)
    return env


@pytest.fixture(scope="session")
def compose_raw() -> dict[str, Any]:
    return load_yaml(COMPOSE_FILE)


@pytest.fixture(scope="session")
def compose(compose_raw: dict[str, Any]) -> dict[str, Any]:
    """compose.yaml as `docker compose config` would see it with a filled-in .env."""
    return render(compose_raw, example_env())


@pytest.fixture(scope="session")
def schema() -> dict[str, Any]:
    return compose_schema()


@pytest.fixture(scope="session")
def env_example() -> dict[str, str]:
    return read_env_file(ENV_EXAMPLE)


@pytest.fixture(scope="session")
def render_compose() -> Callable[[Mapping[str, str]], dict[str, Any]]:
    """Render compose.yaml with exactly the given environment (raises MissingVariable)."""
    return lambda env: render(load_yaml(COMPOSE_FILE), env)


@pytest.fixture(scope="session")
def deploy() -> Any:
    """The helpers above, for test modules (conftest modules cannot be imported by tests)."""
    import types

    return types.SimpleNamespace(
        REPO=REPO,
        COMPOSE_FILE=COMPOSE_FILE,
        OVERRIDE_FILES=OVERRIDE_FILES,
        ENV_EXAMPLE=ENV_EXAMPLE,
        ZENOH_DIR=ZENOH_DIR,
        MissingVariable=MissingVariable,
        variables_in=variables_in,
        interpolate=interpolate,
        render=render,
        read_env_file=read_env_file,
        load_yaml=load_yaml,
        service_environment=service_environment,
        is_our_image=is_our_image,
        example_env=example_env,
        load_make_acl=load_make_acl,
        zenoh_dir_with_acl=zenoh_dir_with_acl,
    )
