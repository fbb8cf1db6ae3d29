//! What a failed step puts back: a step that fails its health check (or whose pressure solve
//! fails) leaves no trace.

use super::Simulation;
use super::phases::search_neighbors;
use crate::pressure::solver::SolveStats;
use nalgebra::SVector;

/// The state before the current step: positions, velocities and pressures, and the rest of what
/// a step changes ([`Kept`]).
#[derive(Debug, Clone, Default)]
pub(super) struct Rollback<const D: usize> {
    pub position: Vec<SVector<f64, D>>,
    pub velocity: Vec<SVector<f64, D>>,
    pub pressure: Vec<f64>,
    pub kept: Kept<D>,
}

impl<const D: usize> Rollback<D> {
    pub fn with_capacity(n: usize) -> Self {
        Rollback {
            position: Vec::with_capacity(n),
            velocity: Vec::with_capacity(n),
            pressure: Vec::with_capacity(n),
            kept: Kept::default(),
        }
    }
}

/// What a step changes besides positions, velocities and pressure, kept so that a failed step
/// leaves no trace: the outputs of the last good step, the neighbour list's positions, the counters.
#[derive(Debug, Clone, Default)]
pub(super) struct Kept<const D: usize> {
    number_density: Vec<f64>,
    on_surface: Vec<bool>,
    porosity: Vec<f64>,
    build_position: Vec<SVector<f64, D>>,
    last_solve: SolveStats,
    cg_iterations: u64,
    extra_neighbor_searches: u64,
    neighbor_searches: u64,
}

impl<const D: usize> Simulation<D> {
    /// Saves the state before a step.
    pub(super) fn save_for_rollback(&mut self) {
        let r = &mut self.rollback;
        r.position.clone_from(&self.particles.position);
        r.velocity.clone_from(&self.particles.velocity);
        r.pressure.clone_from(&self.particles.pressure);
        let k = &mut r.kept;
        k.number_density.clone_from(&self.buffers.number_density);
        k.on_surface.clone_from(&self.buffers.on_surface);
        k.porosity.clone_from(&self.porous.local.porosity);
        k.build_position.clone_from(&self.build_position);
        let c = &self.counters;
        (k.last_solve, k.cg_iterations, k.extra_neighbor_searches, k.neighbor_searches) =
            (c.last_solve, c.cg_iterations, c.extra_neighbor_searches, c.neighbor_searches);
        self.buffers.solver_workspace.mark();
    }

    /// After a failed step: the particles, outputs, counters and neighbour list of the last good
    /// step.
    pub(super) fn roll_back(&mut self) {
        let r = &self.rollback;
        self.particles.position.clone_from(&r.position);
        self.particles.velocity.clone_from(&r.velocity);
        self.particles.pressure.clone_from(&r.pressure);
        let k = &r.kept;
        self.buffers.number_density.clone_from(&k.number_density);
        self.buffers.on_surface.clone_from(&k.on_surface);
        self.porous.local.porosity.clone_from(&k.porosity);
        let c = &mut self.counters;
        (c.last_solve, c.cg_iterations, c.extra_neighbor_searches, c.neighbor_searches) =
            (k.last_solve, k.cg_iterations, k.extra_neighbor_searches, k.neighbor_searches);
        self.buffers.solver_workspace.roll_back(); // the kept factor as before the step
        if self.build_position != k.build_position {
            if k.build_position.is_empty() {
                self.build_position.clear();
            } else {
                let radii = self.list_radii();
                search_neighbors(&mut self.neighbors, &k.build_position, &self.particles.kind, &self.domain, radii, false);
                self.build_position.clone_from(&k.build_position);
            }
        }
    }
}
