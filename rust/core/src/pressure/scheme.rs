//! The pressure model of a step as one trait: what it builds once the number density n* is known,
//! its source, its assembly and its pressure force. The step calls it in that order (Fig. 2:
//! pressure equation, then correction) and does not know which model it runs.
//!
//! Implemented by eq. (12)'s model ([`super::laplacian::LaplacianModel`]: the Laplacian model's
//! pressure equation and the gradient model, eq. 5) and by the number-density constraint
//! ([`super::constraint::ConstraintModel`]). A new model is one new file implementing
//! [`PressureScheme`] and one arm in [`scheme_for`].

use super::constraint::ConstraintModel;
use super::laplacian::LaplacianModel;
use super::source::SourceCoefficients;
use super::{PorousPressure, PressureEquation, PressureModel};
use crate::kernel::KernelConstants;
use crate::operators::Stencil;
use crate::parameters::Parameters;
use nalgebra::SVector;

/// What an assembly reads: the particles' view, the Laplacian's kernel, the Dirichlet conditions,
/// the source and the coefficients of the step.
#[derive(Clone, Copy)]
pub struct System<'a, const D: usize> {
    pub stencil: Stencil<'a, D>,
    /// The kernel of the Laplacian radius (eq. 6).
    pub kernel: &'a KernelConstants,
    /// `given[i]`: particle `i` has a given pressure (free surface, inflow) and no unknown.
    pub given: &'a [bool],
    /// The given pressures where some are not zero (inflow particles); `None`: all zero.
    pub given_pressure: Option<&'a [f64]>,
    /// The right-hand side of each particle ([`super::source`]).
    pub source: &'a [f64],
    /// `ρα/Δt²` of the compressibility term.
    pub diagonal_shift: f64,
    /// `h_i/Δt` of each particle where the porous medium enters in divergence form; `None`: 1.
    pub coefficient: Option<&'a [f64]>,
}

/// A pressure model: the pair of pressure equation and pressure force of a step.
pub trait PressureScheme<const D: usize>: Send + Sync {
    /// The model's name, as in the parameters (`"laplacian"`, `"constraint"`).
    fn name(&self) -> &'static str;

    /// How the porous factor `h/Δt` enters this model's pressure equation: eq. (12)'s local source
    /// or the divergence form.
    fn porous_pressure(&self) -> PorousPressure;

    /// What the model builds at the temporary positions r* once eq. (9)'s number density
    /// `number_density` is known (the constraint's Jacobian), and, with `rate` (the mixed source),
    /// the rate of the number density its source uses.
    fn prepare(
        &mut self,
        stencil: &Stencil<'_, D>,
        kernel: &KernelConstants,
        number_density: &[f64],
        velocity: &[SVector<f64, D>],
        rate: Option<&mut [f64]>,
    );

    /// The right-hand side of every particle ([`super::source::fill_source`] with the model's own
    /// deviation and rate); `correction_step`: eq. (12)'s local porous scaling by `Δt/h_i`.
    fn source(
        &self,
        coefficients: &SourceCoefficients,
        number_density: &[f64],
        n0: f64,
        rate: &[f64],
        correction_step: Option<&[f64]>,
        out: &mut [f64],
    );

    /// Assembles the pressure equation into `equation` (reusing its storage).
    fn assemble(&mut self, equation: &mut PressureEquation, system: &System<'_, D>);

    /// The pressure force per unit `h/ρ` at each moving particle, `∇p` of the correction
    /// `u^{k+1} = u* − (h/ρ) ∇p` (eq. 11).
    fn pressure_gradient(&mut self, stencil: &Stencil<'_, D>, kernel: &KernelConstants, pressure: &[f64], out: &mut [SVector<f64, D>]);
}

/// The pressure model the parameters choose, made once per simulation.
pub fn scheme_for<const D: usize>(params: &Parameters<D>) -> Box<dyn PressureScheme<D>> {
    match params.pressure.pressure_model {
        PressureModel::Laplacian => {
            Box::new(LaplacianModel::new(params.porous.porous_pressure, params.pressure.gradient, params.pressure.gradient_correction))
        }
        PressureModel::Constraint { laplacian_blend, weight } => Box::new(ConstraintModel::new(laplacian_blend, weight)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parameters choose the model once: eq. (12)'s by default (with the porous form of the
    /// parameters), the constraint's (always in divergence form) when asked.
    #[test]
    fn the_parameters_choose_the_model() {
        let mut p = Parameters::<2>::mps_basic(1e-3);
        let m = scheme_for(&p);
        assert_eq!((m.name(), m.porous_pressure()), ("laplacian", PorousPressure::LocalSource));
        p.porous.porous_pressure = PorousPressure::HarmonicMean;
        assert_eq!(scheme_for(&p).porous_pressure(), PorousPressure::HarmonicMean);
        p.porous.porous_pressure = PorousPressure::LocalSource;
        p.use_constraint_pressure(0.3);
        let m = scheme_for(&p);
        assert_eq!((m.name(), m.porous_pressure()), ("constraint", PorousPressure::HarmonicMean));
    }
}
