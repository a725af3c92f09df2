"""protocol.settings, the one configuration mechanism: flags from the declaration, precedence
flag > environment > config file > default, and a one-line SettingsError naming the setting, the
value and its source whichever source a bad value came from."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Literal

import pytest
from pydantic import Field, SecretStr

from protocol.settings import (
    ENV_ONLY,
    Settings,
    SettingsError,
    add_arguments,
    env_name,
    from_args,
    load,
)


class Demo(Settings):
    port: int = Field(8000, ge=0, le=65535, description="a port")
    mode: Literal["peer", "client"] = Field("peer", description="a mode")
    name: str = Field("go1", description="a name")
    fast: bool = Field(False, description="a switch")
    token: SecretStr | None = Field(None, description="a secret", json_schema_extra=ENV_ONLY)


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("port", "mode", "name", "fast", "token", "config_file"):
        monkeypatch.delenv(env_name(name), raising=False)


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_arguments(parser, Demo)
    return parser.parse_args(argv)


def test_flags_come_from_the_declaration() -> None:
    parser = argparse.ArgumentParser()
    add_arguments(parser, Demo)
    text = parser.format_help()
    assert "--port PORT" in text and "a port (default 8000; env DIFFUSELOCO_PORT)" in text
    assert "--mode {peer,client}" in text and "--fast" in text and "--config-file" in text
    assert "--token" not in text  # a secret is never a flag (argv shows in `ps`)
    assert set(vars(parse())) == {"settings_class", "settings_prog"}  # flags not given: absent


def test_precedence_flag_env_file_default(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    file = tmp_path / "demo.toml"
    file.write_text('port = 7000\nmode = "client"\nname = "from-file"\n')
    monkeypatch.setenv("DIFFUSELOCO_CONFIG_FILE", str(file))
    monkeypatch.setenv("DIFFUSELOCO_PORT", "7100")
    monkeypatch.setenv("DIFFUSELOCO_NAME", "from-env")
    settings = from_args(parse("--port", "7200"))
    assert settings.port == 7200  # flag beats environment
    assert settings.name == "from-env"  # environment beats file
    assert settings.mode == "client"  # file beats default
    assert settings.fast is False  # default
    assert settings.config_file == file


def test_a_json_file_named_by_flag(tmp_path: Path) -> None:
    file = tmp_path / "demo.json"
    file.write_text(json.dumps({"port": 9000, "fast": True, "token": "s3cret-token"}))
    settings = from_args(parse("--config-file", str(file)))
    assert settings.port == 9000 and settings.fast is True
    assert settings.token is not None and settings.token.get_secret_value() == "s3cret-token"


def test_empty_variable_means_unset(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DIFFUSELOCO_PORT", "")
    assert load(Demo).port == 8000


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("flag", "argument --port: invalid value '70000': "),
        ("env", "argument --port: invalid value '70000' from env DIFFUSELOCO_PORT: "),
        ("file", "argument --port: invalid value 70000 from "),
    ],
)
def test_a_bad_value_names_setting_value_and_source(
    source: str, expected: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    argv: list[str] = []
    if source == "flag":
        argv = ["--port", "70000"]
    elif source == "env":
        monkeypatch.setenv("DIFFUSELOCO_PORT", "70000")
    else:
        (tmp_path / "bad.toml").write_text("port = 70000\n")
        argv = ["--config-file", str(tmp_path / "bad.toml")]
    with pytest.raises(SettingsError) as info:
        from_args(parse(*argv))
    message = str(info.value)
    assert message.startswith(expected), message
    assert "less than or equal to 65535" in message and "\n" not in message


def test_bad_files_are_one_line_errors(tmp_path: Path) -> None:
    cases = {
        "missing.toml": None,
        "typo.toml": "prot = 1\n",
        "broken.toml": "port = \n",
        "list.json": "[1, 2]",
        "demo.yaml": "port: 1\n",
    }
    for name, text in cases.items():
        path = tmp_path / name
        if text is not None:
            path.write_text(text)
        with pytest.raises(SettingsError) as info:
            from_args(parse("--config-file", str(path)))
        message = str(info.value)
        assert message.startswith(f"argument --config-file: {path}: "), message
        assert "\n" not in message
    with pytest.raises(SettingsError, match="unknown setting 'prot'"):
        from_args(parse("--config-file", str(tmp_path / "typo.toml")))


def test_a_bad_secret_is_never_echoed(monkeypatch: pytest.MonkeyPatch) -> None:
    class Strict(Demo):
        token: SecretStr | None = Field(
            None, min_length=100, description="a secret", json_schema_extra=ENV_ONLY
        )

    monkeypatch.setenv("DIFFUSELOCO_TOKEN", "short-secret")
    with pytest.raises(SettingsError) as info:
        load(Strict)
    message = str(info.value)
    assert message.startswith("setting DIFFUSELOCO_TOKEN: invalid value *** from env")
    assert "short-secret" not in message
