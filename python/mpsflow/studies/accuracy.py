"""Accuracy against cost: each reference case run along a ladder of settings, one knob at a time.

:func:`accuracy_study` (``mpsflow study accuracy``) runs every reference case along single-knob
ladders — particle spacing, time step (fixed values and a Courant limit dt = C l0/U), CG tolerance,
preconditioner, Laplacian radius, PPE source scheme and (full study only) dimension — each run in
its own process (so its peak memory is its own), and writes into the output folder:

* ``study.csv`` — one row per run: case, knob, value, the error and the metric it is, wall time,
  particles, steps, CG iterations per step, peak memory, status (an unstable run is recorded, not
  raised);
* ``study.md`` — the same as a Markdown table;
* ``convergence.md`` — observed orders of the error in l0 and Δt (least-squares slope of
  log error against log knob, :func:`observed_order`);
* ``accuracy_cost.png`` — error against wall time (log–log), one panel per case, one curve per
  knob, the default settings marked, the Pareto front drawn.

Every error is against an exact solution or measured data (``METRICS`` says which): plane
Poiseuille against the series solution of Morris et al. (1997); the porous channel's start-up
against the exact solution of du/dt = (n g/C_r)(i − a u − b u|u|); the tank at rest against
ρ g (H − z); the dam-break front against Koshizuka & Oka (1996) (:mod:`mpsflow.studies` data); the seepage
box's discharge against the Dupuit–Forchheimer discharge with a free outfall (Charnyi's exact
formula for b = 0; an estimate for b > 0), its middle velocity against the 1-D Forchheimer velocity
at the run's gradient (an estimate), and both against the finest run of the study.

The engine has no unpreconditioned CG: the preconditioner ladder is Jacobi, IC(0), MIC(0) and the
two-level solver (IC(0) with aggregate deflation); the default, "auto", is MIC(0) at the study's
sizes (below 15,000 unknowns). A run
that fails its health check (``UnstableError``) or times out is recorded in its row (``status``),
not raised. While the study runs, each result is appended to ``partial.jsonl`` in the output folder
(:func:`rows_from_partial` reads an interrupted study back); :func:`read_csv` reads ``study.csv``
back, and :func:`write_outputs` writes the tables and the plot again from rows.
"""

from __future__ import annotations

import json
import math
import os
import resource
import subprocess
import sys
import time
from typing import Any, Iterable, Optional, Sequence

from ..constants import G
from ..files import atomic_path, atomic_write, read_rows
from ..files import write_csv as _write_table
from ..simulation import option_schema
from . import read_data

RHO = 1000.0

CASES = {
    "poiseuille": "plane Poiseuille (start-up, Morris 1997)",
    "porous_channel": "porous channel start-up, gravel 1, i = 1",
    "hydrostatic_tank": "hydrostatic tank, 0.2 m deep",
    "dam_break": "dam-break surge front (K&O 1996 geometry)",
    "seepage": "seepage box, gravel 1, h2 = 0.20 m",
}
"""The reference cases, by the names the table uses."""

METRICS = {
    "poiseuille": "max |u − u_exact| over the section profile at t = 1 s (near steady), % of u_max; exact: Morris et al. (1997) series",
    "porous_channel": "max |ū − u_exact(t)| over 25 samples t ≤ 0.05 s, % of u∞; exact: Riccati start-up solution",
    "hydrostatic_tank": "max |p̄ − ρg(H − z)| / ρg(H − z) over the layers deeper than 2 cm, p̄ = layer mean over 2–3 s, %",
    "dam_break": "RMS of Z_sim − Z_data, Z = x_front/L, at the data's T ≤ 2.3 (Koshizuka & Oka 1996), no time shift",
    "seepage": "|q/q_DF − 1|, %: middle-section discharge at steady state vs Dupuit–Forchheimer with a free outfall (Charnyi for b = 0; an estimate)",
}
"""What each case's ``error`` column is."""

ENGINE_DEFAULTS: dict[str, Any] = {
    name: next(o["default"] for o in option_schema(2) if o["name"] == name)
    for name in ("cg_tolerance", "factor_reuse", "neighbor_reuse", "preconditioner", "laplacian_radius", "viscosity_radius", "source_term")
}
"""The Simulation defaults (formulation "standard", from the engine's option schema) of the knobs the study turns."""

# defaults of the package for each case (case functions and Simulation defaults), the ladders'
# base settings; a row is marked "default" when its settings are these
DEFAULTS: dict[str, dict[str, Any]] = {
    "poiseuille": {"spacing": 5e-5, "dt": 5e-4, **ENGINE_DEFAULTS},
    "porous_channel": {"spacing": 0.01, "dt": 1e-3, **ENGINE_DEFAULTS},
    "hydrostatic_tank": {"spacing": 0.01, "dt": 1e-3, **ENGINE_DEFAULTS},
    "dam_break": {"spacing": 0.01, "courant": 0.2, **ENGINE_DEFAULTS},
    "seepage": {"spacing": 0.01, "dim": 2, **ENGINE_DEFAULTS},
}
# the base of the ladders where it differs from the defaults: Poiseuille with the viscous term's
# radius its validation uses (2.1 l0; the default 3.1 l0 is one point of that ladder)
BASE: dict[str, dict[str, Any]] = {
    "poiseuille": {**DEFAULTS["poiseuille"], "viscosity_radius": 2.1},
}

KNOB_LABELS = {
    "spacing": "particle spacing l0 [m]",
    "dt": "time step Δt [s]",
    "courant": "Courant limit C (Δt = C l0/U)",
    "cg_tolerance": "CG tolerance",
    "factor_reuse": "solves per MIC(0) factorisation",
    "neighbor_reuse": "neighbour list kept across steps",
    "preconditioner": "preconditioner",
    "laplacian_radius": "pressure equation's Laplacian radius [l0]",
    "viscosity_radius": "viscous term's Laplacian radius [l0]",
    "source_term": "PPE source",
    "dim": "dimension",
}


# --- the ladders --------------------------------------------------------------------------


def ladder(quick: bool = False) -> list[dict[str, Any]]:
    """The runs of the study: dicts with ``case``, ``knob``, ``value`` and the full ``settings``."""
    runs: list[dict[str, Any]] = []

    def add(case: str, knob: str, values: Iterable[Any], extra=None) -> None:
        for v in values:
            settings = dict(BASE.get(case, DEFAULTS[case]))
            settings[knob] = v
            if extra is not None:
                settings.update(extra(v))
            runs.append({"case": case, "knob": knob, "value": v, "settings": settings})

    # Poiseuille: width L = 1 mm; Δt shrinks as l0² below L/20 (viscous limit)
    def pois_dt(l0: float) -> dict[str, float]:
        return {"dt": 5e-4 * min(1.0, (l0 / 5e-5) ** 2)}

    add("poiseuille", "spacing", (1e-4, 5e-5, 2.5e-5) if quick else (1e-4, 5e-5, 2.5e-5, 1.25e-5), pois_dt)
    add("poiseuille", "laplacian_radius", (2.1, 3.1))
    add("poiseuille", "viscosity_radius", (2.1, 3.1))
    add("poiseuille", "dt", (1e-3, 5e-4, 2.5e-4) if quick else (1e-3, 5e-4, 2.5e-4, 1.25e-4))
    # the CG tolerance in every case: what the iterations buy (issue 17's first lever)
    tolerances = (1e-4, 1e-6, 1e-8) if quick else (1e-3, 1e-4, 1e-5, 1e-6, 1e-8, 1e-10)
    # and the factor's reuse across steps in every case (1: a factorisation per step)
    reuses = (1, 8) if quick else (1, 2, 4, 8, 16)
    for case in ("poiseuille", "porous_channel", "hydrostatic_tank", "dam_break", "seepage"):
        add(case, "factor_reuse", reuses)
        # and the neighbour list's (False: a search at r* every step)
        add(case, "neighbor_reuse", (False, True))
    add("poiseuille", "cg_tolerance", tolerances)
    # porous channel: the start-up is uniform flow, so the error is the time integration's
    add("porous_channel", "dt", (1e-3, 5e-4, 2e-4, 1e-4) if quick else (2e-3, 1e-3, 5e-4, 2e-4, 1e-4, 5e-5))
    add("porous_channel", "spacing", (0.02, 0.01, 0.005) if quick else (0.02, 0.01, 0.005, 0.0025))
    add("porous_channel", "cg_tolerance", tolerances)
    # tank at rest (3 s each): the pressure is the measured quantity, so the PPE's knobs matter
    add("hydrostatic_tank", "spacing", (0.02, 0.01, 0.005) if quick else (0.02, 0.01, 0.005, 0.0025))
    add("hydrostatic_tank", "source_term", ("number_density", "mixed"))
    add("hydrostatic_tank", "cg_tolerance", (1e-3, *tolerances) if quick else tolerances)
    add("hydrostatic_tank", "preconditioner", ("jacobi", "ic0", "mic0", "two_level"))
    add("hydrostatic_tank", "laplacian_radius", (2.1, 3.1))
    add("hydrostatic_tank", "viscosity_radius", (2.1, 3.1))
    if not quick:
        add("hydrostatic_tank", "dt", (2e-3, 1e-3, 5e-4))
    # dam break
    add("dam_break", "spacing", (0.02, 0.01, 0.005, 0.0025) if quick else (0.02, 0.01, 0.005, 0.0025, 0.00125))
    add("dam_break", "courant", (0.1, 0.2, 0.3, 0.4) if quick else (0.05, 0.1, 0.2, 0.3, 0.4))
    add("dam_break", "cg_tolerance", (1e-3, *tolerances) if quick else tolerances)
    add("dam_break", "preconditioner", ("jacobi", "ic0", "mic0", "two_level"))
    add("dam_break", "laplacian_radius", (2.1, 3.1))
    add("dam_break", "viscosity_radius", (2.1, 3.1))
    add("dam_break", "source_term", ("number_density", "mixed"))
    # seepage box
    add("seepage", "spacing", (0.02, 0.01) if quick else (0.02, 0.01, 0.005))
    add("seepage", "cg_tolerance", tolerances)
    if not quick:
        add("seepage", "dim", (2, 3), lambda d: {"spacing": 0.02})
    return runs


def _key(case: str, settings: dict[str, Any]) -> str:
    return json.dumps({"case": case, **settings}, sort_keys=True)


# --- one measurement (in this process) ----------------------------------------------------


def _options(settings: dict[str, Any]) -> dict[str, Any]:
    keys = ("cg_tolerance", "factor_reuse", "neighbor_reuse", "preconditioner", "laplacian_radius", "viscosity_radius", "source_term")
    return {k: settings[k] for k in keys if k in settings}


def _cg(sim) -> float:
    return sim.phase_times["cg_iterations"] / max(sim.steps, 1)


def measure(case: str, settings: dict[str, Any]) -> dict[str, Any]:
    """Runs one case with ``settings`` in this process: its error (see :data:`METRICS`), further
    errors, particles, steps, CG iterations per step and wall time. An unstable run returns its
    error message in ``status``."""
    from ..errors import MpsError

    start = time.perf_counter()
    try:
        out = _MEASURES[case](dict(settings))
        out["status"] = "ok"
    except MpsError as e:
        out = {"error": math.nan, "status": f"{type(e).__name__}: {e}"}
    out["wall_s"] = time.perf_counter() - start
    out["peak_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def _poiseuille(s: dict[str, Any]) -> dict[str, Any]:
    import numpy as np

    import mpsflow as mf

    sim = mf.cases.poiseuille(spacing=s["spacing"], dt=s["dt"], **_options(s))
    sim.run(until=1.0)
    z, u = sim.velocity_profile(x=8 * sim.spacing, width=16.5 * sim.spacing)
    err = np.abs(u - mf.cases.poiseuille_velocity(z, sim.time)).max() / sim.info["u_max"]
    return {"error": 100 * float(err), "particles": len(sim.positions), "steps": sim.steps, "cg_per_step": _cg(sim)}


def _porous(s: dict[str, Any]) -> dict[str, Any]:
    import numpy as np

    import mpsflow as mf

    medium, i = mf.media.GRAVEL_1, 1.0
    a, b, k = medium.a, medium.b, medium.porosity * G / medium.inertia_coefficient
    root = math.sqrt(a * a + 4 * b * i)
    u1, u2 = (-a + root) / (2 * b), (-a - root) / (2 * b)
    sim = mf.cases.porous_channel(medium, i, spacing=s["spacing"], dt=s["dt"], **_options(s))
    worst = 0.0
    for t in np.linspace(0.002, 0.05, 25):
        sim.run(until=t)
        r = (u1 / u2) * math.exp(-k * root * sim.time)
        worst = max(worst, abs(sim.velocities[sim.fluid, 0].mean() - (u1 - r * u2) / (1 - r)) / u1)
    return {"error": 100 * worst, "particles": len(sim.positions), "steps": sim.steps, "cg_per_step": _cg(sim)}


def _tank(s: dict[str, Any]) -> dict[str, Any]:
    import numpy as np

    import mpsflow as mf

    sim = mf.cases.hydrostatic_tank(spacing=s["spacing"], depth=0.2, dt=s["dt"], **_options(s))
    l0, H = sim.spacing, sim.info["depth"]
    layers = int(round(H / l0))
    sim.run(until=2.0)
    total, samples = np.zeros(layers), 0
    every = max(1, int(round(0.005 / sim.dt)))
    while sim.time < 3.0 - 1e-9:  # mean over the last second, every 5 ms
        sim.step(every)
        fluid = sim.fluid
        z, p = sim.positions[fluid, 1], sim.pressure[fluid]
        layer = np.clip(np.floor(z / l0).astype(int), 0, layers - 1)
        total += np.bincount(layer, weights=p, minlength=layers) / np.maximum(np.bincount(layer, minlength=layers), 1)
        samples += 1
    mean = total / samples
    zc = (np.arange(layers) + 0.5) * l0
    exact = RHO * G * (H - zc)
    # layers deeper than 2 cm: the test's "below the top two layers" at l0 = 0.01 m, at a depth
    # that does not move with l0 (relative errors grow without bound towards the surface, p → 0)
    keep = zc < H - 0.02
    err = np.abs(mean - exact)[keep] / exact[keep]
    speed = np.linalg.norm(sim.velocities[sim.fluid], axis=1)
    return {
        "error": 100 * float(err.max()),
        "others": {
            "bulk (lower half) %": 100 * float(err[: len(err) // 2].max()),
            "max |Δp| / ρgH, all layers %": 100 * float(np.abs(mean - exact).max() / (RHO * G * H)),
            "RMS speed m/s": float(np.sqrt((speed**2).mean())),
        },
        "particles": len(sim.positions),
        "steps": sim.steps,
        "cg_per_step": _cg(sim),
    }


def _dam(s: dict[str, Any]) -> dict[str, Any]:
    import numpy as np

    import mpsflow as mf

    data = read_data("koshizuka_oka_1996_front_pysph.csv")
    l0 = s["spacing"]
    n = max(2, round(0.146 / l0))
    dt = s["courant"] * l0 / math.sqrt(2 * G * 2 * n * l0)  # the case's velocity scale √(2 g 2L)
    sim = mf.cases.dam_break(spacing=l0, dt=dt, **_options(s))
    L = sim.info["L"]
    scale = math.sqrt(2 * G / L)
    T, Z = [0.0], [sim.surge_front() / L]
    while sim.time * scale < 2.4:
        sim.step(5)
        T.append(sim.time * scale)
        Z.append(sim.surge_front() / L)
    keep = data["T"] <= 2.3
    diff = np.interp(data["T"][keep], T, Z) - data["Z"][keep]
    return {
        "error": float(np.sqrt(np.mean(diff**2))),
        "others": {"mean lead": float(np.mean(diff)), "dt s": dt},
        "particles": len(sim.positions),
        "steps": sim.steps,
        "cg_per_step": _cg(sim),
    }


def dupuit_forchheimer_discharge(medium, h2: float, L: float) -> float:
    """Discharge per unit width [m²/s] through a block L long holding h2 upstream with a free
    outfall, by Dupuit–Forchheimer: L = ∫₀^h2 h² dh / (a q h + b q²). For b = 0 it is Charnyi's
    exact q = k h2²/(2L)."""
    from scipy.integrate import quad
    from scipy.optimize import brentq

    a, b = medium.a, medium.b
    if b == 0:
        return h2 * h2 / (2 * L * a)
    return brentq(lambda q: quad(lambda h: h * h / (a * q * h + b * q * q), 0, h2)[0] - L, 1e-9, 1.0)


def _seepage(s: dict[str, Any], quick_steady: bool = False) -> dict[str, Any]:
    from . import paper

    h2 = 0.20
    run = paper.run_seepage("gravel1", h2, spacing=s["spacing"], dim=s["dim"], **_options(s))
    medium = paper.MEDIA["gravel1"]
    L = round(0.27 / s["spacing"]) * s["spacing"]
    q_df = dupuit_forchheimer_discharge(medium, round(h2 / s["spacing"]) * s["spacing"], L)
    return {
        "error": 100 * abs(run.discharge / q_df - 1),
        "others": {
            "u_middle vs 1-D Forchheimer %": 100 * abs(run.u_middle / run.u_forchheimer - 1),
            "q m2/s": run.discharge,
            "u_middle m/s": run.u_middle,
            "i": run.hydraulic_gradient,
            "steady": run.converged,
        },
        "particles": run.particles,
        "steps": run.steps,
        "cg_per_step": run.cg_per_step,
    }


_MEASURES = {"poiseuille": _poiseuille, "porous_channel": _porous, "hydrostatic_tank": _tank, "dam_break": _dam, "seepage": _seepage}


# --- the study ----------------------------------------------------------------------------


def run_isolated(case: str, settings: dict[str, Any], timeout: Optional[float] = None) -> dict[str, Any]:
    """:func:`measure` in a fresh Python process (its peak memory its own, one thread)."""
    cmd = [sys.executable, "-m", "mpsflow.studies.accuracy", "_run", json.dumps({"case": case, "settings": settings})]
    env = dict(os.environ, RAYON_NUM_THREADS="1")
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": math.nan, "status": f"timed out after {timeout:.0f} s", "wall_s": math.nan, "peak_mib": math.nan}
    lines = res.stdout.strip().splitlines()
    if res.returncode != 0 or not lines:
        tail = (res.stderr.strip().splitlines() or ["no output"])[-1]
        return {"error": math.nan, "status": f"failed: {tail}", "wall_s": math.nan, "peak_mib": math.nan}
    return json.loads(lines[-1])


_LABELS = {
    "spacing": "l0 = {:g} m",
    "dt": "Δt = {:g} s",
    "courant": "C = {:g}",
    "cg_tolerance": "tol = {:g}",
    "factor_reuse": "reuse = {:g}",
    "laplacian_radius": "r_e = {:g} l0",
    "viscosity_radius": "r_e,ν = {:g} l0",
    "dim": "{}-D",
}


def _label(knob: str, value: Any) -> str:
    return _LABELS[knob].format(value) if knob in _LABELS else str(value)


def accuracy_study(
    quick: bool = False,
    out: Optional[str] = None,
    progress: bool = True,
    runs: Optional[Sequence[dict[str, Any]]] = None,
    timeout: Optional[float] = None,
) -> list[dict]:
    """Runs the study (``runs``: a ladder as :func:`ladder` gives, default ``ladder(quick)``),
    each setting in its own process, and returns the table: one dict per run. With ``out`` it
    writes ``study.csv``, ``study.md``, ``convergence.md`` and ``accuracy_cost.png`` there.
    Settings shared by several ladders (the base point) run once."""
    runs = list(ladder(quick) if runs is None else runs)
    done: dict[str, dict[str, Any]] = {}
    bar = None
    unique = list(dict.fromkeys(_key(r["case"], r["settings"]) for r in runs))
    if progress:
        from ..progress import bar as progress_bar

        bar = progress_bar(total=len(unique), unit="run", desc="study")
    rows: list[dict] = []
    start = time.perf_counter()
    try:
        for r in runs:
            key = _key(r["case"], r["settings"])
            if key not in done:
                if bar is not None:
                    bar.set_postfix_str(f"{r['case']} {_label(r['knob'], r['value'])}")
                done[key] = run_isolated(r["case"], r["settings"], timeout=timeout)
                if bar is not None:
                    bar.update(1)
                if out is not None:  # an interrupted study keeps what it did
                    os.makedirs(out, exist_ok=True)
                    with open(os.path.join(out, "partial.jsonl"), "a") as f:
                        f.write(json.dumps({"case": r["case"], "settings": r["settings"], **done[key]}) + "\n")
            rows.append(_row(r, done[key]))
    finally:
        if bar is not None:
            bar.close()
    _against_finest(rows)
    if out is not None:
        write_outputs(rows, out, wall=time.perf_counter() - start, quick=quick)
        partial = os.path.join(out, "partial.jsonl")
        if os.path.exists(partial):
            os.remove(partial)
    return rows


def _row(run: dict[str, Any], m: dict[str, Any]) -> dict[str, Any]:
    """A table row from a ladder entry and its measurement."""
    return {
        "case": run["case"],
        "knob": run["knob"],
        "value": run["value"],
        "label": _label(run["knob"], run["value"]),
        "default": run["settings"] == DEFAULTS[run["case"]],
        "metric": METRICS[run["case"]],
        "error": m.get("error", math.nan),
        "wall_s": m.get("wall_s", math.nan),
        "particles": m.get("particles", 0),
        "steps": m.get("steps", 0),
        "cg_per_step": m.get("cg_per_step", math.nan),
        "peak_mib": m.get("peak_mib", math.nan),
        "status": m.get("status", "?"),
        "others": dict(m.get("others", {})),
        "settings": run["settings"],
    }


def rows_from_partial(path: str, quick: bool = False) -> list[dict]:
    """The table of an interrupted study from its ``partial.jsonl``: the ladder's rows whose run
    finished (the further outputs can then be written with :func:`write_outputs`)."""
    done = {}
    with open(path) as f:
        for line in f:
            if line.strip():
                m = json.loads(line)
                done[_key(m.pop("case"), m.pop("settings"))] = m
    rows = [_row(r, done[_key(r["case"], r["settings"])]) for r in ladder(quick) if _key(r["case"], r["settings"]) in done]
    _against_finest(rows)
    return rows


def read_csv(path: str) -> list[dict]:
    """The rows of a ``study.csv`` (to write the other outputs again with :func:`write_outputs`)."""
    rows = []
    for r in read_rows(path):
        row: dict[str, Any] = dict(r)
        for k in ("error", "wall_s", "cg_per_step", "peak_mib"):
            row[k] = float(row[k])
        for k in ("particles", "steps"):
            row[k] = int(float(row[k]))
        row["default"] = row["default"] == "True"
        row["others"] = json.loads(row["others"])
        try:
            row["value"] = float(row["value"]) if row["knob"] != "dim" else int(row["value"])
        except ValueError:
            pass
        row["settings"] = json.loads(row["settings"]) if row.get("settings") else {}
        rows.append(row)
    return rows


def _against_finest(rows: list[dict]) -> None:
    """Seepage rows: discharge and middle velocity against the finest 2-D run of the study."""
    seep = [r for r in rows if r["case"] == "seepage" and r["status"] == "ok" and r["settings"].get("dim", 2) == 2]
    if len(seep) < 2:
        return
    finest = min(seep, key=lambda r: r["settings"]["spacing"])
    q0, u0 = finest["others"]["q m2/s"], finest["others"]["u_middle m/s"]
    for r in rows:
        if r["case"] == "seepage" and r["status"] == "ok" and r["settings"].get("dim", 2) == 3:
            same = [t for t in seep if t["settings"]["spacing"] == r["settings"]["spacing"]]
            if same:
                r["others"]["q vs 2-D at the same l0 %"] = 100 * (r["others"]["q m2/s"] / same[0]["others"]["q m2/s"] - 1)
                r["others"]["u_middle vs 2-D at the same l0 %"] = 100 * (
                    r["others"]["u_middle m/s"] / same[0]["others"]["u_middle m/s"] - 1
                )
        if r["case"] == "seepage" and r["status"] == "ok":
            r["others"][f"q vs finest (l0 = {finest['settings']['spacing']:g}) %"] = 100 * abs(r["others"]["q m2/s"] / q0 - 1)
            r["others"][f"u_middle vs finest (l0 = {finest['settings']['spacing']:g}) %"] = 100 * abs(r["others"]["u_middle m/s"] / u0 - 1)


# --- convergence ----------------------------------------------------------------------------


def observed_order(knob: Sequence[float], error: Sequence[float]) -> float:
    """Observed order p of ``error ≈ C knob^p``: the least-squares slope of log error against
    log knob (finite, positive pairs only; NaN with fewer than two)."""
    import numpy as np

    x, y = np.asarray(knob, dtype=float), np.asarray(error, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 2:
        return math.nan
    lx, ly = np.log(x[ok]), np.log(y[ok])
    return float(np.polyfit(lx, ly, 1)[0])


CONVERGENCE = [
    ("poiseuille", "spacing"),
    ("poiseuille", "dt"),
    ("porous_channel", "spacing"),
    ("porous_channel", "dt"),
    ("hydrostatic_tank", "spacing"),
    ("dam_break", "spacing"),
    ("dam_break", "courant"),
    ("seepage", "spacing"),
]
"""The ladders whose observed order the study states."""


def convergence(rows: Sequence[dict]) -> list[dict]:
    """Observed order of the error along each ladder of :data:`CONVERGENCE` that ran."""
    out = []
    for case, knob in CONVERGENCE:
        pts = sorted((float(r["value"]), r["error"]) for r in rows if r["case"] == case and r["knob"] == knob and r["status"] == "ok")
        if len(pts) < 2:
            continue
        out.append(
            {
                "case": case,
                "knob": knob,
                "values": [p[0] for p in pts],
                "errors": [p[1] for p in pts],
                "order": observed_order([p[0] for p in pts], [p[1] for p in pts]),
                "finest_pair": observed_order([p[0] for p in pts[:2]], [p[1] for p in pts[:2]]),
            }
        )
    return out


# --- outputs ----------------------------------------------------------------------------------

COLUMNS = [
    "case",
    "knob",
    "value",
    "label",
    "default",
    "error",
    "wall_s",
    "particles",
    "steps",
    "cg_per_step",
    "peak_mib",
    "status",
    "others",
    "metric",
    "settings",
]


def _fmt(v: Any, digits: int = 3) -> str:
    if isinstance(v, bool):
        return "yes" if v else ""
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        return f"{v:.{digits}g}"
    return str(v)


def write_csv(rows: Sequence[dict], path: str) -> str:
    """Writes the table as ``study.csv`` (the columns of :data:`COLUMNS`; ``others`` and
    ``settings`` as JSON), atomically; :func:`read_csv` reads it back. Returns the path."""
    _write_table(
        path, COLUMNS, ([json.dumps(r[c], sort_keys=True) if c in ("others", "settings") else r[c] for c in COLUMNS] for r in rows)
    )
    return path


def markdown(rows: Sequence[dict]) -> str:
    lines = []
    for case in CASES:
        mine = [r for r in rows if r["case"] == case]
        if not mine:
            continue
        lines += [
            f"**{CASES[case]}** — error: {METRICS[case]}",
            "",
            "| knob | setting | default | error | wall [s] | particles | steps | CG it/step | peak MiB | other errors | status |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in mine:
            others = "; ".join(f"{k} {_fmt(v)}" for k, v in r["others"].items() if k not in ("q m2/s", "u_middle m/s", "dt s"))
            others = others.replace("|", "\\|")
            lines.append(
                f"| {r['knob']} | {r['label']} | {_fmt(r['default'])} | {_fmt(r['error'])} | {_fmt(r['wall_s'])} | "
                f"{r['particles']} | {r['steps']} | {_fmt(r['cg_per_step'])} | {_fmt(r['peak_mib'])} | {others} | {r['status']} |"
            )
        lines.append("")
    return "\n".join(lines)


def _order(p: float) -> str:
    return "–" if not math.isfinite(p) else f"{round(p, 2) + 0.0:.2f}"


def convergence_markdown(conv: Sequence[dict]) -> str:
    lines = [
        "| case | knob | values | errors | observed order (least squares) | order between the two finest |",
        "|---|---|---|---|---|---|",
    ]
    for c in conv:
        lines.append(
            f"| {CASES[c['case']]} | {KNOB_LABELS[c['knob']]} | {', '.join(f'{v:g}' for v in c['values'])} | "
            f"{', '.join(_fmt(e) for e in c['errors'])} | {_order(c['order'])} | {_order(c['finest_pair'])} |"
        )
    return "\n".join(lines)


def pareto(points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """The non-dominated (wall time, error) points, by increasing wall time."""
    front, best = [], math.inf
    for w, e in sorted(p for p in points if all(math.isfinite(v) and v > 0 for v in p)):
        if e < best:
            front.append((w, e))
            best = e
    return front


def plot(rows: Sequence[dict], path: str) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator

    cases = [c for c in CASES if any(r["case"] == c for r in rows)]
    ncol = min(3, len(cases))
    nrow = math.ceil(len(cases) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 4.2 * nrow), squeeze=False)
    markers = dict(zip(KNOB_LABELS, "osD^vP*Xh<>pd"))
    for ax, case in zip(axes.flat, cases):
        mine = [r for r in rows if r["case"] == case and r["status"] == "ok" and r["error"] > 0 and r["wall_s"] > 0]
        for knob in KNOB_LABELS:
            pts = [r for r in mine if r["knob"] == knob]
            if not pts:
                continue
            if knob in ("spacing", "dt", "courant", "cg_tolerance"):
                pts = sorted(pts, key=lambda r: -float(r["value"]))
            (line,) = ax.plot(
                [r["wall_s"] for r in pts], [r["error"] for r in pts], marker=markers[knob], ms=5, lw=1.2, label=KNOB_LABELS[knob]
            )
            for r in pts:
                if r["default"]:
                    continue  # the star marks it
                ax.annotate(
                    r["label"].split("= ")[-1],
                    (r["wall_s"], r["error"]),
                    fontsize=6,
                    xytext=(3, 3),
                    textcoords="offset points",
                    color=line.get_color(),
                )
        front = pareto([(r["wall_s"], r["error"]) for r in mine])
        if front:
            ax.step([p[0] for p in front], [p[1] for p in front], where="post", color="0.4", ls="--", lw=1, label="Pareto front")
        default = [r for r in mine if r["default"]]
        if default:
            ax.plot([default[0]["wall_s"]], [default[0]["error"]], marker="*", ms=15, mfc="gold", mec="k", ls="none", label="defaults")
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_locator(LogLocator(base=10, subs=(2.0, 5.0)))
            axis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_tick_params(which="minor", labelsize=7)
        unit = "RMS in Z" if case == "dam_break" else "error [%]"
        ax.set(xlabel="wall time [s] (one core)", ylabel=unit, title=CASES[case])
        ax.title.set_fontsize(9)
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
        ax.legend(fontsize=6, loc="best")
    for ax in list(axes.flat)[len(cases) :]:
        ax.axis("off")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def write_outputs(rows: Sequence[dict], out: str, wall: float = math.nan, quick: bool = False) -> dict[str, str]:
    """Writes ``study.csv``, ``study.md``, ``convergence.md`` and ``accuracy_cost.png`` into ``out``
    (each atomically)."""
    os.makedirs(out, exist_ok=True)
    paths = {"csv": write_csv(rows, os.path.join(out, "study.csv"))}
    head = (
        f"Accuracy against cost ({'quick' if quick else 'full'} study, `mpsflow study accuracy{' --quick' if quick else ''}`): "
        f"{len({_key(r['case'], r['settings']) for r in rows})} runs, each in its own process on one thread; "
        f"study wall time {wall:.0f} s. Wall time: the run's own (case set-up, stepping, measurement), not the process start. "
        "The engine has no unpreconditioned CG.\n\n"
    )
    paths["md"] = os.path.join(out, "study.md")
    atomic_write(paths["md"], head + markdown(rows) + "\n")
    paths["convergence"] = os.path.join(out, "convergence.md")
    atomic_write(
        paths["convergence"],
        "Observed order p of error ≈ C knob^p (least-squares slope of log error against log knob; errors as in study.md).\n\n"
        + convergence_markdown(convergence(rows))
        + "\n",
    )
    paths["plot"] = plot(rows, os.path.join(out, "accuracy_cost.png"))
    return paths


def main(argv: Optional[list[str]] = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "_run":
        spec = json.loads(argv[1])
        print(json.dumps(measure(spec["case"], spec["settings"])))
        return
    raise SystemExit("use `mpsflow study accuracy`")


if __name__ == "__main__":
    main()
