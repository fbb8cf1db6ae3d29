"""Probes: quantities measured on a running simulation, recorded as time series.

A probe is an object of one of the :class:`Probe` classes below. Calling it with the
:class:`~mpsflow.Simulation` measures it now: ``probe(sim)`` returns a float (a *scalar* probe),
an array of floats (:class:`Speed`, :class:`Particles`: one value per column; :class:`SurfaceProfile`:
one depth per section) or, for the profiles whose bins follow the water (:class:`VelocityProfile`,
:class:`FreeSurface`), a pair of arrays (bin centres, values).

There are two ways to record one, and they take the same probe objects:

* :meth:`Simulation.run` records each probe given in ``probes=`` (and those a stopping rule
  :func:`steady` watches) every ``every`` seconds of simulated time, into the probe's own
  ``probe.times`` and ``probe.values`` (:meth:`Probe.record`); ``probe.mean(since)`` averages them.
* :class:`mpsflow.output.Recorder` (what a scene file's run uses) writes ``probe.measure(sim)`` —
  the same measurement as named columns, e.g. ``{"q": 1.2e-4}`` or ``{"x": [...], "h": [...]}`` —
  to ``<probe name>.csv``, one row per record (a *profile* probe, ``probe.profile``: one row per
  bin per record).

Each class has a scene-file name, its :attr:`Probe.kind` (the keys of :data:`KINDS`), and
describes its parameters in :attr:`Probe.parameters`; ``probe.params`` gives the parameters of one
probe as plain data and :func:`make` builds a probe from them, so that
``make(p.kind, name=p.name, **p.params)`` is ``p`` again. In a scene file::

    [[probes]]
    name = "u_middle"
    kind = "mean_velocity"
    x = 0.135
    band = 0.02
    direction = -1

The kinds — scene-file name, class with its scene-file parameters (* required), columns::

    discharge           Discharge(x*, axis, band, direction, across, window)   q
    mean_velocity       MeanVelocity(x*, axis, band, direction, window)        u
    depth               Depth(x*, axis, band, floor)                           h
    surface_profile     SurfaceProfile(xs*, axis, band, floor)                 x, h (profile)
    hydraulic_gradient  HydraulicGradient(length*, downstream*, upstream | upstream_x,
                                          axis, band, floor)                   i
    velocity_profile    VelocityProfile(x*, axis, band, bin)                   z, u (profile)
    free_surface        FreeSurface(bin, axis)                                 x, h (profile)
    surge_front         SurgeFront(axis)                                       front
    speed               Speed()                                                max, rms
    pressure            Pressure(at*, radius)                                  p
    particles           Particles()                                            fluid, added, removed, absorbed

Sections are planes ``x[axis] = x``; a section's particles are the fluid particles within
``band/2`` of it (default band: 2 spacings), each counted whole (``window="box"``, the default).
With ``window="hat"`` (discharge and mean velocity) a particle at a distance s from the plane is
weighted ``1 − |s|/band`` out to ``|s| < band``: the weights integrate to ``band`` as the box's
do, so steady uniform flow gives the same q, but a particle entering or leaving the section counts
in gradually instead of at once. That is the field's practice (SPH gauges interpolate with the
kernel), and on a steady flow it is the quieter estimate: in the paper's seepage box (glass beads,
h2 = 0.30 m, l0 = 0.01 m) the 0.1-s samples of the middle section's discharge over the last 10 s
of 20 s spread by 3.6 % with a 2-l0 box (about 60 particles, each entering or leaving moves q by
~1.7 %) and by 0.8 % with a 2-l0 hat, while their 1-s means spread by 0.4–0.5 % in both. Velocities in porous media are filtration (Darcy)
velocities, so a section's discharge is ``q = Σ u_i V_i / band`` with ``V_i = l0^dim`` the volume a
particle stands for, per unit width across the flow (in 3-D divided by the section's width
``across``). ``direction`` = −1 counts flow towards −x as positive (the seepage box drains to the
left).

Adding a probe kind is one :class:`Probe` subclass with a ``kind``, ``columns``, ``parameters``
(its constructor's arguments but ``name``) and ``__call__``, listed in :data:`KINDS`. The data
function :func:`free_surface` is also used by :mod:`mpsflow.plots`. Only numpy is needed here.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Mapping, Optional, Sequence

import numpy as np

from .errors import invalid
from .scene import FLUID

if TYPE_CHECKING:  # pragma: no cover
    from .simulation import Simulation

__all__ = [
    "Probe",
    "Discharge",
    "MeanVelocity",
    "Depth",
    "SurfaceProfile",
    "HydraulicGradient",
    "VelocityProfile",
    "FreeSurface",
    "SurgeFront",
    "Speed",
    "Pressure",
    "Particles",
    "KINDS",
    "REQUIRED",
    "make",
    "Steady",
    "steady",
    "seepage_probes",
    "free_surface",
]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()
"""Marks a required parameter in :attr:`Probe.parameters`."""


class Probe:
    """Base class: a named quantity with its recorded time series.

    Class attributes of each kind: ``kind`` (its name in scene files, a key of :data:`KINDS`),
    ``columns`` (the names of what :meth:`measure` returns, the CSV columns after ``t``),
    ``profile`` (True if those are arrays, one CSV row per bin) and ``parameters`` (constructor
    argument → ``(type, default)``, type ``"float"``, ``"int"``, ``"vector"`` (one coordinate per
    axis), ``"floats"`` (a list of numbers) or a tuple of the strings allowed; default
    :data:`REQUIRED`, a value, or None for
    "chosen from the simulation")."""

    name: str = "probe"
    kind: str = ""
    columns: tuple[str, ...] = ("value",)
    profile: bool = False
    parameters: Mapping[str, tuple[Any, Any]] = {}

    def __init__(self) -> None:
        self._times: list[float] = []
        self._values: list = []

    def __call__(self, sim: "Simulation"):  # pragma: no cover - abstract
        raise NotImplementedError

    def record(self, sim: "Simulation") -> None:
        """Measures now and appends (time, value) to the series."""
        self._times.append(sim.time)
        self._values.append(self(sim))

    @property
    def times(self) -> np.ndarray:
        """Times of the recorded values [s]."""
        return np.asarray(self._times, dtype=float)

    @property
    def values(self) -> np.ndarray:
        """Recorded values (one row per time for array probes)."""
        return np.asarray(self._values, dtype=float)

    def mean(self, since: float = 0.0) -> float:
        """Mean of the values recorded at t ≥ ``since``."""
        keep = self.times >= since
        return float(np.mean(self.values[keep])) if keep.any() else math.nan

    def measure(self, sim: "Simulation") -> dict:
        """The probe measured now, as columns (:attr:`columns` → value): floats for a scalar
        probe, equal-length arrays for a profile probe. What a :class:`mpsflow.output.Recorder`
        writes; it does not touch :attr:`times` and :attr:`values`."""
        return self._columns(self(sim))

    def _columns(self, value: Any) -> dict:
        if len(self.columns) == 1:
            return {self.columns[0]: value}
        return dict(zip(self.columns, value))

    @property
    def params(self) -> dict:
        """This probe's parameters (of :attr:`parameters`) as plain data: the required ones and
        those that differ from their defaults."""
        out: dict[str, Any] = {}
        for key, (_, default) in self.parameters.items():
            value = getattr(self, key)
            if value is None or (default is not REQUIRED and default is not None and _plain(value) == default):
                continue
            out[key] = _plain(value)
        return out

    @classmethod
    def from_params(cls, params: Mapping[str, Any], name: Optional[str] = None) -> "Probe":
        """A probe of this kind from :attr:`params`-style plain data (see :func:`make`)."""
        return cls(**params, **({} if name is None else {"name": name}))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, {len(self._times)} samples)"


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def _fluid(sim: Any) -> np.ndarray:
    return np.asarray(sim.kind) == FLUID


def _band(sim: "Simulation", band: Optional[float]) -> float:
    band = 2 * sim.spacing if band is None else float(band)
    if not (math.isfinite(band) and band > 0):
        raise invalid("band", band, "a section thickness > 0 m")
    return band


def _section(sim: "Simulation", x: float, axis: int, band: Optional[float]) -> tuple[np.ndarray, np.ndarray, float]:
    """Positions and velocities of the fluid within band/2 of the section, and the band."""
    band = _band(sim, band)
    fluid = sim.fluid
    pos, vel = sim.positions[fluid], sim.velocities[fluid]
    inside = np.abs(pos[:, axis] - x) <= 0.5 * band
    return pos[inside], vel[inside], band


WINDOWS = ("box", "hat")
"""How a section weights its particles: ``"box"`` counts those within band/2 whole, ``"hat"``
weights them ``1 − |s|/band`` out to band (see the module's docstring)."""


def _check_window(window: str) -> str:
    if window not in WINDOWS:
        raise invalid("window", window, "'box' (the particles within band/2, whole) or 'hat' (weighted 1 − |s|/band)")
    return str(window)


def _weighted_section(sim: "Simulation", x: float, axis: int, band: Optional[float], window: str) -> tuple[np.ndarray, np.ndarray, float]:
    """Velocities of the fluid in the section, their weights (1 in the box; ``1 − |s|/band`` in
    the hat) and the band: ``Σ w_i`` estimates the section's particles per band."""
    if window == "box":
        _, vel, band = _section(sim, x, axis, band)
        return vel, np.ones(len(vel)), band
    band = _band(sim, band)
    fluid = sim.fluid
    w = 1.0 - np.abs(sim.positions[fluid, axis] - x) / band
    inside = w > 0
    return sim.velocities[fluid][inside], w[inside], band


def _check_axis(axis: int) -> int:
    if axis not in (0, 1):
        raise invalid("axis", axis, "0 (x) or 1 (y, in 3-D): a horizontal axis")
    return int(axis)


def _check_direction(direction: int) -> int:
    if direction not in (1, -1):
        raise invalid("direction", direction, "+1 (flow towards +x is positive) or -1")
    return int(direction)


class Discharge(Probe):
    """Discharge per unit width through the section ``x`` [m²/s]: ``Σ w_i u_i l0^dim / band``
    (divided by ``across`` [m], the section's width, in 3-D); ``w_i`` is 1 for the particles
    within band/2 (``window="box"``) or ``1 − |s_i|/band`` (``"hat"``). Column ``q``."""

    kind = "discharge"
    columns = ("q",)
    parameters = {
        "x": ("float", REQUIRED),
        "axis": ("int", 0),
        "band": ("float", None),
        "direction": ("int", 1),
        "across": ("float", None),
        "window": (WINDOWS, "box"),
    }

    def __init__(
        self,
        x: float,
        axis: int = 0,
        band: Optional[float] = None,
        direction: int = 1,
        across: Optional[float] = None,
        window: str = "box",
        name: Optional[str] = None,
    ) -> None:
        super().__init__()
        self.x, self.axis, self.band = float(x), _check_axis(axis), band
        self.direction, self.across, self.window = _check_direction(direction), across, _check_window(window)
        self.name = name or f"discharge@{x:g}"

    def __call__(self, sim: "Simulation") -> float:
        vel, w, band = _weighted_section(sim, self.x, self.axis, self.band, self.window)
        q = self.direction * (w * vel[:, self.axis]).sum() * sim.spacing**sim.dim / band
        if sim.dim == 3:
            across = sim.info.get("width") if self.across is None and hasattr(sim, "info") else self.across
            if not across:
                raise invalid("across", across, "the section's width in metres (3-D)")
            q /= across
        return float(q)


class MeanVelocity(Probe):
    """Mean velocity component along ``axis`` (times ``direction``) of the fluid in the section
    [m/s], weighted as :class:`Discharge` weights it (``window``); NaN when the section holds no
    fluid. Column ``u``."""

    kind = "mean_velocity"
    columns = ("u",)
    parameters = {
        "x": ("float", REQUIRED),
        "axis": ("int", 0),
        "band": ("float", None),
        "direction": ("int", 1),
        "window": (WINDOWS, "box"),
    }

    def __init__(
        self, x: float, axis: int = 0, band: Optional[float] = None, direction: int = 1, window: str = "box", name: Optional[str] = None
    ) -> None:
        super().__init__()
        self.x, self.axis, self.band, self.direction = float(x), _check_axis(axis), band, _check_direction(direction)
        self.window = _check_window(window)
        self.name = name or f"mean_velocity@{x:g}"

    def __call__(self, sim: "Simulation") -> float:
        vel, w, _ = _weighted_section(sim, self.x, self.axis, self.band, self.window)
        return float(self.direction * (w * vel[:, self.axis]).sum() / w.sum()) if len(vel) else math.nan


class Depth(Probe):
    """Water depth at the section [m]: the highest fluid particle within band/2, plus l0/2 (a
    particle stands for the cell around it), above ``floor``; NaN without fluid. Column ``h``."""

    kind = "depth"
    columns = ("h",)
    parameters = {"x": ("float", REQUIRED), "axis": ("int", 0), "band": ("float", None), "floor": ("float", 0.0)}

    def __init__(self, x: float, axis: int = 0, band: Optional[float] = None, floor: float = 0.0, name: Optional[str] = None) -> None:
        super().__init__()
        self.x, self.axis, self.band, self.floor = float(x), _check_axis(axis), band, float(floor)
        self.name = name or f"depth@{x:g}"

    def __call__(self, sim: "Simulation") -> float:
        pos, _, _ = _section(sim, self.x, self.axis, self.band)
        return float(pos[:, -1].max() + 0.5 * sim.spacing - self.floor) if len(pos) else math.nan


class SurfaceProfile(Probe):
    """Free-surface profile h(x) at the sections ``xs`` (one :class:`Depth` each) [m]. A profile
    probe: columns ``x`` (the sections) and ``h``."""

    kind = "surface_profile"
    columns = ("x", "h")
    profile = True
    parameters = {"xs": ("floats", REQUIRED), "axis": ("int", 0), "band": ("float", None), "floor": ("float", 0.0)}

    def __init__(
        self,
        xs: "Sequence[float] | np.ndarray",
        axis: int = 0,
        band: Optional[float] = None,
        floor: float = 0.0,
        name: str = "surface_profile",
    ) -> None:
        super().__init__()
        self.xs = np.asarray(xs, dtype=float)
        if self.xs.ndim != 1 or len(self.xs) == 0 or not np.isfinite(self.xs).all():
            raise invalid("xs", xs, "a non-empty list of finite section positions in metres")
        self._depths = [Depth(x, axis, band, floor) for x in self.xs]
        self.axis, self.band, self.floor = int(axis), band, float(floor)
        self.name = name

    def __call__(self, sim: "Simulation") -> np.ndarray:
        return np.array([d(sim) for d in self._depths])

    def _columns(self, value: Any) -> dict:
        return {"x": self.xs.copy(), "h": np.asarray(value, dtype=float)}


class HydraulicGradient(Probe):
    """Hydraulic gradient ``i = (h_up − h_down)/length`` between an upstream depth (a number, such
    as a held inflow depth, or a :class:`Depth`) and a downstream :class:`Depth`. Column ``i``.

    In a scene file (and :attr:`params`) the depths are sections: ``downstream`` and
    ``upstream_x`` are their positions x [m] (with ``axis``, ``band`` and ``floor`` shared by
    both), or ``upstream`` is a fixed depth [m]."""

    kind = "hydraulic_gradient"
    columns = ("i",)
    parameters = {
        "length": ("float", REQUIRED),
        "downstream": ("float", REQUIRED),
        "upstream": ("float", None),
        "upstream_x": ("float", None),
        "axis": ("int", 0),
        "band": ("float", None),
        "floor": ("float", 0.0),
    }

    def __init__(self, upstream: "float | Depth", downstream: Depth, length: float, name: str = "hydraulic_gradient") -> None:
        super().__init__()
        if not (isinstance(length, (int, float)) and math.isfinite(length) and length > 0):
            raise invalid("length", length, "a flow length > 0 m")
        self.upstream, self.downstream, self.length, self.name = upstream, downstream, float(length), name

    def __call__(self, sim: "Simulation") -> float:
        up = self.upstream(sim) if callable(self.upstream) else float(self.upstream)
        return float((up - self.downstream(sim)) / self.length)

    @classmethod
    def from_params(cls, params: Mapping[str, Any], name: Optional[str] = None) -> "HydraulicGradient":
        """From plain data: ``length``, ``downstream`` (x of the downstream section), either
        ``upstream`` (a depth [m]) or ``upstream_x`` (x of the upstream section), and the
        sections' ``axis``, ``band``, ``floor``."""
        p: dict[str, Any] = dict(params)
        if ("upstream" in p) == ("upstream_x" in p):
            raise invalid(
                "upstream", p.get("upstream", p.get("upstream_x")), "either upstream (a depth in m) or upstream_x (a section's x)"
            )
        section: dict[str, Any] = {k: p.pop(k) for k in ("axis", "band", "floor") if k in p}
        downstream = Depth(p.pop("downstream"), **section)
        upstream = Depth(p.pop("upstream_x"), **section) if "upstream_x" in p else float(p.pop("upstream"))
        if name is not None:
            p["name"] = name
        return cls(upstream, downstream, **p)

    @property
    def params(self) -> dict:
        """As plain data (see the class); raises InvalidParameterError if the two depths are not
        sections of the same axis, band and floor."""
        d = self.downstream
        out: dict[str, Any] = {"length": self.length, "downstream": d.x}
        if isinstance(self.upstream, Depth):
            u = self.upstream
            if (u.axis, u.band, u.floor) != (d.axis, d.band, d.floor):
                raise invalid("upstream", u, "a Depth of the downstream's axis, band and floor (to be written as parameters)")
            out["upstream_x"] = u.x
        elif callable(self.upstream):
            raise invalid("upstream", self.upstream, "a depth or a Depth (to be written as parameters)")
        else:
            out["upstream"] = float(self.upstream)
        out.update({k: v for k, v in d.params.items() if k != "x"})
        return out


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


class _Binned(Probe):
    """A profile whose bins follow the water, so their number changes from record to record:
    ``probe(sim)`` is a pair (bin centres, values), :attr:`values` a list of such pairs."""

    profile = True

    @property
    def values(self) -> list:  # type: ignore[override]
        """Recorded (bin centres, values) pairs, one per time (their lengths differ)."""
        return list(self._values)

    def mean(self, since: float = 0.0) -> float:
        """Not defined: the bins change between records (raises InvalidParameterError)."""
        raise invalid(f"{self.name}.mean", since, "a probe with fixed bins (SurfaceProfile instead of FreeSurface)")


class VelocityProfile(_Binned):
    """Velocity profile across the section ``x`` (:meth:`Simulation.velocity_profile`): the fluid
    within ``band/2`` of it (default 2 l0) in bins ``bin`` high (default l0) along the vertical.
    A profile probe: columns ``z`` (bin centres [m]) and ``u`` (mean velocity along ``axis`` [m/s])."""

    kind = "velocity_profile"
    columns = ("z", "u")
    parameters = {"x": ("float", REQUIRED), "axis": ("int", 0), "band": ("float", None), "bin": ("float", None)}

    def __init__(
        self, x: float, axis: int = 0, band: Optional[float] = None, bin: Optional[float] = None, name: Optional[str] = None
    ) -> None:
        super().__init__()
        self.x, self.axis, self.band, self.bin = float(x), int(axis), band, bin
        self.name = name or f"velocity_profile@{x:g}"

    def __call__(self, sim: "Simulation") -> tuple[np.ndarray, np.ndarray]:
        z, u = sim.velocity_profile(x=self.x, axis=self.axis, width=self.band, bin=self.bin)
        return np.asarray(z, dtype=float), np.asarray(u, dtype=float)


class FreeSurface(_Binned):
    """Free-surface profile over the whole water (:func:`free_surface`): columns ``bin`` wide
    (default l0) from the water's left edge. A profile probe: columns ``x`` and ``h`` [m]. For
    fixed sections use :class:`SurfaceProfile`."""

    kind = "free_surface"
    columns = ("x", "h")
    parameters = {"bin": ("float", None), "axis": ("int", 0)}

    def __init__(self, bin: Optional[float] = None, axis: int = 0, name: str = "free_surface") -> None:
        super().__init__()
        self.bin, self.axis, self.name = bin, int(axis), name

    def __call__(self, sim: "Simulation") -> tuple[np.ndarray, np.ndarray]:
        return free_surface(sim, bin=self.bin, axis=self.axis)


class SurgeFront(Probe):
    """Largest fluid coordinate along ``axis`` [m] (the dam-break front). Column ``front``."""

    kind = "surge_front"
    columns = ("front",)
    parameters = {"axis": ("int", 0)}

    def __init__(self, axis: int = 0, name: str = "surge_front") -> None:
        super().__init__()
        self.axis, self.name = int(axis), name

    def __call__(self, sim: "Simulation") -> float:
        return float(sim.surge_front(axis=self.axis))


class Speed(Probe):
    """Maximum and RMS speed of the fluid [m/s] (NaN without fluid): ``probe(sim)`` is the array
    [max, rms]; columns ``max`` and ``rms``."""

    kind = "speed"
    columns = ("max", "rms")

    def __init__(self, name: str = "speed") -> None:
        super().__init__()
        self.name = name

    def __call__(self, sim: "Simulation") -> np.ndarray:
        fluid = _fluid(sim)
        if not fluid.any():
            return np.array([math.nan, math.nan])
        s = np.linalg.norm(np.asarray(sim.velocities)[fluid], axis=1)
        return np.array([s.max(), np.sqrt(np.mean(s**2))])


class Pressure(Probe):
    """Mean fluid pressure within ``radius`` (default 1.5 l0) of the point ``at`` [Pa]; NaN if no
    fluid is that close. Column ``p``."""

    kind = "pressure"
    columns = ("p",)
    parameters = {"at": ("vector", REQUIRED), "radius": ("float", None)}

    def __init__(self, at: Sequence[float], radius: Optional[float] = None, name: str = "pressure") -> None:
        super().__init__()
        self.at = [float(v) for v in at]
        self.radius, self.name = radius, name

    def __call__(self, sim: "Simulation") -> float:
        r = 1.5 * float(sim.spacing) if self.radius is None else float(self.radius)
        pos = np.asarray(sim.positions, dtype=float)
        near = _fluid(sim) & (np.linalg.norm(pos - np.asarray(self.at, dtype=float), axis=1) <= r)
        return float(np.asarray(sim.pressure)[near].mean()) if near.any() else math.nan


class Particles(Probe):
    """Particle counts: fluid particles now, and so far the particles added by the inflow,
    removed at the outflow and absorbed back into an inflow buffer
    (:attr:`Simulation.absorbed_at_inflow`). ``probe(sim)`` is the array of the four; columns
    ``fluid``, ``added``, ``removed``, ``absorbed``."""

    kind = "particles"
    columns = ("fluid", "added", "removed", "absorbed")

    def __init__(self, name: str = "particles") -> None:
        super().__init__()
        self.name = name

    def __call__(self, sim: "Simulation") -> np.ndarray:
        added, removed = sim.open_boundary_counts
        return np.array([int(_fluid(sim).sum()), int(added), int(removed), int(sim.absorbed_at_inflow)], dtype=np.int64)

    def _columns(self, value: Any) -> dict:
        return {c: int(v) for c, v in zip(self.columns, value)}


KINDS: dict[str, type[Probe]] = {
    cls.kind: cls
    for cls in (
        Discharge,
        MeanVelocity,
        Depth,
        SurfaceProfile,
        HydraulicGradient,
        VelocityProfile,
        FreeSurface,
        SurgeFront,
        Speed,
        Pressure,
        Particles,
    )
}
"""The probe classes by their scene-file name (:attr:`Probe.kind`)."""


def make(kind: str, name: Optional[str] = None, **params: Any) -> Probe:
    """A probe of the kind named ``kind`` (a key of :data:`KINDS`) from plain parameters, e.g.
    ``make("mean_velocity", name="u", x=0.135, direction=-1)``; the parameters are checked against
    the kind's :attr:`Probe.parameters` (unknown or missing ones raise InvalidParameterError).
    Returns the probe; ``make(p.kind, name=p.name, **p.params)`` rebuilds a probe ``p``."""
    if kind not in KINDS:
        raise invalid("probe kind", kind, "one of " + ", ".join(repr(k) for k in KINDS))
    cls = KINDS[kind]
    label = f"probe {name}" if name else f"probe {kind}"
    for key in params:
        if key not in cls.parameters:
            raise invalid(f"{label}: {key}", params[key], f"a parameter of {kind!r}: {', '.join(cls.parameters) or 'none'}")
    for key, (_, default) in cls.parameters.items():
        if default is REQUIRED and key not in params:
            raise invalid(f"{label}: {key}", "missing", f"{kind!r} requires {key}")
    return cls.from_params(params, name)


class Steady:
    """A stopping rule for :meth:`Simulation.run`: ``sim.run(until=mpsflow.steady(...))``.

    The run stops once every watched quantity changed by less than ``rtol`` (relative to its mean
    magnitude, or by less than ``atol``) over the last ``window`` seconds — the change is the slope
    of a least-squares line through the samples times the window, which is not fooled by the
    step-to-step noise of particle velocities — or at ``max_time``. After the run, ``converged``
    says which, ``time`` when, and :meth:`result` gives each quantity's mean over the window.
    """

    def __init__(
        self,
        *quantities: Probe,
        rtol: float = 0.02,
        window: float = 3.0,
        max_time: float = 60.0,
        every: float = 0.1,
        atol: float = 0.0,
        min_time: float = 0.0,
    ) -> None:
        if not quantities or not all(isinstance(q, Probe) for q in quantities):
            raise invalid("quantities", quantities, "one or more mpsflow.probes probes to watch")
        for name, v, lo in (("rtol", rtol, 0.0), ("window", window, 0.0), ("max_time", max_time, 0.0), ("every", every, 0.0)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > lo):
                raise invalid(name, v, f"a finite number > {lo}")
        if not (isinstance(atol, (int, float)) and atol >= 0 and math.isfinite(atol)):
            raise invalid("atol", atol, "a finite number ≥ 0")
        if window < 5 * every:
            raise invalid("window", window, f"at least 5 samples (5 × every = {5 * every} s)")
        self.quantities = list(quantities)
        self.rtol, self.window, self.max_time, self.every = float(rtol), float(window), float(max_time), float(every)
        self.atol, self.min_time = float(atol), float(min_time)
        self.converged = False
        self.time = math.nan
        self.changes: dict[str, float] = {}

    def change(self, probe: Probe, now: float) -> float:
        """Relative change of ``probe`` over the last window (inf when not enough samples)."""
        t, v = probe.times, probe.values
        keep = t >= now - self.window - 1e-9
        if t.size == 0 or t[0] > now - self.window + 1e-9 or keep.sum() < 5:
            return math.inf
        t, v = t[keep], v[keep]
        if not np.isfinite(v).all():
            return math.inf
        slope = np.polyfit(t - t.mean(), v, 1)[0]
        drift = abs(slope) * self.window
        if drift <= self.atol:
            return 0.0
        scale = abs(float(v.mean()))
        return drift / scale if scale > 0 else math.inf

    def check(self, now: float) -> bool:
        """Whether all quantities are steady at time ``now`` (also sets :attr:`changes`)."""
        self.changes = {q.name: self.change(q, now) for q in self.quantities}
        steady = now >= self.min_time + self.window and all(c <= self.rtol for c in self.changes.values())
        if steady:
            self.converged, self.time = True, now
        return steady

    def result(self) -> dict[str, float]:
        """Each watched quantity's mean over the last window."""
        end = max((q.times[-1] for q in self.quantities if len(q.times)), default=0.0)
        return {q.name: q.mean(since=end - self.window) for q in self.quantities}

    def __repr__(self) -> str:
        state = f"converged at t = {self.time:.2f} s" if self.converged else "not converged"
        return f"steady({', '.join(q.name for q in self.quantities)}; rtol {self.rtol}, window {self.window} s: {state})"


def steady(
    *quantities: Probe,
    rtol: float = 0.02,
    window: float = 3.0,
    max_time: float = 60.0,
    every: float = 0.1,
    atol: float = 0.0,
    min_time: float = 0.0,
) -> Steady:
    """Stopping rule for ``sim.run(until=...)``: run until the watched probes change by less than
    ``rtol`` over ``window`` seconds, or until ``max_time`` [s] (see :class:`Steady`)."""
    return Steady(*quantities, rtol=rtol, window=window, max_time=max_time, every=every, atol=atol, min_time=min_time)


def seepage_probes(sim: "Simulation") -> dict[str, Probe]:
    """The probes of the paper's seepage box (:func:`mpsflow.cases.paper_seepage`): discharge at
    the inflow end, middle and outflow end of the block (sections at x = L − 2 l0, L/2, 2 l0),
    mean filtration velocity at the middle (x = L/2 ± l0) and at the outflow end (the first two
    spacings of the block, 0 < x < 2 l0), depth h1 at the outflow end, the free-surface profile
    over the block, and the hydraulic gradient (h2 − h1)/L. Flow towards the outflow (−x) counts
    positive. (``scenes/paper_seepage.toml`` lists the same probes.)"""
    L, h2, l0 = sim.info["L"], sim.info["h2"], sim.spacing
    h1 = Depth(l0, band=2 * l0, name="h1")
    return {
        "discharge_inflow": Discharge(L - 2 * l0, band=2 * l0, direction=-1, name="discharge_inflow"),
        "discharge_middle": Discharge(L / 2, band=2 * l0, direction=-1, name="discharge_middle"),
        "discharge_outflow": Discharge(2 * l0, band=2 * l0, direction=-1, name="discharge_outflow"),
        "u_middle": MeanVelocity(L / 2, band=2 * l0, direction=-1, name="u_middle"),
        "u_outflow": MeanVelocity(l0, band=2 * l0, direction=-1, name="u_outflow"),
        "h1": h1,
        "hydraulic_gradient": HydraulicGradient(h2, h1, L),
        "surface": SurfaceProfile(np.arange(0.5 * l0, L, l0), band=l0, name="surface"),
    }
