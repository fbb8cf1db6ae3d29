//! The simulation that owns the state, and its semi-implicit time step (the paper's Fig. 2), run as
//! a sequence of named phases ([`phases`]).
//!
//! * [`Simulation`]: the particles, the scene's fixed parts, the pressure model and the grouped
//!   state of the step (buffers, counters, timers, rollback, open boundaries);
//! * [`phases`]: predict (eqs. 10–11), neighbour search, collide, number density and free surface
//!   (eqs. 9, 13), pressure (eq. 12, through [`crate::pressure::PressureScheme`]), correct (eq. 11),
//!   shift, open boundaries;
//! * [`rollback`]: what a failed step puts back;
//! * [`lost`]: the water that left the domain, removed and counted;
//! * [`checkpoint`]: [`State`], the plain data a run is checkpointed to and resumed from.

mod buffers;
pub mod checkpoint;
mod lost;
mod phases;
mod rollback;
mod timers;

pub use checkpoint::State;
pub use timers::{EffectTimes, PhaseTimes};

use crate::boundaries::open::{BufferRows, Inflow, Outflow};
use crate::domain::{Aabb, Domain};
use crate::effects::Effects;
use crate::effects::porous::{LocalMedium, Medium, PorousZone};
use crate::error::{MpsError, Result};
use crate::kernel::KernelConstants;
use crate::neighbors::NeighborList;
use crate::operators::Stencil;
use crate::options::{OptionValue, python_float};
use crate::parameters::Parameters;
use crate::particles::{Kind, Particles};
use crate::pressure::PressureScheme;
use crate::pressure::scheme::scheme_for;
use crate::pressure::solver::SolveStats;
use crate::scene::{Scene, SceneDescription};
use buffers::StepBuffers;
use nalgebra::SVector;
use rollback::Rollback;
use timers::Timers;

/// A running simulation: the particles, their parameters, the pressure model and the state of the
/// step, in groups.
pub struct Simulation<const D: usize> {
    pub particles: Particles<D>,
    params: Parameters<D>,
    spacing: f64,
    domain: Domain<D>,
    /// The solids the walls fill, to catch a particle that went through one.
    solids: Vec<Aabb<D>>,
    /// Which parts of the model run (those the scene calls for).
    effects: Effects,
    /// n0 and λ of the number-density radius (eqs. 5, 9) and of the Laplacian radius (eq. 6).
    kernel_density: KernelConstants,
    kernel_laplacian: KernelConstants,
    /// n0 and λ of the viscous term's radius (eq. 6 on the velocity).
    kernel_viscosity: KernelConstants,
    /// The pressure equation and force, chosen once from the parameters.
    pressure_model: Box<dyn PressureScheme<D>>,
    porous: PorousState<D>,
    open: OpenBoundaries<D>,
    /// The neighbour list and the positions it was built at (empty: stale, rebuilt before use).
    neighbors: NeighborList,
    build_position: Vec<SVector<f64, D>>,
    /// The simulation's own thread pool (threads > 1), never rayon's global one.
    pool: Option<rayon::ThreadPool>,
    clock: Clock,
    counters: Counters,
    timers: Timers,
    buffers: StepBuffers<D>,
    rollback: Rollback<D>,
}

/// Where the run stands in time.
#[derive(Debug, Clone, Copy)]
struct Clock {
    time: f64,
    steps: u64,
    /// The largest step: the Δt given (the step itself when it is adaptive).
    max_dt: f64,
    /// Time an `advance_to` must land on (∞ otherwise).
    step_end: f64,
}

/// Statistics summed over the steps (the last solve's for `last_solve`).
#[derive(Debug, Clone, Copy, Default)]
struct Counters {
    last_solve: SolveStats,
    cg_iterations: u64,
    /// Neighbour searches beyond the one per step.
    extra_neighbor_searches: u64,
    /// All neighbour searches (with the list kept across steps, fewer than the steps).
    neighbor_searches: u64,
    /// Steps whose loops ran in parallel (on the simulation's own pool).
    parallel_steps: u64,
    /// Fluid particles that left the domain and were removed ([`crate::health::LostParticles::Remove`]).
    lost: u64,
    /// Changes whenever particles are added, removed or renumbered: a kept factor of the pressure
    /// equation serves only systems of the same numbering ([`crate::pressure::solver::RowIdentity`]).
    particle_epoch: u64,
}

/// The porous zones and the local medium of every particle.
struct PorousState<const D: usize> {
    media: Vec<Medium>,
    zones: Vec<PorousZone<D>>,
    /// n, C_r, a, b at each particle (smoothed at zone edges), updated in the predict phase.
    local: LocalMedium,
    /// `h_i` of the correction `u^{k+1} = u* − h_i ∇p/ρ`: Δt in free water, (nΔt/C_r)/(1 + drag) in a medium.
    correction_step: Vec<f64>,
}

/// The inflow and outflow, and what they did so far.
struct OpenBoundaries<const D: usize> {
    inflow: Option<Inflow<D>>,
    outflow: Option<Outflow>,
    /// The reservoir's lattice points where water is topped up.
    generation_points: Vec<SVector<f64, D>>,
    /// How an inflow buffer's particles lie in rows (the scene's packing).
    rows: BufferRows,
    /// Fluid particles added by the inflow (entered from the buffer, or topped up).
    generated: u64,
    /// Fluid particles removed at the outflow.
    removed: u64,
    /// Fluid particles that went back into an inflow buffer and were absorbed.
    absorbed: u64,
}

impl<const D: usize> Simulation<D> {
    /// A simulation of a scene description with options by name — what `mpsflow.Simulation`
    /// makes. The options are resolved first ([`Parameters::from_options`]: preset, overrides,
    /// rules), then the rules that tie them to the scene — wall layers that cover the largest
    /// effective radius, porous options only in a scene with porous zones — then the scene is
    /// built ([`SceneDescription::build`]) and the simulation made ([`Simulation::new`]).
    pub fn from_description<S: AsRef<str>>(description: &SceneDescription, dt: f64, options: &[(S, OptionValue)]) -> Result<Self> {
        let params = Parameters::<D>::from_options(dt, options)?;
        let radius = params.radii.largest();
        let layers = (radius - 1e-9).ceil() as usize;
        if description.wall_layers < layers {
            return Err(MpsError::invalid(
                "wall_layers",
                description.wall_layers,
                format!("at least {layers} layers to cover the effective radius {} l0", python_float(radius)),
            ));
        }
        if description.zones.is_empty() {
            // the first, by name, of the porous options given
            let porous = options
                .iter()
                .map(|(n, v)| (n.as_ref(), v))
                .filter(|(n, _)| Parameters::<D>::option(n).is_some_and(|o| o.group == "porous"))
                .min_by_key(|(n, _)| *n);
            if let Some((name, value)) = porous {
                return Err(MpsError::invalid(
                    name,
                    value,
                    "only in a scene with porous zones (add_porous_zone): this scene has none, so no porous resistance runs",
                ));
            }
        }
        Simulation::new(description.build()?, params)
    }

    /// Validates the scene and parameters and prepares the step. When `params.health.speed_limit`
    /// is 0 it is set to 10× the scene's velocity scale: the free-fall speed over the domain's
    /// height `√(2 g H)` plus `√(2 f L)` for a body force over the domain's length.
    pub fn new(scene: Scene<D>, mut params: Parameters<D>) -> Result<Self> {
        scene.validate()?;
        params.validate()?;
        let l0 = scene.spacing;
        let extent = (0..D).map(|k| scene.domain.length(k)).fold(0.0, f64::max);
        if params.health.speed_limit == 0.0 {
            let scale = (2.0 * params.fluid.gravity.norm() * extent).sqrt() + (2.0 * params.fluid.body_force.norm() * extent).sqrt();
            params.health.speed_limit = 10.0 * scale.max(1e-3 * l0 / params.time.dt);
        }
        let threads = if params.parallel.threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            params.parallel.threads
        };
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
            gravity: params.fluid.gravity.norm() > 0.0,
            body_force: params.fluid.body_force.norm() > 0.0,
            viscosity: params.fluid.viscosity > 0.0,
            collision: params.stabilisation.collision.is_some(),
            free_surface: scene.free_surface,
            periodic: scene.domain.has_periodic_axis(),
            shifting: params.stabilisation.shifting > 0.0,
            porous: !scene.zones.is_empty(),
            inflow: scene.inflow.is_some(),
            outflow: scene.outflow.is_some(),
        };
        let generation_points = match scene.inflow {
            Some(Inflow::Reservoir(r)) => r.generation_points(l0),
            _ => Vec::new(),
        };
        let n = scene.particles.len();
        let max_dt = params.time.dt;
        if !scene.free_surface {
            require_no_free_surface(&scene, &params)?;
        }
        Ok(Simulation {
            kernel_density: KernelConstants::from_packing(scene.packing, D, l0, params.radii.number_density_radius * l0),
            kernel_laplacian: KernelConstants::from_packing(scene.packing, D, l0, params.radii.laplacian_radius * l0),
            kernel_viscosity: KernelConstants::from_packing(scene.packing, D, l0, params.radii.viscosity_radius * l0),
            pressure_model: scheme_for(&params),
            particles: scene.particles,
            spacing: l0,
            domain: scene.domain,
            solids: scene.solids,
            porous: PorousState { media: scene.media, zones: scene.zones, local: LocalMedium::default(), correction_step: Vec::new() },
            open: OpenBoundaries {
                inflow: scene.inflow,
                outflow: scene.outflow,
                generation_points,
                rows: BufferRows::of(scene.packing, l0),
                generated: 0,
                removed: 0,
                absorbed: 0,
            },
            effects,
            params,
            neighbors: NeighborList::default(),
            build_position: Vec::with_capacity(n),
            pool,
            clock: Clock { time: 0.0, steps: 0, max_dt, step_end: f64::INFINITY },
            counters: Counters::default(),
            timers: Timers::default(),
            buffers: StepBuffers::new(n),
            rollback: Rollback::with_capacity(n),
        })
    }

    pub fn time(&self) -> f64 {
        self.clock.time
    }
    pub fn steps(&self) -> u64 {
        self.clock.steps
    }
    /// The step of the last time step [s] (Δt, or the adaptive step last taken).
    pub fn dt(&self) -> f64 {
        self.params.time.dt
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
    /// The name of the pressure model the step runs (`"laplacian"`, `"constraint"`).
    pub fn pressure_model_name(&self) -> &'static str {
        self.pressure_model.name()
    }
    /// Statistics of the last pressure solve.
    pub fn last_solve(&self) -> SolveStats {
        self.counters.last_solve
    }
    /// CG iterations summed over all steps.
    pub fn cg_iterations(&self) -> u64 {
        self.counters.cg_iterations
    }

    /// Steps whose loops ran in parallel: with `threads` > 1, those of at least
    /// `parallel_threshold` particles.
    pub fn parallel_steps(&self) -> u64 {
        self.counters.parallel_steps
    }
    pub fn phase_times(&self) -> PhaseTimes {
        self.timers.phases
    }
    /// Time spent in each optional effect so far.
    pub fn effect_times(&self) -> EffectTimes {
        self.timers.effects
    }
    /// Neighbour searches beyond the one per step, done because a particle moved more than half
    /// the skin between the last search and the explicit step.
    pub fn extra_neighbor_searches(&self) -> u64 {
        self.counters.extra_neighbor_searches
    }
    /// All neighbour searches so far ([`crate::parameters::Parallel::neighbor_reuse`] keeps the
    /// list across steps).
    pub fn neighbor_searches(&self) -> u64 {
        self.counters.neighbor_searches
    }
    /// n0 and λ of the number-density radius and of the Laplacian radius.
    pub fn kernels(&self) -> (KernelConstants, KernelConstants) {
        (self.kernel_density, self.kernel_laplacian)
    }
    /// Number density n* of the last step (at the temporary positions).
    pub fn number_density(&self) -> &[f64] {
        &self.buffers.number_density
    }
    /// Local porosity of each particle (1 without porous zones).
    pub fn porosity(&self) -> Vec<f64> {
        if self.effects.porous { self.porous.local.porosity.clone() } else { vec![1.0; self.particles.len()] }
    }
    /// Free-surface flags of the last step.
    pub fn on_surface(&self) -> &[bool] {
        &self.buffers.on_surface
    }

    /// The step to take next: Δt, or with an adaptive step (`courant` > 0) the smallest of the
    /// largest step, the Courant limit `C l0 / max|u|`, the body-force limit `C √(l0/|g + f|)`,
    /// the viscous limit `l0² / (8 ν)` and, with the explicit resistance, half its stability
    /// bound `2 C_r / (n g (a + b|u|))`.
    pub fn step_size(&self) -> f64 {
        let c = self.params.time.courant;
        if c == 0.0 {
            return self.clock.max_dt;
        }
        let p = &self.particles;
        let mut dt = self.clock.max_dt;
        let speed = (0..p.len()).filter(|&i| p.kind[i].moves()).map(|i| p.velocity[i].norm()).fold(0.0, f64::max);
        if speed > 0.0 {
            dt = dt.min(c * self.spacing / speed);
        }
        // the body force's limit, C √(l0 / |g + f|): water starting from rest moves C² l0/2 in it
        let accel = (self.params.fluid.gravity + self.params.fluid.body_force).norm();
        if accel > 0.0 {
            dt = dt.min(c * (self.spacing / accel).sqrt());
        }
        if self.params.fluid.viscosity > 0.0 {
            dt = dt.min(self.spacing * self.spacing / (8.0 * self.params.fluid.viscosity));
        }
        let local = &self.porous.local;
        if self.effects.porous
            && self.params.porous.resistance == crate::effects::porous::Resistance::Explicit
            && local.porosity.len() == p.len()
        {
            let g = self.params.porous.resistance_gravity;
            for i in (0..p.len()).filter(|&i| p.kind[i].moves()) {
                let drag = local.factor(i) * g * (local.a[i] + local.b[i] * p.velocity[i].norm());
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
        let slack = if self.params.time.courant > 0.0 { 1e-9 * self.clock.max_dt } else { 0.5 * self.clock.max_dt };
        self.clock.time >= end - slack
    }

    /// One step towards the time `end`; an adaptive step is shortened to land on it.
    pub fn step_towards(&mut self, end: f64) -> Result<()> {
        self.clock.step_end = end;
        let outcome = self.step();
        self.clock.step_end = f64::INFINITY;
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

    /// One semi-implicit step (Fig. 2, [`phases`]), then the health check, the open boundaries and
    /// the removal of the water that left the domain ([`lost`]). On a failed health check the state
    /// before the step is restored and the error names the step, time, particle and cause.
    pub fn step(&mut self) -> Result<()> {
        if self.params.time.courant > 0.0 {
            // the adaptive step, shortened to land on the end of an advance_to
            let to_end = self.clock.step_end - self.clock.time;
            self.params.time.dt = self.step_size().min(if to_end > 1e-9 * self.clock.max_dt { to_end } else { f64::INFINITY });
        }
        self.save_for_rollback();
        // parallel loops only with our own pool (threads > 1), never on rayon's global pool, and
        // only for enough particles; below that the step runs on this thread (handing it to the
        // pool and back costs ~0.2 ms)
        let parallel = self.pool.is_some() && self.particles.len() >= self.params.parallel.parallel_threshold;
        let outcome = match self.pool.take() {
            Some(pool) if parallel => {
                let r = pool.install(|| self.run_phases(true));
                self.pool = Some(pool);
                self.counters.parallel_steps += 1;
                r
            }
            pool => {
                self.pool = pool;
                self.run_phases(false)
            }
        };
        if let Err((particle, cause)) = outcome {
            self.roll_back();
            return Err(MpsError::Unstable { step: self.clock.steps + 1, time: self.clock.time + self.params.time.dt, particle, cause });
        }
        self.clock.time += self.params.time.dt;
        self.clock.steps += 1;
        self.open_boundaries();
        self.remove_lost();
        Ok(())
    }

    /// Fluid particles added by the inflow and removed at the outflow so far.
    pub fn open_boundary_counts(&self) -> (u64, u64) {
        (self.open.generated, self.open.removed)
    }

    /// Fluid particles absorbed by an inflow buffer (reverse flow) so far.
    pub fn absorbed_at_inflow(&self) -> u64 {
        self.open.absorbed
    }

    /// The search radius of the neighbour list: the larger effective radius plus the skin.
    fn neighbor_radius(&self) -> f64 {
        (self.params.radii.largest() + self.params.parallel.neighbor_skin) * self.spacing
    }
}

/// A scene declared without a free surface (a closed duct) must have none: every fluid particle
/// needs the full number density at the start (n ≥ β n0). Water with air above it cannot run
/// without free-surface detection — it would be held by a pressure equation with no Dirichlet
/// condition.
fn require_no_free_surface<const D: usize>(scene: &Scene<D>, params: &Parameters<D>) -> Result<()> {
    let l0 = scene.spacing;
    let kernel = KernelConstants::from_packing(scene.packing, D, l0, params.radii.number_density_radius * l0);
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
        (0..n.len()).filter(|&i| scene.particles.kind[i] == Kind::Fluid && n[i] < params.pressure.surface_threshold * kernel.n0).collect();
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
