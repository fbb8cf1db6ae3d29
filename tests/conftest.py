"""Shared helpers: the reference data, from the package's copy (``mpsflow/studies/data``); and
Hypothesis's folder (its example database and caches, by default ``.hypothesis/`` in the working
directory) in a temporary folder, removed at the end, so that the tests write only into
temporary folders."""

from __future__ import annotations

import shutil
import tempfile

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


_HYPOTHESIS_HOME = pytest.StashKey[str]()


def pytest_configure(config: pytest.Config) -> None:
    try:
        from hypothesis.configuration import set_hypothesis_home_dir
    except ImportError:  # hypothesis is only needed by the fuzz tests
        return
    config.stash[_HYPOTHESIS_HOME] = tempfile.mkdtemp(prefix="mpsflow-hypothesis-")
    set_hypothesis_home_dir(config.stash[_HYPOTHESIS_HOME])


def pytest_unconfigure(config: pytest.Config) -> None:
    home = config.stash.get(_HYPOTHESIS_HOME, None)
    if home is not None:
        shutil.rmtree(home, ignore_errors=True)
