//! Particle shifting: a small displacement of each fluid particle away from crowded neighbours,
//! towards a uniform arrangement (after Xu, Stansby & Laurence 2009; Lind et al. 2012, in MPS form
//! after Duan et al. 2017). It counters the clustering and lattice break-up that make MPS pressure
//! noisy. Free-surface particles and their neighbours are not shifted (no normal drift at the
//! surface).

use crate::kernel::KernelConstants;
use crate::operators::{Stencil, for_each_particle};
use nalgebra::SVector;

/// The largest shift in one step, in particle spacings: `|δr_i| ≤ MAX_SHIFT · l0`.
pub const MAX_SHIFT: f64 = 0.1;

/// Shift of each fluid particle, Fickian with the diffusion coefficient of Lind et al. (2012),
/// `D_i = A l0 |u_i| Δt`: `δr_i = −D_i ∇C_i`, with the concentration gradient in the MPS gradient
/// form `∇C_i = (d/n0) Σ_j r_ij/|r_ij|² w_ij` (zero on a full lattice, growing as neighbours
/// crowd in), limited to `max_ratio · l0`. Proportional to each particle's own displacement per
/// step, so slow flows are left alone.
#[allow(clippy::too_many_arguments)]
pub fn shift<const D: usize>(
    stencil: &Stencil<'_, D>,
    kernel: &KernelConstants,
    velocity: &[SVector<f64, D>],
    near_surface: &[bool],
    coefficient: f64,
    dt: f64,
    l0: f64,
    max_ratio: f64,
    out: &mut [SVector<f64, D>],
) {
    let c = coefficient * l0 * dt * kernel.gradient_coefficient(D);
    let max = max_ratio * l0;
    for_each_particle(out, stencil.parallel, |i| {
        if !stencil.kinds[i].moves() || near_surface[i] {
            return SVector::zeros();
        }
        let mut g = SVector::<f64, D>::zeros();
        stencil.for_neighbors(i, kernel.re, |_, rij, w| g += rij * (w / rij.norm_squared()));
        let dr = g * (-c * velocity[i].norm());
        let len = dr.norm();
        if len > max { dr * (max / len) } else { dr }
    });
}
