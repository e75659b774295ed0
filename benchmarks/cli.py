"""`zerotilt bench NAME`: every ``benchmarks/bench_<name>.py`` module registers one benchmark."""

from __future__ import annotations

import argparse
import importlib
import pkgutil

import benchmarks

__all__ = ["bench_modules", "register"]


def bench_modules() -> list[str]:
    """Names of the benchmark modules present, sorted."""
    return sorted(
        f"benchmarks.{m.name}"
        for m in pkgutil.iter_modules(benchmarks.__path__)
        if m.name.startswith("bench_")
    )


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add `bench` with one sub-command per benchmark module; nothing when there are none."""
    names = bench_modules()
    if not names:
        return
    parser = subparsers.add_parser("bench", help="run a measured comparison and print its table")
    sub = parser.add_subparsers(dest="bench_command", required=True, metavar="BENCHMARK")
    for name in names:
        importlib.import_module(name).register(sub)
