"""Files: every writer and reader of the package goes through here.

* **Atomic writes** — :func:`atomic_path` and :func:`atomic_write`: a file is written to a
  temporary name in its folder and moved onto its name with :func:`os.replace` (atomic on one file
  system), so a reader (ParaView, a plot script, a resumed sweep or study) never sees half a file.
  Output CSV series, snapshots, scene-file dumps, checkpoints, the studies' tables and figures all
  use it.
* **CSV** — :func:`write_csv` writes a table at once (atomically, the ``csv`` module's dialect);
  :func:`append_csv` grows a time series by whole rows; :func:`read_rows` reads a table as rows
  of strings and :func:`read_csv` as columns of floats. The readers skip blank lines and comment
  lines (starting with ``#``: the reference data's headers naming their sources).
* **VTK** — :func:`write_vtk` writes points with point data through one writer,
  `meshio <https://github.com/nschloe/meshio>`_: an unstructured grid of vertex cells as VTK XML
  (``.vtu``, and any name but ``.vtk``) or, for a ``.vtk`` name, legacy binary VTK 4.2; ParaView
  and ``meshio.read`` read either. :func:`read_vtk` reads either back (by meshio).
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Optional, Sequence, Union

import numpy as np

__all__ = ["atomic_path", "atomic_write", "write_csv", "append_csv", "read_rows", "read_csv", "write_vtk", "read_vtk"]

PathLike = Union[str, "os.PathLike[str]"]


# --- atomic writes ------------------------------------------------------------------------------
@contextlib.contextmanager
def atomic_path(path: PathLike) -> Iterator[Path]:
    """Context manager giving a temporary path in the folder of ``path`` (created if missing);
    when the block ends without an exception the temporary file is moved onto ``path``
    (:func:`os.replace`, atomic on one file system), otherwise it is removed. The temporary name
    keeps the suffix of ``path`` (so a writer that picks its format by suffix picks the right one)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, os.fspath(path))
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def atomic_write(path: PathLike, data: Union[str, bytes]) -> Path:
    """Writes ``data`` (text as UTF-8, or bytes) to ``path`` atomically (flushed and synced before
    the rename); returns the path."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
    return Path(path)


# --- CSV ----------------------------------------------------------------------------------------
def _csv_text(columns: Optional[Sequence[str]], rows: Iterable[Any], lineterminator: str) -> str:
    """The CSV text of ``rows`` (sequences of cells, or mappings read by ``columns``, a missing
    key an empty cell), after the header ``columns`` (None: no header). Cells are formatted by the
    ``csv`` module (``str``, ``repr`` for floats), quoted where they hold a comma or a quote."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator=lineterminator)
    if columns is not None:
        w.writerow(columns)
    for row in rows:
        w.writerow([row.get(c, "") for c in columns] if isinstance(row, Mapping) and columns is not None else row)
    return buf.getvalue()


def write_csv(path: PathLike, columns: Sequence[str], rows: Iterable[Any]) -> Path:
    """Writes a table as CSV at ``path``, atomically: the header ``columns``, then one line per
    row — a sequence of cells, or a mapping whose cells are taken by column name (a missing name
    gives an empty cell, other keys are ignored). Lines end in CRLF (the ``csv`` module's dialect).
    Returns the path."""
    return atomic_write(path, _csv_text(columns, rows, "\r\n"))


def _cell(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return str(int(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return repr(float(v))


def append_csv(path: PathLike, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> Path:
    """Appends numeric ``rows`` to the CSV file ``path``, creating it with the header ``columns``
    (atomically) if it does not exist. The rows go in one ``write`` call on the file opened in
    append mode, then flushed, so the file holds whole rows after every call. Floats are written
    with full precision (``repr``), booleans as 0/1; lines end in LF."""
    p = Path(path)
    if not p.exists():
        atomic_write(p, _csv_text(columns, (), "\n"))
    if rows:
        text = _csv_text(None, ([_cell(v) for v in row] for row in rows), "\n")
        with open(p, "a", encoding="utf-8") as f:
            f.write(text)
            f.flush()
    return p


def _records(path: PathLike) -> tuple[list[str], list[list[str]]]:
    """The header and the records of a CSV file, blank lines and comment lines (``#``) skipped."""
    with open(path, newline="", encoding="utf-8") as f:
        records = [r for r in csv.reader(line for line in f if line.strip() and not line.startswith("#")) if r]
    return (records[0], records[1:]) if records else ([], [])


def read_rows(path: PathLike) -> list[dict[str, str]]:
    """The rows of a CSV table (a header line, then records) as dicts of strings keyed by the
    header (a short record lacks the last keys); blank and comment (``#``) lines are skipped."""
    header, records = _records(path)
    return [dict(zip(header, r)) for r in records]


def read_csv(path: PathLike) -> dict[str, np.ndarray]:
    """The columns of a numeric CSV file — a series written by :func:`append_csv` (or a
    :class:`~mpsflow.output.Recorder`), a reference data file — as column name → float array;
    blank and comment (``#``) lines are skipped."""
    header, records = _records(path)
    values = np.array([[float(c) for c in r] for r in records], dtype=float).reshape(-1, len(header))
    return {h: values[:, k] for k, h in enumerate(header)}


# --- VTK ----------------------------------------------------------------------------------------
def _pad3(a: Any) -> np.ndarray:
    """(N, 2) or (N, 3) → (N, 3): VTK points and vectors have three components (2-D: the
    simulation's vertical axis stays the second component, the third is 0)."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 2 and a.shape[1] == 3:
        return np.ascontiguousarray(a)
    return np.column_stack([a, np.zeros((len(a), 3 - a.shape[1]))])


#: meshio's writer of each format: VTK XML, and legacy VTK 4.2 (read by every ParaView and VisIt;
#: meshio's default legacy version, 5.1, needs a reader of VTK 9 or newer)
_MESHIO_FORMAT = {"vtu": "vtu", "vtk": "vtk42"}


def _vtk_format(path: PathLike) -> str:
    return "vtk" if Path(path).suffix.lower() == ".vtk" else "vtu"


def write_vtk(
    path: PathLike, points: Any, point_data: Mapping[str, Any], title: Optional[str] = None, format: Optional[str] = None
) -> Path:
    """Writes ``points`` ((N, 2) or (N, 3) [m]; 2-D gets a third coordinate 0) with
    ``point_data`` (name → (N,) or (N, 3) array; (N, 2) vectors padded like the points) as one
    vertex cell per point, atomically, by `meshio <https://github.com/nschloe/meshio>`_ (the one
    VTK writer of the package). ``format`` ``"vtu"`` (the default for any name but ``.vtk``)
    gives VTK XML (binary, zlib-compressed); ``"vtk"`` (the default for a ``.vtk`` name) legacy
    binary VTK 4.2. Both are read back exactly by :func:`read_vtk` (``meshio.read``) and by
    ParaView. ``title`` is no longer written (meshio writes its own header; the legacy title
    line held it before): passing one warns (DeprecationWarning). Returns the path."""
    fmt = _vtk_format(path) if format is None else format
    if fmt not in _MESHIO_FORMAT:
        raise ValueError(f"format {format!r}: 'vtu' or 'vtk'")
    if title is not None:
        warnings.warn("write_vtk: title is no longer written (meshio writes the header)", DeprecationWarning, stacklevel=2)
    import meshio

    pts = _pad3(points)
    data = {k: _pad3(v) if np.ndim(v) == 2 else np.asarray(v) for k, v in point_data.items()}
    mesh = meshio.Mesh(pts, [("vertex", np.arange(len(pts), dtype=np.int64).reshape(-1, 1))], point_data=data)
    with atomic_path(path) as tmp:
        meshio.write(str(tmp), mesh, file_format=_MESHIO_FORMAT[fmt])
    return Path(path)


def read_vtk(path: PathLike, format: Optional[str] = None) -> Any:
    """A file of :func:`write_vtk` read back by meshio (``format`` as there: by default legacy
    ``"vtk"`` for a ``.vtk`` name, ``"vtu"`` otherwise): a ``meshio.Mesh`` with ``points`` (N, 3)
    and ``point_data``, in the machine's byte order (legacy VTK stores big-endian), scalars as
    (N,) arrays."""
    import meshio

    mesh = meshio.read(os.fspath(path), file_format=_vtk_format(path) if format is None else format)
    mesh.points = mesh.points.astype(mesh.points.dtype.newbyteorder("="))
    mesh.point_data = {
        k: (v[:, 0] if v.ndim == 2 and v.shape[1] == 1 else v).astype(v.dtype.newbyteorder("=")) for k, v in mesh.point_data.items()
    }
    return mesh
