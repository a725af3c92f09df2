"""`diffuseloco bench NAME [ARGS...]`: run one of the benchmarks in the checkout's `bench/` folder.

    diffuseloco bench inference --json bench/results/inference.json

Benchmarks are scripts (they print a markdown table and write JSON), kept out of the installed
packages; this command finds them beside the installed source tree.
"""

from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent.parent / "bench"


def _available() -> list[str]:
    if not BENCH_DIR.is_dir():
        return []
    return sorted(p.stem for p in BENCH_DIR.glob("*.py") if not p.stem.startswith("_"))


def _run(args: argparse.Namespace) -> int:
    script = BENCH_DIR / f"{args.name}.py"
    if not script.is_file():
        names = ", ".join(_available()) or "none (no bench/ folder beside this install)"
        print(f"unknown benchmark {args.name!r}; available: {names}", file=sys.stderr)
        return 2
    sys.argv = [str(script), *args.bench_args]
    try:
        runpy.run_path(str(script), run_name="__main__")
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "bench",
        help="run a benchmark from bench/ (inference, fleet, loop, zenoh_roundtrip)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("name", help=f"benchmark name: {', '.join(_available())}")
    parser.add_argument("bench_args", nargs=argparse.REMAINDER, help="arguments for the benchmark")
    parser.set_defaults(func=_run)
