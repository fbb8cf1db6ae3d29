//! Particle shifting: a small displacement of each fluid particle away from crowded neighbours,
//! towards a uniform arrangement (after Xu, Stansby & Laurence 2009; Lind et al. 2012, in MPS form
//! after Duan et al. 2017). It counters the clustering and lattice break-up that make MPS pressure
//! noisy. Free-surface particles and their neighbours are not shifted (no normal drift at the
//! surface).

use crate::kernel::KernelConstants;
use crate::operators::{Stencil, for_each_particle};
use nalgebra::SVector;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// The largest shift in one step, in particle spacings: `|δr_i| ≤ MAX_SHIFT · l0`.
pub const MAX_SHIFT: f64 = 0.1;

/// Fluid particles within this distance of a free-surface particle, in spacings, are not shifted.
/// 3.3 l0 is the reach of the neighbour list the mask was first read from (the Laplacian's 3.1 l0
/// plus the 0.2 l0 skin, unscreened), with which the porous surges and the Darcy box were tuned:
/// screened at 3.1 l0 instead, the Darcy box's discharge moves from −3.4 % to −5.0 % of Charnyi's
/// (bound 5 %) and the fine-sand surge's pressure past its bound (`tests/test_seepage.py`,
/// `tests/test_stability.py`). The mask reads the neighbour list (3.1 l0 plus the skin, 3.3 l0),
/// which holds every pair within 3.3 l0 less twice the particles' drift since the search: a list
/// kept across steps can miss pairs in the last 0.2 l0 of the radius, as the list of a fresh
/// search at r* missed those that the correction brought in. Ten runs of the porous surge with
/// Δt perturbed by k·1e-6 gave the same speeds and pressures to three decimals with the list kept
/// and searched every step; a list reaching 3.5 l0 (all pairs of the mask) gave the same again
/// and cost MPS-Basic's dam break 5 % of its wall time.
pub const NEAR_SURFACE_RADIUS: f64 = 3.3;

/// The mask of the particles not to shift: on the free surface (`on_surface`), or within
/// `radius` of a surface particle, screened by distance (the same particles from a list kept
/// across steps as from a fresh one): each surface particle marks the particles of its row, on
/// the threads when `stencil.parallel` (a mark is only ever set, so the mask is the same in any
/// order).
pub fn near_surface<const D: usize>(stencil: &Stencil<'_, D>, on_surface: &[bool], radius: f64, out: &mut Vec<bool>) {
    out.clear();
    out.extend_from_slice(on_surface);
    if stencil.parallel {
        // SAFETY: `AtomicBool` has the size, alignment and bit validity of `bool`, and `out` is
        // borrowed mutably for as long as the atomic view lives
        let mask: &[AtomicBool] = unsafe { &*(out.as_mut_slice() as *mut [bool] as *const [AtomicBool]) };
        (0..on_surface.len()).into_par_iter().filter(|&i| on_surface[i]).for_each(|i| {
            stencil.for_neighbors(i, radius, |j, _, _| mask[j].store(true, Ordering::Relaxed));
        });
    } else {
        let mask = out.as_mut_slice();
        for i in (0..on_surface.len()).filter(|&i| on_surface[i]) {
            stencil.for_neighbors(i, radius, |j, _, _| mask[j] = true);
        }
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::{Aabb, Domain};
    use crate::neighbors::NeighborList;
    use crate::particles::Kind;
    use nalgebra::Vector2;

    const L0: f64 = 0.01;
    const DT: f64 = 1e-3;

    /// The shifts of the fluid particles at `x` (periodic box of `n` × `n` spacings), each moving at
    /// `u`, with Lind et al.'s A = 2 and the number-density radius 2.1 l0.
    fn shifts(x: &[Vector2<f64>], n: usize, u: Vector2<f64>, near_surface: &[bool]) -> Vec<Vector2<f64>> {
        let side = n as f64 * L0;
        let domain = Domain::new(Aabb::new(Vector2::zeros(), Vector2::new(side, side)), [true, true]);
        let kernel = KernelConstants::from_lattice(2, L0, 2.1 * L0);
        let mut list = NeighborList::default();
        list.build(x, &domain, kernel.re, false);
        let kinds = vec![Kind::Fluid; x.len()];
        let stencil = Stencil { positions: x, kinds: &kinds, domain: &domain, neighbors: &list, parallel: false };
        let velocity = vec![u; x.len()];
        let mut out = vec![Vector2::zeros(); x.len()];
        shift(&stencil, &kernel, &velocity, near_surface, 2.0, DT, L0, MAX_SHIFT, &mut out);
        out
    }

    fn lattice(n: usize) -> Vec<Vector2<f64>> {
        (0..n * n).map(|k| Vector2::new((k % n) as f64 * L0, (k / n) as f64 * L0)).collect()
    }

    /// The mask made on the threads is the one-thread mask: a dam break, with a free surface and
    /// walls, the dummies without rows as in a step.
    #[test]
    fn the_near_surface_mask_is_the_same_on_the_threads() {
        use crate::boundaries::free_surface::detect_free_surface;
        use crate::scene::examples::dam_break_2d;
        let l0 = 0.01;
        let scene = dam_break_2d(l0, 4);
        let p = &scene.particles;
        let mut list = NeighborList::default();
        list.build_with_inner(&p.position, &scene.domain, 3.3 * l0, Some(2.3 * l0), &|i| p.kind[i].needs_neighbors(), false);
        let kernel = KernelConstants::from_lattice(2, l0, 2.1 * l0);
        let sequential = Stencil { positions: &p.position, kinds: &p.kind, domain: &scene.domain, neighbors: &list, parallel: false };
        let mut n = vec![0.0; p.len()];
        sequential.number_density(&kernel, &mut n);
        let mut on_surface = vec![false; p.len()];
        detect_free_surface(&n, &p.kind, 0.97, kernel.n0, &mut on_surface);
        assert!(on_surface.iter().filter(|&&s| s).count() > 20, "a free surface");
        let (mut one, mut threads) = (Vec::new(), Vec::new());
        near_surface(&sequential, &on_surface, NEAR_SURFACE_RADIUS * l0, &mut one);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        pool.install(|| near_surface(&Stencil { parallel: true, ..sequential }, &on_surface, NEAR_SURFACE_RADIUS * l0, &mut threads));
        let water: Vec<usize> = (0..p.len()).filter(|&i| p.kind[i].moves()).collect();
        let marked = water.iter().filter(|&&i| one[i]).count();
        assert!(marked > 2 * on_surface.iter().filter(|&&s| s).count() / 3 && marked < water.len(), "{marked} of {}", water.len());
        assert_eq!(one, threads, "the masks differ");
    }

    /// On a full regular lattice (periodic: no surface anywhere) the concentration gradient
    /// vanishes, so no particle is shifted, however fast it moves. The pair terms cancel only to
    /// rounding (the lattice's coordinates are not exact in binary): the bound 1e-12 l0 is ten
    /// orders of magnitude below the shift of one neighbour moved by 0.05 l0 (next test).
    #[test]
    fn a_full_lattice_is_not_shifted() {
        let n = 12;
        let x = lattice(n);
        let out = shifts(&x, n, Vector2::new(3.0, -2.0), &vec![false; x.len()]);
        for (i, dr) in out.iter().enumerate() {
            assert!(dr.norm() <= 1e-12 * L0, "particle {i} shifted by {dr:?}");
        }
    }

    /// A particle pushed towards its right neighbour is shifted back, away from the crowding;
    /// slow, it moves by `−A l0 |u| Δt ∇C` below the cap; fast, by exactly the cap
    /// [`MAX_SHIFT`] l0, in the same direction. Particles marked as near the surface stay.
    #[test]
    fn a_crowded_particle_moves_away_and_its_shift_is_capped() {
        let n = 12;
        let mut x = lattice(n);
        let i = 5 * n + 5;
        x[i][0] += 0.05 * L0;
        let slow = shifts(&x, n, Vector2::new(0.1, 0.0), &vec![false; x.len()]);
        assert!(slow[i][0] < 0.0, "shifted away from the crowded side: {:?}", slow[i]);
        assert!(slow[i][1].abs() <= 1e-9 * slow[i][0].abs());
        assert!(slow[i].norm() < MAX_SHIFT * L0 && slow[i].norm() > 1e-6 * L0, "{:?}", slow[i]);
        // ten thousand times faster: the uncapped shift would be 1e4 times the slow one
        let fast = shifts(&x, n, Vector2::new(1e3, 0.0), &vec![false; x.len()]);
        assert!(1e4 * slow[i].norm() > MAX_SHIFT * L0, "the case reaches the cap");
        assert!((fast[i].norm() - MAX_SHIFT * L0).abs() <= 1e-15 * L0, "capped at 0.1 l0: {}", fast[i].norm() / L0);
        assert!((fast[i].normalize() - slow[i].normalize()).norm() <= 1e-12, "same direction");
        let mut near = vec![false; x.len()];
        near[i] = true;
        assert_eq!(shifts(&x, n, Vector2::new(1e3, 0.0), &near)[i], Vector2::zeros(), "near the surface: not shifted");
    }
}
