//! The health check run after every step: it finds the first particle in trouble and says why;
//! and the fluid particles that left the domain, which the step removes and counts
//! ([`LostParticles::Remove`], the default) or stops on ([`LostParticles::Error`]).

use crate::boundaries::walls::penetrated_solid;
use crate::domain::{Aabb, Domain};
use crate::error::Cause;
use crate::particles::Particles;
use nalgebra::SVector;
use rayon::prelude::*;

/// What becomes of a fluid particle that leaves the domain along a non-periodic axis — water
/// splashing over the top of an open tank, or falling off the end of an apron.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum LostParticles {
    /// It is removed after the step and counted (`Simulation::lost`); the run goes on. A particle
    /// cannot leave through a wall without the through-wall check stopping the run first (it
    /// moves at most `max_courant` spacings a step into the wall's solid), so only water that
    /// leaves where there is no wall is removed.
    #[default]
    Remove,
    /// It stops the run: an [`crate::MpsError::Unstable`] with the cause `OutOfDomain`.
    Error,
}

/// Limits of a healthy step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthLimits {
    /// Largest allowed speed [m/s].
    pub speed_limit: f64,
    /// Largest allowed displacement in one step, in particle spacings.
    pub max_courant: f64,
    /// What becomes of a fluid particle that left the domain.
    pub lost_particles: LostParticles,
}

impl Default for HealthLimits {
    /// The speed limit derived from the scene (0), at most one spacing per step, water that
    /// leaves the domain removed.
    fn default() -> Self {
        HealthLimits { speed_limit: 0.0, max_courant: 1.0, lost_particles: LostParticles::Remove }
    }
}

/// Whether the fluid particle at `x` is outside the domain along a non-periodic axis; the first
/// such axis.
fn outside_axis<const D: usize>(x: &SVector<f64, D>, domain: &Domain<D>) -> Option<usize> {
    (0..D).find(|&k| !domain.periodic[k] && (x[k] < domain.bounds.lo[k] || x[k] > domain.bounds.hi[k]))
}

/// The particles to keep: `false` for each fluid particle outside the domain along a
/// non-periodic axis (what [`LostParticles::Remove`] removes); `None` if there is none.
pub fn lost<const D: usize>(particles: &Particles<D>, domain: &Domain<D>) -> Option<Vec<bool>> {
    let gone = |i: usize| particles.kind[i].moves() && outside_axis(&particles.position[i], domain).is_some();
    if !(0..particles.len()).any(gone) {
        return None;
    }
    Some((0..particles.len()).map(|i| !gone(i)).collect())
}

/// The first problem found: (particle, cause). A fluid particle outside the domain is one only
/// with [`LostParticles::Error`] (otherwise [`lost`] finds it, to be removed). With `parallel` the
/// particles are checked on the current rayon pool: the same first problem.
pub fn check<const D: usize>(
    particles: &Particles<D>,
    previous_position: &[SVector<f64, D>],
    domain: &Domain<D>,
    solids: &[Aabb<D>],
    spacing: f64,
    limits: &HealthLimits,
    parallel: bool,
) -> Option<(usize, Cause)> {
    let problem = |i: usize| -> Option<(usize, Cause)> {
        if !particles.kind[i].moves() {
            return None;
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
        if limits.lost_particles == LostParticles::Error {
            if let Some(k) = outside_axis(x, domain) {
                return Some((i, Cause::OutOfDomain { axis: k, coordinate: x[k] }));
            }
        }
        None
    };
    let n = particles.len();
    let first = if parallel { (0..n).into_par_iter().find_map_first(problem) } else { (0..n).find_map(problem) };
    first.or_else(|| {
        penetrated_solid(&particles.position, &particles.kind, solids, 0.25 * spacing).map(|(i, solid)| (i, Cause::ThroughWall { solid }))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::Kind;
    use nalgebra::Vector2;

    const L0: f64 = 0.01;
    const LIMITS: HealthLimits = HealthLimits { speed_limit: 2.0, max_courant: 1.0, lost_particles: LostParticles::Error };

    /// Three fluid particles at rest in a box 1 m wide, periodic along x, a solid (a wall block)
    /// in its lower left corner, and one wall particle (which the check skips).
    fn healthy() -> (Particles<2>, Domain<2>, Vec<Aabb<2>>) {
        let position = vec![Vector2::new(0.5, 0.5), Vector2::new(0.6, 0.5), Vector2::new(0.7, 0.5), Vector2::new(0.05, 0.05)];
        let n = position.len();
        let particles = Particles {
            position,
            velocity: vec![Vector2::zeros(); n],
            pressure: vec![0.0; n],
            kind: vec![Kind::Fluid, Kind::Fluid, Kind::Fluid, Kind::Wall],
            medium: vec![0; n],
        };
        let domain = Domain::new(Aabb::new(Vector2::zeros(), Vector2::new(1.0, 1.0)), [true, false]);
        let solids = vec![Aabb::new(Vector2::zeros(), Vector2::new(0.1, 0.1))];
        (particles, domain, solids)
    }

    #[test]
    fn a_healthy_step_passes() {
        let (mut p, domain, solids) = healthy();
        let before = p.position.clone();
        p.velocity[1] = Vector2::new(1.9, 0.0); // below the speed limit
        p.position[1][0] += 0.9 * L0; // below one spacing
        p.position[3] = Vector2::new(5.0, f64::NAN); // a wall particle is not checked
        assert_eq!(check(&p, &before, &domain, &solids, L0, &LIMITS, false), None);
        // beyond the bounds of the periodic axis (not yet wrapped) is not out of the domain
        p.position[2][0] = 1.002;
        let before = p.position.clone();
        assert_eq!(check(&p, &before, &domain, &solids, L0, &LIMITS, false), None);
    }

    /// On two threads the check finds the same first problem as on one: among 100k particles,
    /// those at 61 234 (too fast) and 71 000 (NaN pressure) are spoiled, and the first is named.
    #[test]
    fn the_parallel_check_names_the_first_problem_as_the_sequential_one() {
        let n = 100_000;
        let position: Vec<Vector2<f64>> = (0..n).map(|i| Vector2::new(0.2 + 0.6 * i as f64 / n as f64, 0.5)).collect();
        let mut p = Particles {
            position: position.clone(),
            velocity: vec![Vector2::zeros(); n],
            pressure: vec![0.0; n],
            kind: vec![Kind::Fluid; n],
            medium: vec![0; n],
        };
        let (_, domain, solids) = healthy();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let on_two = |p: &Particles<2>| pool.install(|| check(p, &position, &domain, &solids, L0, &LIMITS, true));
        assert_eq!(on_two(&p), None);
        p.pressure[71_000] = f64::NAN;
        p.velocity[61_234] = Vector2::new(3.0, 0.0);
        let expected = Some((61_234, Cause::TooFast { speed: 3.0, limit: 2.0 }));
        assert_eq!(check(&p, &position, &domain, &solids, L0, &LIMITS, false), expected);
        assert_eq!(on_two(&p), expected);
    }

    /// Each cause, raised by particle 1 (particle 0 before it is healthy), with the values it
    /// names. `moved`: the step started from the healthy positions; otherwise from the spoiled
    /// ones (no displacement), so that the check gets past the Courant number to the later causes.
    #[test]
    fn each_cause_is_raised_by_its_own_case() {
        type Case = (&'static str, fn(&mut Particles<2>), bool, Cause);
        let cases: [Case; 7] = [
            ("NaN position", |p| p.position[1][1] = f64::NAN, false, Cause::NonFinite { quantity: "position" }),
            ("infinite velocity", |p| p.velocity[1][0] = f64::INFINITY, false, Cause::NonFinite { quantity: "velocity" }),
            ("NaN pressure", |p| p.pressure[1] = f64::NAN, false, Cause::NonFinite { quantity: "pressure" }),
            ("too fast", |p| p.velocity[1] = Vector2::new(0.0, -2.5), false, Cause::TooFast { speed: 2.5, limit: 2.0 }),
            ("Courant", |p| p.position[1][1] = 0.5 + 1.5 * L0, true, Cause::CourantExceeded { courant: 1.5, limit: 1.0 }),
            ("out of the domain", |p| p.position[1] = Vector2::new(0.6, 1.25), false, Cause::OutOfDomain { axis: 1, coordinate: 1.25 }),
            ("through a wall", |p| p.position[1] = Vector2::new(0.05, 0.05), false, Cause::ThroughWall { solid: 0 }),
        ];
        for (name, spoil, moved, expected) in cases {
            let (mut p, domain, solids) = healthy();
            let start = p.position.clone();
            spoil(&mut p);
            let before = if moved { start } else { p.position.clone() };
            let found = check(&p, &before, &domain, &solids, L0, &LIMITS, false);
            if let (Some((1, Cause::CourantExceeded { courant, limit })), Cause::CourantExceeded { courant: c, limit: l }) =
                (&found, &expected)
            {
                // 0.515 − 0.5 is 1.5 l0 to rounding only
                assert!((courant - c).abs() < 1e-12 && limit == l, "{name}: {found:?}");
            } else {
                assert_eq!(found, Some((1, expected)), "{name}");
            }
        }
    }

    /// A particle that crossed into a solid by less than a quarter spacing (a wall particle's
    /// neighbourhood) passes; deeper, it is caught.
    #[test]
    fn the_wall_check_allows_a_quarter_spacing() {
        let (mut p, _, _) = healthy();
        p.position[1] = Vector2::new(0.05, 0.1 - 0.2 * L0);
        let (before, domain, solids) = healthy();
        let moved = [before.position[0], p.position[1], before.position[2], before.position[3]];
        // from a start next to the solid, so that only the wall check can fail
        assert_eq!(check(&p, &moved, &domain, &solids, L0, &LIMITS, false), None);
        p.position[1][1] = 0.1 - 0.3 * L0;
        assert_eq!(check(&p, &moved, &domain, &solids, L0, &LIMITS, false), Some((1, Cause::ThroughWall { solid: 0 })));
    }

    /// With the default, a fluid particle outside the domain is no failure but is marked to be
    /// removed (a wall particle outside is not: only water moves); none outside, nothing to remove.
    #[test]
    fn water_out_of_the_domain_is_marked_lost_by_default() {
        let (mut p, domain, solids) = healthy();
        assert_eq!(lost(&p, &domain), None);
        p.position[1] = Vector2::new(0.6, 1.25);
        p.position[3] = Vector2::new(0.5, -2.0);
        let before = p.position.clone();
        let limits = HealthLimits { lost_particles: LostParticles::Remove, ..LIMITS };
        assert_eq!(check(&p, &before, &domain, &solids, L0, &limits, false), None);
        assert_eq!(lost(&p, &domain), Some(vec![true, false, true, true]));
        // across a periodic axis is not out of the domain
        p.position[1] = Vector2::new(1.002, 0.5);
        assert_eq!(lost(&p, &domain), None);
    }
}
