"""The ``mpsflow`` command line: one module per subcommand.

Each module listed in :data:`MODULES` defines ``NAME``, ``HELP`` and ``add_arguments(parser)``
and ``main(args)``; :func:`mpsflow.cli.main` builds the parser from them.
"""

from __future__ import annotations

import argparse
from typing import Callable

MODULES = ["seepage", "paper", "run", "study"]
"""Subcommand modules, in the order ``mpsflow --help`` lists them."""


def medium_name(names: list[str]) -> Callable[[str], str]:
    """An argparse ``type`` for a medium of Table 1 that takes either spelling — ``gravel1`` or
    ``gravel_1``, any case — and gives the one in ``names`` (the command's own spelling)."""
    by_key = {n.replace("_", "").lower(): n for n in names}

    def parse(text: str) -> str:
        key = text.replace("_", "").replace("-", "").lower()
        if key not in by_key:
            raise argparse.ArgumentTypeError(f"{text!r} is not a medium of the paper: {', '.join(names)} (with or without '_')")
        return by_key[key]

    return parse
