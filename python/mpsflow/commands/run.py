"""``mpsflow run CASE``: runs a scene file (or a shipped case by name, see ``mpsflow run --list``)
with a progress bar and writes its outputs — probe time series as CSV, particle snapshots as
``.vtu`` with a ``particles.pvd`` collection for ParaView, a plot — to the case's output folder
(``[output] folder``, default ``<case>-output``) or ``--out DIR``."""

from __future__ import annotations

import argparse
import sys
import time

NAME = "run"
HELP = "run a scene file (TOML) and write its outputs"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("case", nargs="?", help="a scene file (.toml) or the name of a shipped case")
    parser.add_argument("--out", metavar="DIR", help="output folder (default: the file's [output] folder, or <case>-output)")
    parser.add_argument("--until", type=float, help="end time [s] (default: the file's [run] until)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    parser.add_argument("--list", action="store_true", help="list the shipped cases and exit")


def main(args: argparse.Namespace) -> int:
    from mpsflow import scenefile
    from mpsflow.errors import MpsError

    if args.list or args.case is None:
        if not args.list:
            print("mpsflow run: give a scene file or the name of a shipped case:", file=sys.stderr)
        for name, path in scenefile.shipped().items():
            case = scenefile.load(path)
            print(f"{name:18} {case.title}")
        return 0 if args.list else 2
    try:
        case = scenefile.load(args.case)
        start = time.perf_counter()
        if not args.quiet:
            print(f"{case.name}: {case.title or case.description}")
        result = case.run(out=args.out, progress=not args.quiet, until=args.until)
    except (MpsError, FileNotFoundError) as e:
        print(f"mpsflow run: {e}", file=sys.stderr)
        return 1
    if not args.quiet:
        sim, rec = result.simulation, result.recorder
        print(f"simulated {sim.time:.3f} s in {time.perf_counter() - start:.1f} s ({sim.steps} steps, {len(sim.kind)} particles)")
        for key, value in rec.last().items():
            print(f"  {key} = {value:.6g}")
        print(f"outputs in {result.folder}/" + (f" ({len(rec.snapshots)} snapshots, {rec.pvd_path.name})" if rec.snapshots else ""))
    return 0
