"""The paper's seepage study (Izumi & Mizuta 2018, Figs. 5–7 and Table 4), as functions.

For each medium of Table 1 the seepage box (:func:`mpsflow.cases.paper_seepage`) is run at several
inflow depths h2, each to a steady state, and the mean filtration velocity at the middle section
and at the outflow end is set against the hydraulic gradient i = (h2 − h1)/L. The coefficients of
Forchheimer's law ``i = a u + b u²`` are then fitted to the computed u(i) by least squares and set
beside the input a (= 1/k_s, the paper's computation) and the paper's experimental a (Table 4).

``mpsflow paper`` (see :mod:`mpsflow.commands.paper`) runs it from the command line.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Iterable, Optional, Sequence

import numpy as np

from .. import media as _media
from ..errors import invalid
from ..files import atomic_path, atomic_write, read_rows
from ..files import write_csv as _write_table

MEDIA = {"gravel1": _media.GRAVEL_1, "gravel2": _media.GRAVEL_2, "glass_beads": _media.GLASS_BEADS}
"""The media of Table 1, by the names the command line takes."""

PAPER_TABLE_4 = {"gravel1": (37.0, 4.86), "gravel2": (37.0, 3.41), "glass_beads": (66.7, 5.62)}
"""Table 4 of the paper: coefficient a [s/m] of the computation (1/k_s) and of the experiment."""

DEFAULT_H2 = (0.04, 0.06, 0.10, 0.15, 0.20, 0.25, 0.30)
"""Inflow depths h2 [m] of the sweep (the block is 0.30 m high)."""


@dataclass
class SeepageRun:
    """One steady seepage run: inputs, the steady values (means over the last window) and cost."""

    medium: str
    h2: float
    h1: float
    hydraulic_gradient: float
    u_middle: float
    u_outflow: float
    discharge: float
    discharge_inflow: float
    discharge_outflow: float
    inflow_rate: float
    outflow_rate: float
    converged: bool
    steady_time: float
    simulated_time: float
    wall_time: float
    particles: int
    spacing: float
    dim: int
    u_forchheimer: float = math.nan
    u_darcy: float = math.nan
    surface: list = field(default_factory=list)
    steps: int = 0
    """Time steps taken (0 for a run read back from CSV)."""
    cg_per_step: float = math.nan
    """Mean CG iterations per step of the pressure solve."""


def run_seepage(
    medium: str,
    h2: float,
    spacing: float = 0.01,
    dt: Optional[float] = None,
    dim: int = 2,
    rtol: float = 0.03,
    window: float = 4.0,
    max_time: float = 40.0,
    min_time: float = 6.0,
    progress: bool = False,
    **options,
) -> SeepageRun:
    """Runs the seepage box for one medium and depth h2 to a steady state and returns its results.

    Steady: the discharge through the middle section and the mean velocities at the middle and
    the outflow end change by less than ``rtol`` over ``window`` seconds (after at least
    ``min_time``), or ``max_time`` is reached (``converged`` False). The results are means over
    the last window. Inflow and outflow rates are the particles entering from the inflow buffer
    (net of those the buffer absorbed) and removed at the outflow over that window, times the
    volume a particle stands for (l0^dim, per unit width)."""
    from ..cases import paper_seepage
    from ..probes import seepage_probes, steady

    if medium not in MEDIA:
        raise invalid("medium", medium, f"one of {', '.join(MEDIA)}")
    dt = 1e-3 * spacing / 0.01 if dt is None else dt
    sim = paper_seepage(MEDIA[medium], h2=h2, spacing=spacing, dt=dt, dim=dim, **options)
    probes = seepage_probes(sim)
    rule = steady(
        probes["discharge_middle"],
        probes["u_middle"],
        probes["u_outflow"],
        rtol=rtol,
        window=window,
        max_time=max_time,
        every=0.1,
        min_time=min_time,
    )
    counts: list[tuple[float, int, int]] = []

    def count(s) -> None:
        a, r = s.open_boundary_counts
        counts.append((s.time, a - s.absorbed_at_inflow, r))

    start = time.perf_counter()
    sim.run(until=rule, progress=progress, probes=list(probes.values()), callback=count)
    wall = time.perf_counter() - start
    end = sim.time
    since = end - window
    old = min(counts, key=lambda c: abs(c[0] - since))
    volume = spacing**dim / (sim.info["width"] if dim == 3 else 1.0)
    span = max(end - old[0], 1e-12)
    i = probes["hydraulic_gradient"].mean(since)
    m = MEDIA[medium]
    surface = probes["surface"].values[probes["surface"].times >= since]
    return SeepageRun(
        medium=medium,
        h2=h2,
        h1=probes["h1"].mean(since),
        hydraulic_gradient=i,
        u_middle=probes["u_middle"].mean(since),
        u_outflow=probes["u_outflow"].mean(since),
        discharge=probes["discharge_middle"].mean(since),
        discharge_inflow=probes["discharge_inflow"].mean(since),
        discharge_outflow=probes["discharge_outflow"].mean(since),
        inflow_rate=(counts[-1][1] - old[1]) * volume / span,
        outflow_rate=(counts[-1][2] - old[2]) * volume / span,
        converged=rule.converged,
        steady_time=rule.time if rule.converged else math.nan,
        simulated_time=end,
        wall_time=wall,
        particles=len(sim.positions),
        spacing=spacing,
        dim=dim,
        u_forchheimer=float(m.filtration_velocity(i)) if i > 0 else 0.0,
        u_darcy=m.hydraulic_conductivity * i,
        surface=[float(v) for v in np.nanmean(surface, axis=0)] if len(surface) else [],
        steps=sim.steps,
        cg_per_step=sim.phase_times["cg_iterations"] / max(sim.steps, 1),
    )


def fit_forchheimer(gradient: Sequence[float], velocity: Sequence[float]) -> tuple[float, float]:
    """Least-squares fit of Forchheimer's law ``i = a u + b u²`` (through the origin) to pairs
    (i, u): returns (a [s/m], b [s²/m²])."""
    i = np.asarray(gradient, dtype=float)
    u = np.asarray(velocity, dtype=float)
    ok = np.isfinite(i) & np.isfinite(u)
    if ok.sum() < 2:
        raise invalid("velocity", velocity, "at least two finite (i, u) pairs")
    A = np.column_stack([u[ok], u[ok] ** 2])
    (a, b), *_ = np.linalg.lstsq(A, i[ok], rcond=None)
    return float(a), float(b)


def fit_forchheimer_a(gradient: Sequence[float], velocity: Sequence[float], b: float) -> float:
    """Least-squares fit of a in ``i = a u + b u²`` with b held fixed (the paper's practice: b is
    the model's fitting parameter, set per medium, and Table 4 compares a): returns a [s/m]."""
    i = np.asarray(gradient, dtype=float)
    u = np.asarray(velocity, dtype=float)
    ok = np.isfinite(i) & np.isfinite(u)
    if ok.sum() < 1 or not np.any(u[ok] != 0):
        raise invalid("velocity", velocity, "at least one finite, non-zero (i, u) pair")
    u, i = u[ok], i[ok]
    return float(np.sum(u * (i - b * u**2)) / np.sum(u**2))


def table_4(runs: Iterable[SeepageRun]) -> list[dict]:
    """The Table 4 analogue: per medium, a fitted to the computed u(i) at the middle and at the
    outflow end with b held at its input value (as the paper compares a alone), and the free
    two-parameter fit of a and b, beside the input a and b and the paper's computed and
    experimental a. Over the gradients the box allows (u ≲ 0.02 m/s) the term b u² is only a few
    per cent of i, so b is poorly determined by a free fit and a absorbs any trend of u(i)."""
    runs = list(runs)
    rows = []
    for name in MEDIA:
        mine = [r for r in runs if r.medium == name]
        if len(mine) < 2:
            continue
        i = [r.hydraulic_gradient for r in mine]
        m = MEDIA[name]
        a_mid, b_mid = fit_forchheimer(i, [r.u_middle for r in mine])
        a_out, b_out = fit_forchheimer(i, [r.u_outflow for r in mine])
        rows.append(
            {
                "medium": name,
                "input_a": m.a,
                "input_b": m.b,
                "a_middle": fit_forchheimer_a(i, [r.u_middle for r in mine], m.b),
                "a_outflow": fit_forchheimer_a(i, [r.u_outflow for r in mine], m.b),
                "free_a_middle": a_mid,
                "free_b_middle": b_mid,
                "free_a_outflow": a_out,
                "free_b_outflow": b_out,
                "paper_a_computation": PAPER_TABLE_4[name][0],
                "paper_a_experiment": PAPER_TABLE_4[name][1],
                "runs": len(mine),
            }
        )
    return rows


CSV_FIELDS = (
    "medium",
    "h2",
    "h1",
    "hydraulic_gradient",
    "u_middle",
    "u_outflow",
    "discharge",
    "discharge_inflow",
    "discharge_outflow",
    "inflow_rate",
    "outflow_rate",
    "u_forchheimer",
    "u_darcy",
    "converged",
    "steady_time",
    "simulated_time",
    "wall_time",
    "particles",
    "spacing",
    "dim",
)


def write_csv(runs: Iterable[SeepageRun], path: str) -> str:
    """Writes the runs as CSV (one row per run, the fields of :data:`CSV_FIELDS`), atomically."""
    _write_table(path, CSV_FIELDS, (asdict(r) for r in runs))
    return path


def read_csv(path: str) -> list[SeepageRun]:
    """Reads runs written by :func:`write_csv`."""
    runs = []
    for row in read_rows(path):
        kw: dict = {}
        for k, v in row.items():
            if k == "medium":
                kw[k] = v
            elif k == "converged":
                kw[k] = v == "True"
            elif k in ("particles", "dim"):
                kw[k] = int(v)
            else:
                kw[k] = float(v)
        runs.append(SeepageRun(**kw))
    return runs


def write_table_4(rows: list[dict], path: str) -> str:
    """Writes the Table 4 analogue as Markdown."""
    lines = [
        "| medium | input a = 1/k_s [s/m] | a fitted, middle | a fitted, outflow end | paper a, computation | paper a, experiment | "
        "input b [s²/m²] | free fit a, b (middle) | runs |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['medium']} | {r['input_a']:.1f} | {r['a_middle']:.1f} ({r['a_middle'] / r['input_a'] - 1:+.0%}) | "
            f"{r['a_outflow']:.1f} | {r['paper_a_computation']:.1f} | {r['paper_a_experiment']:.2f} | {r['input_b']:.0f} | "
            f"{r['free_a_middle']:.1f}, {r['free_b_middle']:.0f} | {r['runs']} |"
        )
    lines.append("")
    lines.append(
        "a fitted to i = a u + b u² by least squares with b held at its input value (the paper compares a "
        "alone; b is its fitting parameter); the free fit of both is ill-conditioned here (b u² is a few per cent of i)."
    )
    atomic_write(path, "\n".join(lines) + "\n")
    return path


def plot_velocity_gradient(runs: Iterable[SeepageRun], path: str) -> str:
    """The Figs. 5–7 analogue: per medium, the computed mean velocity at the middle and at the
    outflow end against the hydraulic gradient, with the Darcy line u_D = k_s i and the 1-D
    Forchheimer velocity of the input coefficients."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = list(runs)
    names = [n for n in MEDIA if any(r.medium == n for r in runs)]
    fig, axes = plt.subplots(1, len(names), figsize=(4.6 * len(names), 4.2), squeeze=False)
    for ax, name in zip(axes[0], names):
        mine = sorted((r for r in runs if r.medium == name), key=lambda r: r.hydraulic_gradient)
        m = MEDIA[name]
        i = np.array([r.hydraulic_gradient for r in mine])
        ax.plot(i, [r.u_middle for r in mine], "o", label="MPS, middle")
        ax.plot(i, [r.u_outflow for r in mine], "s", mfc="none", label="MPS, outflow end")
        grid = np.linspace(0, max(1.05 * i.max(), 0.1), 100)
        ax.plot(grid, m.hydraulic_conductivity * grid, "k--", lw=1, label="Darcy u_D = k_s i")
        ax.plot(grid, m.filtration_velocity(grid), "k-", lw=1, label="1-D Forchheimer (input a, b)")
        ax.set(title=f"{m.name}", xlabel="hydraulic gradient i", ylabel="filtration velocity u [m/s]")
        ax.set_xlim(0, None)
        ax.set_ylim(0, None)
        ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return path
