"""Plots with matplotlib: particles coloured by pressure or speed, a velocity profile at a
section, the free-surface profile h(x).

Each function takes a :class:`~mpsflow.Simulation` (or anything with its ``positions``,
``velocities``, ``pressure``, ``kind`` and ``spacing``), returns the
:class:`matplotlib.figure.Figure` and, given ``path``, also saves it as a PNG (atomically). The
figures are made without pyplot, so they work in any thread and with any backend; the data they
plot come from :mod:`mpsflow.probes` (``free_surface``) and ``Simulation.velocity_profile``, so
what is drawn can be checked against them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np

from .errors import invalid
from .probes import free_surface
from .scene import FLUID

__all__ = ["plot_particles", "plot_velocity_profile", "plot_free_surface", "save"]

PathLike = Union[str, Path]


def _figure(figsize: tuple[float, float]) -> Any:
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def save(fig: Any, path: PathLike, dpi: int = 120) -> Path:
    """Saves ``fig`` as a PNG at ``path`` (atomically: a temporary file, then renamed)."""
    from .files import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return Path(path)


def plot_particles(
    sim: Any,
    color: str = "pressure",
    path: Optional[PathLike] = None,
    fluid_only: bool = False,
    size: Optional[float] = None,
    title: Optional[str] = None,
) -> Any:
    """The particles in the x–z plane (2-D; 3-D: projected along y), fluid coloured by
    ``color`` — ``"pressure"`` [Pa] or ``"speed"`` [m/s] — walls grey.

    Parameters
    ----------
    sim : Simulation
        The state to draw.
    color : {"pressure", "speed"}
        What colours the fluid particles.
    path : path, optional
        Save the figure as a PNG there.
    fluid_only : bool
        Leave the wall particles out.
    size : float, optional
        Marker size [points²]; default from the particle count.
    title : str, optional
        Default: the simulated time.

    Returns
    -------
    matplotlib.figure.Figure
        Axis 0 holds the wall (if drawn) and fluid scatter collections; the colour bar is labelled
        with the quantity.
    """
    if color not in ("pressure", "speed"):
        raise invalid("color", color, "'pressure' or 'speed'")
    x = np.asarray(sim.positions, dtype=float)
    kind = np.asarray(sim.kind)
    fluid = kind == FLUID
    values = (
        np.asarray(sim.pressure, dtype=float) if color == "pressure" else np.linalg.norm(np.asarray(sim.velocities, dtype=float), axis=1)
    )
    span = np.ptp(x[:, 0]) if len(x) else 1.0
    height = np.ptp(x[:, -1]) if len(x) else 1.0
    aspect = height / span if span > 0 else 1.0
    fig = _figure((8.0, max(2.5, min(8.0, 7.0 * aspect + 1.0))))
    ax = fig.add_subplot()
    s = size if size is not None else max(0.5, min(20.0, 4e4 / max(1, len(x))))
    if not fluid_only and (~fluid).any():
        ax.scatter(x[~fluid, 0], x[~fluid, -1], s=s, c="0.65", marker="s", linewidths=0)
    sc = ax.scatter(x[fluid, 0], x[fluid, -1], s=s, c=values[fluid], cmap="viridis", linewidths=0)
    fig.colorbar(sc, ax=ax, label="pressure [Pa]" if color == "pressure" else "speed [m/s]")
    ax.set_aspect("equal")
    ax.set(xlabel="x [m]", ylabel="z [m]", title=title if title is not None else f"t = {float(sim.time):.3f} s")
    if path is not None:
        save(fig, path)
    return fig


def plot_velocity_profile(
    sim: Any,
    x: float,
    axis: int = 0,
    width: Optional[float] = None,
    bin: Optional[float] = None,
    exact: Optional[tuple[Sequence[float], Sequence[float]]] = None,
    path: Optional[PathLike] = None,
) -> Any:
    """The velocity profile across the section ``x[axis] = x`` (``sim.velocity_profile``): the
    velocity component along ``axis`` [m/s] against the vertical coordinate [m].

    Parameters
    ----------
    sim : Simulation
    x : float
        Position of the section [m].
    axis, width, bin
        As in :meth:`Simulation.velocity_profile` (defaults: axis 0, width 2 l0, bins of l0).
    exact : (z, u), optional
        A reference profile to draw as a line.
    path : path, optional
        Save the figure as a PNG there.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.axes[0].lines[0]`` holds the measured profile as (u, z) points.
    """
    z, u = sim.velocity_profile(x=x, axis=axis, width=width, bin=bin)
    fig = _figure((5.0, 5.0))
    ax = fig.add_subplot()
    ax.plot(u, z, "o-", ms=3, label="mpsflow")
    if exact is not None:
        ax.plot(np.asarray(exact[1], dtype=float), np.asarray(exact[0], dtype=float), "k--", lw=1, label="reference")
    ax.set(xlabel=f"u{'xyz'[axis]} [m/s]", ylabel="z [m]", title=f"section x = {x:g} m, t = {float(sim.time):.3f} s")
    ax.legend()
    if path is not None:
        save(fig, path)
    return fig


def plot_free_surface(sim: Any, bin: Optional[float] = None, path: Optional[PathLike] = None, particles: bool = True) -> Any:
    """The free-surface profile h(x) of :func:`mpsflow.probes.free_surface` (highest fluid
    particle per column + l0/2), over the fluid particles if ``particles``.

    Parameters
    ----------
    sim : Simulation
    bin : float, optional
        Column width [m] (default l0).
    path : path, optional
        Save the figure as a PNG there.
    particles : bool
        Also draw the fluid particles (light blue).

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.axes[0].lines[0]`` holds the profile as (x, h) points.
    """
    xs, h = free_surface(sim, bin=bin)
    fig = _figure((8.0, 3.5))
    ax = fig.add_subplot()
    ax.plot(xs, h, "-", color="tab:blue", lw=1.5, label="free surface h(x)")
    if particles:
        pos = np.asarray(sim.positions, dtype=float)
        fluid = np.asarray(sim.kind) == FLUID
        ax.scatter(pos[fluid, 0], pos[fluid, -1], s=2, c="lightskyblue", linewidths=0)
    ax.set(xlabel="x [m]", ylabel="h [m]", title=f"free surface, t = {float(sim.time):.3f} s")
    ax.legend(loc="upper right")
    if path is not None:
        save(fig, path)
    return fig
