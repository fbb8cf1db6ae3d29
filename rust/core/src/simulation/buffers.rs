//! The work arrays of the step, kept from step to step so that a step allocates nothing once
//! the particle count has settled.

use crate::pressure::PressureEquation;
use crate::pressure::solver::Workspace;
use nalgebra::SVector;

/// Per-particle arrays of the step (resized to the particle count at its start, which changes
/// with open boundaries), and the storage of its pressure equation. `number_density` and
/// `on_surface` are also the step's outputs.
#[derive(Debug, Default)]
pub(super) struct StepBuffers<const D: usize> {
    /// n* at the temporary positions (eq. 9).
    pub number_density: Vec<f64>,
    /// Free-surface flags (eq. 13).
    pub on_surface: Vec<bool>,
    /// Free-surface particles and their neighbours (not shifted).
    pub near_surface: Vec<bool>,
    /// Particles with a given pressure in this step's pressure equation (free surface, inflow).
    pub given: Vec<bool>,
    /// The viscous acceleration `ν∇²u`.
    pub acceleration: Vec<SVector<f64, D>>,
    /// Velocities after the collisions, then the pressure gradient, then the shifts.
    pub work: Vec<SVector<f64, D>>,
    /// The pressure equation's right-hand side (eq. 12).
    pub source: Vec<f64>,
    /// The rate of the number density of the mixed source (`∇·u*`, or the constraint's `J u*`).
    pub divergence: Vec<f64>,
    /// `h/Δt` per particle, the pressure equation's coefficient in divergence form.
    pub coefficient: Vec<f64>,
    /// The last step's pressure equation and its unknowns, kept for their storage.
    pub equation: PressureEquation,
    pub unknowns: Vec<f64>,
    /// The pressure solver's storage.
    pub solver_workspace: Workspace,
}

impl<const D: usize> StepBuffers<D> {
    pub fn new(n: usize) -> Self {
        StepBuffers {
            number_density: vec![0.0; n],
            on_surface: vec![false; n],
            near_surface: Vec::with_capacity(n),
            given: vec![false; n],
            acceleration: vec![SVector::zeros(); n],
            work: vec![SVector::zeros(); n],
            source: vec![0.0; n],
            divergence: vec![0.0; n],
            ..Default::default()
        }
    }

    /// Resizes the per-particle arrays to `n` particles.
    pub fn fit(&mut self, n: usize) {
        self.number_density.resize(n, 0.0);
        self.on_surface.resize(n, false);
        self.given.resize(n, false);
        self.acceleration.resize(n, SVector::zeros());
        self.work.resize(n, SVector::zeros());
        self.source.resize(n, 0.0);
        self.divergence.resize(n, 0.0);
    }
}
