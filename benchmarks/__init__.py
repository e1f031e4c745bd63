"""Benchmarks: micro-benchmarks run as `python -m benchmarks.<name>`; comparisons of planners,
predictors and scenarios as `bash benchmarks/<name>.sh` (Hydra multiruns, one table each)."""

from __future__ import annotations

import argparse
from pathlib import Path


def named_folders(parser: argparse.ArgumentParser, option: str, items: list[str]) -> dict[str, Path]:
    """`NAME=DIR` arguments of `option` -> {NAME: DIR}, in order; a malformed or repeated name is a usage error."""
    named = {}
    for item in items:
        name, sep, folder = item.partition("=")
        if not sep or not name or not folder:
            parser.error(f"{option}: expected NAME=DIR, got {item!r}")
        if name in named:
            parser.error(f"{option}: {name!r} given twice")
        named[name] = Path(folder)
    return named
