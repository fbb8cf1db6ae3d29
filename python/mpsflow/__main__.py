"""``python -m mpsflow``: the same as the ``mpsflow`` command (see :mod:`mpsflow.cli`)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
