//! The health check run after every step: it finds the first particle in trouble and says why.

use crate::boundaries::walls::penetrated_solid;
use crate::domain::{Aabb, Domain};
use crate::error::Cause;
use crate::particles::Particles;
use nalgebra::SVector;

/// Limits of a healthy step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthLimits {
    /// Largest allowed speed [m/s].
    pub speed_limit: f64,
    /// Largest allowed displacement in one step, in particle spacings.
    pub max_courant: f64,
}

/// The first problem found: (particle, cause).
pub fn check<const D: usize>(
    particles: &Particles<D>,
    previous_position: &[SVector<f64, D>],
    domain: &Domain<D>,
    solids: &[Aabb<D>],
    spacing: f64,
    limits: &HealthLimits,
) -> Option<(usize, Cause)> {
    for i in 0..particles.len() {
        if !particles.kind[i].moves() {
            continue;
        }
        let (x, u, p) = (&particles.position[i], &particles.velocity[i], particles.pressure[i]);
        if x.iter().any(|v| !v.is_finite()) {
            return Some((i, Cause::NonFinite { quantity: "position" }));
        }
        if u.iter().any(|v| !v.is_finite()) {
            return Some((i, Cause::NonFinite { quantity: "velocity" }));
        }
        if !p.is_finite() {
            return Some((i, Cause::NonFinite { quantity: "pressure" }));
        }
        let speed = u.norm();
        if speed > limits.speed_limit {
            return Some((i, Cause::TooFast { speed, limit: limits.speed_limit }));
        }
        let moved = domain.displacement(&previous_position[i], x).norm() / spacing;
        if moved > limits.max_courant {
            return Some((i, Cause::CourantExceeded { courant: moved, limit: limits.max_courant }));
        }
        for k in 0..D {
            if !domain.periodic[k] && (x[k] < domain.bounds.lo[k] || x[k] > domain.bounds.hi[k]) {
                return Some((i, Cause::OutOfDomain { axis: k, coordinate: x[k] }));
            }
        }
    }
    penetrated_solid(&particles.position, &particles.kind, solids, 0.25 * spacing).map(|(i, solid)| (i, Cause::ThroughWall { solid }))
}
