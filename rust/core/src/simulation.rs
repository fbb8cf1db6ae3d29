//! The semi-implicit time step of the paper (Fig. 2) and the simulation that owns the state.

use crate::boundaries::free_surface::detect_free_surface;
use crate::boundaries::open::{Inflow, Outflow};
use crate::domain::{Aabb, Domain};
use crate::effects::collision::velocity_after_collision;
use crate::effects::porous::{LocalMedium, Medium, PorousZone, assign_media, temporary_velocity};
use crate::effects::shifting::shift;
use crate::effects::{Effects, viscous_acceleration};
use crate::error::{Cause, MpsError, Result};
use crate::health;
use crate::kernel::KernelConstants;
use crate::kernel::weight;
use crate::neighbors::NeighborList;
use crate::operators::Stencil;
use crate::parameters::Parameters;
use crate::particles::{Kind, Particles};
use crate::pressure::solver::{SolveStats, Workspace, solve_with};
use crate::pressure::{self, NO_ROW, PorousPressure, PressureModel, SourceTerm};
use crate::scene::Scene;
use nalgebra::{SMatrix, SVector};
use std::time::{Duration, Instant};

/// Wall-clock time spent in each phase of the step, summed over all steps.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseTimes {
    pub neighbors: Duration,
    pub explicit: Duration,
    pub assembly: Duration,
    pub solve: Duration,
    pub correction: Duration,
}

/// Wall-clock time spent in each optional effect, summed over all steps (inside the phases of
/// [`PhaseTimes`]): zero for the effects a scene does not call for, which run no code.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EffectTimes {
    pub viscosity: Duration,
    pub porous: Duration,
    pub collision: Duration,
    pub shifting: Duration,
    /// Inflow and outflow bookkeeping (buffer update, top-up, removal).
    pub open_boundaries: Duration,
}

/// A running simulation: the particles, their parameters, and reusable work arrays.
pub struct Simulation<const D: usize> {
    pub particles: Particles<D>,
    params: Parameters<D>,
    spacing: f64,
    domain: Domain<D>,
    solids: Vec<Aabb<D>>,
    media: Vec<Medium>,
    zones: Vec<PorousZone<D>>,
    local: LocalMedium,
    /// `h_i` of the correction `u^{k+1} = u* − h_i ∇p/ρ`: Δt in free water, (nΔt/C_r)/(1 + drag) in a medium.
    correction_step: Vec<f64>,
    inflow: Option<Inflow<D>>,
    outflow: Option<Outflow>,
    generation_points: Vec<SVector<f64, D>>,
    /// Fluid particles added by the inflow (entered from the buffer, or topped up).
    generated: u64,
    /// Fluid particles removed at the outflow.
    removed: u64,
    /// Fluid particles that went back into an inflow buffer and were absorbed.
    absorbed: u64,
    /// Particles with a given pressure in this step's pressure equation (free surface, inflow).
    given: Vec<bool>,
    effects: Effects,
    kernel_density: KernelConstants,
    kernel_laplacian: KernelConstants,
    neighbors: NeighborList,
    pool: Option<rayon::ThreadPool>,
    time: f64,
    steps: u64,
    last_solve: SolveStats,
    /// The pressure solver's storage, reused from step to step.
    solver_workspace: Workspace,
    times: PhaseTimes,
    effect_times: EffectTimes,
    /// The largest step: the Δt given (the step itself when it is adaptive).
    max_dt: f64,
    /// Time an `advance_to` must land on (∞ otherwise).
    step_end: f64,
    extra_neighbor_searches: u64,
    cg_iterations: u64,
    /// Steps whose loops ran in parallel (on the simulation's own pool).
    parallel_steps: u64,
    // work arrays, kept between steps to avoid allocation
    number_density: Vec<f64>,
    on_surface: Vec<bool>,
    /// Free-surface particles and their neighbours (not shifted), reused between steps.
    near_surface: Vec<bool>,
    acceleration: Vec<SVector<f64, D>>,
    work: Vec<SVector<f64, D>>,
    source: Vec<f64>,
    divergence: Vec<f64>,
    /// Gradient correction matrices (with `gradient_correction`; empty otherwise).
    correction: Vec<SMatrix<f64, D, D>>,
    /// h/Δt per particle, the pressure equation's coefficient with `PorousPressure::HarmonicMean`.
    coefficient: Vec<f64>,
    /// The number-density constraint's Jacobian, with `PressureModel::Constraint`.
    constraint: crate::pressure::constraint::Constraint<D>,
    /// Eq. (12)'s part of the constraint model's pressure equation, and its source.
    blended_equation: pressure::PressureEquation,
    blended_source: Vec<f64>,
    /// The last step's pressure equation and its unknowns, kept for their storage.
    equation: pressure::PressureEquation,
    unknowns: Vec<f64>,
    saved_position: Vec<SVector<f64, D>>,
    saved_velocity: Vec<SVector<f64, D>>,
    saved_pressure: Vec<f64>,
    build_position: Vec<SVector<f64, D>>,
    /// The rest of the state before the current step, put back if it fails (see `keep_outputs`).
    kept: Kept<D>,
}

impl<const D: usize> Simulation<D> {
    /// Validates the scene and parameters and prepares the step. When `params.health.speed_limit`
    /// is 0 it is set to 10× the scene's velocity scale: the free-fall speed over the domain's
    /// height `√(2 g H)` plus `√(2 f L)` for a body force over the domain's length.
    pub fn new(scene: Scene<D>, mut params: Parameters<D>) -> Result<Self> {
        scene.validate()?;
        params.validate()?;
        let l0 = scene.spacing;
        let extent = (0..D).map(|k| scene.domain.length(k)).fold(0.0, f64::max);
        if params.health.speed_limit == 0.0 {
            let scale = (2.0 * params.gravity.norm() * extent).sqrt() + (2.0 * params.body_force.norm() * extent).sqrt();
            params.health.speed_limit = 10.0 * scale.max(1e-3 * l0 / params.dt);
        }
        let threads = if params.threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { params.threads };
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| MpsError::invalid("threads", threads, e.to_string()))?,
            )
        } else {
            None
        };
        let effects = Effects {
            gravity: params.gravity.norm() > 0.0,
            body_force: params.body_force.norm() > 0.0,
            viscosity: params.viscosity > 0.0,
            collision: params.collision.is_some(),
            free_surface: scene.free_surface,
            periodic: scene.domain.has_periodic_axis(),
            shifting: params.shifting > 0.0,
            porous: !scene.zones.is_empty(),
            inflow: scene.inflow.is_some(),
            outflow: scene.outflow.is_some(),
        };
        let generation_points = match scene.inflow {
            Some(Inflow::Reservoir(r)) => r.generation_points(l0),
            _ => Vec::new(),
        };
        let n = scene.particles.len();
        let max_dt = params.dt;
        if !scene.free_surface {
            require_no_free_surface(&scene, &params)?;
        }
        Ok(Simulation {
            kernel_density: KernelConstants::from_packing(scene.packing, D, l0, params.number_density_radius * l0),
            kernel_laplacian: KernelConstants::from_packing(scene.packing, D, l0, params.laplacian_radius * l0),
            particles: scene.particles,
            spacing: l0,
            domain: scene.domain,
            solids: scene.solids,
            media: scene.media,
            zones: scene.zones,
            local: LocalMedium::default(),
            correction_step: Vec::new(),
            inflow: scene.inflow,
            outflow: scene.outflow,
            generation_points,
            generated: 0,
            removed: 0,
            absorbed: 0,
            given: vec![false; n],
            effects,
            params,
            neighbors: NeighborList::default(),
            pool,
            time: 0.0,
            steps: 0,
            last_solve: SolveStats::default(),
            solver_workspace: Workspace::default(),
            times: PhaseTimes::default(),
            effect_times: EffectTimes::default(),
            max_dt,
            step_end: f64::INFINITY,
            extra_neighbor_searches: 0,
            cg_iterations: 0,
            parallel_steps: 0,
            number_density: vec![0.0; n],
            on_surface: vec![false; n],
            near_surface: Vec::with_capacity(n),
            acceleration: vec![SVector::zeros(); n],
            work: vec![SVector::zeros(); n],
            source: vec![0.0; n],
            divergence: vec![0.0; n],
            correction: Vec::new(),
            coefficient: Vec::new(),
            constraint: Default::default(),
            blended_equation: Default::default(),
            blended_source: Vec::new(),
            equation: pressure::PressureEquation::default(),
            unknowns: Vec::new(),
            saved_position: Vec::with_capacity(n),
            saved_velocity: Vec::with_capacity(n),
            saved_pressure: Vec::with_capacity(n),
            build_position: Vec::with_capacity(n),
            kept: Kept::default(),
        })
    }

    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The step of the last time step [s] (Δt, or the adaptive step last taken).
    pub fn dt(&self) -> f64 {
        self.params.dt
    }
    pub fn spacing(&self) -> f64 {
        self.spacing
    }
    pub fn parameters(&self) -> &Parameters<D> {
        &self.params
    }
    pub fn domain(&self) -> &Domain<D> {
        &self.domain
    }
    pub fn effects(&self) -> Effects {
        self.effects
    }
    /// Statistics of the last pressure solve.
    pub fn last_solve(&self) -> SolveStats {
        self.last_solve
    }
    /// CG iterations summed over all steps.
    pub fn cg_iterations(&self) -> u64 {
        self.cg_iterations
    }

    /// Steps whose loops ran in parallel: with `threads` > 1, those of at least
    /// `parallel_threshold` particles.
    pub fn parallel_steps(&self) -> u64 {
        self.parallel_steps
    }
    pub fn phase_times(&self) -> PhaseTimes {
        self.times
    }
    /// Time spent in each optional effect so far.
    pub fn effect_times(&self) -> EffectTimes {
        self.effect_times
    }
    /// Neighbour searches beyond the one per step, done because a particle moved more than half
    /// the skin between the last search and the explicit step.
    pub fn extra_neighbor_searches(&self) -> u64 {
        self.extra_neighbor_searches
    }
    /// n0 and λ of the number-density radius and of the Laplacian radius.
    pub fn kernels(&self) -> (KernelConstants, KernelConstants) {
        (self.kernel_density, self.kernel_laplacian)
    }
    /// Number density n* of the last step (at the temporary positions).
    pub fn number_density(&self) -> &[f64] {
        &self.number_density
    }
    /// Local porosity of each particle (1 without porous zones).
    pub fn porosity(&self) -> Vec<f64> {
        if self.effects.porous { self.local.porosity.clone() } else { vec![1.0; self.particles.len()] }
    }
    /// Free-surface flags of the last step.
    pub fn on_surface(&self) -> &[bool] {
        &self.on_surface
    }

    /// The step to take next: Δt, or with an adaptive step (`courant` > 0) the smallest of the
    /// largest step, the Courant limit `C l0 / max|u|`, the body-force limit `C √(l0/|g + f|)`,
    /// the viscous limit `l0² / (8 ν)` and, with the explicit resistance, half its stability
    /// bound `2 C_r / (n g (a + b|u|))`.
    pub fn step_size(&self) -> f64 {
        let c = self.params.courant;
        if c == 0.0 {
            return self.max_dt;
        }
        let p = &self.particles;
        let mut dt = self.max_dt;
        let speed = (0..p.len()).filter(|&i| p.kind[i].moves()).map(|i| p.velocity[i].norm()).fold(0.0, f64::max);
        if speed > 0.0 {
            dt = dt.min(c * self.spacing / speed);
        }
        // the body force's limit, C √(l0 / |g + f|): water starting from rest moves C² l0/2 in it
        let accel = (self.params.gravity + self.params.body_force).norm();
        if accel > 0.0 {
            dt = dt.min(c * (self.spacing / accel).sqrt());
        }
        if self.params.viscosity > 0.0 {
            dt = dt.min(self.spacing * self.spacing / (8.0 * self.params.viscosity));
        }
        if self.effects.porous
            && self.params.resistance == crate::effects::porous::Resistance::Explicit
            && self.local.porosity.len() == p.len()
        {
            let g = self.params.resistance_gravity;
            for i in (0..p.len()).filter(|&i| p.kind[i].moves()) {
                let drag = self.local.factor(i) * g * (self.local.a[i] + self.local.b[i] * p.velocity[i].norm());
                if drag > 0.0 {
                    dt = dt.min(1.0 / drag);
                }
            }
        }
        dt
    }

    /// Whether the simulated time has reached `end`: within half a step with a fixed Δt, to
    /// rounding with an adaptive one (which lands on it, see [`Simulation::step_towards`]).
    pub fn reached(&self, end: f64) -> bool {
        let slack = if self.params.courant > 0.0 { 1e-9 * self.max_dt } else { 0.5 * self.max_dt };
        self.time >= end - slack
    }

    /// One step towards the time `end`; an adaptive step is shortened to land on it.
    pub fn step_towards(&mut self, end: f64) -> Result<()> {
        self.step_end = end;
        let outcome = self.step();
        self.step_end = f64::INFINITY;
        outcome
    }

    /// Steps until the simulated time reaches `end`; stops at the first unstable step, keeping the
    /// state before it.
    pub fn advance_to(&mut self, end: f64) -> Result<()> {
        if !end.is_finite() {
            return Err(MpsError::invalid("until", end, "a finite time in seconds"));
        }
        while !self.reached(end) {
            self.step_towards(end)?;
        }
        Ok(())
    }

    /// Advances `n` steps; stops at the first unstable step, keeping the state before it.
    pub fn advance(&mut self, n: u64) -> Result<()> {
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    /// One semi-implicit step. On a failed health check the state before the step is restored
    /// and the error names the step, time, particle and cause.
    pub fn step(&mut self) -> Result<()> {
        if self.params.courant > 0.0 {
            // the adaptive step, shortened to land on the end of an advance_to
            let to_end = self.step_end - self.time;
            self.params.dt = self.step_size().min(if to_end > 1e-9 * self.max_dt { to_end } else { f64::INFINITY });
        }
        self.saved_position.clone_from(&self.particles.position);
        self.saved_velocity.clone_from(&self.particles.velocity);
        self.saved_pressure.clone_from(&self.particles.pressure);
        self.keep_outputs();
        // parallel loops only with our own pool (threads > 1), never on rayon's global pool, and
        // only for enough particles; below that the step runs on this thread (handing it to the
        // pool and back costs ~0.2 ms)
        let parallel = self.pool.is_some() && self.particles.len() >= self.params.parallel_threshold;
        let outcome = match self.pool.take() {
            Some(pool) if parallel => {
                let r = pool.install(|| self.step_inner(true));
                self.pool = Some(pool);
                self.parallel_steps += 1;
                r
            }
            pool => {
                self.pool = pool;
                self.step_inner(false)
            }
        };
        let failure = match outcome {
            Err(failure) => Some(failure),
            Ok(()) => health::check(&self.particles, &self.saved_position, &self.domain, &self.solids, self.spacing, &self.params.health),
        };
        if let Some((particle, cause)) = failure {
            self.particles.position.clone_from(&self.saved_position);
            self.particles.velocity.clone_from(&self.saved_velocity);
            self.particles.pressure.clone_from(&self.saved_pressure);
            self.restore_outputs();
            return Err(MpsError::Unstable { step: self.steps + 1, time: self.time + self.params.dt, particle, cause });
        }
        self.time += self.params.dt;
        self.steps += 1;
        let t = Instant::now();
        let before = (self.removed, self.generated, self.absorbed);
        if let Some(outflow) = self.outflow {
            self.removed += outflow.remove(&mut self.particles) as u64;
        }
        match self.inflow {
            Some(Inflow::Reservoir(r)) => self.generated += r.top_up(&mut self.particles, &self.generation_points, self.spacing) as u64,
            Some(Inflow::Buffer(b)) => {
                let done = b.update(&mut self.particles, self.params.dt, self.spacing);
                self.generated += done.entered as u64;
                self.absorbed += done.absorbed as u64;
            }
            None => {}
        }
        if before != (self.removed, self.generated, self.absorbed) {
            self.build_position.clear(); // indices changed: the neighbour list is stale
        }
        if self.effects.inflow || self.effects.outflow {
            self.effect_times.open_boundaries += t.elapsed();
        }
        Ok(())
    }

    /// Fluid particles added by the inflow and removed at the outflow so far.
    pub fn open_boundary_counts(&self) -> (u64, u64) {
        (self.generated, self.removed)
    }

    /// Fluid particles absorbed by an inflow buffer (reverse flow) so far.
    pub fn absorbed_at_inflow(&self) -> u64 {
        self.absorbed
    }

    /// Resizes the work arrays to the particle count (it changes with open boundaries).
    fn fit_work_arrays(&mut self) {
        let n = self.particles.len();
        self.number_density.resize(n, 0.0);
        self.on_surface.resize(n, false);
        self.given.resize(n, false);
        self.acceleration.resize(n, SVector::zeros());
        self.work.resize(n, SVector::zeros());
        self.source.resize(n, 0.0);
        self.divergence.resize(n, 0.0);
        if self.effects.porous {
            // walls and inflow particles keep nΔt/C_r of their medium (no drag: they do not move)
            self.correction_step.resize(n, 0.0);
        }
    }

    /// Whether the neighbour list still holds every pair within the effective radii: true while no
    /// particle moved more than half the skin since it was built.
    fn neighbors_valid(&self) -> bool {
        let p = &self.particles;
        if self.build_position.len() != p.len() {
            return false;
        }
        let limit = (0.5 * self.params.neighbor_skin * self.spacing).powi(2);
        (0..p.len()).all(|i| {
            !(p.kind[i].moves() || p.kind[i] == Kind::Inflow)
                || self.domain.displacement(&self.build_position[i], &p.position[i]).norm_squared() <= limit
        })
    }

    fn build_neighbors(&mut self, parallel: bool) {
        let radius = (self.params.number_density_radius.max(self.params.laplacian_radius) + self.params.neighbor_skin) * self.spacing;
        self.neighbors.build(&self.particles.position, &self.domain, radius, parallel);
        self.build_position.clone_from(&self.particles.position);
    }

    /// The steps of Fig. 2; returns the particle and cause if the pressure solve fails.
    /// `parallel`: the loops run in parallel (on the pool this is called in).
    fn step_inner(&mut self, parallel: bool) -> std::result::Result<(), (usize, Cause)> {
        self.fit_work_arrays();
        let dt = self.params.dt;
        let rho = self.params.density;
        let l0 = self.spacing;

        // 1. explicit step, eqs. (10)-(11): u* = u + (nΔt/C_r)((ν/n)∇²u − a g u − b g u|u| + g + f),
        //    r* = r + Δt u*, with the neighbour list of the last step's r* (valid while nobody moved
        //    more than half the skin); in free water n = C_r = 1, a = b = 0
        let t = Instant::now();
        let smoothing = self.effects.porous && self.params.porosity_smoothing;
        if (self.effects.viscosity || smoothing) && !self.neighbors_valid() {
            self.build_neighbors(parallel);
            self.extra_neighbor_searches += 1;
        }
        self.times.neighbors += t.elapsed();
        let t = Instant::now();
        if self.effects.porous {
            let t = Instant::now();
            assign_media(&self.particles.position, &self.zones, &mut self.particles.medium);
            let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
            let re = self.kernel_density.re;
            let smoothing = smoothing.then(|| (re, weight(l0, re)));
            self.local.update(&stencil, &self.media, &self.particles.medium, smoothing);
            for i in 0..self.correction_step.len() {
                self.correction_step[i] = self.local.factor(i) * dt;
            }
            self.effect_times.porous += t.elapsed();
        }
        if self.effects.viscosity {
            let t = Instant::now();
            let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
            viscous_acceleration(&stencil, &self.kernel_laplacian, &self.particles.velocity, self.params.viscosity, &mut self.acceleration);
            self.effect_times.viscosity += t.elapsed();
        }
        let body = self.params.gravity + self.params.body_force;
        let g = self.params.resistance_gravity;
        let p = &mut self.particles;
        for i in 0..p.len() {
            if p.kind[i].moves() {
                let viscous = if self.effects.viscosity { self.acceleration[i] } else { SVector::zeros() };
                p.velocity[i] = if self.effects.porous {
                    let (n, a, b) = (self.local.porosity[i], self.local.a[i], self.local.b[i]);
                    let drag = g * (a + b * p.velocity[i].norm());
                    let (u, h) =
                        temporary_velocity(&p.velocity[i], self.local.factor(i), dt, &(viscous / n + body), drag, self.params.resistance);
                    self.correction_step[i] = h;
                    u
                } else {
                    p.velocity[i] + (viscous + body) * dt
                };
                p.position[i] += p.velocity[i] * dt;
                self.domain.wrap(&mut p.position[i]);
            }
        }
        self.times.explicit += t.elapsed();

        // a runaway step (Δt far too large) can fling particles to infinity: stop before the search
        if let Some(i) = (0..self.particles.len()).find(|&i| self.particles.position[i].iter().any(|v| !v.is_finite())) {
            return Err((i, Cause::NonFinite { quantity: "position" }));
        }

        // 2. neighbours at r*: one search per step serves collision, number density, pressure
        //    equation and gradient
        let t = Instant::now();
        self.build_neighbors(parallel);
        self.times.neighbors += t.elapsed();
        let t = Instant::now();
        if let Some(c) = self.params.collision {
            let t = Instant::now();
            let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
            velocity_after_collision(
                &stencil,
                &self.particles.velocity,
                c.distance_ratio * l0,
                c.wall_distance_ratio * l0,
                c.restitution,
                &mut self.work,
            );
            let p = &mut self.particles;
            for i in 0..p.len() {
                if p.kind[i].moves() {
                    p.position[i] += (self.work[i] - p.velocity[i]) * dt;
                    p.velocity[i] = self.work[i];
                    self.domain.wrap(&mut p.position[i]);
                }
            }
            self.effect_times.collision += t.elapsed();
        }
        self.times.explicit += t.elapsed();

        // 3. number density n* at r*, free surface (eq. 13), source term, assembly of eq. (12)
        let t = Instant::now();
        let n0 = self.kernel_density.n0;
        let mixed = matches!(self.params.source_term, SourceTerm::Mixed { .. });
        let constraint = matches!(self.params.pressure_model, PressureModel::Constraint { .. });
        {
            let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
            stencil.number_density(&self.kernel_density, &mut self.number_density);
            if let PressureModel::Constraint { weight, .. } = self.params.pressure_model {
                self.constraint.build(&stencil, &self.kernel_density, weight, &self.number_density);
                if mixed {
                    // the rate of n_k in place of the divergence model
                    self.constraint.number_density_rate(&self.particles.velocity, &mut self.divergence);
                }
            } else if mixed {
                stencil.divergence(&self.kernel_density, &self.particles.velocity, &mut self.divergence);
            }
        }
        if self.effects.free_surface {
            detect_free_surface(&self.number_density, &self.particles.kind, self.params.surface_threshold, n0, &mut self.on_surface);
        }
        let density_term = rho / (dt * dt);
        // eq. (12)'s local porous source; the constraint model is in divergence form
        let local = self.effects.porous && !constraint && self.params.porous_pressure == PorousPressure::LocalSource;
        for i in 0..self.source.len() {
            // eq. (12): (n* − n0)/n0 and −∇·u*; the constraint model: n*_k − n0 and the rate of n_k
            // (n0 times those: its matrix is n0 times eq. 12's)
            let (deviation, rate) = if constraint {
                (self.constraint.density[i] - self.constraint.n0, self.divergence[i])
            } else {
                ((self.number_density[i] - n0) / n0, -self.divergence[i])
            };
            let source = match self.params.source_term {
                SourceTerm::NumberDensity => self.params.relaxation * density_term * deviation,
                SourceTerm::Mixed { weight } => rho / dt * rate + weight * density_term * deviation,
            };
            // eq. (12): the source carries C_r/n inside a porous medium (Δt/h with the semi-implicit drag)
            //    (or, in divergence form, h/Δt is the pressure equation's coefficient instead)
            self.source[i] = if local { source / (self.correction_step[i] / dt) } else { source };
        }
        self.given.clone_from(&self.on_surface);
        if let Some(Inflow::Buffer(b)) = self.inflow {
            // inflow particles: given hydrostatic pressure (a Dirichlet condition)
            let g = self.params.gravity.norm();
            let p = &mut self.particles;
            for i in 0..p.len() {
                if p.kind[i] == Kind::Inflow {
                    p.pressure[i] = b.pressure(p.position[i][D - 1], rho, g, l0);
                    self.given[i] = true;
                }
            }
        }
        let mut equation = std::mem::take(&mut self.equation);
        {
            let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
            let shift = rho * self.params.compressibility / (dt * dt);
            let given_pressure = matches!(self.inflow, Some(Inflow::Buffer(_))).then_some(&self.particles.pressure[..]);
            // h/Δt per particle: the coefficient of the divergence form, and of the constraint
            // model's J H Jᵀ, in porous scenes
            let divergence_form = self.effects.porous && (constraint || self.params.porous_pressure == PorousPressure::HarmonicMean);
            if divergence_form {
                self.coefficient.clear();
                self.coefficient.extend(self.correction_step.iter().map(|h| h / dt));
            }
            let coefficient = divergence_form.then_some(&self.coefficient[..]);
            if let PressureModel::Constraint { laplacian_blend, .. } = self.params.pressure_model {
                // the blended part: eq. (12) in divergence form, scaled to the constraint's S/d
                let sd = self.constraint.lattice_sum / D as f64;
                let mut laplacian = std::mem::take(&mut self.blended_equation);
                self.blended_source.clear();
                self.blended_source.extend(self.source.iter().map(|b| b / sd));
                pressure::assemble_into(
                    &mut laplacian,
                    &stencil,
                    &self.kernel_laplacian,
                    &self.given,
                    given_pressure,
                    &self.blended_source,
                    shift,
                    coefficient,
                );
                let blend = (&laplacian, laplacian_blend);
                self.constraint.assemble_into(
                    &mut equation,
                    &stencil,
                    &self.given,
                    given_pressure,
                    &self.source,
                    shift * sd,
                    coefficient,
                    blend,
                );
                self.blended_equation = laplacian;
            } else {
                pressure::assemble_into(
                    &mut equation,
                    &stencil,
                    &self.kernel_laplacian,
                    &self.given,
                    given_pressure,
                    &self.source,
                    shift,
                    coefficient,
                );
            }
        }
        self.times.assembly += t.elapsed();

        // 4. solve by preconditioned CG, warm-started from the last pressure
        let t = Instant::now();
        let x = &mut self.unknowns;
        x.clear();
        x.extend(equation.particle_of.iter().map(|&i| self.particles.pressure[i as usize]));
        let result = solve_with(&mut self.solver_workspace, &equation.matrix, &equation.rhs, x, &self.params.solver, parallel);
        self.times.solve += t.elapsed();
        match result {
            Ok(stats) => {
                self.last_solve = stats;
                self.cg_iterations += stats.iterations as u64;
            }
            Err(error) => {
                // the particle of the row the failure is about (of the first unknown where none is)
                let row = error.row().unwrap_or(0);
                let particle = equation.particle_of.get(row).copied().unwrap_or(0) as usize;
                return Err((particle, Cause::Solver(error)));
            }
        }

        // 5. correction: u^{k+1} = u* − (nΔt/(C_r ρ)) ∇p^{k+1}, r^{k+1} = r* + (u^{k+1} − u*) Δt
        let t = Instant::now();
        let clip = self.params.clip_negative_pressure;
        let x = &self.unknowns;
        for (i, p) in self.particles.pressure.iter_mut().enumerate() {
            let row = equation.row_of[i];
            *p = if row == NO_ROW {
                if self.particles.kind[i] == Kind::Inflow { *p } else { 0.0 }
            } else if clip {
                x[row as usize].max(0.0)
            } else {
                x[row as usize]
            };
        }
        self.equation = equation; // its storage serves the next step's assembly
        {
            let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
            // (validation refuses the correction with the constraint model)
            let correction = if self.params.gradient_correction {
                self.correction.resize(self.particles.len(), SMatrix::zeros());
                stencil.gradient_correction(&self.kernel_density, &mut self.correction);
                Some(&self.correction[..])
            } else {
                None
            };
            if constraint {
                self.constraint.pressure_gradient(&self.particles.pressure, &mut self.work);
            } else {
                stencil.gradient(&self.kernel_density, &self.particles.pressure, self.params.gradient, correction, &mut self.work);
            }
        }
        let p = &mut self.particles;
        for i in 0..p.len() {
            if p.kind[i].moves() {
                let h = if self.effects.porous { self.correction_step[i] } else { dt };
                let du = self.work[i] * (-h / rho);
                p.velocity[i] += du;
                p.position[i] += du * dt;
                self.domain.wrap(&mut p.position[i]);
            }
        }
        if self.effects.shifting {
            let t = Instant::now();
            // particles next to the free surface are not shifted
            self.near_surface.clone_from(&self.on_surface);
            for i in 0..self.on_surface.len() {
                if self.on_surface[i] {
                    for &j in self.neighbors.of(i) {
                        self.near_surface[j as usize] = true;
                    }
                }
            }
            let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
            shift(
                &stencil,
                &self.kernel_density,
                &self.particles.velocity,
                &self.near_surface,
                self.params.shifting,
                dt,
                l0,
                0.1,
                &mut self.work,
            );
            let p = &mut self.particles;
            for i in 0..p.len() {
                if p.kind[i].moves() {
                    p.position[i] += self.work[i];
                    self.domain.wrap(&mut p.position[i]);
                }
            }
            self.effect_times.shifting += t.elapsed();
        }
        self.times.correction += t.elapsed();
        Ok(())
    }
}

/// A scene declared without a free surface (a closed duct) must have none: every fluid particle
/// needs the full number density at the start (n ≥ β n0). Water with air above it cannot run
/// without free-surface detection — it would be held by a pressure equation with no Dirichlet
/// condition.
fn require_no_free_surface<const D: usize>(scene: &Scene<D>, params: &Parameters<D>) -> Result<()> {
    let l0 = scene.spacing;
    let kernel = KernelConstants::from_packing(scene.packing, D, l0, params.number_density_radius * l0);
    let mut list = NeighborList::default();
    list.build(&scene.particles.position, &scene.domain, kernel.re, false);
    let stencil = Stencil {
        positions: &scene.particles.position,
        kinds: &scene.particles.kind,
        domain: &scene.domain,
        neighbors: &list,
        parallel: false,
    };
    let mut n = vec![0.0; scene.particles.len()];
    stencil.number_density(&kernel, &mut n);
    let open: Vec<usize> =
        (0..n.len()).filter(|&i| scene.particles.kind[i] == Kind::Fluid && n[i] < params.surface_threshold * kernel.n0).collect();
    if let Some(&i) = open.first() {
        return Err(MpsError::invalid(
            "free_surface",
            "False",
            format!(
                "True: {} water particles have a free surface (the first at {:?}, number density {:.3} n0) — only a closed, full domain runs without free-surface detection",
                open.len(),
                scene.particles.position[i].as_slice(),
                n[i] / kernel.n0
            ),
        ));
    }
    Ok(())
}

/// The operators' view of the particles (a free function so that other fields stay borrowable).
fn stencil_of<'a, const D: usize>(
    p: &'a Particles<D>,
    domain: &'a Domain<D>,
    neighbors: &'a NeighborList,
    parallel: bool,
) -> Stencil<'a, D> {
    Stencil { positions: &p.position, kinds: &p.kind, domain, neighbors, parallel }
}

/// What a step changes besides positions, velocities and pressure, kept so that a failed step
/// leaves no trace: the outputs of the last good step, the neighbour list's positions, the counters.
#[derive(Debug, Clone, Default)]
struct Kept<const D: usize> {
    number_density: Vec<f64>,
    on_surface: Vec<bool>,
    porosity: Vec<f64>,
    build_position: Vec<SVector<f64, D>>,
    last_solve: SolveStats,
    cg_iterations: u64,
    extra_neighbor_searches: u64,
}

impl<const D: usize> Simulation<D> {
    fn keep_outputs(&mut self) {
        let k = &mut self.kept;
        k.number_density.clone_from(&self.number_density);
        k.on_surface.clone_from(&self.on_surface);
        k.porosity.clone_from(&self.local.porosity);
        k.build_position.clone_from(&self.build_position);
        (k.last_solve, k.cg_iterations, k.extra_neighbor_searches) = (self.last_solve, self.cg_iterations, self.extra_neighbor_searches);
    }

    /// After a failed step: the outputs, counters and neighbour list of the last good step.
    fn restore_outputs(&mut self) {
        let k = &self.kept;
        self.number_density.clone_from(&k.number_density);
        self.on_surface.clone_from(&k.on_surface);
        self.local.porosity.clone_from(&k.porosity);
        (self.last_solve, self.cg_iterations, self.extra_neighbor_searches) = (k.last_solve, k.cg_iterations, k.extra_neighbor_searches);
        if self.build_position != k.build_position {
            if k.build_position.is_empty() {
                self.build_position.clear();
            } else {
                let radius =
                    (self.params.number_density_radius.max(self.params.laplacian_radius) + self.params.neighbor_skin) * self.spacing;
                self.neighbors.build(&k.build_position, &self.domain, radius, false);
                self.build_position.clone_from(&k.build_position);
            }
        }
    }
}

/// Everything of a [`Simulation`] that carries over from one step to the next, as plain data: with
/// [`Simulation::state`] and [`Simulation::restore`] a run can be checkpointed and resumed (in a new
/// simulation of the same scene and parameters) bit for bit as if it had not been interrupted.
///
/// Not in it, because each step recomputes it before use: the media of the zones' particles'
/// neighbours (`a`, `b`, `C_r`), the correction factors, the near-surface mask of the shifting, the
/// work arrays. In it although a step recomputes them: the outputs of the last step (number
/// density, free-surface flags, porosity), so that a restored simulation reads the same. The
/// neighbour list is rebuilt from the positions it was built at (`neighbor_positions`), which gives
/// the same list in the same order: the next step's viscous term then sums in the same order.
/// Wall-clock phase times are not kept.
#[derive(Debug, Clone, PartialEq)]
pub struct State<const D: usize> {
    pub time: f64,
    pub steps: u64,
    pub position: Vec<SVector<f64, D>>,
    pub velocity: Vec<SVector<f64, D>>,
    /// The pressure of the last step: also the warm start of the next pressure solve.
    pub pressure: Vec<f64>,
    pub kind: Vec<Kind>,
    pub medium: Vec<u16>,
    /// Fluid particles generated at the inflow and removed at the outflow so far.
    pub generated: u64,
    pub removed: u64,
    /// Fluid particles absorbed by an inflow buffer so far.
    pub absorbed: u64,
    /// Positions the neighbour list was built at (empty: the list is stale and is rebuilt).
    pub neighbor_positions: Vec<SVector<f64, D>>,
    pub number_density: Vec<f64>,
    pub on_surface: Vec<bool>,
    /// Local porosity of the last step (empty before the first step or without porous zones).
    pub porosity: Vec<f64>,
    pub last_solve: SolveStats,
    pub cg_iterations: u64,
    pub extra_neighbor_searches: u64,
}

impl<const D: usize> Simulation<D> {
    /// The state that carries over between steps (see [`State`]).
    pub fn state(&self) -> State<D> {
        let p = &self.particles;
        State {
            time: self.time,
            steps: self.steps,
            position: p.position.clone(),
            velocity: p.velocity.clone(),
            pressure: p.pressure.clone(),
            kind: p.kind.clone(),
            medium: p.medium.clone(),
            generated: self.generated,
            removed: self.removed,
            absorbed: self.absorbed,
            neighbor_positions: self.build_position.clone(),
            number_density: self.number_density.clone(),
            on_surface: self.on_surface.clone(),
            porosity: if self.effects.porous { self.local.porosity.clone() } else { Vec::new() },
            last_solve: self.last_solve,
            cg_iterations: self.cg_iterations,
            extra_neighbor_searches: self.extra_neighbor_searches,
        }
    }

    /// Puts back a state taken by [`Simulation::state`] from a simulation of the same scene and
    /// parameters. Checks that it is consistent (equal lengths, finite values, media of this
    /// scene); on an error the simulation is unchanged.
    pub fn restore(&mut self, state: State<D>) -> Result<()> {
        let n = state.position.len();
        for (name, len) in [
            ("velocity", state.velocity.len()),
            ("pressure", state.pressure.len()),
            ("kind", state.kind.len()),
            ("medium", state.medium.len()),
        ] {
            if len != n {
                return Err(MpsError::invalid(format!("state {name}"), format!("{len} values"), format!("one per particle ({n})")));
            }
        }
        if !(state.time.is_finite() && state.time >= 0.0) {
            return Err(MpsError::invalid("state time", state.time, "a finite time ≥ 0 s"));
        }
        if !state.neighbor_positions.is_empty() && state.neighbor_positions.len() != n {
            return Err(MpsError::invalid(
                "state neighbor_positions",
                format!("{} positions", state.neighbor_positions.len()),
                format!("none or one per particle ({n})"),
            ));
        }
        let finite = |v: &SVector<f64, D>| v.iter().all(|c| c.is_finite());
        for (name, values) in
            [("position", &state.position), ("velocity", &state.velocity), ("neighbor_positions", &state.neighbor_positions)]
        {
            if let Some(i) = values.iter().position(|v| !finite(v)) {
                return Err(MpsError::invalid(format!("state {name}[{i}]"), format!("{:?}", values[i].as_slice()), "finite components"));
            }
        }
        if let Some(i) = state.pressure.iter().position(|v| !v.is_finite()) {
            return Err(MpsError::invalid(format!("state pressure[{i}]"), state.pressure[i], "a finite pressure"));
        }
        if let Some(i) = state.medium.iter().position(|&m| m as usize >= self.media.len()) {
            return Err(MpsError::invalid(
                format!("state medium[{i}]"),
                state.medium[i],
                format!("a medium of this scene (below {})", self.media.len()),
            ));
        }
        if state.kind.iter().all(|&k| k != Kind::Fluid) {
            return Err(MpsError::invalid("state kind", "no fluid particle", "at least one fluid particle"));
        }
        self.particles = Particles {
            position: state.position,
            velocity: state.velocity,
            pressure: state.pressure,
            kind: state.kind,
            medium: state.medium,
        };
        self.time = state.time;
        self.steps = state.steps;
        self.generated = state.generated;
        self.absorbed = state.absorbed;
        self.removed = state.removed;
        if state.neighbor_positions.is_empty() {
            self.build_position.clear();
        } else {
            let radius = (self.params.number_density_radius.max(self.params.laplacian_radius) + self.params.neighbor_skin) * self.spacing;
            self.neighbors.build(&state.neighbor_positions, &self.domain, radius, false);
            self.build_position = state.neighbor_positions;
        }
        self.number_density = state.number_density;
        self.on_surface = state.on_surface;
        if self.effects.porous {
            self.local.porosity = state.porosity;
        }
        self.last_solve = state.last_solve;
        self.cg_iterations = state.cg_iterations;
        self.extra_neighbor_searches = state.extra_neighbor_searches;
        Ok(())
    }
}
