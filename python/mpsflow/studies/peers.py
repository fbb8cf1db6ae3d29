"""``python -m mpsflow.bench peers --mps-basic PATH``: MPS-Basic's own 2-D dam break (0.25 × 0.5 m
column, 1.0 m tank, l0 = 6.25 mm, Δt = 2.5e-4 s, 0–0.6 s) run by MPS-Basic and by mpsflow, one
thread each, rounds alternated in one session. Writes a Markdown table (``--out``, default
``bench-peers.md``) with, per code, the wall time per simulated second (median of the rounds), the
per-round ratio mpsflow / MPS-Basic (median and range) and the surge front at t = 0.1, 0.2, 0.3 s
with its difference from MPS-Basic's.

``PATH`` is MPS-Basic's ``mps`` binary, built as in the project's peer recipe (MPS-Basic is not
shipped with mpsflow, nor built by it). Its own sources must sit two levels up (``<src>/build/mps``):
the case's ``settings.yml`` is MPS-Basic's ``input/dambreak/settings.yml`` with only the spacing,
Δt, end time and output period replaced. Its input particles come from :func:`mps_basic_dam_break`,
our re-implementation of MPS-Basic's generator with l0 as a parameter (byte-identical to it at
l0 = 0.025, 0.00625 and 0.003125 m). mpsflow runs the same case (:func:`mpsflow_dam_break`: the
nominal 0.25 × 0.5 m column, MPS-Basic's domain [−0.1, 1.1] × [−0.1, 2.0]) with its default
options at MPS-Basic's Δt, with its default options at its own time step (:func:`own_dt`: the
Courant number 0.2 at the velocity scale √(2 g H) that mpsflow's dam-break cases use) and at
Courant numbers 0.3 and 0.4, and with ``formulation="mps_basic"`` at MPS-Basic's Δt.

The surge front is the rightmost fluid particle with at least two fluid neighbours within 1.5 l0
(a lone splash does not count), read from MPS-Basic's snapshots every 0.02 s (its clock is a sum of
Δt, so a snapshot can land one step late) and from mpsflow at the same times.

Each run is a child process timed as a whole (wall and CPU time). Compare ratios measured in one
session only: absolute times vary ±10 % between clean runs and more between machines.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from ..files import atomic_write

SPACING, DT, END = 0.00625, 2.5e-4, 0.6
COLUMN_HEIGHT = 0.5  # H of MPS-Basic's column [m]
FRONT_TIMES = (0.1, 0.2, 0.3)
GHOST, FLUID, WALL, DUMMY = 0, 1, 2, 3  # MPS-Basic's particle types


def _cround(v: float) -> int:
    """C++ round(): half away from zero."""
    return int(math.floor(v + 0.5)) if v >= 0 else -int(math.floor(-v + 0.5))


def mps_basic_dam_break(l0: float) -> list[tuple[int, float, float]]:
    """MPS-Basic's dam-break particles ``(type, x, y)`` at spacing ``l0``: our re-implementation of
    its ``generator/generate_dambreak.cpp`` (which hard-codes l0 = 0.025) — particles on the nodes
    (i l0, j l0), region tests with eps = 0.01 l0, later regions overriding earlier ones, ix outer
    and iy inner."""
    eps = 0.01 * l0

    def inside(x: float, y: float, xr: tuple[float, float], yr: tuple[float, float]) -> bool:
        return (min(xr) - eps < x < max(xr) + eps) and (min(yr) - eps < y < max(yr) + eps)

    out = []
    for ix in range(_cround(0.0 / l0) - 4, _cround(1.0 / l0) + 4 + 1):
        for iy in range(_cround(0.0 / l0) - 4, _cround(0.6 / l0) + 4 + 1):
            x, y = float(ix) * l0, float(iy) * l0
            t = GHOST
            if inside(x, y, (-4.0 * l0, 1.0 + 4.0 * l0), (-4.0 * l0, 0.6)):
                t = DUMMY
            if inside(x, y, (-2.0 * l0, 1.0 + 2.0 * l0), (-2.0 * l0, 0.6)):
                t = WALL
            if inside(x, y, (-4.0 * l0, 1.0 + 4.0 * l0), (0.6 - 2.0 * l0, 0.6)):
                t = WALL
            if inside(x, y, (0.0, 1.0), (0.0, 0.6)):
                t = GHOST
            if inside(x, y, (0.0, 0.25), (0.0, 0.50)):
                t = FLUID
            if t != GHOST:
                out.append((t, x, y))
    return out


def write_prof(particles: list[tuple[int, float, float]], path: pathlib.Path) -> None:
    """MPS-Basic's ``.prof`` input: the time, the count, then ``type x y z vx vy vz`` per line
    (C++ iostream's default 6 significant digits, i.e. ``%g``)."""
    lines = ["0", str(len(particles))] + ["%d %g %g %g %g %g %g" % (t, x, y, 0.0, 0.0, 0.0, 0.0) for t, x, y in particles]
    path.write_text("\n".join(lines) + "\n")


def mps_basic_case(source: pathlib.Path, folder: pathlib.Path, l0: float, dt: float, end: float) -> pathlib.Path:
    """Writes MPS-Basic's input for the dam break into ``folder``: ``input.prof`` and the shipped
    ``settings.yml`` with only the spacing, Δt, end time, output period (0.02 s) and binary VTK
    replaced. Returns the settings file."""
    folder.mkdir(parents=True, exist_ok=True)
    write_prof(mps_basic_dam_break(l0), folder / "input.prof")
    text = (source / "input" / "dambreak" / "settings.yml").read_text()
    for key, value in (("particleDistance", l0), ("dt", dt), ("endTime", end), ("outputPeriod", 0.02), ("outputVtkInBinary", "true")):
        text, n = re.subn(rf"^{key}: .*$", f"{key}: {value}", text, flags=re.M)
        if n != 1:
            raise ValueError(f"MPS-Basic's settings.yml has no single '{key}:' line to replace ({source})")
    settings = folder / "settings.yml"
    settings.write_text(text)
    return settings


def surge_front(x: np.ndarray, l0: float) -> float:
    """The rightmost fluid particle with at least two fluid neighbours within 1.5 l0 [m]."""
    for i in np.argsort(-x[:, 0]):
        if np.count_nonzero(np.sum((x - x[i]) ** 2, axis=1) <= (1.5 * l0) ** 2) - 1 >= 2:
            return float(x[i, 0])
    raise ValueError("no fluid particle has two fluid neighbours within 1.5 l0")


def read_mps_basic_fronts(output: pathlib.Path, l0: float, end: float) -> dict[float, float]:
    """The surge front at each time of :data:`FRONT_TIMES` up to ``end`` from MPS-Basic's
    ``prof/`` snapshots (the first snapshot at or after it)."""
    snapshots = []
    for path in sorted((output / "prof").glob("output_*.prof")):
        with open(path) as f:
            t = float(f.readline())
            data = np.loadtxt(f, skiprows=1, ndmin=2)
        snapshots.append((t, data))
    fronts = {}
    for when in (w for w in FRONT_TIMES if w <= end + 1e-12):
        t, data = next((t, d) for t, d in snapshots if t >= when - 1e-9)
        fluid = data[data[:, 0] == FLUID]
        fronts[when] = surge_front(fluid[:, 1:3], l0)
    return fronts


def mpsflow_dam_break(l0: float, dt: float, **options):
    """The same dam break in mpsflow: the 0.25 × 0.5 m column at the left of a 1.0 × 0.6 m open
    tank (walls outside it), MPS-Basic's domain [−0.1, 1.1] × [−0.1, 2.0], one thread."""
    import mpsflow as mf

    scene = mf.Scene(spacing=l0, dim=2)
    scene.add_tank(mf.Box((0.0, 0.0), (1.0, 0.6)))
    scene.add_water(mf.Box((0.0, 0.0), (0.25, 0.5)))
    scene.set_domain(mf.Box((-0.1, -0.1), (1.1, 2.0)))
    return mf.Simulation(scene, dt=dt, threads=1, **options)


def run_mpsflow(l0: float, dt: float, end: float, options: dict) -> dict:
    """Runs the mpsflow case in this process: wall time of the run and the fronts."""
    sim = mpsflow_dam_break(l0, dt, **options)
    fronts = {}
    start = time.perf_counter()
    for when in (w for w in FRONT_TIMES if w <= end + 1e-12):
        sim.run(until=when, progress=False)
        fronts[str(when)] = surge_front(sim.positions[sim.fluid], l0)  # a few ms against the run
    sim.run(until=end, progress=False)
    wall = time.perf_counter() - start
    return {"wall": wall, "fronts": fronts, "particles": len(sim.positions), "steps": sim.steps}


def own_dt(l0: float, courant: float = 0.2) -> float:
    """mpsflow's own time step for this dam break: Courant number ``courant`` at the velocity
    scale √(2 g H) of the column's height H — with 0.2 the rule of :func:`mpsflow.cases.dam_break`
    (4.0e-4 s at l0 = 6.25 mm, where MPS-Basic's settings take 2.5e-4 s). The accuracy study's
    Courant ladder shows what it costs in the front (``python -m mpsflow.bench accuracy``)."""
    from ..cases import _courant_dt
    from ..constants import G

    return _courant_dt(l0, math.sqrt(2 * G * COLUMN_HEIGHT), courant)


def variants(l0: float, dt: float) -> dict[str, dict | None]:
    """The runs of each round, by name: ``None`` for MPS-Basic, else mpsflow's options with the
    run's ``dt``."""
    return {
        "MPS-Basic": None,
        "mpsflow default, MPS-Basic's Δt": {"dt": dt},
        "mpsflow default, its own Δt": {"dt": own_dt(l0)},
        "mpsflow default, Δt at Courant 0.3": {"dt": own_dt(l0, 0.3)},
        "mpsflow default, Δt at Courant 0.4": {"dt": own_dt(l0, 0.4)},
        'mpsflow formulation="mps_basic", MPS-Basic\'s Δt': {"dt": dt, "formulation": "mps_basic"},
    }


def _timed(command: list[str], env: dict | None = None, stdout=subprocess.DEVNULL) -> tuple[float, float, subprocess.CompletedProcess]:
    """Runs a child process; returns its wall time, CPU time (user + system) and the result."""
    before = os.times()
    start = time.perf_counter()
    done = subprocess.run(command, env=env, stdout=stdout, stderr=subprocess.STDOUT if stdout is subprocess.DEVNULL else subprocess.PIPE)
    wall = time.perf_counter() - start
    after = os.times()
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    if done.returncode != 0:
        raise RuntimeError(f"{command[0]} failed ({done.returncode}): {getattr(done, 'stderr', b'') or ''}")
    return wall, cpu, done


def peers(mps_basic: str, rounds: int, out: str, l0: float = SPACING, dt: float = DT, end: float = END) -> dict:
    """Alternates MPS-Basic and the mpsflow runs of :func:`variants` for ``rounds`` rounds and
    writes the table (see the module's docstring). Returns the measurements."""
    binary = pathlib.Path(mps_basic).resolve()
    if not binary.is_file():
        raise FileNotFoundError(f"mps_basic = {mps_basic!r}: no MPS-Basic binary there (build it as in the peer recipe)")
    source = binary.parent.parent
    runs = variants(l0, dt)
    results: dict[str, list[dict]] = {name: [] for name in runs}
    env = dict(os.environ, OMP_NUM_THREADS="1", OMP_WAIT_POLICY="passive")
    with tempfile.TemporaryDirectory(prefix="mpsflow-peers-") as scratch:
        settings = mps_basic_case(source, pathlib.Path(scratch) / "case", l0, dt, end)
        for r in range(rounds):
            for name, spec in runs.items():
                if spec is None:
                    output = pathlib.Path(scratch) / f"mb_{r}"
                    output.mkdir()
                    wall, cpu, _ = _timed([str(binary), "--setting", str(settings), "--output", str(output)], env=env)
                    fronts = read_mps_basic_fronts(output, l0, end)
                    results[name].append({"wall": wall, "cpu": cpu, "fronts": fronts, "dt": dt})
                else:
                    args = [
                        sys.executable,
                        "-m",
                        "mpsflow.bench",
                        "_peer",
                        json.dumps({"l0": l0, "end": end, **spec}),
                    ]
                    wall, cpu, done = _timed(args, env=env, stdout=subprocess.PIPE)
                    child = json.loads(done.stdout.decode().strip().splitlines()[-1])
                    results[name].append(
                        {
                            "wall": wall,
                            "cpu": cpu,
                            "run_wall": child["wall"],
                            "dt": spec["dt"],
                            "fronts": {float(k): v for k, v in child["fronts"].items()},
                        }
                    )
                print(f"round {r + 1}/{rounds} {name}: {results[name][-1]['wall']:.1f} s", flush=True)
    table = markdown(results, l0, dt, end, rounds)
    print(table)
    atomic_write(out, table + "\n")
    return results


def markdown(results: dict[str, list[dict]], l0: float, dt: float, end: float, rounds: int) -> str:
    """The table of :func:`peers`."""
    base = results["MPS-Basic"]
    times = [t for t in FRONT_TIMES if t <= end + 1e-12]
    lines = [
        f"MPS-Basic's 2-D dam break, l0 = {l0 * 1000:g} mm, 0–{end:g} s (MPS-Basic's Δt = {dt:g} s), one thread each, {rounds} rounds alternated "
        f"(`python -m mpsflow.bench peers`; each run a child process, wall time of the whole process).",
        "",
        "| code | Δt [s] | wall s per simulated s (median) | ratio to MPS-Basic per round: median (range) | speed-up (median) "
        + "".join(f"| front at {t:g} s [m] (vs MPS-Basic) " for t in times)
        + "|",
        "|---|---|---|---|---" + "|---" * len(times) + "|",
    ]
    for name, runs in results.items():
        per_second = statistics.median(r["wall"] for r in runs) / end
        if name == "MPS-Basic":
            ratio, speedup = "—", "1"
        else:
            ratios = [r["wall"] / b["wall"] for r, b in zip(runs, base)]
            ratio = f"{statistics.median(ratios):.3f} ({min(ratios):.3f}–{max(ratios):.3f})"
            speedup = f"{1 / statistics.median(ratios):.2f}×"
        fronts = ""
        for t in times:
            front = statistics.median(r["fronts"][t] for r in runs)
            ref = statistics.median(b["fronts"][t] for b in base)
            fronts += f"| {front:.3f}" + ("" if name == "MPS-Basic" else f" ({100 * (front - ref) / ref:+.1f} %)") + " "
        lines.append(f"| {name} | {runs[0].get('dt', dt):.2g} | {per_second:.1f} | {ratio} | {speedup} {fronts}|")
    return "\n".join(lines)


def child(argv: list[str]) -> None:
    """``python -m mpsflow.bench _peer JSON``: one mpsflow run, its result as JSON on stdout."""
    spec = json.loads(argv[0])
    l0, dt, end = spec.pop("l0"), spec.pop("dt"), spec.pop("end")
    print(json.dumps(run_mpsflow(l0, dt, end, spec)))
