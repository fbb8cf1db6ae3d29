//! The water that left the domain: with `lost_particles = "remove"` (the default,
//! [`LostParticles::Remove`]) a fluid particle outside the domain along a non-periodic axis after a
//! healthy step — a splash over the top of an open tank — is removed and counted, as
//! DualSPHysics excludes the particles that leave its domain; with `"error"` the health check
//! stops the run on it instead ([`crate::health::check`]).

use super::Simulation;
use crate::health::{self, LostParticles};
use crate::particles::retain_flagged;

impl<const D: usize> Simulation<D> {
    /// Removes the fluid particles outside the domain (after a healthy step) and counts them. The
    /// other per-particle arrays that outlive the step — its outputs (number density, free-surface
    /// flags, porosity) — lose the same entries; the neighbour list is rebuilt before the next use.
    pub(super) fn remove_lost(&mut self) {
        if self.params.health.lost_particles != LostParticles::Remove {
            return;
        }
        let Some(keep) = health::lost(&self.particles, &self.domain) else {
            return;
        };
        let n = keep.len();
        self.particles.retain(&keep);
        // the step's outputs, where this step made them (porosity only with porous zones)
        for v in [&mut self.buffers.number_density, &mut self.porous.local.porosity] {
            if v.len() == n {
                retain_flagged(v, &keep);
            }
        }
        if self.buffers.on_surface.len() == n {
            retain_flagged(&mut self.buffers.on_surface, &keep);
        }
        self.build_position.clear(); // indices changed: the neighbour list is stale
        self.counters.lost += (n - self.particles.len()) as u64;
        self.counters.particle_epoch += 1;
    }

    /// Fluid particles that left the domain and were removed so far (`lost_particles = "remove"`).
    pub fn lost(&self) -> u64 {
        self.counters.lost
    }

    /// The water volume of the particles removed so far: one cell `l0^D` each [m³; m² per metre
    /// of width in 2-D].
    pub fn lost_volume(&self) -> f64 {
        self.counters.lost as f64 * self.spacing.powi(D as i32)
    }
}
