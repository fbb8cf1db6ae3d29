"""The stability study: the hard cases under each named stabilisation scheme, as a table.

``mpsflow study stability [--quick] [--out DIR]`` (or :func:`stability_study`) runs, for every
scheme of :data:`SCHEMES`, the cases of the stability suite and records what each run shows:

* **tank at rest** (0.2 m deep): RMS water speed over √(gH) at the end, bottom-pressure error
  (the bottom row's mean, averaged over the last fifth of the run),
  the slope of the kinetic energy over the second half of the run (≤ 0: not growing);
* **wall impact** (Buchner 2002 dam break): highest mechanical energy over its start, the wall
  pressure while the water runs up the wall (T = 3–5) against the experiment;
* **porous dam break** into crushed rock (n = 0.49, d50 = 16 mm): peak speed over Ritter's 2√(gH),
  99th-percentile pressure over ρgH;
* **seepage steadiness**: the paper's box in glass beads at its steepest gradient (h2 = 0.30 m),
  the spread (standard deviation over mean) of the middle discharge over the last 10 s.

A run that fails its health check is recorded with the time it failed. The short tests of the
same cases are in ``tests/test_stability.py``.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any, Callable, Optional

import numpy as np

from ..constants import G
from ..files import atomic_write, write_csv
from . import read_data

SCHEMES: dict[str, dict[str, Any]] = {
    "paper": {"formulation": "paper"},
    "mps_basic": {"formulation": "mps_basic"},
    "standard (default)": {},
    "standard + mixed source": {"source_term": "mixed"},
    "standard + gradient correction": {"gradient_correction": True},
    "standard + constraint pressure": {"pressure_model": "constraint"},
    "constraint + smooth weight + hexagonal packing": {
        "pressure_model": "constraint",
        "constraint_weight": "smooth",
        "packing": "hexagonal",
    },
    "standard - collision": {"collision": False},
    "standard - shifting": {"shifting": 0.0},
}
"""The named schemes: the paper's formulation, MPS-Basic, the default (MPS-Basic + particle
shifting), and the default with one stabilisation changed: the mixed PPE source of Tanaka &
Masunaga (2010), the gradient correction of Khayyer & Gotoh (2011), the number-density
constraint's pressure (``pressure_model="constraint"``) alone and with its smooth weight on the
hexagonal packing (``Scene(packing="hexagonal")``, the seepage box's inflow buffer on it too), no
collision model, no particle shifting."""


def tank_at_rest(options: dict, quick: bool) -> dict[str, float]:
    import mpsflow as mf

    spacing, until = (0.02, 3.0) if quick else (0.01, 10.0)
    sim = mf.cases.hydrostatic_tank(spacing=spacing, depth=0.2, **options)  # options may hold "packing"
    n = int(sim.fluid.sum())
    # the rows as built: the square lattice's are l0 apart from l0/2 up to H − l0/2, the
    # hexagonal one's 0.93 l0; the water's surface is half a row above the top row
    rows = np.unique(np.round(sim.positions[sim.fluid, 1], 9))
    row = rows[1] - rows[0]
    H = rows[-1] + row / 2
    t, ke, p_bottom = [], [], []
    while sim.time < until - 1e-9:
        sim.step(max(1, round(0.05 / sim.dt)))
        v = sim.velocities[sim.fluid]
        t.append(sim.time)
        ke.append(0.5 * (v**2).sum())
        bottom = sim.fluid & (sim.positions[:, 1] < rows[0] + row / 2)  # halfway to the second row
        p_bottom.append(sim.pressure[bottom].mean())
    f = sim.fluid
    p_exact = 1000 * G * (H - rows[0])
    half = np.array(t) >= until / 2
    # the bottom row's mean pressure averaged over the last fifth of the run: one instant of a
    # churning tank swings by ±20 % (rounding alone moved the end value from +12 % to −21 %)
    last = np.array(t) >= 0.8 * until
    slope = np.polyfit(np.array(t)[half], np.array(ke)[half], 1)[0]
    speed = np.sqrt(np.mean(np.sum(sim.velocities[f] ** 2, axis=1)))
    return {
        "tank: RMS speed / √(gH)": speed / math.sqrt(G * H),
        "tank: bottom pressure error": float(np.mean(np.array(p_bottom)[last]) / p_exact - 1),
        "tank: KE slope [J/kg/s per particle]": float(slope / n),
        "tank: particles lost": n - int(f.sum()),
    }


def mechanical_energy(sim) -> float:
    """Kinetic plus potential energy of the water per unit mass, summed over particles [m²/s²]."""
    f = sim.fluid
    return float(0.5 * (sim.velocities[f] ** 2).sum() + G * sim.positions[f, -1].sum())


def wall_impact(options: dict, quick: bool) -> dict[str, float]:
    import mpsflow as mf

    sim = mf.cases.wall_impact(spacing=0.02 if quick else 0.01, **options)
    H, probe = sim.info["H"], sim.info["probe"]

    def energy() -> float:
        return mechanical_energy(sim)

    e0, e_max, T, P = energy(), -math.inf, [], []
    while sim.time * math.sqrt(G / H) < 6.0:
        sim.step(2)
        e_max = max(e_max, energy())
        T.append(sim.time * math.sqrt(G / H))
        P.append(sim.pressure[probe].mean() / (1000 * G * H))
    T, P = np.array(T), np.array(P)
    plateau = P[(T >= 3) & (T <= 5)].mean()
    out = {"impact: max energy / E0": e_max / e0}
    d = read_data("buchner2002_dambreak_wall_pressure_jaxsph.csv")
    out["impact: plateau pressure error"] = float(plateau / d["P"][(d["T"] >= 3) & (d["T"] <= 5)].mean() - 1)
    return out


def porous_dam_break(options: dict, quick: bool) -> dict[str, float]:
    import mpsflow as mf

    rock = mf.Medium.from_grain(d50=0.016, porosity=0.49, law="van_gent")
    sim = mf.cases.porous_dam_break(rock, spacing=0.02 if quick else 0.01, **options)
    H = 2 * sim.info["L"]
    speed, p99 = 0.0, 0.0
    while sim.time < 1.5:
        sim.step(10)
        f = sim.fluid
        speed = max(speed, float(np.linalg.norm(sim.velocities[f], axis=1).max()))
        p99 = max(p99, float(np.percentile(sim.pressure[f], 99)))
    return {"rock: peak speed / 2√(gH)": speed / (2 * math.sqrt(G * H)), "rock: p99 / ρgH": p99 / (1000 * G * H)}


def seepage_steadiness(options: dict, quick: bool) -> dict[str, float]:
    import mpsflow as mf

    from ..probes import Discharge

    until = 20.0 if quick else 60.0
    sim = mf.cases.paper_seepage(mf.media.GLASS_BEADS, h2=0.30, **options)
    # the hat window: a 2-l0 box's samples spread by ~4 % from particles entering and leaving it
    # alone (~60 in it), while the flow's 1-s means spread by 0.5 % (probes' docstring)
    q = Discharge(sim.info["L"] / 2, band=2 * sim.spacing, direction=-1, window="hat")
    sim.run(until=until, every=0.1, probes=[q])
    last = q.values[q.times >= until - 10.0]
    return {"seepage: discharge spread (last 10 s)": float(last.std() / abs(last.mean()))}


CASES: dict[str, Callable[[dict, bool], dict[str, float]]] = {
    "tank at rest": tank_at_rest,
    "wall impact": wall_impact,
    "porous dam break": porous_dam_break,
    "seepage steadiness": seepage_steadiness,
}


PREFIX = {"tank": "tank at rest", "impact": "wall impact", "rock": "porous dam break", "seepage": "seepage steadiness"}
"""The case each metric's prefix belongs to."""


def stability_study(
    quick: bool = False,
    out: Optional[str] = None,
    progress: bool = True,
    schemes: Optional[dict[str, dict]] = None,
    cases: Optional[list[str]] = None,
) -> list[dict]:
    """Runs every case under every scheme; returns one row per (scheme, case) with its metrics,
    wall time and, for a run that went unstable, the error. With ``out`` it writes
    ``stability.csv`` and ``stability.md`` there."""
    import mpsflow as mf

    schemes = SCHEMES if schemes is None else schemes
    names = list(CASES) if cases is None else cases
    jobs = [(s, c) for s in schemes for c in names]
    bar = None
    if progress:
        from ..progress import bar as progress_bar

        bar = progress_bar(total=len(jobs), unit="run", desc="stability")
    rows = []
    try:
        for scheme, case in jobs:
            start = time.perf_counter()
            row: dict[str, Any] = {"scheme": scheme, "case": case, "error": ""}
            try:
                row.update(CASES[case](dict(schemes[scheme]), quick))
            except mf.UnstableError as e:
                row["error"] = f"unstable at t = {e.time:.3f} s ({e.cause})"
            row["wall_time"] = time.perf_counter() - start
            rows.append(row)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(scheme=scheme, case=case)
    finally:
        if bar is not None:
            bar.close()
    if out is not None:
        os.makedirs(out, exist_ok=True)
        write(rows, out)
    return rows


def markdown(rows: list[dict]) -> str:
    """The table: one row per scheme, one column per metric (or the failure)."""
    metrics = [k for r in rows for k in r if k not in ("scheme", "case", "error", "wall_time")]
    metrics = list(dict.fromkeys(metrics))
    schemes = list(dict.fromkeys(r["scheme"] for r in rows))
    lines = ["| scheme | " + " | ".join(metrics) + " | wall [s] |", "|---|" + "---|" * (len(metrics) + 1)]
    for s in schemes:
        mine = [r for r in rows if r["scheme"] == s]
        cells = []
        for m in metrics:
            r = next((r for r in mine if r["case"] == PREFIX[m.split(":")[0]]), None)
            if r is None:
                cells.append("—")
            elif r["error"]:
                cells.append("unstable")
            else:
                v = r.get(m, math.nan)
                cells.append(f"{v:.3g}" if isinstance(v, float) else str(v))
        lines.append(f"| {s} | " + " | ".join(cells) + f" | {sum(r['wall_time'] for r in mine):.0f} |")
    failures = [f"- {r['scheme']}, {r['case']}: {r['error']}" for r in rows if r["error"]]
    if failures:
        lines += ["", "Failed runs:", *failures]
    return "\n".join(lines)


def write(rows: list[dict], out: str) -> None:
    """Writes ``stability.csv`` and ``stability.md`` into ``out`` (each atomically)."""
    write_csv(os.path.join(out, "stability.csv"), list(dict.fromkeys(k for r in rows for k in r)), rows)
    atomic_write(os.path.join(out, "stability.md"), markdown(rows) + "\n")
