"""The `zerotilt` command line. Each sub-command is registered by its own module."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from companion import __version__
from companion.config.errors import ConfigError
from companion.config.loader import load_config
from companion.io.log_setup import configure_logging

__all__ = ["build_parser", "logging_settings", "main"]

# Modules that provide `register(subparsers)`; each adds one top-level sub-command.
COMMAND_MODULES: tuple[str, ...] = (
    "companion.config.cli",
    "benchmarks.cli",
    "sitl_sim.cli",
    "companion.replay.cli",
    "companion.launch.cli",
    "sitl_sim.campaign.cli",
    "benchmarks.results_readme",
    "companion.kit.cli",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered sub-command."""
    parser = argparse.ArgumentParser(
        prog="zerotilt",
        description="Land a multirotor on a rolling boat deck: MPC-NE over MAVLink, from vision alone.",
    )
    parser.add_argument("--version", action="version", version=f"zerotilt {__version__}")
    parser.add_argument(
        "--log-level",
        default=None,
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
        help="override [logging] level",
    )
    parser.add_argument("--log-json", action="store_true", help="log JSON lines instead of key=value text")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def logging_settings(args: argparse.Namespace) -> tuple[str, bool]:
    """(level, json_lines): the command line's flags over ``[logging]`` of the sub-command's
    ``--config`` file over the defaults. A file that does not load gives the defaults here; the
    sub-command reports its problems."""
    level, json_lines = "INFO", False
    path = getattr(args, "config", None)
    if path:
        try:
            section = load_config(path).logging
        except ConfigError:
            section = None
        if section is not None:
            level, json_lines = section.level, section.json_lines
    return args.log_level or level, bool(args.log_json) or json_lines


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    level, json_lines = logging_settings(args)
    configure_logging(level, json_lines=json_lines)
    status: int = args.func(args)
    return status


if __name__ == "__main__":
    sys.exit(main())
