"""`diffuseloco bench NAME [ARGS...]`: run one of the benchmarks of the `bench` package.

    diffuseloco bench inference --json bench/results/inference.json

The same as `python -m bench.NAME ARGS...`, which it runs as a child process: a benchmark pins
its BLAS/OpenMP threads before numpy loads (bench._common.single_thread_env), which only a fresh
interpreter allows.
"""

from __future__ import annotations

import argparse
import pkgutil
import subprocess
import sys

import bench


def available() -> list[str]:
    """The benchmark modules of the `bench` package."""
    return sorted(
        m.name for m in pkgutil.iter_modules(bench.__path__) if not m.name.startswith("_")
    )


def _run(args: argparse.Namespace) -> int:
    if args.name not in available():
        print(
            f"unknown benchmark {args.name!r}; available: {', '.join(available())}",
            file=sys.stderr,
        )
        return 2
    return subprocess.call([sys.executable, "-m", f"bench.{args.name}", *args.bench_args])


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "bench",
        help=f"run a benchmark of bench/ ({', '.join(available())})",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("name", help=f"benchmark name: {', '.join(available())}")
    parser.add_argument("bench_args", nargs=argparse.REMAINDER, help="arguments for the benchmark")
    parser.set_defaults(func=_run)
