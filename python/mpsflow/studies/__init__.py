"""The research harnesses, beside the library: they use :mod:`mpsflow` and the library never
imports them.

* :mod:`mpsflow.studies.paper` — the paper's seepage study (Figs. 5–7, Table 4; ``mpsflow paper``);
* :mod:`mpsflow.studies.accuracy` — accuracy against cost along single knobs (``mpsflow study accuracy``);
* :mod:`mpsflow.studies.stability` — the hard cases under each stabilisation scheme (``mpsflow study stability``);
* :mod:`mpsflow.studies.lin1998` — the Lin (1998) crushed-rock dam break against its measured free surface
  (``python -m mpsflow.studies.lin1998``);
* :mod:`mpsflow.studies.bench` — the benchmarks (``python -m mpsflow.bench``).

The reference data they and the tests read ship with the package in ``mpsflow/studies/data/``
(``DATA``; its README lists the sources, each file's header names its own): :func:`data_file`
finds a file in ``$MPSFLOW_DATA`` if that is set and holds it, else in the package's copy.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

__all__ = ["data_file", "read_data"]  # and DATA, the folder (left out of docs/api.md: its value is a path of this checkout)

DATA = Path(__file__).resolve().parent / "data"
"""The package's copy of the reference data."""


def data_file(name: str) -> Path:
    """The reference data file ``name``: in ``$MPSFLOW_DATA`` if that is set and holds it, else in
    the package's copy (:data:`DATA`); FileNotFoundError naming the folders searched if neither has it."""
    folders = [Path(os.environ["MPSFLOW_DATA"])] if os.environ.get("MPSFLOW_DATA") else []
    folders.append(DATA)
    for folder in folders:
        if (folder / name).is_file():
            return folder / name
    raise FileNotFoundError(f"reference data {name!r} is in none of {', '.join(str(f) for f in folders)}")


def read_data(name: str) -> dict[str, "np.ndarray"]:
    """Columns of the reference CSV ``name`` (:func:`data_file`) as float arrays; the header's
    comment lines (``#``, naming the source) are skipped (:func:`mpsflow.files.read_csv`)."""
    from ..files import read_csv

    return read_csv(data_file(name))
