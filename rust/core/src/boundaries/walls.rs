//! Walls are fixed particles (innermost layer: [`Kind::Wall`], in the pressure equation; outer
//! layers: [`Kind::Dummy`], number density only) with zero velocity. The solids they fill are kept
//! as boxes so that a fluid particle that went through a wall is caught.

use crate::domain::Aabb;
use crate::particles::Kind;
use nalgebra::SVector;

/// First fluid particle found deeper than `tolerance` inside one of `solids`, with that solid's index.
pub fn penetrated_solid<const D: usize>(
    positions: &[SVector<f64, D>],
    kinds: &[Kind],
    solids: &[Aabb<D>],
    tolerance: f64,
) -> Option<(usize, usize)> {
    if solids.is_empty() {
        return None;
    }
    // each solid shrunk by the tolerance, on the fly: the check allocates nothing per step
    positions.iter().zip(kinds).enumerate().find_map(|(i, (x, k))| {
        if !k.moves() {
            return None;
        }
        solids.iter().position(|s| s.shrunk(tolerance).contains(x)).map(|s| (i, s))
    })
}
