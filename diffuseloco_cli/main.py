"""The `diffuseloco` command line: one entry point, one subcommand per job.

Run `diffuseloco --help`. Each package adds its own subcommands through a `register(subparsers)`
function in its `cli` module, listed explicitly below; the cross-package providers are registered
in `diffuseloco_cli.wiring`. Heavy imports (torch, mujoco, onnxruntime, zenoh) happen inside the
command functions, so `--help` stays fast and a server install never imports torch.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from pydantic import Field, field_validator

from diffuseloco_cli import bench_cmd
from diffuseloco_cli.wiring import register_components
from protocol.settings import EnvSettings, SettingsError, add_arguments, load
from protocol.version import PACKAGE_VERSION, PROTOCOL_VERSION
from robot_client import cli as robot_cli
from server import cli as server_cli
from sim import cli as sim_cli
from trainer import cli as trainer_cli

# Packages that contribute subcommands, in the order `--help` lists them.
_COMMAND_MODULES = (
    sim_cli,  # collect, dataset, eval, diagnose
    trainer_cli,  # train, export
    server_cli,  # serve
    robot_cli,  # robot, record, demo
    bench_cmd,  # bench
)


class CommandSettings(EnvSettings):
    """The options of `diffuseloco` itself, given before the subcommand."""

    log_level: str = Field("INFO", description="logging level")

    @field_validator("log_level")
    @classmethod
    def _known_level(cls, value: str) -> str:
        levels = logging.getLevelNamesMapping()
        if value.upper() not in levels:
            raise ValueError(f"`log_level` must be one of {sorted(levels)}. Got {value!r}.")
        return value.upper()


def _version(_: argparse.Namespace) -> int:
    print(f"diffuseloco {PACKAGE_VERSION} (protocol {PROTOCOL_VERSION})")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="diffuseloco",
        description="DiffuseLoco: diffusion-policy locomotion control service for a Unitree Go1.",
    )
    add_arguments(parser, CommandSettings)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    version = sub.add_parser("version", help="print the package and protocol versions")
    version.set_defaults(func=_version)
    for module in _COMMAND_MODULES:
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    given = {"log_level": args.log_level} if "log_level" in vars(args) else {}
    try:
        options = load(CommandSettings, given)
    except SettingsError as exc:
        print(f"diffuseloco: {exc}", file=sys.stderr)
        return 2
    logging.basicConfig(
        level=options.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    register_components()
    try:
        return int(args.func(args) or 0)
    except SettingsError as exc:  # a bad flag, variable or config-file value: one line, exit 2
        print(f"{args.settings_prog}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
