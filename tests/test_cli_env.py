"""Settings read from DIFFUSELOCO_* variables: a bad value is a one-line error of the command that
uses it (naming the option, exit 2), and never breaks the commands that do not."""

from __future__ import annotations

import os
import subprocess
import sys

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
