"""Shared helpers: the reference data, from the package's copy (``mpsflow/studies/data``)."""

from __future__ import annotations

import numpy as np
import pytest

from mpsflow.files import read_csv as _read_csv
from mpsflow.studies import DATA


def read_csv(name: str) -> dict[str, np.ndarray]:
    """Columns of a reference CSV in :data:`DATA` (its comment lines, ``#``, skipped)."""
    path = DATA / name
    if not path.exists():
        pytest.fail(f"reference data {path} is missing")
    return _read_csv(path)
