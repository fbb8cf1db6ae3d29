"""``mpsflow`` (also ``python -m mpsflow``): the command line. ``mpsflow --help`` lists the
subcommands; with none, it runs ``mpsflow seepage`` (the main job: the paper's seepage case)."""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Optional

from .commands import MODULES


def parser() -> argparse.ArgumentParser:
    from . import __version__

    top = argparse.ArgumentParser(prog="mpsflow", description=__doc__)
    top.add_argument("--version", action="version", version=f"mpsflow {__version__}")
    sub = top.add_subparsers(dest="command", metavar="COMMAND")
    for name in MODULES:
        module = importlib.import_module(f"mpsflow.commands.{name}")
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(func=module.main)
    return top


def main(argv: Optional[list[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    top = parser()
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help", "--version")):
        argv = ["seepage", *argv]  # the main job
    args = top.parse_args(argv)
    result = args.func(args)
    return int(result or 0)
