"""Probes: quantities measured on a running simulation and recorded as time series.

A :class:`Probe` is a named measurement of one :data:`KINDS` entry with its parameters, e.g.
``Probe("front", "surge_front")`` or ``Probe("middle", "mean_velocity", {"x": 0.135})``.
``probe.measure(sim)`` returns a dict of columns: floats for a *scalar* probe (one row per
record), equal-length 1-D arrays for a *profile* probe (one row per bin per record).

The data functions :func:`free_surface` and :func:`depth` are also used by :mod:`mpsflow.plots`.
Only numpy is needed here.

Adding a probe kind is one :class:`ProbeKind` entry in :data:`KINDS`: its parameters (name →
type and default) and a function ``measure(sim, **params) -> dict``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Optional

import numpy as np

from .errors import invalid
from .scene import FLUID

__all__ = ["Probe", "ProbeKind", "KINDS", "REQUIRED", "free_surface", "depth"]


def _fluid(sim: Any) -> np.ndarray:
    return np.asarray(sim.kind) == FLUID


def free_surface(sim: Any, bin: Optional[float] = None, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Free-surface profile h(x): the fluid cut into columns ``bin`` wide along the horizontal
    ``axis`` (default 0, x); in each column that holds fluid, h is the vertical coordinate (last
    axis) of its highest fluid particle plus l0/2 (the top of that particle's cell).

    Parameters
    ----------
    sim : Simulation (or anything with ``positions``, ``kind`` and ``spacing``)
        The state to measure.
    bin : float, optional
        Column width [m]; default one spacing l0. The columns start at the left edge of the
        leftmost fluid particle's cell (its x − l0/2), so with the default width each column
        holds one column of the particle lattice.
    axis : int, optional
        The horizontal axis along which the columns run (not the vertical, last axis).

    Returns
    -------
    x, h : numpy.ndarray
        Column centres [m] and free-surface heights [m], for the columns holding fluid, in
        increasing x; empty arrays if there is no fluid.
    """
    x = np.asarray(sim.positions, dtype=float)
    l0 = float(sim.spacing)
    dim = x.shape[1]
    if not (isinstance(axis, (int, np.integer)) and 0 <= axis < dim - 1):
        raise invalid("axis", axis, f"a horizontal axis index from 0 to {dim - 2}")
    width = l0 if bin is None else float(bin)
    if not (math.isfinite(width) and width > 0):
        raise invalid("bin", bin, "a column width > 0 m")
    fluid = x[_fluid(sim)]
    if len(fluid) == 0:
        return np.zeros(0), np.zeros(0)
    origin = fluid[:, axis].min() - l0 / 2
    index = np.floor((fluid[:, axis] - origin) / width).astype(np.int64)
    top = np.full(index.max() + 1, -np.inf)
    np.maximum.at(top, index, fluid[:, -1])
    held = np.isfinite(top)
    centres = origin + (np.arange(len(top)) + 0.5) * width
    return centres[held], top[held] + 0.5 * l0


def depth(sim: Any, x: float, width: Optional[float] = None, axis: int = 0) -> float:
    """Height of the free surface at the section ``x`` [m]: the highest fluid particle within
    ``width/2`` of it (default width 2 l0) plus l0/2; NaN if the section holds no fluid."""
    l0 = float(sim.spacing)
    width = 2 * l0 if width is None else float(width)
    pos = np.asarray(sim.positions, dtype=float)
    near = _fluid(sim) & (np.abs(pos[:, axis] - float(x)) <= width / 2)
    return float(pos[near, -1].max() + 0.5 * l0) if near.any() else float("nan")


def _surge_front(sim: Any, axis: int = 0) -> dict[str, float]:
    return {"front": sim.surge_front(axis=axis)}


def _mean_velocity(sim: Any, x: float, axis: int = 0, width: Optional[float] = None) -> dict[str, float]:
    return {"u": sim.mean_velocity(x=x, axis=axis, width=width)}


def _velocity_profile(sim: Any, x: float, axis: int = 0, width: Optional[float] = None, bin: Optional[float] = None) -> dict[str, np.ndarray]:
    z, u = sim.velocity_profile(x=x, axis=axis, width=width, bin=bin)
    return {"z": np.asarray(z, dtype=float), "u": np.asarray(u, dtype=float)}


def _depth(sim: Any, x: float, width: Optional[float] = None, axis: int = 0) -> dict[str, float]:
    return {"h": depth(sim, x, width=width, axis=axis)}


def _free_surface(sim: Any, bin: Optional[float] = None, axis: int = 0) -> dict[str, np.ndarray]:
    x, h = free_surface(sim, bin=bin, axis=axis)
    return {"x": x, "h": h}


def _speed(sim: Any) -> dict[str, float]:
    fluid = _fluid(sim)
    if not fluid.any():
        return {"max": float("nan"), "rms": float("nan")}
    s = np.linalg.norm(np.asarray(sim.velocities)[fluid], axis=1)
    return {"max": float(s.max()), "rms": float(np.sqrt(np.mean(s**2)))}


def _pressure(sim: Any, at: list[float], radius: Optional[float] = None) -> dict[str, float]:
    r = 1.5 * float(sim.spacing) if radius is None else float(radius)
    pos = np.asarray(sim.positions, dtype=float)
    near = _fluid(sim) & (np.linalg.norm(pos - np.asarray(at, dtype=float), axis=1) <= r)
    return {"p": float(np.asarray(sim.pressure)[near].mean()) if near.any() else float("nan")}


def _particles(sim: Any) -> dict[str, float]:
    added, removed = sim.open_boundary_counts
    return {"fluid": int(_fluid(sim).sum()), "added": int(added), "removed": int(removed)}


@dataclass(frozen=True)
class ProbeKind:
    """One kind of probe.

    Attributes
    ----------
    parameters : dict
        Parameter name → ``(type, default)``; type is ``"float"``, ``"int"`` or ``"vector"`` (one
        coordinate per axis); default ``REQUIRED`` for a required parameter, None for "the
        function's default".
    measure : callable
        ``measure(sim, **params) -> dict`` of columns.
    profile : bool
        True if the columns are arrays (one row per bin), False for scalars.
    doc : str
        One line for the documentation.
    """

    parameters: Mapping[str, tuple[str, Any]]
    measure: Callable[..., dict]
    profile: bool
    doc: str


REQUIRED = object()
"""Marks a required probe parameter in :attr:`ProbeKind.parameters`."""

KINDS: dict[str, ProbeKind] = {
    "surge_front": ProbeKind({"axis": ("int", 0)}, _surge_front, False, "largest fluid coordinate along axis [m] (column front)"),
    "mean_velocity": ProbeKind(
        {"x": ("float", REQUIRED), "axis": ("int", 0), "width": ("float", None)}, _mean_velocity, False,
        "mean velocity component along axis of the fluid within width/2 of the section x [m/s] (column u)",
    ),
    "velocity_profile": ProbeKind(
        {"x": ("float", REQUIRED), "axis": ("int", 0), "width": ("float", None), "bin": ("float", None)}, _velocity_profile, True,
        "velocity profile across the section x: bin centres z [m], mean velocity u [m/s]",
    ),
    "depth": ProbeKind(
        {"x": ("float", REQUIRED), "width": ("float", None), "axis": ("int", 0)}, _depth, False,
        "free-surface height at the section x (highest fluid particle + l0/2) [m] (column h)",
    ),
    "free_surface": ProbeKind(
        {"bin": ("float", None), "axis": ("int", 0)}, _free_surface, True,
        "free-surface profile h(x): column centres x [m], heights h [m]",
    ),
    "speed": ProbeKind({}, _speed, False, "maximum and RMS fluid speed [m/s] (columns max, rms)"),
    "pressure": ProbeKind(
        {"at": ("vector", REQUIRED), "radius": ("float", None)}, _pressure, False,
        "mean fluid pressure within radius (default 1.5 l0) of the point at [Pa] (column p)",
    ),
    "particles": ProbeKind({}, _particles, False, "fluid particle count, particles added (inflow) and removed (outflow) (columns fluid, added, removed)"),
}
"""The probe kinds, by name."""


@dataclass(frozen=True)
class Probe:
    """A named measurement: ``kind`` is a key of :data:`KINDS`, ``params`` its parameters (only
    those given; the rest take their defaults).

    Examples
    --------
    >>> Probe("middle", "mean_velocity", {"x": 0.135}).measure(sim)   # doctest: +SKIP
    {'u': -0.0151}
    """

    name: str
    kind: str
    params: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name and all(c.isalnum() or c in "_-" for c in self.name)):
            raise invalid("probe name", self.name, "a non-empty name of letters, digits, '_' and '-' (it names a CSV file)")
        if self.kind not in KINDS:
            raise invalid("probe kind", self.kind, "one of " + ", ".join(repr(k) for k in KINDS))
        spec = KINDS[self.kind].parameters
        for key in self.params:
            if key not in spec:
                raise invalid(f"probe {self.name}: {key}", self.params[key], f"a parameter of {self.kind!r}: {', '.join(spec) or 'none'}")
        for key, (_, default) in spec.items():
            if default is REQUIRED and key not in self.params:
                raise invalid(f"probe {self.name}: {key}", "missing", f"{self.kind!r} requires {key}")

    @property
    def profile(self) -> bool:
        """True if the probe measures arrays (one CSV row per bin)."""
        return KINDS[self.kind].profile

    def measure(self, sim: Any) -> dict:
        """The probe's columns now: floats (scalar probe) or equal-length arrays (profile probe)."""
        return KINDS[self.kind].measure(sim, **self.params)
