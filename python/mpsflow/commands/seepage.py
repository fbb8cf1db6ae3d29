"""``mpsflow seepage`` (the default of ``mpsflow`` and ``python -m mpsflow``): the main job — the paper's seepage case (Izumi & Mizuta 2018): water
seeps through a block of gravel 1 from an inflow holding h2 to a free outfall. It runs with a
progress bar, prints the outflow-end depth h1, the hydraulic gradient i and the mean filtration
velocities at the middle section and the outflow end (with the Darcy line k_s i), and writes a plot
(``mpsflow-seepage.png``)."""

from __future__ import annotations

import argparse
import time

import numpy as np

import mpsflow as mf

from . import medium_name

NAME = "seepage"
HELP = "the main job: one run of the paper's seepage case, printed and plotted (the default)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--h2", type=float, default=0.25, help="water depth held at the inflow end [m] (default 0.25)")
    names = ["gravel_1", "gravel_2", "glass_beads"]
    parser.add_argument(
        "--medium", type=medium_name(names), default="gravel_1", help=f"{', '.join(names)} (also written gravel1; default gravel_1)"
    )
    parser.add_argument("--spacing", type=float, default=0.01, help="particle spacing l0 [m] (default 0.01, as in the paper)")
    parser.add_argument("--until", type=float, default=20.0, help="simulated time [s] (default 20)")
    parser.add_argument("--plot", default="mpsflow-seepage.png", help="where to write the plot")
    parser.add_argument("--no-progress", "--quiet", dest="no_progress", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> None:
    medium = getattr(mf.media, args.medium.upper())
    sim = mf.cases.paper_seepage(medium=medium, h2=args.h2, spacing=args.spacing)
    L = sim.info["L"]
    print(
        f"mpsflow {mf.__version__}: seepage through {medium.name} (n = {medium.porosity}, a = 1/k_s = {medium.a:.1f} s/m, "
        f"b = {medium.b:.0f} s²/m²), block {L} × {sim.info['height']} m, h2 = {args.h2} m"
    )
    print(f"{len(sim.positions)} particles, l0 = {sim.spacing} m, dt = {sim.dt:g} s; effects: {', '.join(sim.effects)}")
    history: list[tuple[float, dict[str, float]]] = []
    start = time.perf_counter()
    sim.run(
        until=args.until,
        progress=not args.no_progress,
        every=0.25,
        callback=lambda s: history.append((s.time, mf.cases.seepage_results(s))),
    )
    wall = time.perf_counter() - start
    added, removed = sim.open_boundary_counts
    print(f"\nsimulated {sim.time:.1f} s in {wall:.0f} s ({sim.steps} steps); water added {added}, removed {removed} particles")
    print(f"{'t [s]':>6} {'h1 [m]':>8} {'i':>7} {'u_middle':>10} {'u_outflow':>10} {'u_D = k_s i':>12}")
    for t, r in history[:: max(1, len(history) // 8)] + [history[-1]]:
        print(
            f"{t:6.1f} {r['h1']:8.3f} {r['hydraulic_gradient']:7.3f} {r['u_middle']:10.4f} {r['u_outflow_end']:10.4f} {r['u_darcy']:12.4f}"
        )
    last = [r for t, r in history if t >= 0.75 * sim.time]
    mean = {k: float(np.mean([r[k] for r in last])) for k in last[0]}
    print(
        f"\nlast quarter of the run: h1 = {mean['h1']:.3f} m, i = {mean['hydraulic_gradient']:.3f}, "
        f"u_middle = {mean['u_middle']:.4f} m/s, u_outflow_end = {mean['u_outflow_end']:.4f} m/s "
        f"(Darcy {mean['u_darcy']:.4f}, Forchheimer {mean['u_forchheimer']:.4f} m/s)"
    )

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4.5), gridspec_kw={"width_ratios": [1.5, 1]})
    x, v, kind = sim.positions, sim.velocities, sim.kind
    walls = kind != mf.FLUID
    ax.scatter(x[walls, 0], x[walls, 1], s=2, c="0.6", marker="s")
    sc = ax.scatter(x[~walls, 0], x[~walls, 1], s=5, c=np.linalg.norm(v[~walls], axis=1), cmap="viridis")
    ax.add_patch(Rectangle((0, 0), L, sim.info["height"], fill=False, hatch="//", ec="saddlebrown", lw=1.2, label=medium.name))
    ax.axhline(args.h2, color="tab:blue", ls=":", lw=1, label="h2")
    ax.set_aspect("equal")
    ax.set(xlabel="x [m]", ylabel="z [m]", title=f"t = {sim.time:.1f} s")
    ax.legend(loc="upper left")
    fig.colorbar(sc, ax=ax, label="speed [m/s]")
    times = [h[0] for h in history]
    for key, label in (("u_middle", "u middle"), ("u_outflow_end", "u outflow end"), ("u_darcy", "k_s i (Darcy)")):
        ax2.plot(times, [h[1][key] for h in history], label=label)
    ax2.set(xlabel="t [s]", ylabel="filtration velocity [m/s]")
    ax2.legend()
    fig.tight_layout()
    from mpsflow.files import atomic_path

    with atomic_path(args.plot) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    print(f"plot written to {args.plot}")
