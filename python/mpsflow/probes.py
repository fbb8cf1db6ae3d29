"""Probes: quantities measured on a running simulation, recorded as time series.

Every probe is called with the :class:`~mpsflow.Simulation` and returns a float (or, for
:class:`SurfaceProfile`, an array); :meth:`Simulation.run` records each probe given in ``probes=``
every ``every`` seconds of simulated time, into ``probe.times`` and ``probe.values``.

Sections are planes ``x[axis] = x``; a section's particles are the fluid particles within
``band/2`` of it (default band: 2 spacings). Velocities in porous media are filtration (Darcy)
velocities, so a section's discharge is ``q = Σ u_i V_i / band`` with ``V_i = l0^dim`` the volume a
particle stands for, per unit width across the flow (in 3-D divided by the section's width
``across``). ``direction`` = −1 counts flow towards −x as positive (the seepage box drains to the
left).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np

from .errors import invalid

if TYPE_CHECKING:  # pragma: no cover
    from .simulation import Simulation


class Probe:
    """Base class: a named quantity with its recorded time series."""

    name: str = "probe"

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

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, {len(self._times)} samples)"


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


def _check_axis(axis: int) -> int:
    if axis not in (0, 1):
        raise invalid("axis", axis, "0 (x) or 1 (y, in 3-D): a horizontal axis")
    return int(axis)


def _check_direction(direction: int) -> int:
    if direction not in (1, -1):
        raise invalid("direction", direction, "+1 (flow towards +x is positive) or -1")
    return int(direction)


class Discharge(Probe):
    """Discharge per unit width through the section ``x`` [m²/s]: ``Σ u_i l0^dim / band``
    (divided by ``across`` [m], the section's width, in 3-D)."""

    def __init__(self, x: float, axis: int = 0, band: Optional[float] = None, direction: int = 1,
                 across: Optional[float] = None, name: Optional[str] = None) -> None:
        super().__init__()
        self.x, self.axis, self.band = float(x), _check_axis(axis), band
        self.direction, self.across = _check_direction(direction), across
        self.name = name or f"discharge@{x:g}"

    def __call__(self, sim: "Simulation") -> float:
        _, vel, band = _section(sim, self.x, self.axis, self.band)
        q = self.direction * vel[:, self.axis].sum() * sim.spacing ** sim.dim / band
        if sim.dim == 3:
            across = sim.info.get("width") if self.across is None and hasattr(sim, "info") else self.across
            if not across:
                raise invalid("across", across, "the section's width in metres (3-D)")
            q /= across
        return float(q)


class MeanVelocity(Probe):
    """Mean velocity component along ``axis`` (times ``direction``) of the fluid in the section
    [m/s]; NaN when the section holds no fluid."""

    def __init__(self, x: float, axis: int = 0, band: Optional[float] = None, direction: int = 1,
                 name: Optional[str] = None) -> None:
        super().__init__()
        self.x, self.axis, self.band, self.direction = float(x), _check_axis(axis), band, _check_direction(direction)
        self.name = name or f"mean_velocity@{x:g}"

    def __call__(self, sim: "Simulation") -> float:
        _, vel, _ = _section(sim, self.x, self.axis, self.band)
        return float(self.direction * vel[:, self.axis].mean()) if len(vel) else math.nan


class Depth(Probe):
    """Water depth at the section [m]: the highest fluid particle within band/2, plus l0/2 (a
    particle stands for the cell around it), above ``floor``; NaN without fluid."""

    def __init__(self, x: float, axis: int = 0, band: Optional[float] = None, floor: float = 0.0,
                 name: Optional[str] = None) -> None:
        super().__init__()
        self.x, self.axis, self.band, self.floor = float(x), _check_axis(axis), band, float(floor)
        self.name = name or f"depth@{x:g}"

    def __call__(self, sim: "Simulation") -> float:
        pos, _, _ = _section(sim, self.x, self.axis, self.band)
        return float(pos[:, -1].max() + 0.5 * sim.spacing - self.floor) if len(pos) else math.nan


class SurfaceProfile(Probe):
    """Free-surface profile h(x) at the sections ``xs`` (one :class:`Depth` each) [m]."""

    def __init__(self, xs: Sequence[float], axis: int = 0, band: Optional[float] = None, floor: float = 0.0,
                 name: str = "surface_profile") -> None:
        super().__init__()
        self.xs = np.asarray(xs, dtype=float)
        if self.xs.ndim != 1 or len(self.xs) == 0 or not np.isfinite(self.xs).all():
            raise invalid("xs", xs, "a non-empty list of finite section positions in metres")
        self._depths = [Depth(x, axis, band, floor) for x in self.xs]
        self.name = name

    def __call__(self, sim: "Simulation") -> np.ndarray:
        return np.array([d(sim) for d in self._depths])


class HydraulicGradient(Probe):
    """Hydraulic gradient ``i = (h_up − h_down)/length`` between an upstream depth (a number, such
    as a held inflow depth, or a :class:`Depth`) and a downstream :class:`Depth`."""

    def __init__(self, upstream: "float | Depth", downstream: Depth, length: float, name: str = "hydraulic_gradient") -> None:
        super().__init__()
        if not (isinstance(length, (int, float)) and math.isfinite(length) and length > 0):
            raise invalid("length", length, "a flow length > 0 m")
        self.upstream, self.downstream, self.length, self.name = upstream, downstream, float(length), name

    def __call__(self, sim: "Simulation") -> float:
        up = self.upstream(sim) if callable(self.upstream) else float(self.upstream)
        return float((up - self.downstream(sim)) / self.length)


class Steady:
    """A stopping rule for :meth:`Simulation.run`: ``sim.run(until=mpsflow.steady(...))``.

    The run stops once every watched quantity changed by less than ``rtol`` (relative to its mean
    magnitude, or by less than ``atol``) over the last ``window`` seconds — the change is the slope
    of a least-squares line through the samples times the window, which is not fooled by the
    step-to-step noise of particle velocities — or at ``max_time``. After the run, ``converged``
    says which, ``time`` when, and :meth:`result` gives each quantity's mean over the window.
    """

    def __init__(self, *quantities: Probe, rtol: float = 0.02, window: float = 3.0, max_time: float = 60.0,
                 every: float = 0.1, atol: float = 0.0, min_time: float = 0.0) -> None:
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


def steady(*quantities: Probe, rtol: float = 0.02, window: float = 3.0, max_time: float = 60.0, every: float = 0.1,
           atol: float = 0.0, min_time: float = 0.0) -> Steady:
    """Stopping rule for ``sim.run(until=...)``: run until the watched probes change by less than
    ``rtol`` over ``window`` seconds, or until ``max_time`` [s] (see :class:`Steady`)."""
    return Steady(*quantities, rtol=rtol, window=window, max_time=max_time, every=every, atol=atol, min_time=min_time)


def seepage_probes(sim: "Simulation") -> dict[str, Probe]:
    """The probes of the paper's seepage box (:func:`mpsflow.cases.paper_seepage`): discharge at
    the inflow end, middle and outflow end of the block (sections at x = L − 2 l0, L/2, 2 l0),
    mean filtration velocity at the middle (x = L/2 ± l0) and at the outflow end (the first two
    spacings of the block, 0 < x < 2 l0), depth h1 at the outflow end, the free-surface profile
    over the block, and the hydraulic gradient (h2 − h1)/L. Flow towards the outflow (−x) counts
    positive."""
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
