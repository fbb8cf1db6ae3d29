"""Checkpoints: a :class:`~mpsflow.Simulation` saved to one file and resumed from it.

A checkpoint is an ``.npz`` file (numpy's zip of arrays, read with ``allow_pickle=False``):

- ``meta``: UTF-8 JSON, as uint8 — the format name and version, the scene (every field of the
  :class:`~mpsflow.Scene` dataclass, Boxes, Polygons and Media included), the time step and the
  options the simulation was made with, its resolved ``parameters`` (checked on loading), its
  ``info``, and the engine's scalar state (time, steps, counters);
- one member per array of the engine's state (positions, velocities, pressure, kinds, media,
  the positions the neighbour list was built at, the last step's number density, free-surface
  flags and porosity), and the pressure solver's kept factor where one is (``factor_*``, with
  ``factor_reuse`` > 1), so that a resumed run solves with the same factor;
- ``sha256``: the SHA-256 of all of the above (member names, dtypes, shapes and bytes, in order).

It is written to a temporary file in the target's folder and renamed over the target
(``os.replace``, by :func:`mpsflow.files.atomic_path`), so a checkpoint on disk is always
complete. No pickles: loading a file never runs code from it. Every problem on loading is a :class:`~mpsflow.CheckpointError` that says what is
wrong (missing, not a zip, truncated, checksum mismatch, other format version, not a checkpoint).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import io
import json
import math
import os
from typing import Any

import numpy as np

from .errors import CheckpointError, MpsError
from .files import atomic_path

FORMAT = "mpsflow-checkpoint"
VERSION = 1
#: Engine state entries that are arrays (the others are numbers, kept in ``meta``).
ARRAYS = (
    "positions",
    "velocities",
    "pressure",
    "kinds",
    "medium",
    "neighbor_positions",
    "number_density",
    "on_surface",
    "porosity",
    "solve_counts",
)
#: The pressure solver's kept factor (``factor_reuse`` > 1), in the state only while one is kept.
FACTOR_ARRAYS = (
    "factor_inv_diag",
    "factor_lower_ptr",
    "factor_lower_idx",
    "factor_lower_val",
    "factor_upper_ptr",
    "factor_upper_idx",
    "factor_upper_val",
    "factor_rows",
    "factor_counts",
    "factor_omega",
)


# --- JSON encoding of scenes, options and info ------------------------------------------------
def encode(value: Any, where: str = "value") -> Any:
    """``value`` as JSON data that :func:`decode` turns back into an equal value: numbers,
    strings, None, lists, tuples, dicts with string keys, numpy arrays and scalars, and the
    dataclasses of mpsflow (Scene, Box, Polygon, Medium)."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        # JSON has no inf/nan: tagged
        return x if math.isfinite(x) else {"__float__": repr(x)}
    if isinstance(value, tuple):
        return {"__tuple__": [encode(v, f"{where}[{k}]") for k, v in enumerate(value)]}
    if isinstance(value, list):
        return [encode(v, f"{where}[{k}]") for k, v in enumerate(value)]
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return {"__array__": encode(value.tolist(), where), "dtype": value.dtype.str}
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise TypeError(f"{where}: a dict with keys that are not strings")
        return {"__dict__": {k: encode(v, f"{where}[{k!r}]") for k, v in value.items()}}
    cls = type(value)
    if dataclasses.is_dataclass(value) and cls.__module__.startswith("mpsflow."):
        fields = {f.name: encode(getattr(value, f.name), f"{where}.{f.name}") for f in dataclasses.fields(value)}
        return {"__dataclass__": f"{cls.__module__}:{cls.__qualname__}", "fields": fields}
    raise TypeError(f"{where}: a {cls.__name__}, which a checkpoint cannot store")


def decode(data: Any) -> Any:
    """The inverse of :func:`encode`."""
    if isinstance(data, list):
        return [decode(v) for v in data]
    if not isinstance(data, dict):
        return data
    if "__float__" in data:
        return float(data["__float__"])
    if "__tuple__" in data:
        return tuple(decode(v) for v in data["__tuple__"])
    if "__array__" in data:
        return np.array(decode(data["__array__"]), dtype=np.dtype(data["dtype"]))
    if "__dict__" in data:
        return {k: decode(v) for k, v in data["__dict__"].items()}
    if "__dataclass__" in data:
        module, _, name = data["__dataclass__"].partition(":")
        if not module.startswith("mpsflow."):
            raise ValueError(f"class {data['__dataclass__']} is not one of mpsflow's")
        cls = getattr(importlib.import_module(module), name)
        if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
            raise ValueError(f"{data['__dataclass__']} is not a dataclass")
        fields = {k: decode(v) for k, v in data["fields"].items()}
        init = {f.name for f in dataclasses.fields(cls) if f.init}
        obj = cls(**{k: v for k, v in fields.items() if k in init})
        for k, v in fields.items():
            if k not in init:
                object.__setattr__(obj, k, v)
        return obj
    raise ValueError(f"unknown entry {sorted(data)[:3]}")


def _digest(members: dict[str, np.ndarray]) -> str:
    """SHA-256 of the members other than the checksum, in name order."""
    h = hashlib.sha256()
    for name in sorted(members):
        if name == "sha256":
            continue
        a = np.ascontiguousarray(members[name])
        h.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write_members(path: str, members: dict[str, np.ndarray]) -> None:
    """Writes ``members`` and their checksum as an ``.npz`` at ``path``, atomically."""
    members = dict(members)
    members["sha256"] = np.frombuffer(_digest(members).encode(), dtype=np.uint8)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **members)  # type: ignore[arg-type]  # numpy's stub types the keywords as allow_pickle
            f.flush()
            os.fsync(f.fileno())


def read_members(path: str) -> dict[str, np.ndarray]:
    """The members of a checkpoint file, checksum verified."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise CheckpointError(path, "no such file") from None
    except OSError as e:
        raise CheckpointError(path, f"cannot be read ({e.strerror or e})") from e
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            members = {name: z[name] for name in z.files}
    except Exception as e:  # any failure to parse is a damaged or foreign file
        raise CheckpointError(
            path, f"not a readable checkpoint: the file is truncated, corrupted or of another kind ({type(e).__name__}: {e})"
        ) from e
    if "meta" not in members or "sha256" not in members:
        raise CheckpointError(path, "not an mpsflow checkpoint (an .npz without its 'meta' and 'sha256' entries)")
    try:
        stored = members["sha256"].tobytes().decode("ascii")
    except Exception:
        stored = "?"
    if stored != _digest(members):
        raise CheckpointError(path, "checksum mismatch: the file is corrupted (its SHA-256 is not the one written)")
    return members


def read_meta(path: str, members: dict[str, np.ndarray]) -> dict[str, Any]:
    try:
        meta = json.loads(members["meta"].tobytes().decode("utf-8"))
    except Exception as e:
        raise CheckpointError(path, f"its 'meta' entry is not JSON ({e})") from e
    if not (isinstance(meta, dict) and meta.get("format") == FORMAT):
        raise CheckpointError(path, f"not an mpsflow checkpoint (format {meta.get('format') if isinstance(meta, dict) else meta!r})")
    if meta.get("version") != VERSION:
        raise CheckpointError(path, f"format version {meta.get('version')!r}; this mpsflow reads version {VERSION}")
    return meta


# --- Simulation ---------------------------------------------------------------------------------
def save(sim: Any, path: str) -> str:
    """Writes a checkpoint of ``sim`` (see the module's docstring); returns ``path``."""
    path = os.fspath(path)
    scene, dt, options = sim._init_args
    state = dict(sim._engine.state())
    arrays = {name: np.ascontiguousarray(state.pop(name)) for name in ARRAYS}
    arrays.update({name: np.ascontiguousarray(state.pop(name)) for name in FACTOR_ARRAYS if name in state})
    try:
        meta = {
            "format": FORMAT,
            "version": VERSION,
            "class": f"{type(sim).__module__}:{type(sim).__qualname__}",
            "scene": encode(scene, "scene"),
            "dt": encode(dt),
            "options": encode(options, "options"),
            "parameters": encode(sim.parameters, "parameters"),
            "info": encode(getattr(sim, "info", None), "info"),
            "state": encode(state, "state"),
        }
    except TypeError as e:
        raise CheckpointError(path, f"cannot be written: {e}") from None
    text = json.dumps(meta, allow_nan=False, sort_keys=True)
    arrays["meta"] = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
    write_members(path, arrays)
    return path


def load(cls: Any, path: str) -> Any:
    """The simulation saved at ``path``, as an instance of ``cls``, at the saved step."""
    path = os.fspath(path)
    members = read_members(path)
    meta = read_meta(path, members)
    try:
        scene, dt, options = decode(meta["scene"]), decode(meta["dt"]), decode(meta["options"])
        info, scalars = decode(meta["info"]), decode(meta["state"])
        parameters = meta["parameters"]
        state = {name: members[name] for name in ARRAYS}
        state.update({name: members[name] for name in FACTOR_ARRAYS if name in members})
    except CheckpointError:
        raise
    except Exception as e:
        raise CheckpointError(path, f"its contents cannot be read back ({type(e).__name__}: {e})") from e
    try:
        sim = cls(scene, dt, **options)
    except MpsError as e:
        raise CheckpointError(path, f"its scene and options no longer make a simulation: {e}") from e
    if encode(sim.parameters) != parameters:
        raise CheckpointError(path, "its options resolve to other parameters in this version of mpsflow")
    state.update(scalars)
    try:
        sim._engine.restore(state)
    except MpsError as e:
        raise CheckpointError(path, f"its state does not fit its scene: {e}") from e
    if info is not None:
        sim.info = info
    return sim
