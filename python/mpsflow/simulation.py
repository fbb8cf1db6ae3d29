"""The :class:`Simulation`: set up from a :class:`~mpsflow.Scene`, stepped in Rust."""

from __future__ import annotations

import copy
import math
import os
import warnings
from typing import Any, Callable, Optional, Sequence

import numpy as np

from . import _core
from .errors import LostParticleWarning, invalid
from .probes import Probe, Steady
from .scene import FLUID, Scene, _is_real


def option_schema(dim: int = 2) -> list[dict[str, Any]]:
    """The options of :class:`Simulation` as the engine defines them, in the order it applies
    them: a list of dicts with ``name``, ``group``, ``type`` ("float", "int", "bool", "choice",
    "vector"), ``allowed`` (the names of a choice, else what a value must be), ``meanings`` (name →
    what it is, for a choice), ``default`` (of the "standard" formulation in ``dim`` dimensions),
    ``defaults`` (formulation → default; None where the option is not in use), ``requires`` and
    ``doc``."""
    return _core.option_schema(dim)


_SCHEMA = _core.option_schema(2)


def _option_names(kind: Optional[str] = None, group: Optional[str] = None) -> tuple[str, ...]:
    """The names of the options of a type and/or group (from the engine's schema)."""
    return tuple(o["name"] for o in _SCHEMA if kind in (None, o["type"]) and group in (None, o["group"]))


class Simulation:
    """An MPS simulation of a scene.

    Parameters
    ----------
    scene : Scene
        What to simulate.
    dt : float
        Time step [s] (paper: 1e-3 s at l0 = 0.01 m).
    **options
        Model and solver options (see :attr:`parameters` for the resolved values; the engine
        defines them: :func:`option_schema` lists each with its group, type, allowed values and
        defaults per formulation):

        ``formulation`` ("standard" | "mps_basic" | "paper")
            Preset. "paper" is exactly Izumi & Mizuta (2018): one radius 2.1 l0, source term (12)
            without relaxation, no compressibility, φ̂ = φ_i, no clipping, no collision.
            "mps_basic" is the Koshizuka lab's reference practice (MPS-Basic):
            radii 2.1/3.1 l0, relaxation 0.2, compressibility 0.45e-9 1/Pa, negative pressure
            clipped, φ̂ = min_j φ_j, collision at 0.5 l0 with restitution 0.2.
            "standard" (default) is "mps_basic" plus particle shifting (``shifting=2``, Lind et
            al. 2012), which quiets a tank at rest, and in porous scenes the pressure equation in
            divergence form (``porous_pressure="harmonic"``).
        ``density`` [kg/m³], ``viscosity`` [m²/s], ``gravity``, ``body_force`` [m/s², vectors]
        ``number_density_radius``, ``laplacian_radius`` (the pressure equation's),
        ``viscosity_radius`` (the viscous term's) [spacings]
        ``surface_threshold`` (β), ``relaxation``, ``compressibility`` [1/Pa]
        ``source_term`` ("number_density" | "mixed" | "ecs"), ``mixed_source_weight``; "ecs" is the
        velocity divergence with the error-compensating source of Khayyer & Gotoh (2011)
        ``clip_negative_pressure``, ``gradient`` ("own" | "min")
        ``gradient_correction`` (bool, default False): the corrective matrix of Khayyer & Gotoh
        (2011) in the pressure gradient, exact for linear pressure on any arrangement (see the
        stability page, docs/stability/index.md, for what it changes)
        ``pressure_model`` ("laplacian" | "constraint"): "laplacian" (default) is the paper's
        pair, the pressure equation (12) and the gradient model (5); "constraint" takes the
        pressure as the multiplier of each particle's number-density constraint n = n0 — the
        force is that constraint's exact gradient, so the pressure does no net work on motion
        that keeps the number densities, and the pressure equation is the projection that goes
        with it (a wider stencil: ~1.6× the step time in 2-D; its preconditioner is IC(0), on
        which MIC(0) breaks down). A tank at rest then settles instead of leaving its lattice
        (docs/stability/tank_instability.md), and the wall's run-up pressure in a dam break
        matches the experiment (mean of 8 runs: +0.4 %, against −21 % with "laplacian").
        ``gradient``, ``gradient_correction`` and ``porous_pressure`` do not apply to it (porous
        zones enter in divergence form)
        ``constraint_weight`` ("mps" (default) | "smooth", only with "constraint"): the weight of
        the constraint's number density — eq. (7), or r_e/r + r/r_e − 2 whose slope vanishes at
        r_e, so that the force does not jump where a pair crosses r_e. "smooth" on a hexagonal
        packing (``Scene(packing="hexagonal")``) holds a tank at rest to 1e-4 √(gH) over 10 s
        ``laplacian_blend`` (fraction in (0, 1], default 0.3, only with "constraint"): the share
        of eq. (12)'s Laplacian in its pressure equation, which gives stiffness to an odd–even
        pressure pattern that exerts no force on a lattice
        ``collision``, ``collision_distance`` [spacings], ``restitution``,
        ``wall_collision_distance`` [spacings] between water and wall particles (default 0.5 in
        2-D, 0.8 in 3-D, where a 3-D wall's particles leave square holes that 0.5 l0 lets water
        through; "mps_basic": 0.5)
        ``shifting`` (coefficient A of Lind et al. 2012; 0 turns shifting off)
        ``dynamic_stabilisation`` (α in [0, 1), default 0: off): after the correction, pairs of
        fluid particles closer than α l0 are pushed back to α l0 (Tsuruta, Khayyer & Gotoh 2013;
        docs/stability/tank_instability.md, item 7, for what it does and does not do)
        ``resistance`` ("semi_implicit" | "explicit"): integration of the Forchheimer drag;
        "explicit" is the paper's eq. (10), unstable once (nΔt/C_r) g a > 2
        ``porosity_smoothing`` (bool): average n, a, b over r_e at zone edges (default True;
        the paper: False), ``resistance_gravity`` (g in a g u + b g u|u|, default 9.81)
        ``porous_pressure`` ("harmonic" | "local"): the porous factor h/Δt = n/C_r in the pressure
        equation — "harmonic" (default of "standard") solves ∇·((h/Δt)∇p) = b with the harmonic
        mean per pair, continuous in flux across a porosity jump; "local" (the paper's eq. 12,
        default of "paper" and "mps_basic") divides each particle's source by its own factor
        ``preconditioner`` ("auto" (default) | "mic0" | "two_level" | "ic0" | "jacobi"): "auto" is
        MIC(0), and "two_level" from 15,000 unknowns in 2-D; "two_level" is IC(0) with a coarse
        space of particle aggregates deflated exactly, whose CG iterations do not grow with the
        size (~20 per step from 7k to 110k unknowns; ``python -m mpsflow.bench solver``);
        "ic0" is the paper's ICCG. ``mic_omega``, ``cg_tolerance``,
        ``cg_max_iterations``, ``cg_kernel`` ("fused" (default): the engine's own CG loop with
        fused products; "faer": faer's conjugate_gradient — the same method, kept to compare),
        ``factor_reuse`` (default 4 in "standard", 1 in "mps_basic" and "paper"): pressure solves
        one IC(0)/MIC(0) factorisation serves, refactored sooner when the CG iterations grow by a
        quarter and whenever particles are added or removed; the same pressure to the CG
        tolerance, the step ~10 % cheaper (checkpoints keep the factor: a resumed run matches)
        ``speed_limit`` [m/s] (0: 10× the scene's velocity scale), ``max_courant``
        ``lost_particles`` ("remove" (default) | "error"): a water particle that leaves the domain
        (over the top of an open tank, along any axis that is not periodic) is removed after its
        step and counted in :attr:`lost`, with a :class:`~mpsflow.LostParticleWarning` the first
        time; "error" stops the run instead (:class:`~mpsflow.UnstableError`, cause
        ``"out_of_domain"``). A particle cannot leave through a wall: the health check stops it in
        the wall first. As at an outflow, the particles after a removed one move down one index
        ``courant``: 0 (default) keeps ``dt`` fixed; C in (0, 1] makes the step adaptive: each
        step is the smallest of ``dt`` (the largest step), C l0 / max|u|, C √(l0/|g + f|), the viscous limit
        l0²/(8ν) and, with the explicit resistance, its drag limit; :attr:`dt` is then the last
        step taken and :meth:`run` advances in simulated time
        ``neighbor_skin`` [spacings], ``neighbor_reuse`` (default True in "standard", False in
        "mps_basic" and "paper"): the neighbour list is kept across steps while no particle moved
        more than half the skin since the search (the same pairs, summed in the list's order; a
        slow flow searches on a few steps in a hundred, ``phase_times["neighbor_searches"]``),
        ``threads`` (0: all cores), ``parallel_threshold``
    """

    #: The geometry and settings of a ready-made case (set by :mod:`mpsflow.cases`; absent otherwise).
    info: dict[str, Any]

    def __init__(self, scene: Scene, dt: float, **options: Any) -> None:
        if not isinstance(scene, Scene):
            raise invalid("scene", type(scene).__name__, "an mpsflow.Scene")
        if not (_is_real(dt) and math.isfinite(dt) and dt > 0):
            raise invalid("dt", dt, "a finite time step > 0 s")
        for key in _option_names("vector"):  # numpy arrays and tuples as lists of floats
            if key in options:
                try:
                    options[key] = [float(v) for v in np.asarray(options[key], dtype=float).ravel()]
                except (TypeError, ValueError):
                    raise invalid(key, options[key], f"a vector of {scene.dim} floats [m/s²]") from None
        # the engine checks every option and the rules that tie them to the scene (wall layers,
        # porous options only with porous zones): Simulation::from_description
        self.scene = scene
        # what a checkpoint needs to make this simulation again (the scene as it is now)
        self._init_args = (copy.deepcopy(scene), float(dt), dict(options))
        self._engine = _core.Simulation(scene.description(), float(dt), **options)
        self._warned_lost = False

    # --- state ---------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        return self._engine.dim

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._engine.time

    @property
    def steps(self) -> int:
        return self._engine.steps

    @property
    def dt(self) -> float:
        """The time step [s]: Δt, or with an adaptive step (``courant`` > 0) the last one taken."""
        return self._engine.dt

    @property
    def spacing(self) -> float:
        return self._engine.spacing

    @property
    def positions(self) -> np.ndarray:
        """Particle positions, (N, dim) [m] (a copy)."""
        return self._engine.positions

    @property
    def velocities(self) -> np.ndarray:
        """Particle velocities, (N, dim) [m/s]: filtration (Darcy) velocity inside porous media."""
        return self._engine.velocities

    @property
    def pressure(self) -> np.ndarray:
        """Particle pressure, (N,) [Pa]."""
        return self._engine.pressure

    @property
    def kind(self) -> np.ndarray:
        """Particle kinds, (N,) uint8: FLUID, WALL, DUMMY, INFLOW."""
        return self._engine.kind

    @property
    def fluid(self) -> np.ndarray:
        """Boolean mask of the fluid particles."""
        return self.kind == FLUID

    @property
    def number_density(self) -> np.ndarray:
        """Particle number density n* of the last step (0 at dummy wall particles, which only fill
        their neighbours' number density: nothing is computed at them)."""
        return self._engine.number_density

    @property
    def porosity(self) -> np.ndarray:
        """Local porosity of each particle in the last step (1 in free water)."""
        return self._engine.porosity

    @property
    def on_surface(self) -> np.ndarray:
        """Free-surface flags of the last step."""
        return self._engine.on_surface

    @property
    def effects(self) -> list[str]:
        """The parts of the model this simulation runs (only those its scene calls for)."""
        return self._engine.effects

    @property
    def parameters(self) -> dict[str, Any]:
        """All parameters, as resolved (defaults filled in)."""
        return self._engine.parameters

    @property
    def kernel(self) -> dict[str, float]:
        """n0 and λ of the number-density and Laplacian radii (full lattice)."""
        return self._engine.kernel

    @property
    def solver_stats(self) -> dict[str, float]:
        """Last pressure solve: iterations, relative_residual, unknowns, nonzeros."""
        return self._engine.solver_stats

    @property
    def open_boundary_counts(self) -> tuple[int, int]:
        """Fluid particles added to the reservoir (inflow) and removed at the outflow so far."""
        return self._engine.open_boundary_counts

    @property
    def effect_times(self) -> dict[str, float]:
        """Seconds spent so far in each optional effect (viscosity, porous_resistance, collision,
        shifting, open_boundaries), inside the phases of :attr:`phase_times`; an effect the scene
        does not call for runs no code and stays at 0."""
        return self._engine.effect_times

    @property
    def absorbed_at_inflow(self) -> int:
        """Fluid particles that went back into the inflow buffer (or too close to it) and were
        absorbed, so far. The net inflow is ``open_boundary_counts[0] - absorbed_at_inflow``."""
        return self._engine.absorbed_at_inflow

    @property
    def lost(self) -> int:
        """Water particles that left the domain and were removed so far (see the option
        ``lost_particles``); kept in checkpoints."""
        return self._engine.lost

    @property
    def lost_volume(self) -> float:
        """The water volume of the :attr:`lost` particles, one cell l0^dim each [m³; in 2-D m² per
        metre of width]."""
        return self._engine.lost_volume

    def _warn_lost(self, before: int) -> None:
        """A :class:`~mpsflow.LostParticleWarning` at the first loss of this simulation (``before``:
        :attr:`lost` before the steps just taken; a run resumed from a checkpoint warns at its own
        first loss)."""
        if not self._warned_lost and self._engine.lost > before:
            self._warned_lost = True
            warnings.warn(
                LostParticleWarning(
                    f"{self._engine.lost} water particle(s) left the domain by t = {self.time:.4g} s and were removed "
                    "(sim.lost counts them; lost_particles='error' stops the run instead)"
                ),
                stacklevel=3,
            )

    @property
    def phase_times(self) -> dict[str, float]:
        """Seconds spent so far in neighbour search, explicit terms, assembly, solve, correction;
        also the counts ``neighbor_searches`` (all of them: with ``neighbor_reuse`` the list is kept
        across steps), ``extra_neighbor_searches`` (those beyond one per step, before the viscous
        term), ``cg_iterations`` and ``parallel_steps`` (the steps whose loops ran on more than one
        thread: with ``threads`` > 1, those of at least ``parallel_threshold`` particles)."""
        return self._engine.phase_times

    # --- stepping ------------------------------------------------------------------------
    def step(self, n: int = 1) -> "Simulation":
        """Advances ``n`` steps (GIL released; Ctrl-C stops between steps).

        Raises :class:`~mpsflow.UnstableError` if a health check fails; the simulation then keeps
        the state before the failing step."""
        if not (isinstance(n, (int, np.integer)) and not isinstance(n, bool) and 0 <= n < 2**63):
            raise invalid("n", n, "a number of steps ≥ 0 (an integer)")
        before = self._engine.lost
        try:
            self._engine.step(int(n))
        finally:
            self._warn_lost(before)
        return self

    def run(
        self,
        until: "float | Steady",
        progress: bool = False,
        every: Optional[float] = None,
        callback: Optional[Callable[["Simulation"], None]] = None,
        probes: Sequence[Probe] = (),
        checkpoint: Optional[str] = None,
        checkpoint_every: Optional[float] = None,
    ) -> "Simulation":
        """Runs to time ``until`` [s], or, given ``mpsflow.steady(...)``, until the quantities it
        watches are steady (or its ``max_time``); afterwards that object says whether it converged
        and when.

        Every ``every`` seconds of simulated time (default: the steady rule's ``every``, or 1/200 of
        the run) it records each of ``probes`` (see :mod:`mpsflow.probes`) and calls
        ``callback(sim)``. ``progress`` shows a progress bar (tqdm) with the simulated time, CG
        iterations, steps/s and an ETA.

        With ``checkpoint`` (a path) it saves a checkpoint there (:meth:`save_checkpoint`) every
        ``checkpoint_every`` seconds of simulated time (default: only at the end) and at the end;
        :meth:`load_checkpoint` resumes from it."""
        rule = until if isinstance(until, Steady) else None
        if rule is not None:
            end = rule.max_time
            if every is None:
                every = rule.every
        elif not isinstance(until, Steady) and _is_real(until) and math.isfinite(until):
            end = float(until)
        else:
            raise invalid("until", until, "a finite end time in seconds, or mpsflow.steady(...)")
        if isinstance(probes, Probe) or not all(isinstance(p, Probe) for p in probes):
            raise invalid("probes", probes, "a list of mpsflow.probes probes")
        watched = list(probes) + ([q for q in rule.quantities if q not in probes] if rule is not None else [])
        if callback is not None and not callable(callback):
            raise invalid("callback", callback, "None or a function of the simulation")
        if every is not None and not (_is_real(every) and math.isfinite(every) and every > 0):
            raise invalid("every", every, "an interval > 0 s")
        if checkpoint_every is not None and not (_is_real(checkpoint_every) and math.isfinite(checkpoint_every) and checkpoint_every > 0):
            raise invalid("checkpoint_every", checkpoint_every, "an interval > 0 s of simulated time")
        if checkpoint is not None and not isinstance(checkpoint, (str, os.PathLike)):
            raise invalid("checkpoint", checkpoint, "None or a file path")
        if checkpoint is None and checkpoint_every is not None:
            raise invalid("checkpoint", checkpoint, "a file path, to save to every checkpoint_every seconds")
        next_checkpoint = math.inf if checkpoint is None or checkpoint_every is None else self.time + checkpoint_every
        remaining = (end - self.time) / self.dt
        if remaining > 2**62:
            raise invalid("until", until, f"an end time within 2^62 steps of dt = {self.dt} s")
        total = max(0, int(round(remaining))) if remaining > 0 else 0
        if self.parameters["courant"] > 0:
            # adaptive step: advance in simulated time, landing on each sampling time
            interval = every if every is not None else max((end - self.time) / 200, 1e-12)
            if checkpoint_every is not None:
                interval = min(interval, checkpoint_every)
            slack = 1e-9 * interval

            def advance() -> float:
                before = self.time
                self._engine.advance_to(min(self.time + interval, end))
                return round(self.time - before, 6)

            def finished() -> bool:
                return self.time >= end - slack

            def sample_due() -> bool:
                return True

            bar_total, unit, desc = round(max(end - self.time, 0.0), 6), "s", "mpsflow (adaptive Δt)"
        else:
            chunk = max(1, total // 200)
            if every is not None:
                chunk = max(1, round(min(every / self.dt, 2.0**62)))
            if checkpoint_every is not None and math.isfinite(next_checkpoint):
                chunk = min(chunk, max(1, round(min(checkpoint_every / self.dt, 2.0**62))))
            slack, done = 0.5 * self.dt, [0]

            def advance() -> float:
                n = min(chunk, total - done[0])
                self._engine.step(n)
                done[0] += n
                return n

            def finished() -> bool:
                return done[0] >= total

            def sample_due() -> bool:
                return every is None or done[0] % chunk == 0

            bar_total, unit, desc = total, "step", "mpsflow"
        bar = None
        if progress:
            from .progress import bar as progress_bar

            bar = progress_bar(total=bar_total, unit=unit, desc=desc, leave=True)
        try:
            while not finished():
                before = self._engine.lost
                try:
                    advanced = advance()
                finally:
                    self._warn_lost(before)
                for probe in watched:
                    probe.record(self)
                if bar is not None:
                    bar.update(advanced)
                    bar.set_postfix(t=f"{self.time:.3f}s", dt=f"{self.dt:.2e}s", cg=self.solver_stats["iterations"], refresh=False)
                if callback is not None and sample_due():
                    callback(self)
                if checkpoint is not None and checkpoint_every is not None and self.time >= next_checkpoint - slack:
                    self.save_checkpoint(checkpoint)
                    next_checkpoint += checkpoint_every
                if rule is not None and rule.check(self.time):
                    break
            if checkpoint is not None:
                self.save_checkpoint(checkpoint)
        finally:
            if bar is not None:
                if rule is not None and rule.converged:
                    bar.set_description(f"mpsflow: steady at t = {self.time:.2f} s")
                bar.close()
        return self

    # --- output ------------------------------------------------------------------------
    def save_vtk(self, path: str, fluid_only: bool = False) -> str:
        """Writes the particles for ParaView (:func:`mpsflow.files.write_vtk`, by meshio,
        atomically): points with velocity, pressure, kind, porosity and number density (0 before
        the first step), as VTK XML for any name but ``.vtk`` and as legacy binary VTK for a
        ``.vtk`` name (before, any name but ``.vtu`` got hand-written legacy ASCII VTK whose title
        line held the time and step; the file no longer holds them). ``meshio.read`` reads either
        back, exactly. 2-D points get z = 0 (the vertical axis of the simulation becomes y).
        Returns the path written."""
        from .files import write_vtk

        keep = self.fluid if fluid_only else np.ones(len(self.kind), dtype=bool)
        n = int(keep.sum())
        fields = {
            "velocity": self.velocities[keep],
            "pressure": self.pressure[keep],
            "kind": self.kind[keep].astype(float),
            "porosity": self.porosity[keep],
            "number_density": self.number_density[keep] if len(self.number_density) == len(keep) else np.zeros(n),
        }
        write_vtk(path, self.positions[keep], fields)
        return path

    # --- probes --------------------------------------------------------------------------
    def velocity_profile(
        self, x: float, axis: int = 0, width: Optional[float] = None, bin: Optional[float] = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Velocity profile across the section ``x[axis] = x``: the fluid particles within
        ``width/2`` of it (default width 2 l0), averaged in bins of ``bin`` (default l0) along the
        vertical. Returns ``(z, u)``: bin centres [m] and the mean velocity component along
        ``axis`` [m/s]."""
        self._check_section(x, axis, width)
        if bin is not None and not (_is_real(bin) and math.isfinite(bin) and bin > 0):
            raise invalid("bin", bin, "None or a finite bin height > 0 m")
        width = 2 * self.spacing if width is None else float(width)
        bin = self.spacing if bin is None else float(bin)
        across = self.dim - 1 if axis != self.dim - 1 else 0
        z, u, _ = self._engine.velocity_profile(float(x), int(axis), width, across, bin)
        return z, u

    def mean_velocity(self, x: float, axis: int = 0, width: Optional[float] = None) -> float:
        """Mean velocity component along ``axis`` of the fluid within ``width/2`` of the section
        (default width 2 l0); NaN if the section holds no fluid."""
        self._check_section(x, axis, width)
        width = 2 * self.spacing if width is None else float(width)
        v = self._engine.mean_velocity(float(x), int(axis), width)
        return float("nan") if v is None else v

    def surge_front(self, axis: int = 0) -> float:
        """Largest coordinate of the fluid along ``axis`` [m] (the dam-break front)."""
        self._check_section(0.0, axis, None)
        v = self._engine.surge_front(int(axis))
        return float("nan") if v is None else v

    def _check_section(self, x: Any, axis: Any, width: Any) -> None:
        """Arguments of the probes: a coordinate, an axis index and None or a width > 0."""
        if not _is_real(x):
            raise invalid("x", x, "a coordinate in metres")
        if not (isinstance(axis, (int, np.integer)) and not isinstance(axis, bool) and 0 <= axis < self.dim):
            raise invalid("axis", axis, f"an axis index from 0 to {self.dim - 1}")
        if width is not None and not (_is_real(width) and width > 0):
            raise invalid("width", width, "None or a section width > 0 m")

    # --- checkpoints ---------------------------------------------------------------------
    def save_checkpoint(self, path: str) -> str:
        """Saves everything needed to resume this run — scene, time step, options, ``info`` and
        the engine's state — to ``path`` (an ``.npz`` with a SHA-256 checksum; written to a
        temporary file and renamed, so never half-written). Returns ``path``.
        See :mod:`mpsflow.checkpoint`."""
        from . import checkpoint

        if not isinstance(path, (str, os.PathLike)):
            raise invalid("path", path, "a file path")
        return checkpoint.save(self, path)

    @classmethod
    def load_checkpoint(cls, path: str) -> "Simulation":
        """The simulation saved by :meth:`save_checkpoint` at ``path``, at the step it was saved:
        run on, it gives the same particles, to the bit, as the run that was not interrupted.
        Raises :class:`~mpsflow.CheckpointError` if the file is missing, damaged, of another
        format version or not a checkpoint."""
        from . import checkpoint

        if not isinstance(path, (str, os.PathLike)):
            raise invalid("path", path, "a file path")
        return checkpoint.load(cls, path)
