"""The one configuration mechanism: a command's settings are one pydantic-settings class.

    class RecordSettings(Settings):
        out: str = Field(description="zarr store to write")
        duration: float = Field(0.0, ge=0.0, description="s of wall time; 0 = until Ctrl-C")

    add_arguments(parser, RecordSettings)   # --out, --duration, --config-file, with their help
    settings = from_args(args)              # validated; SettingsError (one line) when a value is bad

Each field is declared once, with its type, default, bounds and help text, and is then three
things: a flag `--duration` (unless marked `ENV_ONLY`: a secret on argv shows in `ps`), an
environment variable `DIFFUSELOCO_DURATION`, and a key `duration` of an optional TOML or JSON
config file (`--config-file` or `DIFFUSELOCO_CONFIG_FILE`). Precedence: flag > environment >
file > default. Values from every source are validated by the same pydantic model; a bad one
becomes a `SettingsError` whose one-line message names the flag, the value and its source, which
the CLI prints with exit code 2 (docs/architecture.md §8).
"""

from __future__ import annotations

import argparse
import json
import os
import tomllib
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from pydantic import Field, SecretStr, ValidationError
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined
from pydantic_settings import BaseSettings, SettingsConfigDict

ENV_PREFIX = "DIFFUSELOCO_"
# `json_schema_extra` of a setting that has no flag: only the environment or the file set it.
ENV_ONLY: dict[str, Any] = {"flag": False}
# `json_schema_extra` of a setting given as a positional argument (it has no `--flag`).
POSITIONAL: dict[str, Any] = {"positional": True}

S = TypeVar("S", bound="EnvSettings")


class SettingsError(ValueError):
    """A setting could not be read or is invalid; `str()` is one line naming it."""


class EnvSettings(BaseSettings):
    """Settings a flag or the environment sets, never a config file: the options of the
    `diffuseloco` command itself, read before it knows which subcommand's file applies."""

    # extra="ignore": one environment holds other commands' DIFFUSELOCO_* variables too (compose
    # sets the server's and the robot's side by side). env_ignore_empty: `VAR=` means unset, as
    # compose's `${VAR:-}` writes it.
    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX, extra="ignore", frozen=True, env_ignore_empty=True
    )


class Settings(EnvSettings):
    """Base of every command's settings (frozen; the environment is read when one is built)."""

    config_file: Path | None = Field(
        None,
        description="TOML or JSON file of these settings, keyed by setting name "
        "(the flags and the environment override it)",
    )


def env_name(name: str) -> str:
    """The environment variable of setting `name`."""
    return f"{ENV_PREFIX}{name.upper()}"


def flag_name(name: str, info: FieldInfo) -> str | None:
    """The command-line flag of setting `name` (its own name if positional); None if ENV_ONLY."""
    extra = _extra(info)
    if extra.get("positional"):
        return name
    flag = extra.get("flag", f"--{name.replace('_', '-')}")
    return flag if isinstance(flag, str) else None


def _extra(info: FieldInfo) -> dict[str, Any]:
    return info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}


def add_arguments(parser: argparse.ArgumentParser, cls: type[EnvSettings]) -> None:
    """One flag per setting of `cls`, help text from its description; `from_args` reads them."""
    for name, info in cls.model_fields.items():
        flag = flag_name(name, info)
        if flag is None:
            continue
        if _extra(info).get("positional"):
            parser.add_argument(name, help=_help(name, info, positional=True))
            continue
        # SUPPRESS: a flag not given is absent from the namespace, so the environment, the file
        # and the default stay distinguishable from an explicit value.
        kwargs: dict[str, Any] = {"dest": name, "default": argparse.SUPPRESS}
        if info.annotation is bool:
            kwargs["action"] = "store_true"
        elif choices := _choices(info.annotation):
            kwargs["choices"] = choices
        else:
            kwargs["metavar"] = flag.lstrip("-").replace("-", "_").upper()
        kwargs["help"] = _help(name, info)
        parser.add_argument(flag, **kwargs)
    parser.set_defaults(settings_class=cls, settings_prog=parser.prog)


def from_args(args: argparse.Namespace) -> Any:
    """The settings of the command `args` were parsed for (see `add_arguments`)."""
    cls: type[EnvSettings] = args.settings_class
    given = {name: getattr(args, name) for name in cls.model_fields if hasattr(args, name)}
    return load(cls, given)


def load(cls: type[S], given: Mapping[str, Any] | None = None) -> S:
    """Build `cls` from explicit values (flags) > environment > config file > defaults."""
    given = dict(given or {})
    env = {key.upper(): value for key, value in os.environ.items() if value != ""}
    from_env = {name for name in cls.model_fields if env_name(name) in env}
    path = given.get("config_file") or env.get(env_name("config_file"))
    has_file = "config_file" in cls.model_fields
    file_values = read_file(Path(path), cls) if path and has_file else {}
    # Init values beat the environment in pydantic-settings: drop file values the environment sets.
    values = {k: v for k, v in file_values.items() if k not in from_env} | given
    try:
        return cls(**values)
    except ValidationError as exc:
        raise SettingsError(_describe(exc, cls, given, from_env, file_values, path)) from None


def read_file(path: Path, cls: type[EnvSettings]) -> dict[str, Any]:
    """A config file's settings (keys may use - or _); SettingsError naming a bad file or key."""
    where = f"argument --config-file: {path}"
    if not path.is_file():
        raise SettingsError(f"{where}: no such file")
    try:
        if path.suffix == ".toml":
            data: Any = tomllib.loads(path.read_text(encoding="utf-8"))
        elif path.suffix == ".json":
            data = json.loads(path.read_text(encoding="utf-8"))
        else:
            raise SettingsError(f"{where}: must end in .toml or .json")
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SettingsError(f"{where}: {str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise SettingsError(f"{where}: must hold a table of settings")
    values = {str(key).replace("-", "_"): value for key, value in data.items()}
    unknown = sorted(k for k in values if k not in cls.model_fields or k == "config_file")
    if unknown:
        known = ", ".join(k for k in cls.model_fields if k != "config_file")
        raise SettingsError(f"{where}: unknown setting {unknown[0]!r} (known: {known})")
    return values


def _describe(
    exc: ValidationError,
    cls: type[EnvSettings],
    given: Mapping[str, Any],
    from_env: set[str],
    file_values: Mapping[str, Any],
    path: object,
) -> str:
    parts = []
    for error in exc.errors():
        message = " ".join(str(error["msg"]).removeprefix("Value error, ").split())
        name = str(error["loc"][0]) if error["loc"] else ""
        info = cls.model_fields.get(name)
        if info is None:  # a check across settings (a model validator): its message names them
            parts.append(message)
            continue
        flag = flag_name(name, info)
        label = f"argument {flag}" if flag else f"setting {env_name(name)}"
        if error["type"] == "missing":
            parts.append(f"{label}: required (or set {env_name(name)})")
            continue
        if name in given:
            source = ""
        elif name in from_env:
            source = f" from env {env_name(name)}"
        elif name in file_values:
            source = f" from {path}"
        else:
            source = " (the default)"
        value = "***" if _is_secret(info.annotation) else repr(error["input"])
        parts.append(f"{label}: invalid value {value}{source}: {message}")
    return "; ".join(parts)


def _choices(annotation: Any) -> tuple[Any, ...] | None:
    """The values of a `Literal[...]` (or `Literal[...] | None`) setting, for argparse's help."""
    options = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) is not typing.Literal and len(options) == 1:
        annotation = options[0]
    return typing.get_args(annotation) if typing.get_origin(annotation) is typing.Literal else None


def _is_secret(annotation: Any) -> bool:
    return annotation is SecretStr or SecretStr in typing.get_args(annotation)


def _help(name: str, info: FieldInfo, positional: bool = False) -> str:
    words = [info.description or name.replace("_", " ")]
    default = info.default
    if not (
        default is PydanticUndefined or default is None or default is False or default in ("", ())
    ):
        if isinstance(default, tuple):
            default = ",".join(map(str, default))
        words.append(f"default {default}")
    if positional:  # always given on the command line, so the environment never applies
        return words[0].replace("%", "%%")
    words.append(f"env {env_name(name)}")
    text = f"{words[0]} ({'; '.join(words[1:])})"
    return text.replace("%", "%%")  # argparse formats help with %
