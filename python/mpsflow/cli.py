"""``mpsflow`` (also ``python -m mpsflow``): the command line. ``mpsflow --help`` lists the
subcommands. The main job is ``mpsflow paper --medium gravel1``: the paper's seepage study for
gravel 1 (seven depths to steady state, a table and a figure). With no subcommand it runs
``mpsflow seepage``: one seepage case of the paper, with a plot of its particles."""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from typing import Optional

from .commands import MODULES

_ROLE = re.compile(r":(?:func|class|mod|meth|attr|data|obj):`~?([^`]+)`")


def plain(text: Optional[str]) -> Optional[str]:
    """A docstring as plain text for ``--help``: reST roles and double backquotes dropped
    (``:mod:`mpsflow.x``` → mpsflow.x, ````--out```` → --out)."""
    if text is None:
        return None
    return _ROLE.sub(r"\1", text).replace("``", "")


def parser() -> argparse.ArgumentParser:
    from . import __version__

    top = argparse.ArgumentParser(prog="mpsflow", description=plain(__doc__))
    top.add_argument("--version", action="version", version=f"mpsflow {__version__}")
    sub = top.add_subparsers(dest="command", metavar="COMMAND")
    for name in MODULES:
        module = importlib.import_module(f"mpsflow.commands.{name}")
        p = sub.add_parser(
            module.NAME, help=plain(module.HELP), description=plain(module.__doc__), formatter_class=argparse.RawDescriptionHelpFormatter
        )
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
