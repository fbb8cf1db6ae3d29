//! Collision model of the Koshizuka lab's reference code (MPS-Basic): particles closer than a
//! collision distance (0.5 l0) that approach each other exchange the normal part of their relative
//! velocity inelastically, with a coefficient of restitution (0.2). It prevents particle clustering
//! and penetration when the pressure gradient alone is too weak.

use crate::operators::{Stencil, for_each_particle};
use nalgebra::SVector;

/// Collision distances and restitution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collision {
    /// Collision distance between fluid particles, as a multiple of the particle spacing.
    pub distance_ratio: f64,
    /// Collision distance between a fluid and a wall particle (spacings). Wall particles stand on
    /// a lattice of spacing l0, so a fluid particle that keeps only `d` from each of them can pass
    /// between them unless `d > l0 √(D − 1) / 2`: 0.5 l0 just closes the gaps of a 2-D wall, a
    /// 3-D wall's square holes need more than 0.71 l0 (see [`Collision::closing_walls`]).
    pub wall_distance_ratio: f64,
    /// Coefficient of restitution e in [0, 1].
    pub restitution: f64,
}

impl Default for Collision {
    /// MPS-Basic's: 0.5 l0 for every pair, restitution 0.2.
    fn default() -> Self {
        Collision { distance_ratio: 0.5, wall_distance_ratio: 0.5, restitution: 0.2 }
    }
}

impl Collision {
    /// MPS-Basic's model with a wall distance that closes the wall lattice's holes in `dim`
    /// dimensions: 0.5 l0 in 2-D, 0.8 l0 in 3-D (a 3-D dam break at l0 = 0.02 m otherwise leaks
    /// water between the side walls' particles as it runs along them, `tests/test_stability.py`).
    pub fn closing_walls(dim: usize) -> Self {
        Collision { wall_distance_ratio: if dim >= 3 { 0.8 } else { 0.5 }, ..Self::default() }
    }
}

/// Velocity of each fluid particle after the collisions with its neighbours, computed from the
/// velocities before (so the result does not depend on the particle order). Between two fluid
/// particles of equal mass closer than `distance` the approach speed `v_n` along the line of
/// centres changes by `(1 + e)/2 · v_n` for each; against a fixed wall particle (infinite mass)
/// closer than `wall_distance` by `(1 + e) · v_n`.
pub fn velocity_after_collision<const D: usize>(
    stencil: &Stencil<'_, D>,
    velocity: &[SVector<f64, D>],
    distance: f64,
    wall_distance: f64,
    restitution: f64,
    out: &mut [SVector<f64, D>],
) {
    for_each_particle(out, stencil.parallel, |i| {
        let mut v = velocity[i];
        if !stencil.kinds[i].moves() {
            return v;
        }
        stencil.for_neighbors(i, distance.max(wall_distance), |j, rij, _| {
            let r = rij.norm();
            let moves = stencil.kinds[j].moves();
            if r == 0.0 || r > if moves { distance } else { wall_distance } {
                return;
            }
            let e = rij / r;
            let approach = (velocity[i] - velocity[j]).dot(&e);
            if approach > 0.0 {
                let share = if moves { 0.5 } else { 1.0 };
                v -= e * ((1.0 + restitution) * share * approach);
            }
        });
        v
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::{Aabb, Domain};
    use crate::neighbors::NeighborList;
    use crate::particles::Kind;
    use nalgebra::Vector2;

    const L0: f64 = 0.01;

    /// The velocities after [`velocity_after_collision`] with MPS-Basic's model (0.5 l0, e = 0.2).
    fn collide(x: &[Vector2<f64>], kinds: &[Kind], u: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
        let domain = Domain::new(Aabb::new(Vector2::new(-1.0, -1.0), Vector2::new(1.0, 1.0)), [false, false]);
        let mut list = NeighborList::default();
        list.build(x, &domain, 2.1 * L0, false);
        let stencil = Stencil { positions: x, kinds, domain: &domain, neighbors: &list, parallel: false };
        let c = Collision::default();
        let mut out = vec![Vector2::zeros(); x.len()];
        velocity_after_collision(&stencil, u, c.distance_ratio * L0, c.wall_distance_ratio * L0, c.restitution, &mut out);
        out
    }

    /// Two fluid particles 0.4 l0 apart approaching each other (and sliding past): the total
    /// momentum stays — the same exchange is taken from one and added to the other, so only the
    /// two roundings of those sums (velocities below 2 m/s: an ulp is 2.2e-16) separate it — the
    /// normal relative velocity turns into −e times itself, the tangential parts stay.
    #[test]
    fn a_fluid_pair_keeps_its_momentum_and_its_approach_turns_by_minus_e() {
        let x = [Vector2::new(0.0, 0.0), Vector2::new(0.24 * L0, 0.32 * L0)]; // 0.4 l0 apart, along (0.6, 0.8)
        let u = [Vector2::new(1.0, 0.5), Vector2::new(-0.5, -0.25)];
        let v = collide(&x, &[Kind::Fluid, Kind::Fluid], &u);
        let e = Collision::default().restitution;
        let n = (x[1] - x[0]).normalize();
        let before = (u[0] - u[1]).dot(&n);
        assert!(before > 0.0, "they approach");
        let total = u[0] + u[1];
        assert!((v[0] + v[1] - total).norm() <= 1e-15, "momentum {:?} vs {:?}", v[0] + v[1], total);
        let after = (v[0] - v[1]).dot(&n);
        assert!((after + e * before).abs() <= 1e-14 * before, "normal relative velocity {after} vs {}", -e * before);
        let t = Vector2::new(-n[1], n[0]);
        for k in 0..2 {
            assert!((v[k] - u[k]).dot(&t).abs() <= 1e-15, "tangential part of particle {k} changed");
        }
    }

    /// A fluid particle approaching a wall particle (fixed, infinite mass) 0.4 l0 below it: its
    /// normal velocity changes by exactly (1 + e) times the approach speed, so it leaves with e
    /// times it; the tangential part and the wall stay.
    #[test]
    fn a_wall_reflects_the_approach_velocity_by_one_plus_e() {
        let x = [Vector2::new(0.0, 0.4 * L0), Vector2::new(0.0, 0.0)];
        let u = [Vector2::new(0.3, -1.0), Vector2::zeros()];
        let v = collide(&x, &[Kind::Fluid, Kind::Wall], &u);
        let e = Collision::default().restitution;
        let n = Vector2::new(0.0, -1.0); // from the fluid particle to the wall particle
        let approach = u[0].dot(&n);
        assert_eq!(approach, 1.0);
        assert_eq!(v[0], u[0] - n * ((1.0 + e) * approach), "the change is (1 + e) v_n along the normal");
        assert!((v[0][1] - e * approach).abs() <= 1e-15, "leaves at e v_n: {}", v[0][1]);
        assert_eq!(v[0][0], 0.3);
        assert_eq!(v[1], Vector2::zeros(), "the wall does not move");
    }

    /// Receding particles and particles beyond the collision distance keep their velocities.
    #[test]
    fn receding_or_distant_particles_do_not_collide() {
        let x = [Vector2::new(0.0, 0.0), Vector2::new(0.4 * L0, 0.0), Vector2::new(1.0 * L0, 0.0)];
        let u = [Vector2::new(-1.0, 0.0), Vector2::new(1.0, 0.0), Vector2::new(-5.0, 0.0)];
        let v = collide(&x, &[Kind::Fluid; 3], &u);
        assert_eq!(v, u.to_vec());
    }
}
