"""Output for ParaView and for analysis: particle snapshots (VTK XML ``.vtu``, one file per
snapshot, with a ``.pvd`` collection listing them with their times) and probe time series (CSV).

Every file is written atomically (:mod:`mpsflow.files`, whose :func:`atomic_path`,
:func:`atomic_write`, :func:`append_csv` and :func:`read_csv` this module also offers): to a
temporary file in the same folder, then moved onto its name with :func:`os.replace`, so a reader
(ParaView, a plot script, a resumed sweep) never sees a half-written file. CSV time series grow by appending: the header is written atomically when the
file is created, and each record is appended as whole rows in a single ``write`` call on a file
opened in append mode, then flushed, so the file holds whole rows after every record.

Snapshots are written with `meshio <https://github.com/nschloe/meshio>`_ (a well-kept VTK XML
writer: binary, zlib-compressed, read by ParaView and by ``meshio.read``).

Typical use, through :meth:`mpsflow.scenefile.Case.run` or by hand::

    rec = Recorder("out", probes=[probes.SurgeFront(name="front")], vtk_every=0.05)
    rec(sim)                                   # the initial state
    sim.run(until=1.0, every=0.01, callback=rec)
    rec.finish(sim)                            # the final state, if not recorded yet
"""

from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path
from typing import Any, Optional, Sequence, Union
from xml.sax.saxutils import quoteattr

import numpy as np

from .errors import invalid
from .files import _pad3, append_csv, atomic_path, atomic_write, read_csv, write_vtk
from .probes import Probe
from .scene import FLUID

__all__ = ["atomic_path", "atomic_write", "snapshot_fields", "write_snapshot", "write_pvd", "append_csv", "read_csv", "Recorder"]

PathLike = Union[str, "os.PathLike[str]"]


def snapshot_fields(sim: Any, fluid_only: bool = False) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The points (N, 3) [m] and point data of a snapshot: ``velocity`` (N, 3) [m/s],
    ``speed`` [m/s], ``pressure`` [Pa], ``kind`` (0 fluid, 1 wall, 2 dummy, 3 inflow),
    ``porosity`` and ``number_density`` (quantities of the last step: NaN before the first step
    where the engine has not computed them yet; the number density is 0 at dummies)."""
    kind = np.asarray(sim.kind)
    keep = kind == FLUID if fluid_only else np.ones(len(kind), dtype=bool)
    v = _pad3(np.asarray(sim.velocities)[keep])

    def per_step(values: Any) -> np.ndarray:
        a = np.asarray(values, dtype=float)
        return a[keep] if len(a) == len(kind) else np.full(int(keep.sum()), np.nan)

    data = {
        "velocity": v,
        "speed": np.linalg.norm(v, axis=1),
        "pressure": np.asarray(sim.pressure, dtype=float)[keep],
        "kind": kind[keep].astype(np.int32),
        "porosity": per_step(sim.porosity),
        "number_density": per_step(sim.number_density),
    }
    return _pad3(np.asarray(sim.positions)[keep]), data


def write_snapshot(sim: Any, path: PathLike, fluid_only: bool = False) -> Path:
    """Writes the particles of ``sim`` as a VTK XML unstructured grid (``.vtu``): points with one
    vertex cell each and the point data of :func:`snapshot_fields` (:func:`mpsflow.files.write_vtk`).
    Atomic. Returns the path."""
    points, data = snapshot_fields(sim, fluid_only)
    return write_vtk(path, points, data, format="vtu")


def write_pvd(path: PathLike, entries: Sequence[tuple[float, str]]) -> Path:
    """Writes a ParaView collection (``.pvd``) listing ``entries`` — (time [s], file name relative
    to the .pvd's folder) — atomically. Returns the path."""
    lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
    for t, name in entries:
        lines.append(f'    <DataSet timestep="{float(t)!r}" group="" part="0" file={quoteattr(str(name))}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    return atomic_write(path, "\n".join(lines))


class Recorder:
    """Records a run: probe time series as CSV and particle snapshots as ``.vtu`` + ``.pvd``.

    Call it with the simulation whenever a record is due — as the ``callback`` of
    ``sim.run(until, every=..., callback=recorder)`` — and once before the run (the initial
    state); :meth:`finish` records the final state if the last call was not at the final time.

    Parameters
    ----------
    folder : path
        Where to write (created if missing): ``<probe name>.csv`` for each probe (columns ``t``
        and the probe's columns; a profile probe writes one row per bin per record),
        ``particles_NNNNNN.vtu`` snapshots and ``particles.pvd``. The CSV files and the .pvd of
        an earlier run in the same folder are removed first.
    probes : sequence of Probe
        What to measure at every call (any :mod:`mpsflow.probes` probe; its names a CSV file, so
        no ``/``). The recorder writes ``probe.measure(sim)``; it leaves the probe's own series
        (``probe.times``, ``probe.values``, filled by ``sim.run(probes=...)``) alone.
    vtk_every : float, optional
        Interval between snapshots [s of simulated time]; None or 0: no snapshots. A snapshot is
        written at the first call at or after each multiple of it (so make it a multiple of the
        run's ``every``).
    csv : bool
        Write the probe time series to CSV (they are always kept in :attr:`series`).
    fluid_only : bool
        Snapshots of the fluid particles only (default: all particles, walls included).
    prefix : str
        Name stem of the snapshot files and the .pvd.

    Attributes
    ----------
    series : dict
        Probe name → column name → list of values (``t`` included), as recorded.
    snapshots : list of (float, Path)
        The snapshots written, with their times.
    """

    def __init__(
        self,
        folder: Optional[PathLike],
        probes: Sequence[Probe] = (),
        vtk_every: Optional[float] = None,
        csv: bool = True,
        fluid_only: bool = False,
        prefix: str = "particles",
    ) -> None:
        if vtk_every is not None and not (isinstance(vtk_every, (int, float)) and math.isfinite(vtk_every) and vtk_every >= 0):
            raise invalid("vtk_every", vtk_every, "None, 0 (no snapshots) or an interval > 0 s")
        if not all(isinstance(p, Probe) for p in probes):
            raise invalid("probes", probes, "mpsflow.probes probes")
        names = [p.name for p in probes]
        for name in names:
            if not (isinstance(name, str) and name not in ("", ".", "..") and not any(c in name for c in "/\\\0")):
                raise invalid("probe name", name, "a name usable as a file name (no '/', '\\')")
        if len(set(names)) != len(names):
            raise invalid("probes", names, "probes with distinct names")
        if folder is None and (csv and probes or vtk_every):
            raise invalid("folder", folder, "a folder to write to (or csv=False and no snapshots)")
        self.folder = None if folder is None else Path(folder)
        self.probes = list(probes)
        self.vtk_every = float(vtk_every) if vtk_every else 0.0
        self.csv = bool(csv)
        self.fluid_only = bool(fluid_only)
        self.prefix = prefix
        self.series: dict[str, dict[str, list[float]]] = {p.name: {} for p in self.probes}
        self.snapshots: list[tuple[float, Path]] = []
        self._last_time: Optional[float] = None
        self._next_vtk = 0.0
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
            # a fresh record: the series and the collection of an earlier run in this folder go
            for old in [self.pvd_path] + [self.csv_path(p.name) for p in self.probes]:
                with contextlib.suppress(FileNotFoundError):
                    old.unlink()

    def __call__(self, sim: Any) -> None:
        """Records the probes at the current time, and a snapshot if one is due."""
        t = float(sim.time)
        if self._last_time is not None and t <= self._last_time:
            return  # already recorded at this time
        self._last_time = t
        for probe in self.probes:
            self._record(probe, t, probe.measure(sim))
        if self.vtk_every and t >= self._next_vtk - 0.5 * float(sim.dt):
            self.snapshot(sim)
            while self._next_vtk <= t + 0.5 * float(sim.dt):
                self._next_vtk += self.vtk_every

    def finish(self, sim: Any) -> None:
        """Records the final state (probes and a snapshot) unless already recorded at this time."""
        t = float(sim.time)
        if self._last_time is not None and t <= self._last_time:
            return
        self._last_time = t
        for probe in self.probes:
            self._record(probe, t, probe.measure(sim))
        if self.vtk_every:
            self.snapshot(sim)

    def snapshot(self, sim: Any) -> Path:
        """Writes a snapshot now and rewrites the .pvd collection; returns the .vtu path."""
        assert self.folder is not None
        name = f"{self.prefix}_{len(self.snapshots):06d}.vtu"
        path = write_snapshot(sim, self.folder / name, fluid_only=self.fluid_only)
        self.snapshots.append((float(sim.time), path))
        write_pvd(self.pvd_path, [(t, p.name) for t, p in self.snapshots])
        return path

    @property
    def pvd_path(self) -> Path:
        """The .pvd collection file (exists once a snapshot was written)."""
        assert self.folder is not None
        return self.folder / f"{self.prefix}.pvd"

    def csv_path(self, probe: str) -> Path:
        """The CSV file of the probe named ``probe``."""
        assert self.folder is not None
        return self.folder / f"{probe}.csv"

    def last(self) -> dict[str, float]:
        """The last recorded value of every scalar probe column, as ``"<probe>.<column>"``."""
        out: dict[str, float] = {}
        for probe in self.probes:
            if probe.profile:
                continue
            for column, values in self.series[probe.name].items():
                if column != "t" and values:
                    out[f"{probe.name}.{column}"] = values[-1]
        return out

    def _record(self, probe: Probe, t: float, values: dict) -> None:
        columns = ["t", *values]
        if probe.profile:
            arrays = [np.asarray(values[c], dtype=float).ravel() for c in values]
            n = len(arrays[0]) if arrays else 0
            rows = [[t, *(a[k] for a in arrays)] for k in range(n)]
        else:
            rows = [[t, *values.values()]]
        store = self.series[probe.name]
        for row in rows:
            for c, v in zip(columns, row):
                store.setdefault(c, []).append(v)
        if self.csv and self.folder is not None:
            append_csv(self.csv_path(probe.name), columns, rows)
