"""bench/ is a package: each benchmark runs as `python -m bench.NAME`, as `python bench/NAME.py`
and as `diffuseloco bench NAME`, from any directory, with no sys.path edits or runpy."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _run(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, *argv], cwd=cwd, capture_output=True, text=True, timeout=120
    )


@pytest.mark.parametrize(
    "argv",
    [
        ("-m", "bench.inference", "--help"),
        ("-m", "bench.fleet", "--help"),
        (str(ROOT / "bench" / "inference.py"), "--help"),
        (str(ROOT / "bench" / "fleet.py"), "--help"),
        ("-m", "diffuseloco_cli.main", "bench", "roofline", "--help"),
    ],
)
def test_a_benchmark_starts_every_way_from_anywhere(argv: tuple[str, ...], tmp_path: Path) -> None:
    proc = _run(*argv, cwd=tmp_path)  # not the checkout: the installed package is what resolves
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith("usage: "), proc.stdout[:200]


def test_an_unknown_benchmark_lists_the_real_ones(tmp_path: Path) -> None:
    proc = _run("-m", "diffuseloco_cli.main", "bench", "nope", cwd=tmp_path)
    assert proc.returncode == 2
    listed = proc.stderr.strip().rsplit("available: ", 1)[1].split(", ")
    assert listed == sorted(p.stem for p in (ROOT / "bench").glob("[!_]*.py"))


def test_nothing_edits_sys_path_or_runs_files() -> None:
    offenders = [
        str(path.relative_to(ROOT))
        for folder in ("bench", "scripts", "diffuseloco_cli", "protocol", "sim", "trainer")
        for path in (ROOT / folder).rglob("*.py")
        if "sys.path.insert" in path.read_text() or "import runpy" in path.read_text()
    ]
    assert offenders == []
