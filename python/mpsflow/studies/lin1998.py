"""The Lin (1998) crushed-rock dam break (h = 0.35 m) as a validation study (issue 15).

``python -m mpsflow.studies.lin1998 --spacing 0.01 --spacing 0.005 --out DIR`` (or
:func:`lin1998_study`) runs :func:`mpsflow.cases.lin1998_dam_break` at each spacing l0 to
t = 1.95 s, takes the free surface at each measured time (the first step at or after it) and
compares it with the experiment's (``lin1998_porous_dambreak_h0.35m_free_surface_olaflow.csv``):
per time, the RMS of (simulated − measured) surface elevation at the measured x positions, over
all of them, inside the dam (0.30 ≤ x ≤ 0.59 m) and outside it, with the mean difference (the
bias) inside and outside; and the same pooled over all five times, which is what the issue bounds
(≤ :data:`BOUND` at l0 ≤ 5 mm, goal ≤ :data:`GOAL`).

The simulated surface is :func:`mpsflow.probes.free_surface` in columns 2 l0 wide, interpolated
linearly to the measured x (held at its end values beyond the water's first and last column).
Why 2 l0 and not one spacing: in the dam the water is thin and its particles scatter off the
lattice, so a column one spacing wide now and then holds no particle, or only one that has
dropped below its neighbours, and the profile gets holes and one-column dips that are lattice
noise, not surface; a column of 2 l0 always holds a column of the lattice. It is still
well under the measured points' spacing (about 25 mm). Its cost: the highest particle of a wider
column sits at its up-slope edge, so on a slope s the profile reads up to s l0 high (at most a few
millimetres, on the steep front at 0.35 s); the CSV also gives the RMS with columns of l0
(``rms_bin_l0``) to show how much that moves the numbers.

Every ``--option key=value`` goes to the :class:`~mpsflow.Simulation` unchanged (numbers, true and
false, JSON lists are parsed), so the study runs as it stands with another porous model once there
is one. Outputs in ``--out``: ``table.md`` (the tables), ``lin1998.csv`` (the numbers, one row
per spacing and time and a row ``all`` per spacing), ``surfaces.csv`` (the simulated profiles) and
``surfaces.png`` (the measured points and the simulated surfaces, one panel per time).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from typing import Any, Optional, Sequence

import numpy as np

from ..files import atomic_path, atomic_write, write_csv
from . import read_data

__all__ = [
    "DATA_FILE",
    "TIMES",
    "BOUND",
    "GOAL",
    "BIN",
    "measured",
    "surface_rms",
    "compare",
    "run",
    "lin1998_study",
    "markdown",
    "plot",
    "write",
    "parse_option",
    "main",
]

DATA_FILE = "lin1998_porous_dambreak_h0.35m_free_surface_olaflow.csv"
"""The measured free surface (``mpsflow/studies/data``)."""
TIMES = (0.35, 0.75, 1.15, 1.55, 1.95)
"""The measured times [s] (the data also hold the initial outline, t = 0)."""
BOUND = 0.010
"""Issue 15's bound on the RMS surface error over all times at l0 ≤ 5 mm [m]."""
GOAL = 0.006
"""Issue 15's goal for the same [m]."""
BIN = 2.0
"""Width of the free-surface columns, in spacings (see the module's docstring)."""
DAM = (0.30, 0.59)
"""The porous dam's x extent [m]."""

COLUMNS = (
    "spacing",
    "options",
    "t",
    "t_sim",
    "rms",
    "rms_inside",
    "rms_outside",
    "bias_inside",
    "bias_outside",
    "points",
    "points_inside",
    "rms_bin_l0",
    "wall_s",
    "error",
)
"""The columns of ``lin1998.csv``: lengths in m, times in s; ``t`` is ``all`` on the pooled row."""


def measured(name: str = DATA_FILE) -> dict[float, tuple[np.ndarray, np.ndarray]]:
    """The measured free surface, per time (0 is the initial outline): time → (x, y) [m], in
    increasing x."""
    d = read_data(name)
    out = {}
    for t in np.unique(d["t_s"]):
        keep = d["t_s"] == t
        x, y = d["x_m"][keep], d["y_m"][keep]
        order = np.argsort(x, kind="stable")
        out[round(float(t), 6)] = (x[order], y[order])
    return out


def _differences(x: np.ndarray, h: np.ndarray, xm: np.ndarray, ym: np.ndarray) -> np.ndarray:
    """Simulated minus measured elevation at the measured ``xm``: the profile (``x``, ``h``)
    interpolated linearly, held at its end values beyond its first and last x."""
    x, h = np.asarray(x, dtype=float), np.asarray(h, dtype=float)
    xm, ym = np.asarray(xm, dtype=float), np.asarray(ym, dtype=float)
    if len(x) == 0:
        return np.full(len(xm), math.nan)
    order = np.argsort(x, kind="stable")
    return np.interp(xm, x[order], h[order]) - ym


def _rms(d: np.ndarray) -> float:
    return float(np.sqrt(np.mean(d**2))) if len(d) else math.nan


def surface_rms(
    x: np.ndarray, h: np.ndarray, xm: np.ndarray, ym: np.ndarray, within: Optional[tuple[float, float]] = None, outside: bool = False
) -> float:
    """RMS of (simulated − measured) surface elevation [m] at the measured points (``xm``, ``ym``),
    the simulated profile (``x``, ``h``) interpolated linearly to ``xm`` (held at its end values
    beyond its first and last x). With ``within`` = (lo, hi) only the points with lo ≤ xm ≤ hi
    count (``outside``: only the others). NaN if no point counts or the profile is empty."""
    d = _differences(x, h, xm, ym)
    if within is not None:
        xm = np.asarray(xm, dtype=float)
        inside = (xm >= within[0]) & (xm <= within[1])
        d = d[~inside] if outside else d[inside]
    return _rms(d)


def compare(x: np.ndarray, h: np.ndarray, xm: np.ndarray, ym: np.ndarray, dam: tuple[float, float] = DAM) -> dict[str, Any]:
    """One snapshot against the measured points: ``rms`` (all points), ``rms_inside`` and
    ``rms_outside`` (the points in the ``dam``, lo ≤ x ≤ hi, and the others), ``bias_inside`` and
    ``bias_outside`` (the mean of simulated − measured there), ``points``, ``points_inside``, and
    ``differences`` (the array, per measured point) [m]."""
    d = _differences(x, h, xm, ym)
    xm = np.asarray(xm, dtype=float)
    inside = (xm >= dam[0]) & (xm <= dam[1])
    return {
        "rms": _rms(d),
        "rms_inside": _rms(d[inside]),
        "rms_outside": _rms(d[~inside]),
        "bias_inside": float(d[inside].mean()) if inside.any() else math.nan,
        "bias_outside": float(d[~inside].mean()) if (~inside).any() else math.nan,
        "points": int(len(d)),
        "points_inside": int(inside.sum()),
        "differences": d,
    }


def _label(options: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in options.items()) if options else "default"


def run(spacing: float, options: Optional[dict[str, Any]] = None, bar: Any = None) -> dict[str, Any]:
    """Runs the case at ``spacing`` with the Simulation ``options`` to the last measured time and
    compares each snapshot (:func:`compare`, columns :data:`BIN` spacings wide). Returns
    ``rows`` (one per measured time, then the pooled row ``t = "all"``, with the keys of
    :data:`COLUMNS`), ``profiles`` (time → the simulated (x, h), with the initial one at 0),
    ``wall_s`` and ``error`` (empty, or where the run went unstable: the times after it are NaN).
    ``bar``: a progress bar advanced by one per snapshot."""
    import mpsflow as mf
    from mpsflow.probes import free_surface

    options = dict(options or {})
    data = measured()
    start = time.perf_counter()
    sim = mf.cases.lin1998_dam_break(spacing=spacing, **options)
    dam = tuple(sim.info["dam"])
    l0 = sim.spacing
    profiles = {0.0: free_surface(sim, bin=BIN * l0)}
    rows: list[dict[str, Any]] = []
    pooled: dict[str, list] = {"all": [], "inside": [], "outside": [], "bin_l0": []}
    error = ""
    for t in TIMES:
        xm, ym = data[t]
        row: dict[str, Any] = {"spacing": spacing, "options": _label(options), "t": t}
        if not error:
            try:
                steps = max(0, math.ceil((t - sim.time) / sim.dt - 1e-9))  # the first step at or after t
                sim.step(steps)
            except mf.UnstableError as e:
                error = f"unstable at t = {e.time:.3f} s ({e.cause})"
        if error:
            row.update({"t_sim": math.nan, "error": error})
            rows.append(row)
            if bar is not None:
                bar.update(1)
            continue
        x, h = free_surface(sim, bin=BIN * l0)
        profiles[t] = (x, h)
        c = compare(x, h, xm, ym, dam)
        d = c.pop("differences")
        inside = (xm >= dam[0]) & (xm <= dam[1])
        pooled["all"].append(d)
        pooled["inside"].append(d[inside])
        pooled["outside"].append(d[~inside])
        x1, h1 = free_surface(sim, bin=l0)
        fine = _differences(x1, h1, xm, ym)
        pooled["bin_l0"].append(fine)
        row.update(c, t_sim=sim.time, rms_bin_l0=_rms(fine), error="")
        rows.append(row)
        if bar is not None:
            bar.update(1)
            bar.set_postfix(l0=spacing, t=t)
    wall = time.perf_counter() - start
    every = {k: np.concatenate(v) if v else np.zeros(0) for k, v in pooled.items()}
    rows.append(
        {
            "spacing": spacing,
            "options": _label(options),
            "t": "all",
            "t_sim": math.nan,
            "rms": _rms(every["all"]),
            "rms_inside": _rms(every["inside"]),
            "rms_outside": _rms(every["outside"]),
            "bias_inside": float(every["inside"].mean()) if len(every["inside"]) else math.nan,
            "bias_outside": float(every["outside"].mean()) if len(every["outside"]) else math.nan,
            "points": int(len(every["all"])),
            "points_inside": int(len(every["inside"])),
            "rms_bin_l0": _rms(every["bin_l0"]),
            "error": error,
        }
    )
    for row in rows:
        row["wall_s"] = wall
    return {"spacing": spacing, "options": options, "rows": rows, "profiles": profiles, "wall_s": wall, "error": error, "info": sim.info}


def lin1998_study(
    spacings: Sequence[float] = (0.01, 0.005), options: Optional[dict[str, Any]] = None, out: Optional[str] = None, progress: bool = True
) -> list[dict[str, Any]]:
    """:func:`run` at each of ``spacings`` with the same Simulation ``options``; returns the runs.
    With ``out`` it writes ``table.md``, ``lin1998.csv``, ``surfaces.csv`` and ``surfaces.png``
    there."""
    bar = None
    if progress:
        from ..progress import bar as progress_bar

        bar = progress_bar(total=len(spacings) * len(TIMES), unit="snapshot", desc="lin1998")
    runs = []
    try:
        for spacing in spacings:
            runs.append(run(spacing, options, bar))
    finally:
        if bar is not None:
            bar.close()
    if out is not None:
        write(runs, out)
    return runs


def _mm(v: Any) -> str:
    return "—" if not isinstance(v, (int, float)) or not math.isfinite(v) else f"{1000 * v:.1f}"


def markdown(runs: Sequence[dict[str, Any]]) -> str:
    """The tables of ``table.md``: per run, the RMS (all points, inside the dam, outside) and the
    mean difference inside and outside at each measured time and pooled, in mm."""
    lines = []
    for r in runs:
        label = _label(r["options"])
        lines.append(
            f"**l0 = {1000 * r['spacing']:g} mm**, options: {label}; wall time {r['wall_s']:.0f} s"
            + (f"; {r['error']}" if r["error"] else "")
            + "\n"
        )
        lines.append(
            "| t [s] | RMS [mm] | RMS in the dam [mm] | RMS outside [mm] | mean in the dam [mm] | mean outside [mm] | points (in the dam) |"
        )
        lines.append("|---|---|---|---|---|---|---|")
        for row in r["rows"]:
            t = "all" if row["t"] == "all" else f"{row['t']:.2f}"
            points = f"{row.get('points', 0)} ({row.get('points_inside', 0)})" if "points" in row else "—"
            cells = [_mm(row.get(k)) for k in ("rms", "rms_inside", "rms_outside", "bias_inside", "bias_outside")]
            if row["t"] == "all":
                t, cells = "**all**", [f"**{c}**" for c in cells]
            lines.append(f"| {t} | " + " | ".join(cells) + f" | {points} |")
        lines.append("")
    return "\n".join(lines)


def plot(runs: Sequence[dict[str, Any]], path: str, dpi: int = 90) -> str:
    """``surfaces.png``: one panel per time (the initial state first), the measured points and the
    simulated surface of each run, the dam shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = measured()
    times = [0.0, *TIMES]
    fig, axes = plt.subplots(3, 2, figsize=(10, 8.4), sharex=True, sharey=True, squeeze=False)
    for ax, t in zip(axes.flat, times):
        ax.axvspan(*DAM, color="0.85", lw=0, label="porous dam")
        for r in runs:
            if t in r["profiles"]:
                x, h = r["profiles"][t]
                ax.plot(x, h, lw=1.3, label=f"l0 = {1000 * r['spacing']:g} mm" + ("" if not r["options"] else f" ({_label(r['options'])})"))
        xm, ym = data[t]
        if t == 0:
            ax.plot(xm, ym, "k--", lw=1, label="measured (initial outline)")
        else:
            ax.plot(xm, ym, "ko", ms=3, label="measured")
        ax.set_title("initial state" if t == 0 else f"t = {t:.2f} s", fontsize=9)
        ax.set_xlim(0, 0.9)
        ax.set_ylim(0, 0.4)
        ax.grid(True, lw=0.3, alpha=0.5)
    for ax in axes[-1]:
        ax.set_xlabel("x [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("surface elevation [m]")
    axes.flat[0].legend(fontsize=7, loc="upper right")
    fig.suptitle("Lin (1998) dam break through crushed rock, h = 0.35 m: free surface", fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    plt.close(fig)
    return path


def write(runs: Sequence[dict[str, Any]], out: str) -> dict[str, str]:
    """Writes ``table.md``, ``lin1998.csv``, ``surfaces.csv`` and ``surfaces.png`` into ``out``
    (each atomically); returns their paths."""
    os.makedirs(out, exist_ok=True)
    paths = {"csv": str(write_csv(os.path.join(out, "lin1998.csv"), COLUMNS, [row for r in runs for row in r["rows"]]))}
    surfaces = [
        {"spacing": r["spacing"], "options": _label(r["options"]), "t": t, "x": xi, "h": hi}
        for r in runs
        for t, (x, h) in r["profiles"].items()
        for xi, hi in zip(x.tolist(), h.tolist())
    ]
    paths["surfaces"] = str(write_csv(os.path.join(out, "surfaces.csv"), ("spacing", "options", "t", "x", "h"), surfaces))
    head = (
        "Lin (1998) dam break through crushed rock, h = 0.35 m (`python -m mpsflow.studies.lin1998`): "
        "RMS of simulated − measured free-surface elevation at the measured x, per time and over all "
        f"times; the dam is 0.30 ≤ x ≤ 0.59 m; free surface in columns of {BIN:g} l0. Issue 15's bound "
        f"over all times at l0 ≤ 5 mm: {1000 * BOUND:g} mm (goal {1000 * GOAL:g} mm).\n\n"
    )
    paths["md"] = os.path.join(out, "table.md")
    atomic_write(paths["md"], head + markdown(runs))
    paths["plot"] = plot(runs, os.path.join(out, "surfaces.png"))
    return paths


def parse_option(text: str) -> tuple[str, Any]:
    """``key=value`` → (key, value): ``true``/``false`` as booleans, ``none`` as None, numbers as
    int or float, JSON lists and objects as such, anything else as the string."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"{text!r}: an option is key=value")
    v = value.strip()
    if v.lower() in ("true", "false"):
        return key, v.lower() == "true"
    if v.lower() == "none":
        return key, None
    for kind in (int, float):
        try:
            return key, kind(v)
        except ValueError:
            pass
    if v[:1] in ("[", "{"):
        try:
            return key, json.loads(v)
        except ValueError:
            pass
    return key, v


def main(argv: Optional[list[str]] = None) -> None:
    """The command line: ``python -m mpsflow.studies.lin1998 [--spacing L0 ...] [--option
    key=value ...] [--out DIR] [--quiet]``."""
    parser = argparse.ArgumentParser(
        prog="python -m mpsflow.studies.lin1998", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--spacing", type=float, action="append", help="particle spacing l0 [m], repeatable (default 0.01 and 0.005)")
    parser.add_argument(
        "--option", type=parse_option, action="append", default=[], metavar="KEY=VALUE", help="a Simulation option, repeatable"
    )
    parser.add_argument("--out", default="lin1998", help="output folder (default lin1998)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    spacings = args.spacing or [0.01, 0.005]
    for s in spacings:
        if not (math.isfinite(s) and s > 0):
            parser.error(f"--spacing {s}: a spacing > 0 m")
    runs = lin1998_study(spacings, dict(args.option), out=args.out, progress=not args.quiet)
    print(markdown(runs))
    for r in runs:
        print(f"l0 = {r['spacing']:g} m: wall time {r['wall_s']:.1f} s")
    print(f"wrote {args.out}/table.md, lin1998.csv, surfaces.csv, surfaces.png")


if __name__ == "__main__":
    main()
