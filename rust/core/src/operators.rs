//! The MPS particle-interaction models, eqs. (5), (6), (9), and the divergence that goes with (5).
//!
//! Every operator sums over the neighbours `j` of `i` within its own effective radius, read from a
//! [`NeighborList`] built with a radius at least as large.

use crate::domain::Domain;
use crate::kernel::{KernelConstants, weight};
use crate::neighbors::NeighborList;
use crate::particles::Kind;
use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

/// Where the operators read positions and neighbours from.
#[derive(Clone, Copy)]
pub struct Stencil<'a, const D: usize> {
    pub positions: &'a [SVector<f64, D>],
    pub kinds: &'a [Kind],
    pub domain: &'a Domain<D>,
    pub neighbors: &'a NeighborList,
    /// Run the loops over particles in parallel (rayon).
    pub parallel: bool,
}

/// The gradient correction is applied where the moment matrix's determinant is at least this
/// fraction of its full-lattice value (a flat free surface has ~1/2, a corner ~1/4).
pub const CORRECTION_MIN_DETERMINANT: f64 = 0.1;

/// Reference value φ̂_i subtracted in the gradient model, eq. (5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GradientReference {
    /// φ̂_i = φ_i, as written in the paper.
    Own,
    /// φ̂_i = min(φ_i, min_j φ_j) (Koshizuka & Oka 1996): only repulsive pressure forces.
    NeighborMinimum,
}

/// Determinant of a 1×1, 2×2 or 3×3 matrix (nalgebra's needs bounds a const-generic D lacks).
fn determinant<const D: usize>(m: &SMatrix<f64, D, D>) -> f64 {
    match D {
        1 => m[(0, 0)],
        2 => m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)],
        3 => {
            m[(0, 0)] * (m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(2, 1)]) - m[(0, 1)] * (m[(1, 0)] * m[(2, 2)] - m[(1, 2)] * m[(2, 0)])
                + m[(0, 2)] * (m[(1, 0)] * m[(2, 1)] - m[(1, 1)] * m[(2, 0)])
        }
        _ => unreachable!("simulations are 2-D or 3-D"),
    }
}

/// The pairs of one particle kept between two uses, on the stack: `(φ_j, r_ij, w_ij)`, as many as
/// [`PAIR_CAPACITY`] (at 2.1 l0 a particle has ~12 neighbours in 2-D, ~30 in 3-D).
struct PairBuffer<const D: usize> {
    len: usize,
    overflow: bool,
    pairs: [std::mem::MaybeUninit<(f64, SVector<f64, D>, f64)>; PAIR_CAPACITY],
}

const PAIR_CAPACITY: usize = 96;

impl<const D: usize> PairBuffer<D> {
    #[inline]
    fn new() -> Self {
        PairBuffer { len: 0, overflow: false, pairs: [const { std::mem::MaybeUninit::uninit() }; PAIR_CAPACITY] }
    }

    #[inline]
    fn push(&mut self, phi: f64, rij: SVector<f64, D>, w: f64) {
        if self.len < PAIR_CAPACITY {
            self.pairs[self.len].write((phi, rij, w));
            self.len += 1;
        } else {
            self.overflow = true;
        }
    }

    /// The pairs pushed, or None if there were more than the buffer holds.
    #[inline]
    fn as_slice(&self) -> Option<&[(f64, SVector<f64, D>, f64)]> {
        // SAFETY: the first len elements were written by `push`
        (!self.overflow).then(|| unsafe { std::slice::from_raw_parts(self.pairs.as_ptr().cast(), self.len) })
    }
}

/// Fills `out[i] = f(i)` for every particle, in parallel when asked.
pub fn for_each_particle<T: Send>(out: &mut [T], parallel: bool, f: impl Fn(usize) -> T + Sync) {
    if parallel {
        out.par_iter_mut().enumerate().for_each(|(i, o)| *o = f(i));
    } else {
        out.iter_mut().enumerate().for_each(|(i, o)| *o = f(i));
    }
}

/// Appends the `parts` to `out` one after another, each part copied into its own range on the
/// threads (the concatenation of per-thread chunks: the same result as `extend_from_slice` in turn).
pub fn append_on_threads<T: Copy + Default + Send + Sync>(out: &mut Vec<T>, parts: &[&[T]]) {
    let start = out.len();
    out.resize(start + parts.iter().map(|p| p.len()).sum::<usize>(), T::default());
    let mut targets = Vec::with_capacity(parts.len());
    let mut rest = &mut out[start..];
    for part in parts {
        let (target, after) = std::mem::take(&mut rest).split_at_mut(part.len());
        targets.push(target);
        rest = after;
    }
    targets.into_par_iter().zip(parts.par_iter()).for_each(|(target, part)| target.copy_from_slice(part));
}

/// Appends to `row_ptr` (compressed rows, starting with 0) the row ends of chunks of rows built
/// one after another, each chunk's ends counted from its own start: the row pointers of the
/// chunks' rows concatenated (as [`append_on_threads`] concatenates their entries).
pub fn append_row_ends<'e>(row_ptr: &mut Vec<usize>, chunks: impl IntoIterator<Item = &'e [usize]>) {
    for ends in chunks {
        let start = *row_ptr.last().expect("row pointers start at 0");
        row_ptr.extend(ends.iter().map(|e| start + e));
    }
}

impl<'a, const D: usize> Stencil<'a, D> {
    /// Calls `f(j, r_ij, w_ij)` for every neighbour `j` of `i` within `re` (`r_ij = x_j − x_i`).
    ///
    /// The pairs come from the shortest list that holds them all ([`NeighborList::within`]: the
    /// inner list of the short radius where it is valid). Its radius is still larger than `re`
    /// (in 3-D three quarters of the full list's pairs lie beyond 2.1 l0): pairs are screened by
    /// squared distance first, against a bound a hair above `re²`, and only the rest pay for the
    /// square root and the exact test `|r_ij| ≤ re`.
    #[inline]
    pub fn for_neighbors(&self, i: usize, re: f64, mut f: impl FnMut(usize, SVector<f64, D>, f64)) {
        let xi = &self.positions[i];
        // |r| ≤ re implies |r|² ≤ re² (1 + 4ε) in floating point: the screen keeps every pair in
        let screen = re * re * (1.0 + 4.0 * f64::EPSILON);
        for &j in self.neighbors.within(i, re) {
            let j = j as usize;
            let rij = self.domain.displacement(xi, &self.positions[j]);
            let r2 = rij.norm_squared();
            if r2 <= screen {
                let r = r2.sqrt(); // = rij.norm()
                if r <= re {
                    f(j, rij, weight(r, re));
                }
            }
        }
    }

    /// Particle number density, eq. (9): `n_i = Σ_j w(|r_ij|)` over all particles.
    pub fn number_density(&self, kernel: &KernelConstants, out: &mut [f64]) {
        for_each_particle(out, self.parallel, |i| {
            let mut n = 0.0;
            self.for_neighbors(i, kernel.re, |_, _, w| n += w);
            n
        });
    }

    /// Laplacian model of a vector field, eq. (6): `(2d/(n0 λ)) Σ_j (u_j − u_i) w_ij`, at fluid particles
    /// (zero elsewhere). All particle kinds are neighbours; walls carry their own (zero) velocity.
    pub fn laplacian(&self, kernel: &KernelConstants, field: &[SVector<f64, D>], out: &mut [SVector<f64, D>]) {
        let c = kernel.laplacian_coefficient(D);
        for_each_particle(out, self.parallel, |i| {
            let mut sum = SVector::zeros();
            if self.kinds[i].moves() {
                self.for_neighbors(i, kernel.re, |j, _, w| sum += (field[j] - field[i]) * w);
            }
            sum * c
        });
    }

    /// Gradient model, eq. (5): `(d/n0) Σ_j (φ_j − φ̂_i) r_ij/|r_ij|² w_ij`, at fluid particles, over the
    /// neighbours that carry pressure (fluid and wall, not dummy).
    ///
    /// With `correction` (from [`Stencil::gradient_correction`]) the factor `d` becomes the
    /// particle's matrix `C_i` (Khayyer & Gotoh 2011): `(1/n0) C_i Σ_j (φ_j − φ̂_i) r_ij/|r_ij|² w_ij`.
    pub fn gradient(
        &self,
        kernel: &KernelConstants,
        phi: &[f64],
        reference: GradientReference,
        correction: Option<&[SMatrix<f64, D, D>]>,
        out: &mut [SVector<f64, D>],
    ) {
        let c = kernel.gradient_coefficient(D);
        for_each_particle(out, self.parallel, |i| {
            let mut sum = SVector::zeros();
            if !self.kinds[i].moves() {
                return sum;
            }
            match reference {
                GradientReference::Own => {
                    let phi_hat = phi[i];
                    self.for_neighbors(i, kernel.re, |j, rij, w| {
                        if self.kinds[j].has_pressure() {
                            sum += rij * ((phi[j] - phi_hat) * w / rij.norm_squared());
                        }
                    });
                }
                GradientReference::NeighborMinimum => {
                    // one pass over the neighbours: the minimum, and the pairs kept for the sum
                    // (the sum's terms and their order as in a second pass)
                    let mut pairs = PairBuffer::<D>::new();
                    let mut m = phi[i];
                    self.for_neighbors(i, kernel.re, |j, rij, w| {
                        if self.kinds[j].has_pressure() {
                            m = m.min(phi[j]);
                            pairs.push(phi[j], rij, w);
                        }
                    });
                    let phi_hat = m;
                    if let Some(pairs) = pairs.as_slice() {
                        for &(phi_j, rij, w) in pairs {
                            sum += rij * ((phi_j - phi_hat) * w / rij.norm_squared());
                        }
                    } else {
                        // more pairs than the buffer holds: a second pass
                        self.for_neighbors(i, kernel.re, |j, rij, w| {
                            if self.kinds[j].has_pressure() {
                                sum += rij * ((phi[j] - phi_hat) * w / rij.norm_squared());
                            }
                        });
                    }
                }
            }
            match correction {
                Some(m) => m[i] * sum * (c / D as f64),
                None => sum * c,
            }
        });
    }

    /// Gradient correction matrices of Khayyer & Gotoh (2011), after Bonet & Lok (1999):
    /// `C_i = [(1/n0) Σ_j w_ij r_ij ⊗ r_ij / |r_ij|²]⁻¹`, over the neighbours that carry pressure,
    /// so that `(1/n0) Σ_j (φ_j − φ_i) C_i r_ij/|r_ij|² w_ij` is exact for linear φ whatever the
    /// arrangement. On a full lattice `C_i = d I` (eq. 5 unchanged). Where the neighbourhood is
    /// too thin for a well-conditioned inverse (splashes: the moment matrix's determinant below
    /// [`CORRECTION_MIN_DETERMINANT`] of its lattice value d⁻ᵈ) `C_i = d I`, the uncorrected model.
    pub fn gradient_correction(&self, kernel: &KernelConstants, out: &mut [SMatrix<f64, D, D>]) {
        let lattice = SMatrix::<f64, D, D>::identity() * D as f64;
        for_each_particle(out, self.parallel, |i| {
            if !self.kinds[i].moves() {
                return lattice;
            }
            let mut m = SMatrix::<f64, D, D>::zeros();
            self.for_neighbors(i, kernel.re, |j, rij, w| {
                if self.kinds[j].has_pressure() {
                    m += rij * rij.transpose() * (w / rij.norm_squared());
                }
            });
            m /= kernel.n0;
            // det(m) d^D is 1 on a full lattice, ~1/2 on a flat free surface, ~1/4 in a corner
            if determinant(&m) * (D as f64).powi(D as i32) > CORRECTION_MIN_DETERMINANT {
                m.try_inverse().unwrap_or(lattice)
            } else {
                lattice
            }
        });
    }

    /// Divergence model (the vector counterpart of eq. 5): `(d/n0) Σ_j (u_j − u_i)·r_ij/|r_ij|² w_ij`,
    /// at every particle, over all neighbours.
    pub fn divergence(&self, kernel: &KernelConstants, field: &[SVector<f64, D>], out: &mut [f64]) {
        let c = kernel.gradient_coefficient(D);
        for_each_particle(out, self.parallel, |i| {
            let mut sum = 0.0;
            self.for_neighbors(i, kernel.re, |j, rij, w| sum += (field[j] - field[i]).dot(&rij) * w / rij.norm_squared());
            sum * c
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Aabb;
    use nalgebra::{Vector2, Vector3};

    fn lattice2(n: usize, l0: f64) -> Vec<Vector2<f64>> {
        (0..n * n).map(|k| Vector2::new((k % n) as f64 * l0, (k / n) as f64 * l0)).collect()
    }

    struct Fixture<const D: usize> {
        x: Vec<SVector<f64, D>>,
        kinds: Vec<Kind>,
        domain: Domain<D>,
        list: NeighborList,
    }

    impl<const D: usize> Fixture<D> {
        fn new(x: Vec<SVector<f64, D>>, re: f64) -> Self {
            let lo = x.iter().fold(SVector::<f64, D>::repeat(f64::INFINITY), |a, b| a.inf(b));
            let hi = x.iter().fold(SVector::<f64, D>::repeat(f64::NEG_INFINITY), |a, b| a.sup(b));
            let domain = Domain::new(Aabb::new(lo, hi), [false; D]);
            let mut list = NeighborList::default();
            list.build(&x, &domain, re, false);
            let kinds = vec![Kind::Fluid; x.len()];
            Fixture { x, kinds, domain, list }
        }
        fn stencil(&self) -> Stencil<'_, D> {
            Stencil { positions: &self.x, kinds: &self.kinds, domain: &self.domain, neighbors: &self.list, parallel: false }
        }
    }

    /// Interior particles: farther than `re` from the lattice's edge, so their neighbourhood is full.
    fn interior<const D: usize>(x: &[SVector<f64, D>], lo: f64, hi: f64, re: f64) -> Vec<usize> {
        (0..x.len()).filter(|&i| (0..D).all(|k| x[i][k] > lo + re && x[i][k] < hi - re)).collect()
    }

    #[test]
    fn number_density_of_a_full_lattice_is_n0() {
        let l0 = 0.01;
        for ratio in [2.1, 3.1] {
            let f = Fixture::new(lattice2(16, l0), ratio * l0);
            let k = KernelConstants::from_lattice(2, l0, ratio * l0);
            let mut n = vec![0.0; f.x.len()];
            f.stencil().number_density(&k, &mut n);
            for i in interior(&f.x, 0.0, 15.0 * l0, ratio * l0) {
                assert!((n[i] - k.n0).abs() < 1e-12 * k.n0);
            }
        }
    }

    #[test]
    fn gradient_of_a_linear_field_is_exact_on_a_lattice() {
        // On a symmetric lattice Σ r_x r_x/r² w = n0/d, so eq. (5) with φ̂ = φ_i is exact for φ = g·x.
        let l0 = 0.01;
        let f = Fixture::new(lattice2(16, l0), 2.1 * l0);
        let k = KernelConstants::from_lattice(2, l0, 2.1 * l0);
        let g = Vector2::new(3.0, -7.0);
        let phi: Vec<f64> = f.x.iter().map(|x| g.dot(x) + 5.0).collect();
        let mut out = vec![Vector2::zeros(); f.x.len()];
        f.stencil().gradient(&k, &phi, GradientReference::Own, None, &mut out);
        for i in interior(&f.x, 0.0, 15.0 * l0, 2.1 * l0) {
            assert!((out[i] - g).norm() < 1e-10 * g.norm(), "{:?}", out[i]);
        }
        // With φ̂ = min_j φ_j the model adds a repulsive part: (d/n0) Σ (φ_i − φ_min) r_ij/r² w, which
        // cancels on a symmetric lattice, so the result is exact there too.
        f.stencil().gradient(&k, &phi, GradientReference::NeighborMinimum, None, &mut out);
        for i in interior(&f.x, 0.0, 15.0 * l0, 2.1 * l0) {
            assert!((out[i] - g).norm() < 1e-10 * g.norm());
        }
    }

    /// The gradient with the neighbour minimum (eq. 5 with φ̂_i = min(φ_i, min_j φ_j)) is the sum
    /// written out pair by pair, to the bit, on a jittered lattice (the one-pass path) and for a
    /// particle among more neighbours than [`PAIR_CAPACITY`] (a dense cluster: the second pass).
    #[test]
    fn the_minimum_gradient_is_the_sum_of_eq_5_to_the_bit_with_few_and_many_neighbours() {
        let l0 = 0.01;
        let mut state = 99u64;
        let mut jitter = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.4 * l0
        };
        let mut x: Vec<Vector2<f64>> = lattice2(12, l0).into_iter().map(|p| p + Vector2::new(jitter(), jitter())).collect();
        // a cluster of 150 particles within 0.5 l0 of the centre of the lattice
        let centre = Vector2::new(5.5 * l0, 5.5 * l0);
        x.extend((0..150).map(|_| centre + Vector2::new(jitter(), jitter())));
        let f = Fixture::new(x, 2.1 * l0);
        let k = KernelConstants::from_lattice(2, l0, 2.1 * l0);
        let phi: Vec<f64> = f.x.iter().map(|p| 1e3 * (p[0] * p[0] - 2.0 * p[1]) + 7.0).collect();
        let mut out = vec![Vector2::zeros(); f.x.len()];
        let s = f.stencil();
        s.gradient(&k, &phi, GradientReference::NeighborMinimum, None, &mut out);
        let mut crowded = 0;
        for i in 0..f.x.len() {
            let mut pairs = Vec::new();
            s.for_neighbors(i, k.re, |j, rij, w| pairs.push((j, rij, w)));
            crowded += (pairs.len() > PAIR_CAPACITY) as usize;
            let phi_hat = pairs.iter().fold(phi[i], |m, &(j, _, _)| m.min(phi[j]));
            let mut sum = Vector2::zeros();
            for &(j, rij, w) in &pairs {
                sum += rij * ((phi[j] - phi_hat) * w / rij.norm_squared());
            }
            assert_eq!(out[i], sum * k.gradient_coefficient(2), "particle {i}");
        }
        assert!(crowded >= 100, "particles with more than {PAIR_CAPACITY} neighbours: {crowded}");
    }

    #[test]
    fn corrected_gradient_is_exact_for_linear_fields_on_any_arrangement() {
        // a jittered lattice (±0.2 l0) cut off at the top like a free surface: eq. (5) is off by
        // tens of percent there; with the correction matrix every particle whose moment matrix is
        // well conditioned gets the linear field's gradient to rounding
        let l0 = 0.01;
        let mut state = 12345u64;
        let mut jitter = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.4 * l0
        };
        let x: Vec<Vector2<f64>> = lattice2(16, l0).into_iter().map(|p| p + Vector2::new(jitter(), jitter())).collect();
        let f = Fixture::new(x, 2.1 * l0);
        let k = KernelConstants::from_lattice(2, l0, 2.1 * l0);
        let g = Vector2::new(0.5, -9.81);
        let phi: Vec<f64> = f.x.iter().map(|x| g.dot(x) + 2.0).collect();
        let mut c = vec![SMatrix::<f64, 2, 2>::zeros(); f.x.len()];
        f.stencil().gradient_correction(&k, &mut c);
        let (mut plain, mut corrected) = (vec![Vector2::zeros(); f.x.len()], vec![Vector2::zeros(); f.x.len()]);
        f.stencil().gradient(&k, &phi, GradientReference::Own, None, &mut plain);
        f.stencil().gradient(&k, &phi, GradientReference::Own, Some(&c), &mut corrected);
        let top: Vec<usize> = (0..f.x.len()).filter(|&i| i / 16 == 15 && i % 16 > 2 && i % 16 < 13).collect();
        let (mut worst_plain, mut corrected_count) = (0.0f64, 0);
        for i in 0..f.x.len() {
            if c[i] != SMatrix::<f64, 2, 2>::identity() * 2.0 {
                corrected_count += 1;
                assert!((corrected[i] - g).norm() < 1e-9 * g.norm(), "particle {i}: {:?}", corrected[i]);
            }
        }
        for &i in &top {
            worst_plain = worst_plain.max((plain[i] - g).norm() / g.norm());
        }
        // the flat top row is corrected (its moment matrix has about half the lattice determinant)
        assert!(top.iter().all(|&i| c[i] != SMatrix::<f64, 2, 2>::identity() * 2.0));
        // all but the (jittered) corners, whose moment matrices fall near the threshold
        assert!(corrected_count + 4 >= f.x.len(), "well-conditioned particles: {corrected_count} of {}", f.x.len());
        assert!(worst_plain > 0.3, "eq. (5) at the cut-off top row: {worst_plain}");
    }

    #[test]
    fn laplacian_of_a_quadratic_field_is_exact_on_a_lattice() {
        // Σ r_x² w = λ n0 / d on a symmetric lattice, so eq. (6) gives ∇²(x²+y²) = 2d exactly.
        let l0 = 0.01;
        for ratio in [2.1, 3.1] {
            let f = Fixture::new(lattice2(20, l0), ratio * l0);
            let k = KernelConstants::from_lattice(2, l0, ratio * l0);
            let u: Vec<Vector2<f64>> = f.x.iter().map(|x| Vector2::new(x.norm_squared(), 3.0 * x[0] * x[0] - x[1])).collect();
            let mut out = vec![Vector2::zeros(); f.x.len()];
            f.stencil().laplacian(&k, &u, &mut out);
            for i in interior(&f.x, 0.0, 19.0 * l0, ratio * l0) {
                assert!((out[i] - Vector2::new(4.0, 6.0)).norm() < 1e-8, "{:?}", out[i]);
            }
        }
    }

    #[test]
    fn laplacian_and_gradient_in_three_dimensions() {
        let l0 = 0.01;
        let n = 9;
        let x: Vec<Vector3<f64>> =
            (0..n * n * n).map(|k| Vector3::new((k % n) as f64, ((k / n) % n) as f64, (k / (n * n)) as f64) * l0).collect();
        let f = Fixture::new(x, 3.1 * l0);
        let k = KernelConstants::from_lattice(3, l0, 3.1 * l0);
        let u: Vec<Vector3<f64>> = f.x.iter().map(|x| Vector3::new(x[2] * x[2], 0.0, x[0] * x[1])).collect();
        let mut lap = vec![Vector3::zeros(); f.x.len()];
        f.stencil().laplacian(&k, &u, &mut lap);
        let phi: Vec<f64> = f.x.iter().map(|x| x[0] - 2.0 * x[1] + 4.0 * x[2]).collect();
        let mut grad = vec![Vector3::zeros(); f.x.len()];
        f.stencil().gradient(&k, &phi, GradientReference::Own, None, &mut grad);
        let mut div = vec![0.0; f.x.len()];
        let lin: Vec<Vector3<f64>> = f.x.iter().map(|x| Vector3::new(2.0 * x[0], -x[1], 0.5 * x[2])).collect();
        f.stencil().divergence(&k, &lin, &mut div);
        for i in interior(&f.x, 0.0, 8.0 * l0, 3.1 * l0) {
            assert!((lap[i] - Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-8);
            assert!((grad[i] - Vector3::new(1.0, -2.0, 4.0)).norm() < 1e-10);
            assert!((div[i] - 1.5).abs() < 1e-10);
        }
    }
}
