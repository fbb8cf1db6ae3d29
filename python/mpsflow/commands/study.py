"""``mpsflow study accuracy|stability [--quick] [--out DIR]``: accuracy against cost, and the
hard cases under each stabilisation scheme (``stability``: see :mod:`mpsflow.studies.stability`; it writes
``stability.csv`` and ``stability.md``).

``accuracy``:

Runs each reference case (plane Poiseuille, the porous channel's start-up, the tank at rest, the
dam-break front, the seepage box) along ladders of single knobs — particle spacing, time step
(fixed values and a Courant limit), CG tolerance, preconditioner (Jacobi, IC(0), MIC(0), two-level;
the engine has no unpreconditioned CG), Laplacian radius, PPE source scheme and, in the full study, 2-D against
3-D for the seepage box — each run in its own process, with a progress bar. Written into ``--out``
(default ``mpsflow-study/``): ``study.csv``, ``study.md``, ``convergence.md`` (observed orders in
l0 and Δt) and ``accuracy_cost.png`` (error against wall time, log–log, one curve per knob, the
defaults marked, the Pareto front drawn). ``--quick`` runs fewer, coarser settings (a few minutes);
the full study (52 runs) took 768 s on this project's 2-core machine (docs/study/index.md,
"Accuracy against cost"). See :mod:`mpsflow.studies.accuracy`.
"""

from __future__ import annotations

import argparse
import time

NAME = "study"
HELP = "accuracy against cost (error vs wall time along single knobs), or stability under each scheme"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "what",
        choices=["accuracy", "stability"],
        help="which study (accuracy: error against wall time; stability: the hard cases under each scheme)",
    )
    parser.add_argument("--quick", action="store_true", help="fewer, coarser settings (a few minutes)")
    parser.add_argument("--out", default="mpsflow-study", metavar="DIR", help="output folder (default mpsflow-study)")
    parser.add_argument("--timeout", type=float, default=None, help="longest wall time of one run [s] (default: none)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    from ..studies import accuracy

    start = time.perf_counter()
    if args.what == "stability":
        from ..studies import stability

        out = args.out if args.out != "mpsflow-study" else "mpsflow-stability"
        rows = stability.stability_study(quick=args.quick, out=out, progress=not args.quiet)
        print(f"{len(rows)} runs in {time.perf_counter() - start:.0f} s; written to {out}/: stability.csv, stability.md\n")
        print(stability.markdown(rows))
        return 0
    rows = accuracy.accuracy_study(quick=args.quick, out=args.out, progress=not args.quiet, timeout=args.timeout)
    wall = time.perf_counter() - start
    failed = [r for r in rows if r["status"] != "ok"]
    print(
        f"{len(rows)} rows in {wall:.0f} s ({len(failed)} not ok); written to {args.out}/: "
        "study.csv, study.md, convergence.md, accuracy_cost.png"
    )
    with open(f"{args.out}/convergence.md", encoding="utf-8") as f:
        print(f.read())
    return 0
