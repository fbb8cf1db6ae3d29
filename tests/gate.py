"""The behaviour gate: positions and pressures, bit for bit, after a few hundred steps of a set of cases.

A change that should not change results proves it with this script, run before and after::

    python tests/gate.py --write /tmp/before.json     # on the commit before the change
    python tests/gate.py --check /tmp/before.json     # on the commit after it

``--check`` exits 1 and names each case whose positions or pressures differ in a single bit. The
fingerprints are SHA-256 digests of the raw float64 arrays, so they are only comparable on one
machine (the engine picks SIMD kernels at run time): always write the "before" file on the machine
that checks. ``tests/gate_reference.json`` records the last run of this script in the repository
(with the machine it ran on), for the record, not for comparison elsewhere.

The cases (``--steps``, default 300, each): the default dam break, the porous dam break, the paper's
seepage box with its inflow buffer and outflow, the constraint-pressure tank on the hexagonal
lattice, a 3-D dam break and a periodic porous channel; and the dam break on two threads (30 steps)
so that the parallel loops are covered too.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import platform
import sys
import time
from typing import Callable

import mpsflow as mf
import numpy as np
from mpsflow import cases


def _cases() -> dict[str, tuple[Callable[[], mf.Simulation], int | None]]:
    """name → (builder, steps: None for the --steps default)."""
    gravel = mf.media.GRAVEL_1
    return {
        "dam_break": (lambda: cases.dam_break(spacing=0.01), None),
        "porous_dam_break": (lambda: cases.porous_dam_break(spacing=0.01), None),
        "seepage_buffer": (lambda: cases.paper_seepage(h2=0.25, spacing=0.01), None),
        "constraint_hexagonal_tank": (
            lambda: cases.hydrostatic_tank(spacing=0.01, packing="hexagonal", pressure_model="constraint", constraint_weight="smooth"),
            None,
        ),
        "dam_break_3d": (lambda: cases.dam_break(spacing=0.02, dim=3), None),
        "porous_channel_periodic": (lambda: cases.porous_channel(gravel, hydraulic_gradient=0.5, spacing=0.01), None),
        "dam_break_two_threads": (lambda: cases.dam_break(spacing=0.005, threads=2, parallel_threshold=1000), 30),
    }


def fingerprint(sim: mf.Simulation) -> dict[str, object]:
    x = np.ascontiguousarray(sim.positions, dtype=np.float64)
    p = np.ascontiguousarray(sim.pressure, dtype=np.float64)
    return {
        "particles": int(len(p)),
        "time": float(sim.time),
        "positions_sha256": hashlib.sha256(x.tobytes()).hexdigest(),
        "pressure_sha256": hashlib.sha256(p.tobytes()).hexdigest(),
        # readable numbers beside the digests, to see how far apart two runs are
        "positions_sum": float(x.sum()),
        "pressure_sum": float(p.sum()),
    }


def run(steps: int, only: list[str] | None) -> dict[str, dict[str, object]]:
    out: dict[str, dict[str, object]] = {}
    for name, (build, n) in _cases().items():
        if only and name not in only:
            continue
        t = time.perf_counter()
        sim = build()
        sim.step(n or steps)
        out[name] = fingerprint(sim)
        print(f"{name:28s} {out[name]['particles']:6d} particles  {time.perf_counter() - t:6.1f} s", flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", metavar="FILE", help="write the fingerprints to FILE")
    mode.add_argument("--check", metavar="FILE", help="compare with the fingerprints in FILE")
    ap.add_argument("--steps", type=int, default=300, help="steps of each case (default 300)")
    ap.add_argument("--only", nargs="*", help="run only these cases")
    args = ap.parse_args(argv)
    results = run(args.steps, args.only)
    if args.write:
        record = {"steps": args.steps, "machine": platform.machine(), "processor": platform.processor(), "cases": results}
        with open(args.write, "w") as f:
            json.dump(record, f, indent=1)
        print(f"wrote {args.write}")
        return 0
    with open(args.check) as f:
        before = json.load(f)
    if before["steps"] != args.steps:
        print(f"{args.check} was written with --steps {before['steps']}", file=sys.stderr)
        return 2
    failed = []
    for name, now in results.items():
        was = before["cases"].get(name)
        keys = ("particles", "positions_sha256", "pressure_sha256")
        if was is None or any(was[k] != now[k] for k in keys):
            failed.append(name)
            print(f"DIFFERS {name}: before {was}, now {now}")
    print(f"{len(results) - len(failed)} identical, {len(failed)} differ")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
