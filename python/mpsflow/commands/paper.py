"""``mpsflow paper``: the paper's seepage study (Izumi & Mizuta 2018, Figs. 5–7, Table 4).

For each medium (all three of Table 1, or ``--medium``), the seepage box is run at each inflow
depth h2 to a steady state, with a progress bar over the sweep and within each run. Written into
``--out`` (default ``mpsflow-paper/``):

* ``runs.csv`` — medium, h2, h1, i, u_middle, u_outflow, discharge (middle, inflow end, outflow
  end), inflow and outflow rates, converged, steady time, wall time, …
* ``velocity_gradient.png`` — the Figs. 5–7 analogue: u against i at the middle and at the outflow
  end, with the Darcy line u_D = k_s i and the 1-D Forchheimer curve of the input coefficients;
* ``table4.md`` — the Table 4 analogue: a and b fitted by least squares to the computed u(i),
  beside the input a (= 1/k_s) and the paper's computed and experimental a.

Runs already in ``runs.csv`` (same medium, h2, spacing and dimension) are not run again, so an
interrupted study resumes; ``--fresh`` starts over.
"""

from __future__ import annotations

import argparse
import os
import time

from . import medium_name

NAME = "paper"
HELP = "the paper's seepage study: u(i) for each medium to steady state, Figs. 5-7 and Table 4"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..studies.paper import DEFAULT_H2, MEDIA

    parser.add_argument(
        "--medium",
        type=medium_name(list(MEDIA)),
        action="append",
        help=f"medium to run: {', '.join(MEDIA)} (also written gravel_1; repeatable; default: all three)",
    )
    parser.add_argument(
        "--h2", type=float, nargs="+", default=list(DEFAULT_H2), help=f"inflow depths [m] (default {' '.join(map(str, DEFAULT_H2))})"
    )
    parser.add_argument("--spacing", type=float, default=0.01, help="particle spacing l0 [m] (default 0.01, the paper's)")
    parser.add_argument("--dim", type=int, choices=(2, 3), default=2, help="2 (default) or 3 (the 0.15 m slab)")
    parser.add_argument("--max-time", type=float, default=40.0, help="longest simulated time per run [s] (default 40)")
    parser.add_argument(
        "--rtol",
        type=float,
        default=0.03,
        help="steady when the watched quantities change by less than this over the window (default 0.03)",
    )
    parser.add_argument("--window", type=float, default=4.0, help="steady-state window [s] (default 4)")
    parser.add_argument("--out", default="mpsflow-paper", help="output folder (default mpsflow-paper)")
    parser.add_argument("--fresh", action="store_true", help="ignore the runs already in the folder's runs.csv")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def main(args: argparse.Namespace) -> None:
    import mpsflow as mf

    from ..studies import paper

    media = args.medium or list(paper.MEDIA)
    os.makedirs(args.out, exist_ok=True)
    csv_path = os.path.join(args.out, "runs.csv")
    runs: list[paper.SeepageRun] = []
    if os.path.exists(csv_path) and not args.fresh:
        runs = paper.read_csv(csv_path)

    def done(medium: str, h2: float) -> bool:
        return any(
            r.medium == medium and abs(r.h2 - h2) < 1e-12 and abs(r.spacing - args.spacing) < 1e-12 and r.dim == args.dim for r in runs
        )

    todo = [(m, h2) for m in media for h2 in args.h2 if not done(m, h2)]
    print(
        f"mpsflow {mf.__version__}: the paper's seepage study, {len(media)} media × {len(args.h2)} depths h2, "
        f"l0 = {args.spacing} m, {args.dim}-D; {len(todo)} runs to do ({len(media) * len(args.h2) - len(todo)} already in {csv_path})"
    )
    sweep = None
    if not args.quiet:
        from ..progress import bar

        sweep = bar(total=len(todo), unit="run", desc="sweep", position=0)
    start = time.perf_counter()
    try:
        for medium, h2 in todo:
            if sweep is not None:
                sweep.set_postfix(medium=medium, h2=h2)
            run = paper.run_seepage(
                medium,
                h2,
                spacing=args.spacing,
                dim=args.dim,
                rtol=args.rtol,
                window=args.window,
                max_time=args.max_time,
                progress=not args.quiet,
            )
            runs.append(run)
            paper.write_csv(runs, csv_path)  # after every run: an interrupted sweep keeps what it did
            if sweep is not None:
                sweep.update(1)
            state = f"steady at {run.steady_time:.1f} s" if run.converged else f"NOT steady by {run.simulated_time:.0f} s"
            print(
                f"{medium} h2 = {h2:.2f} m: h1 = {run.h1:.3f} m, i = {run.hydraulic_gradient:.3f}, u_middle = {run.u_middle:.4f}, "
                f"u_outflow = {run.u_outflow:.4f} m/s, q = {run.discharge:.2e} m²/s ({state}, {run.wall_time:.0f} s wall)",
                flush=True,
            )
    finally:
        if sweep is not None:
            sweep.close()
    wall = time.perf_counter() - start
    mine = [r for r in runs if r.medium in media and abs(r.spacing - args.spacing) < 1e-12 and r.dim == args.dim]
    figure = paper.plot_velocity_gradient(mine, os.path.join(args.out, "velocity_gradient.png"))
    rows = paper.table_4(mine)
    table = paper.write_table_4(rows, os.path.join(args.out, "table4.md"))
    print(f"\nsweep wall time {wall:.0f} s ({sum(r.wall_time for r in mine):.0f} s of runs in {csv_path})")
    print(f"runs:   {csv_path}\nfigure: {figure}\ntable:  {table}\n")
    with open(table) as f:
        print(f.read())
