"""Settings read from flags, DIFFUSELOCO_* variables and config files: a bad value is a one-line
error of the command that uses it (naming the option, exit 2), and never breaks the commands that
do not."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest


def _run(*args: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "diffuseloco_cli.main", *args],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(
    ("variable", "command", "option"),
    [
        ("DIFFUSELOCO_HISTORY", ("robot", "--duration", "0.1"), "--history"),
        ("DIFFUSELOCO_STARTUP_WAIT", ("robot", "--duration", "0.1"), "--startup-wait"),
        ("DIFFUSELOCO_SAMPLES", ("train", "--data", "x.zarr", "--out", "x"), "--samples"),
    ],
)
def test_a_bad_variable_fails_only_its_command_with_one_line(
    variable: str, command: tuple[str, ...], option: str
) -> None:
    assert _run("version", **{variable: "abc"}).returncode == 0
    bad = _run(*command, **{variable: "abc"})
    assert bad.returncode == 2
    assert "Traceback" not in bad.stderr
    assert f"argument {option}: invalid" in bad.stderr.strip().splitlines()[-1]


@pytest.mark.parametrize(
    ("command", "setting", "flag", "bad"),
    [
        ("serve", "max_batch", "--max-batch", "0"),
        ("robot", "history", "--history", "abc"),
        ("record", "duration", "--duration", "-1"),
        ("demo", "http_port", "--http-port", "70000"),
        ("train", "samples", "--samples", "abc"),
    ],
)
@pytest.mark.parametrize("source", ["flag", "env", "file"])
def test_a_bad_value_from_any_source_is_one_line_naming_it(
    command: str, setting: str, flag: str, bad: str, source: str, tmp_path: Path
) -> None:
    """The same one-line error, exit 2 and no traceback, whether the value came from the flag,
    the DIFFUSELOCO_* variable or the config file (protocol.settings)."""
    args = [command]
    env = {k: v for k, v in os.environ.items() if not k.startswith("DIFFUSELOCO_")}
    if command == "serve":
        args.append("--insecure-local")
    if command in ("record", "train"):
        args += ["--out", str(tmp_path / "out")]
    if command == "train":
        args += ["--data", str(tmp_path / "data.zarr")]
    if source == "flag":
        args += [flag, bad]
    elif source == "env":
        env[f"DIFFUSELOCO_{setting.upper()}"] = bad
    else:
        file = tmp_path / "settings.json"
        value = bad if bad == "abc" else float(bad) if "." in bad else int(bad)
        file.write_text(json.dumps({setting: value}))
        args += ["--config-file", str(file)]
    result = subprocess.run(
        [sys.executable, "-m", "diffuseloco_cli.main", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"diffuseloco {command}: argument {flag}: invalid value "), lines
    where = {"flag": ":", "env": f" from env DIFFUSELOCO_{setting.upper()}:", "file": " from "}
    assert where[source] in lines[0]


def test_the_log_level_is_a_setting_of_the_command_itself() -> None:
    """`--log-level` / DIFFUSELOCO_LOG_LEVEL, given before the subcommand, on the same mechanism:
    any case of a level name works, and anything else is a one-line error (it used to fall back
    to INFO silently)."""
    assert _run("--log-level", "debug", "version").returncode == 0
    assert _run("version", DIFFUSELOCO_LOG_LEVEL="warning").returncode == 0
    bad = _run("version", DIFFUSELOCO_LOG_LEVEL="loud")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.strip().splitlines() == [
        "diffuseloco: argument --log-level: invalid value 'loud' from env DIFFUSELOCO_LOG_LEVEL: "
        "`log_level` must be one of ['CRITICAL', 'DEBUG', 'ERROR', 'FATAL', 'INFO', 'NOTSET', "
        "'WARN', 'WARNING']. Got 'loud'."
    ]
