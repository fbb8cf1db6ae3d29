//! Checkpoint and resume: [`State`], everything of a [`Simulation`] that carries over from one
//! step to the next, as plain data.

use super::Simulation;
use super::phases::search_neighbors;
use crate::error::{MpsError, Result};
use crate::particles::{Kind, Particles};
use crate::pressure::solver::{KeptFactorState, SolveStats};
use nalgebra::SVector;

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
    /// Fluid particles that left the domain and were removed so far.
    pub lost: u64,
    /// Positions the neighbour list was built at (empty: the list is stale and is rebuilt).
    pub neighbor_positions: Vec<SVector<f64, D>>,
    pub number_density: Vec<f64>,
    pub on_surface: Vec<bool>,
    /// Local porosity of the last step (empty before the first step or without porous zones).
    pub porosity: Vec<f64>,
    pub last_solve: SolveStats,
    pub cg_iterations: u64,
    pub extra_neighbor_searches: u64,
    pub neighbor_searches: u64,
    /// The factor of the pressure equation kept for the next solves (`factor_reuse` > 1), if one is.
    pub factor: Option<KeptFactorState>,
}

impl<const D: usize> Simulation<D> {
    /// The state that carries over between steps (see [`State`]).
    pub fn state(&self) -> State<D> {
        let p = &self.particles;
        State {
            time: self.clock.time,
            steps: self.clock.steps,
            position: p.position.clone(),
            velocity: p.velocity.clone(),
            pressure: p.pressure.clone(),
            kind: p.kind.clone(),
            medium: p.medium.clone(),
            generated: self.open.generated,
            removed: self.open.removed,
            absorbed: self.open.absorbed,
            lost: self.counters.lost,
            neighbor_positions: self.build_position.clone(),
            number_density: self.buffers.number_density.clone(),
            on_surface: self.buffers.on_surface.clone(),
            porosity: if self.effects.porous { self.porous.local.porosity.clone() } else { Vec::new() },
            last_solve: self.counters.last_solve,
            cg_iterations: self.counters.cg_iterations,
            extra_neighbor_searches: self.counters.extra_neighbor_searches,
            neighbor_searches: self.counters.neighbor_searches,
            factor: self.buffers.solver_workspace.kept_factor(),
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
        if let Some(i) = state.medium.iter().position(|&m| m as usize >= self.porous.media.len()) {
            return Err(MpsError::invalid(
                format!("state medium[{i}]"),
                state.medium[i],
                format!("a medium of this scene (below {})", self.porous.media.len()),
            ));
        }
        if state.kind.iter().all(|&k| k != Kind::Fluid) {
            return Err(MpsError::invalid("state kind", "no fluid particle", "at least one fluid particle"));
        }
        if let Some(i) = state.factor.as_ref().and_then(|f| f.particle_of.iter().position(|&p| p as usize >= n)) {
            return Err(MpsError::invalid(
                format!("state factor rows[{i}]"),
                "a particle beyond the state's",
                format!("a particle below {n}"),
            ));
        }
        // the kept factor first (the last check), for the particle numbering the restore begins
        let epoch = self.counters.particle_epoch + 1;
        let workspace = &mut self.buffers.solver_workspace;
        workspace.restore_kept_factor(state.factor, epoch).map_err(|e| MpsError::invalid("state factor", e, "a factor of its rows"))?;
        self.particles = Particles {
            position: state.position,
            velocity: state.velocity,
            pressure: state.pressure,
            kind: state.kind,
            medium: state.medium,
        };
        self.clock.time = state.time;
        self.clock.steps = state.steps;
        self.open.generated = state.generated;
        self.open.absorbed = state.absorbed;
        self.open.removed = state.removed;
        self.counters.lost = state.lost;
        if state.neighbor_positions.is_empty() {
            self.build_position.clear();
        } else {
            let radii = self.list_radii();
            search_neighbors(&mut self.neighbors, &state.neighbor_positions, &self.particles.kind, &self.domain, radii, false);
            self.build_position = state.neighbor_positions;
        }
        self.buffers.number_density = state.number_density;
        self.buffers.on_surface = state.on_surface;
        if self.effects.porous {
            self.porous.local.porosity = state.porosity;
        }
        self.counters.last_solve = state.last_solve;
        self.counters.cg_iterations = state.cg_iterations;
        self.counters.extra_neighbor_searches = state.extra_neighbor_searches;
        self.counters.neighbor_searches = state.neighbor_searches;
        self.counters.particle_epoch = epoch; // other particles: only the state's own factor serves them
        Ok(())
    }
}
