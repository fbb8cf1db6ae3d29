"""Sweeps: many cases run in parallel — local processes by default, or a Dask cluster — with
results cached on disk so an interrupted sweep resumes where it stopped.

``mpsflow.sweep(cases, ...)`` (this module's :func:`sweep`; import the rest with
``from mpsflow.sweep import Table, case_key``)::

    import mpsflow as mf
    rows = mf.sweep(
        [{"case": "paper_seepage", "h2": h2, "until": 5.0} for h2 in (0.15, 0.2, 0.25)],
        function=mf.cases.seepage_results,     # sim -> dict, a module-level function
        cache="sweep-cache",
    )
    rows.frame()                               # a pandas DataFrame, if pandas is installed

A case is one of:

* a dict naming a function of :mod:`mpsflow.cases` — ``{"case": "paper_seepage", "h2": 0.2,
  "until": 5}``: the other keys but ``until`` are its arguments (``"medium"`` may name a medium of
  :data:`mpsflow.scenefile.MEDIA`); ``until`` [s] is required;
* a dict naming a scene file or a shipped case — ``{"file": "dam_break", "until": 0.2}``
  (``until`` optional: default the file's ``[run] until``);
* a :class:`~mpsflow.scenefile.Case` (its ``until`` is required), or the path of a scene file.

Each row of the result holds the case's parameters, what ``function(sim)`` returned at the end
of the run (default :func:`summary`; a Case's probes add their last values), ``error`` (None, or
``"UnstableError: ..."`` if the run failed — the sweep goes on), ``cached`` (True if the row came
from the cache), ``key`` (its cache key) and ``wall_s``.

Caching: the key is a SHA-256 hash of the stable JSON of the case description, the result
function's qualified name and the package version; the row is written to ``<cache>/<key>.json``
atomically as soon as the case finishes. A case whose file exists is not run again. Rows of
cases that failed with an :class:`~mpsflow.MpsError` (e.g. an unstable run: deterministic) are
cached too; rows of other exceptions (a bug, a lost worker) are not, so they run again.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping, Optional, Union

import numpy as np

from .errors import MpsError, invalid

if TYPE_CHECKING:
    from .scenefile import Case

__all__ = ["sweep", "summary", "Table", "case_key", "case_functions", "describe"]

CaseLike = Union[Mapping[str, Any], "Case", str, Path]


class Table(list):
    """The rows of a sweep (a list of dicts, in the order of the cases), with helpers."""

    def column(self, name: str) -> np.ndarray:
        """The values of one column (NaN where a row lacks it) as a numpy array."""
        return np.array([row.get(name, math.nan) for row in self])

    def frame(self) -> Any:
        """The rows as a :class:`pandas.DataFrame` (needs pandas, which mpsflow does not require)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Table.frame() needs pandas (pip install pandas); the rows are a list of dicts") from e
        return pd.DataFrame(list(self))


def summary(sim: Any) -> dict[str, Any]:
    """The default result of a sweep case: final ``time`` [s], ``steps``, ``particles``,
    ``fluid`` (fluid particle count), ``max_speed`` [m/s] of the fluid, and ``front`` (the surge
    front, largest fluid x [m])."""
    fluid = sim.fluid
    speed = np.linalg.norm(sim.velocities[fluid], axis=1)
    return {
        "time": float(sim.time),
        "steps": int(sim.steps),
        "particles": int(len(sim.kind)),
        "fluid": int(fluid.sum()),
        "max_speed": float(speed.max()) if len(speed) else math.nan,
        "front": float(sim.surge_front()),
    }


def describe(case: CaseLike) -> dict[str, Any]:
    """The plain-data description of a case that a sweep runs and hashes: a dict case as given
    (checked), a Case or a scene file as ``{"scenefile": <its data>, "name": ..., "until": ...}``."""
    from .scenefile import Case, load

    if isinstance(case, (str, Path)):
        case = load(case)
    if isinstance(case, Case):
        if case.until is None:
            raise invalid(f"case {case.name}: run.until", None, "an end time for each case of a sweep")
        return {"scenefile": case.to_dict(), "name": case.name, "until": float(case.until)}
    if not isinstance(case, Mapping):
        raise invalid("case", type(case).__name__, "a dict, an mpsflow.scenefile.Case or a scene file path")
    d = dict(case)
    if ("case" in d) == ("file" in d):
        raise invalid("case", d, "a dict with either 'case' (a function of mpsflow.cases) or 'file' (a scene file)")
    if "file" in d:
        c = load(d["file"])
        until = d.get("until", c.until)
        if until is None:
            raise invalid(f"{d['file']}: until", None, "an end time (in the dict or the file's [run] table)")
        unknown = set(d) - {"file", "until"}
        if unknown:
            raise invalid("case keys", sorted(unknown), "only 'file' and 'until' with a scene file")
        return {"scenefile": c.to_dict(), "name": c.name, "until": float(until), "file": str(d["file"])}

    name = d["case"]
    if name not in case_functions():
        raise invalid("case", name, "the name of a case function of mpsflow.cases: " + ", ".join(case_functions()))
    if "until" not in d:
        raise invalid(f"{name}: until", None, "an end time in seconds")
    try:
        json.dumps(d, sort_keys=True, allow_nan=True)
    except TypeError:
        raise invalid(f"{name} parameters", d, "plain values (numbers, strings, lists) — name media by string") from None
    return d


def case_functions() -> list[str]:
    """The names of the case functions of :mod:`mpsflow.cases` (those returning a Simulation)
    that a dict case may name."""
    from . import cases as _cases

    return [
        n
        for n, f in vars(_cases).items()
        if inspect.isfunction(f)
        and f.__module__ == _cases.__name__
        and not n.startswith("_")
        and inspect.signature(f).return_annotation in ("Simulation", "'Simulation'")
    ]


def case_key(description: Mapping[str, Any], function: Optional[Callable] = None) -> str:
    """The cache key of a case: SHA-256 (hex) of the stable JSON (sorted keys) of its
    description, the result function's qualified name and the mpsflow version."""
    from . import __version__

    blob = json.dumps(
        {"case": description, "function": _function_name(function), "version": __version__},
        sort_keys=True,
        separators=(",", ":"),
        allow_nan=True,
    )
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def _function_name(function: Optional[Callable]) -> str:
    f = summary if function is None else function
    return f"{getattr(f, '__module__', '?')}.{getattr(f, '__qualname__', repr(f))}"


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    return v


def _simulate(description: Mapping[str, Any], function: Optional[Callable]) -> dict[str, Any]:
    """Runs one described case; returns the result fields."""
    from .output import Recorder
    from .scenefile import MEDIA, from_dict

    f = summary if function is None else function
    if "scenefile" in description:
        case = from_dict(description["scenefile"], name=description.get("name", "case"))
        sim = case.simulation()
        recorder = Recorder(None, case.probes, csv=False)
        recorder(sim)
        until = float(description["until"])
        every = case.every if case.every is not None else until / 100
        sim.run(until=until, every=every, callback=recorder)
        recorder.finish(sim)
        return {**recorder.last(), **dict(f(sim))}
    from . import cases as _cases

    kwargs = {k: v for k, v in description.items() if k not in ("case", "until")}
    if isinstance(kwargs.get("medium"), str):
        if kwargs["medium"] not in MEDIA:
            raise invalid("medium", kwargs["medium"], "one of " + ", ".join(MEDIA))
        kwargs["medium"] = MEDIA[kwargs["medium"]]
    sim = getattr(_cases, description["case"])(**kwargs)
    sim.run(until=float(description["until"]))
    return dict(f(sim))


def _run_one(description: Mapping[str, Any], function: Optional[Callable]) -> dict[str, Any]:
    """Runs one case and returns ``{"result": ..., "error": ..., "cacheable": ..., "wall_s": ...}``
    (never raises for an error of the case itself)."""
    start = time.perf_counter()
    try:
        result, error, cacheable = _plain(_simulate(description, function)), None, True
    except MpsError as e:
        result, error, cacheable = {}, f"{type(e).__name__}: {e}", True
    except Exception as e:  # noqa: BLE001 - recorded in the row, not lost
        result, error, cacheable = {}, f"{type(e).__name__}: {e}", False
    return {"result": result, "error": error, "cacheable": cacheable, "wall_s": time.perf_counter() - start}


def _label(description: Mapping[str, Any]) -> dict[str, Any]:
    if "scenefile" in description:
        return {"case": description.get("name", "case"), "until": description["until"]}
    return dict(description)


def sweep(
    cases: Iterable[CaseLike],
    processes: Optional[int] = None,
    scheduler: Any = None,
    cache: Optional[Union[str, Path]] = None,
    function: Optional[Callable[[Any], Mapping[str, Any]]] = None,
    progress: bool = False,
) -> Table:
    """Runs many cases and returns one row per case, in order.

    Parameters
    ----------
    cases : iterable
        Dicts naming a case function (``{"case": "paper_seepage", "h2": 0.2, "until": 5}``) or a
        scene file (``{"file": "dam_break", "until": 0.2}``), :class:`~mpsflow.scenefile.Case`
        objects or scene-file paths (see the module documentation).
    processes : int, optional
        Local worker processes (default ``os.cpu_count()``), started fresh ("spawn": the
        ``function`` must be importable by name); 1 runs the cases one after another in this
        process. Ignored with a ``scheduler``.
    scheduler : str or dask.distributed.Client, optional
        Run on a Dask cluster instead: a scheduler address (``"tcp://host:8786"``, a client is
        opened and closed here) or a connected Client. Needs ``pip install 'mpsflow[cluster]'``;
        the workers need mpsflow installed.
    cache : path, optional
        Folder of cached rows (created if missing). Cases already in it are not run again.
    function : callable, optional
        ``function(sim) -> dict`` evaluated at the end of each run, e.g.
        :func:`mpsflow.cases.seepage_results`; default :func:`summary`. Must be a module-level
        function (it is sent to the worker processes) returning plain values or numpy arrays.
    progress : bool
        A progress bar over the finished cases.

    Returns
    -------
    Table
        A list of dicts, one per case in the order given: the case's parameters, the results,
        ``error`` (None or ``"<Exception>: message"``), ``cached``, ``key``, ``wall_s``.
        ``Table.frame()`` makes a pandas DataFrame when pandas is installed.

    Raises
    ------
    InvalidParameterError
        If a case cannot be described (unknown case function, missing ``until``, ...) — before
        anything runs. Errors while a case runs are recorded in its row instead.
    """
    descriptions = [describe(c) for c in cases]
    keys = [case_key(d, function) for d in descriptions]
    folder = None if cache is None else Path(cache)
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
    rows: list[Optional[dict[str, Any]]] = [None] * len(descriptions)
    todo: list[int] = []
    for k, key in enumerate(keys):
        cached = _read_cache(folder, key)
        if cached is not None:
            rows[k] = {**cached, "cached": True}
        else:
            todo.append(k)

    def finish(k: int, outcome: Mapping[str, Any]) -> None:
        row = {**_label(descriptions[k]), **outcome["result"], "error": outcome["error"], "key": keys[k], "wall_s": outcome["wall_s"]}
        if folder is not None and outcome["cacheable"]:
            from .files import atomic_write

            atomic_write(
                folder / f"{keys[k]}.json",
                json.dumps(
                    {"key": keys[k], "case": descriptions[k], "function": _function_name(function), "row": row}, allow_nan=True, indent=1
                ),
            )
        rows[k] = {**row, "cached": False}

    bar = None
    if progress and todo:
        from .progress import bar as progress_bar

        bar = progress_bar(total=len(todo), unit="case", desc="sweep")
    try:
        if not todo:
            pass
        elif scheduler is not None:
            _on_dask(scheduler, todo, descriptions, function, finish, bar)
        elif processes == 1:
            for k in todo:
                finish(k, _run_one(descriptions[k], function))
                if bar is not None:
                    bar.update(1)
        else:
            if processes is not None and not (isinstance(processes, int) and processes >= 1):
                raise invalid("processes", processes, "None (all cores) or a number of processes ≥ 1")
            # fresh interpreters (spawn), not forks: a fork of a process whose engine has started
            # its thread pool would inherit a pool without threads
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=min(processes or os.cpu_count() or 1, len(todo)), mp_context=context) as pool:
                futures = {pool.submit(_run_one, descriptions[k], function): k for k in todo}
                for future in as_completed(futures):
                    finish(futures[future], future.result())
                    if bar is not None:
                        bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return Table(rows)  # type: ignore[arg-type]


def _on_dask(scheduler: Any, todo: list[int], descriptions: list, function: Optional[Callable], finish: Callable, bar: Any) -> None:
    try:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("a sweep on a Dask cluster needs dask.distributed: pip install 'mpsflow[cluster]'") from e
    own = not isinstance(scheduler, Client)
    client = Client(scheduler) if own else scheduler
    try:
        futures = client.map(_run_one, [descriptions[k] for k in todo], function=function, pure=False)
        index = {f.key: k for f, k in zip(futures, todo)}
        for future in dask_completed(futures):
            finish(index[future.key], future.result())
            if bar is not None:
                bar.update(1)
    finally:
        if own:
            client.close()


def _read_cache(folder: Optional[Path], key: str) -> Optional[dict[str, Any]]:
    if folder is None:
        return None
    path = folder / f"{key}.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return dict(data["row"]) if data.get("key") == key else None
    except (FileNotFoundError, ValueError, KeyError, TypeError):
        return None
