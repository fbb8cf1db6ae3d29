"""The ``mpsflow`` command line: one module per subcommand.

Each module listed in :data:`MODULES` defines ``NAME``, ``HELP`` and ``add_arguments(parser)``
and ``main(args)``; :func:`mpsflow.cli.main` builds the parser from them.
"""

MODULES = ["seepage", "paper", "run", "study"]
"""Subcommand modules, in the order ``mpsflow --help`` lists them."""
