//! The right-hand side of the pressure equation, eq. (12):
//!
//! `∇²p_i = −(C_r/n)_i ρ/Δt² (n*_i − n0)/n0`,
//!
//! relaxed by a coefficient (MPS-Basic 0.2, paper 1) or mixed with the velocity divergence
//! (Tanaka & Masunaga 2010), and, inside a porous medium, carrying `C_r/n` — `Δt/h_i` with the
//! semi-implicit drag, `h_i` the correction step of eq. (11) — unless the medium enters the
//! pressure equation in divergence form ([`super::PorousPressure`]). A pressure model supplies its
//! own deviation and rate ([`super::PressureScheme::source`]); the formula is this module's.

use super::SourceTerm;

/// The coefficients of eq. (12)'s source in one step: the source term, the relaxation, `ρ/Δt`
/// and `ρ/Δt²`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SourceCoefficients {
    pub term: SourceTerm,
    pub relaxation: f64,
    pub density: f64,
    pub dt: f64,
    /// `ρ/Δt²`.
    pub density_term: f64,
}

impl SourceCoefficients {
    pub fn new(term: SourceTerm, relaxation: f64, density: f64, dt: f64) -> Self {
        SourceCoefficients { term, relaxation, density, dt, density_term: density / (dt * dt) }
    }

    /// Whether the source needs the rate of the number density (the mixed source).
    pub fn needs_rate(&self) -> bool {
        matches!(self.term, SourceTerm::Mixed { .. })
    }

    /// `b` of one particle from its number-density deviation (`(n* − n0)/n0` in eq. 12) and its
    /// rate (`−∇·u*`): `relaxation · ρ/Δt² · deviation`, or with the mixed source
    /// `ρ/Δt · rate + weight · ρ/Δt² · deviation`.
    #[inline]
    pub fn at(&self, deviation: f64, rate: f64) -> f64 {
        match self.term {
            SourceTerm::NumberDensity => self.relaxation * self.density_term * deviation,
            SourceTerm::Mixed { weight } => self.density / self.dt * rate + weight * self.density_term * deviation,
        }
    }
}

/// Fills `out[i]` with eq. (12)'s source of every particle, from `deviation_and_rate(i)`; with
/// `correction_step` (eq. 12's porous form, the local source) divided by `h_i/Δt` (`n/C_r` of the
/// paper), so that the source carries `C_r/n` inside a medium.
#[inline]
pub fn fill_source(
    coefficients: &SourceCoefficients,
    correction_step: Option<&[f64]>,
    deviation_and_rate: impl Fn(usize) -> (f64, f64),
    out: &mut [f64],
) {
    let dt = coefficients.dt;
    for (i, b) in out.iter_mut().enumerate() {
        let (deviation, rate) = deviation_and_rate(i);
        let source = coefficients.at(deviation, rate);
        *b = match correction_step {
            Some(h) => source / (h[i] / dt),
            None => source,
        };
    }
}

/// Eq. (12)'s own deviation and rate: `(n*_i − n0)/n0` and `−∇·u*_i`.
#[inline]
pub fn number_density_deviation(number_density: &[f64], n0: f64, divergence: &[f64], i: usize) -> (f64, f64) {
    ((number_density[i] - n0) / n0, -divergence[i])
}
