//! Eq. (12)'s pressure model: the Laplacian model's pressure equation and the gradient model (5)
//! for its force ([`LaplacianModel`]), and the assembly of eq. (12) as a sparse symmetric positive
//! definite system ([`assemble_into`]).
//!
//! With the Laplacian model (6), `−∇²p_i = c Σ_j w_ij (p_i − p_j)`, `c = 2d/(n0 λ)`, so the rows of
//! `A p = b` read
//!
//! `A_ii = c Σ_j w_ij + ρα/Δt²`,  `A_ij = −c w_ij`,  `b_i = −(right-hand side of eq. 12)`,
//!
//! over the particles that carry pressure (fluid and innermost wall layer). Neighbours with a given
//! pressure (free surface, p = 0) stay in the diagonal and drop out of the off-diagonal part
//! (Dirichlet condition). `α` is the optional compressibility; it also keeps a closed domain
//! (no Dirichlet particle) nonsingular.

use super::scheme::{PressureScheme, System};
use super::source::{SourceCoefficients, fill_source, number_density_deviation};
use super::{NO_ROW, PorousPressure, PressureEquation, RowChunk, matrix::SymmetricCsr, number_unknowns};
use crate::kernel::KernelConstants;
use crate::operators::{GradientReference, Stencil, append_on_threads, append_row_ends};
use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

/// Fewest unknowns from which [`assemble_into`] builds the rows on the threads (when the stencil
/// is parallel).
pub const PARALLEL_ASSEMBLY_ROWS: usize = 8192;

/// Assembles `A p = b` at the current positions.
///
/// * `given[i]`: particle `i` has a given pressure (free surface or inflow) and no unknown;
/// * `given_pressure`: the given pressures where some are not zero (inflow particles): a
///   neighbour `j` of given pressure `p_j` adds `c w_ij p_j` to row `i`'s right-hand side (the
///   diagonal already holds `c w_ij`, from `c Σ_j w_ij (p_i − p_j)` of eq. 6); `None` when every
///   given pressure is 0 (free surface only);
/// * `source[i]`: `b_i` of particle `i` (only read for unknowns);
/// * `diagonal_shift`: `ρα/Δt²` of the compressibility term (0 for the paper's incompressible form).
///
/// The unknowns are numbered in the order of the neighbour list's cells (see
/// [`crate::neighbors::NeighborList::cell_order`]): neighbours in space are near in the numbering,
/// which is the ordering incomplete Cholesky works well with, and the neighbour search then lists
/// each particle's neighbours in ascending row order, so the rows come out sorted.
pub fn assemble<const D: usize>(
    stencil: &Stencil<'_, D>,
    kernel: &KernelConstants,
    given: &[bool],
    given_pressure: Option<&[f64]>,
    source: &[f64],
    diagonal_shift: f64,
) -> PressureEquation {
    let mut equation = PressureEquation::default();
    assemble_into(&mut equation, stencil, kernel, given, given_pressure, source, diagonal_shift, None);
    equation
}

/// [`assemble`] into the storage of an earlier equation (a step's system is ~2 MB at 7k
/// unknowns: reusing it saves the allocation and its page faults; same result), for
/// `−∇·(s ∇p) = b` with a coefficient `s_i` per particle: each pair's entry
/// `c w_ij` becomes `c w_ij s_ij` with the harmonic mean `s_ij = 2 s_i s_j / (s_i + s_j)`, which
/// keeps `A` symmetric and is the flux-continuous choice where `s` jumps (as for the inverse
/// density of multiphase MPS). With `s = h/Δt` (`h = nΔt/C_r` of the correction step, eq. 11) this
/// is the pressure equation of a porous zone in divergence form, `∇·((h/ρ) ∇p) = ∇·u*`; eq. (12)
/// instead divides the source by the local `s_i`, the same where `s` is uniform. `None`: `s = 1`.
#[allow(clippy::too_many_arguments)]
pub fn assemble_into<const D: usize>(
    equation: &mut PressureEquation,
    stencil: &Stencil<'_, D>,
    kernel: &KernelConstants,
    given: &[bool],
    given_pressure: Option<&[f64]>,
    source: &[f64],
    diagonal_shift: f64,
    coefficient: Option<&[f64]>,
) {
    let n = stencil.positions.len();
    let (mut row_ptr, mut col_idx, mut values) = std::mem::take(&mut equation.matrix).into_parts();
    let (mut row_of, mut particle_of, mut rhs) =
        (std::mem::take(&mut equation.row_of), std::mem::take(&mut equation.particle_of), std::mem::take(&mut equation.rhs));
    number_unknowns(stencil, given, &mut row_of, &mut particle_of);
    let c = kernel.laplacian_coefficient(D);
    let (row_of, particle_of) = (row_of, particle_of);
    // appends row r: the off-diagonal entries of the neighbours with an unknown, the diagonal
    // (neighbours with a given pressure only add to it) and a sort if the neighbours came unsorted
    let row = |r: usize, idx: &mut Vec<u32>, val: &mut Vec<f64>, rhs: &mut Vec<f64>| {
        let start = idx.len();
        let r32 = r as u32;
        let mut diagonal = diagonal_shift;
        let mut at = usize::MAX;
        let i = particle_of[r] as usize;
        let mut b = source[i];
        stencil.for_neighbors(i, kernel.re, |j, _, w| {
            if stencil.kinds[j].has_pressure() {
                let cw = match coefficient {
                    None => c * w,
                    Some(s) => c * w * (2.0 * s[i] * s[j] / (s[i] + s[j])),
                };
                diagonal += cw;
                let rj = row_of[j];
                if rj != NO_ROW {
                    if rj > r32 && at == usize::MAX {
                        at = idx.len();
                        idx.push(r32);
                        val.push(0.0);
                    }
                    idx.push(rj);
                    val.push(-cw);
                } else if let Some(p) = given_pressure {
                    if given[j] && p[j] != 0.0 {
                        b += cw * p[j];
                    }
                }
            }
        });
        rhs.push(b);
        if at == usize::MAX {
            at = idx.len();
            idx.push(r32);
            val.push(0.0);
        }
        val[at] = diagonal;
        if !idx[start..].is_sorted() {
            sort_row(&mut idx[start..], &mut val[start..]);
        }
    };
    let m = particle_of.len();
    row_ptr.clear();
    row_ptr.reserve(m + 1);
    row_ptr.push(0usize);
    col_idx.clear();
    values.clear();
    rhs.clear();
    let mut chunks = std::mem::take(&mut equation.chunks);
    if stencil.parallel && m >= PARALLEL_ASSEMBLY_ROWS {
        // chunks of rows on the threads, each into its own buffers, then copied into place: the
        // same rows, so the same matrix as the sequential loop
        let per = m.div_ceil(rayon::current_num_threads() * 4).max(PARALLEL_ASSEMBLY_ROWS / 8);
        let count = m.div_ceil(per);
        chunks.resize_with(count, RowChunk::default);
        chunks.par_iter_mut().enumerate().for_each(|(k, chunk)| {
            let RowChunk { columns, values, rhs, ends } = chunk;
            columns.clear();
            values.clear();
            rhs.clear();
            ends.clear();
            for r in k * per..((k + 1) * per).min(m) {
                row(r, columns, values, rhs);
                ends.push(columns.len());
            }
        });
        append_row_ends(&mut row_ptr, chunks.iter().map(|c| &c.ends[..]));
        append_on_threads(&mut col_idx, &chunks.iter().map(|c| &c.columns[..]).collect::<Vec<_>>());
        append_on_threads(&mut values, &chunks.iter().map(|c| &c.values[..]).collect::<Vec<_>>());
        append_on_threads(&mut rhs, &chunks.iter().map(|c| &c.rhs[..]).collect::<Vec<_>>());
    } else {
        // the rows hold about as many entries as the list has neighbours per particle (its radius
        // is a little larger than re, the diagonal comes on top)
        let capacity = stencil.neighbors.indices.len() / n.max(1) * m + m;
        col_idx.reserve(capacity);
        values.reserve(capacity);
        rhs.reserve(m);
        for r in 0..m {
            row(r, &mut col_idx, &mut values, &mut rhs);
            row_ptr.push(col_idx.len());
        }
    }
    let matrix = SymmetricCsr::from_sorted_rows(m, row_ptr, col_idx, values);
    *equation = PressureEquation { row_of, particle_of, matrix, rhs, chunks };
}

/// Sorts a short row by column index (insertion sort: rows are short and nearly sorted).
fn sort_row(idx: &mut [u32], val: &mut [f64]) {
    for k in 1..idx.len() {
        let (key, v) = (idx[k], val[k]);
        let mut p = k;
        while p > 0 && idx[p - 1] > key {
            idx[p] = idx[p - 1];
            val[p] = val[p - 1];
            p -= 1;
        }
        idx[p] = key;
        val[p] = v;
    }
}

/// Eq. (12)'s pressure model (the paper's): the Laplacian model's pressure equation, with the
/// source `(n* − n0)/n0` of eq. (12), and the gradient model (5) for the pressure force, with the
/// gradient correction of Khayyer & Gotoh (2011) when asked.
#[derive(Debug, Clone)]
pub struct LaplacianModel<const D: usize> {
    porous_pressure: PorousPressure,
    gradient: GradientReference,
    gradient_correction: bool,
    /// The gradient correction matrices (empty without the correction).
    correction: Vec<SMatrix<f64, D, D>>,
}

impl<const D: usize> LaplacianModel<D> {
    pub fn new(porous_pressure: PorousPressure, gradient: GradientReference, gradient_correction: bool) -> Self {
        LaplacianModel { porous_pressure, gradient, gradient_correction, correction: Vec::new() }
    }
}

impl<const D: usize> PressureScheme<D> for LaplacianModel<D> {
    fn name(&self) -> &'static str {
        "laplacian"
    }

    fn porous_pressure(&self) -> PorousPressure {
        self.porous_pressure
    }

    /// Nothing to build; the mixed source's rate is `∇·u*` of the divergence model.
    fn prepare(
        &mut self,
        stencil: &Stencil<'_, D>,
        kernel: &KernelConstants,
        _number_density: &[f64],
        velocity: &[SVector<f64, D>],
        rate: Option<&mut [f64]>,
    ) {
        if let Some(divergence) = rate {
            stencil.divergence(kernel, velocity, divergence);
        }
    }

    /// Eq. (12): deviation `(n*_i − n0)/n0`, rate `−∇·u*_i`.
    fn source(
        &self,
        coefficients: &SourceCoefficients,
        number_density: &[f64],
        n0: f64,
        rate: &[f64],
        correction_step: Option<&[f64]>,
        out: &mut [f64],
    ) {
        fill_source(coefficients, correction_step, |i| number_density_deviation(number_density, n0, rate, i), out);
    }

    /// The Laplacian model's equation ([`assemble_into`]).
    fn assemble(&mut self, equation: &mut PressureEquation, s: &System<'_, D>) {
        assemble_into(equation, &s.stencil, s.kernel, s.given, s.given_pressure, s.source, s.diagonal_shift, s.coefficient);
    }

    /// The gradient model, eq. (5) (corrected when asked).
    fn pressure_gradient(&mut self, stencil: &Stencil<'_, D>, kernel: &KernelConstants, pressure: &[f64], out: &mut [SVector<f64, D>]) {
        let correction = if self.gradient_correction {
            self.correction.resize(stencil.positions.len(), SMatrix::zeros());
            stencil.gradient_correction(kernel, &mut self.correction);
            Some(&self.correction[..])
        } else {
            None
        };
        stencil.gradient(kernel, pressure, self.gradient, correction, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbors::NeighborList;
    use crate::scene::examples::dam_break_2d;

    /// A 2-D dam break of spacing `l0`, the Laplacian's kernel (3.1 l0) and its neighbour list
    /// (3.3 l0).
    fn dam_break_with_list(l0: f64) -> (crate::scene::Scene<2>, KernelConstants, NeighborList) {
        let scene = dam_break_2d(l0, 4);
        let kernel = KernelConstants::from_lattice(2, l0, 3.1 * l0);
        let mut list = NeighborList::default();
        list.build(&scene.particles.position, &scene.domain, 3.3 * l0, false);
        (scene, kernel, list)
    }

    /// Rows built on the threads (in chunks, then copied into place) give the sequential loop's
    /// matrix and right-hand side bit for bit, on pools of 1, 2 and 3 threads, and into the
    /// storage of an earlier equation.
    #[test]
    fn parallel_assembly_is_the_sequential_one() {
        let (scene, kernel, list) = dam_break_with_list(0.002);
        let p = &scene.particles;
        let given: Vec<bool> = (0..p.len()).map(|i| i % 7 == 0).collect();
        let pressure: Vec<f64> = (0..p.len()).map(|i| (i % 3) as f64).collect();
        let source: Vec<f64> = (0..p.len()).map(|i| (i as f64).sin()).collect();
        let s: Vec<f64> = (0..p.len()).map(|i| 1.0 + (i % 5) as f64).collect();
        let assemble_on = |parallel: bool, equation: &mut PressureEquation| {
            let stencil = Stencil { positions: &p.position, kinds: &p.kind, domain: &scene.domain, neighbors: &list, parallel };
            assemble_into(equation, &stencil, &kernel, &given, Some(&pressure), &source, 2.0, Some(&s));
        };
        let mut sequential = PressureEquation::default();
        assemble_on(false, &mut sequential);
        assert!(sequential.unknowns() >= PARALLEL_ASSEMBLY_ROWS, "{} unknowns", sequential.unknowns());
        let parts = |e: &PressureEquation| (e.matrix.clone().into_parts(), e.rhs.clone(), e.particle_of.clone());
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut equation = PressureEquation::default();
            for _ in 0..2 {
                pool.install(|| assemble_on(true, &mut equation));
                assert!(parts(&equation) == parts(&sequential), "{threads} threads");
            }
        }
    }

    /// The matrix of a small dam break against its definition, computed pair by pair.
    #[test]
    fn assembly_matches_the_definition() {
        let (scene, kernel, list) = dam_break_with_list(0.02);
        let p = &scene.particles;
        let stencil = Stencil { positions: &p.position, kinds: &p.kind, domain: &scene.domain, neighbors: &list, parallel: false };
        // every fifth particle has a given pressure
        let given: Vec<bool> = (0..p.len()).map(|i| i % 5 == 0).collect();
        let source: Vec<f64> = (0..p.len()).map(|i| i as f64).collect();
        let shift = 3.0;
        let eq = assemble(&stencil, &kernel, &given, None, &source, shift);
        let c = kernel.laplacian_coefficient(2);
        let m = eq.unknowns();
        let mut dense = vec![vec![0.0; m]; m];
        for (r, &i) in eq.particle_of.iter().enumerate() {
            let i = i as usize;
            assert_eq!(eq.row_of[i] as usize, r);
            assert_eq!(eq.rhs[r], source[i]);
            dense[r][r] = shift;
            for j in 0..p.len() {
                let d = scene.domain.displacement(&p.position[i], &p.position[j]).norm();
                let w = crate::kernel::weight(d, kernel.re);
                if j != i && p.kind[j].has_pressure() && w > 0.0 {
                    dense[r][r] += c * w;
                    if eq.row_of[j] != NO_ROW {
                        dense[r][eq.row_of[j] as usize] = -c * w;
                    }
                }
            }
        }
        let a = eq.matrix.to_faer();
        for r in 0..m {
            for k in 0..m {
                let v = a.as_ref().get(r, k).copied().unwrap_or(0.0);
                assert!((v - dense[r][k]).abs() <= 1e-12 * dense[r][r].abs(), "({r}, {k}): {v} vs {}", dense[r][k]);
            }
        }
        for i in 0..p.len() {
            assert_eq!(eq.row_of[i] == NO_ROW, !p.kind[i].has_pressure() || given[i]);
        }
    }

    /// Two layers in series, `s = 1` then `s = 1/4` along x, pressure 1 and 0 given at the ends,
    /// no source: the flux `s ∂p/∂x` is continuous, so the exact pressure where the layers meet is
    /// `(s1/a)/(s1/a + s2/(L − a)) = 0.8` for a = L/2 (a uniform coefficient gives 0.5).
    #[test]
    fn harmonic_coefficient_keeps_the_flux_continuous_across_a_jump() {
        use crate::domain::{Aabb, Domain};
        use crate::particles::Kind;
        use crate::pressure::solver::{SolverOptions, solve};
        use nalgebra::Vector2;
        let l0 = 0.01;
        let (nx, ny) = (41usize, 8usize); // x = 0 … 40 l0; the layers meet at x = 20 l0
        let x: Vec<Vector2<f64>> = (0..nx * ny).map(|k| Vector2::new((k % nx) as f64 * l0, (k / nx) as f64 * l0)).collect();
        let kinds = vec![Kind::Fluid; x.len()];
        let domain = Domain::new(Aabb::new(Vector2::zeros(), Vector2::new(40.0 * l0, ny as f64 * l0)), [false, true]);
        let kernel = KernelConstants::from_lattice(2, l0, 3.1 * l0);
        let mut list = NeighborList::default();
        list.build(&x, &domain, kernel.re, false);
        let stencil = Stencil { positions: &x, kinds: &kinds, domain: &domain, neighbors: &list, parallel: false };
        // three columns at each end carry the given pressure (the stencil reaches 3 l0)
        let column = |k: usize| k % nx;
        let given: Vec<bool> = (0..x.len()).map(|k| column(k) < 3 || column(k) > nx - 4).collect();
        let p_given: Vec<f64> = (0..x.len()).map(|k| if column(k) < 3 { 1.0 } else { 0.0 }).collect();
        let s: Vec<f64> = (0..x.len()).map(|k| if column(k) <= 20 { 1.0 } else { 0.25 }).collect();
        let source = vec![0.0; x.len()];
        let interface = |coefficient: Option<&[f64]>| {
            let mut eq = PressureEquation::default();
            assemble_into(&mut eq, &stencil, &kernel, &given, Some(&p_given), &source, 0.0, coefficient);
            let mut p = vec![0.0; eq.unknowns()];
            solve(&eq.matrix, &eq.rhs, &mut p, &SolverOptions { rel_tolerance: 1e-12, ..SolverOptions::default() }, false).unwrap();
            // the pressure at the meeting plane (x = 20 l0), averaged over the strip
            let at: Vec<f64> = eq.particle_of.iter().zip(&p).filter(|&(&i, _)| column(i as usize) == 20).map(|(_, &v)| v).collect();
            at.iter().sum::<f64>() / at.len() as f64
        };
        // the given columns end at x = 2 l0 and x = 38 l0: exact values for that span
        let (a, l) = (18.0, 36.0);
        let exact = (1.0 / a) / (1.0 / a + 0.25 / (l - a));
        let harmonic = interface(Some(&s));
        let uniform = interface(None);
        assert!((uniform - 0.5).abs() < 1e-6, "uniform coefficient: {uniform}");
        // pairs within 3 l0 of the jump straddle it with the harmonic mean, a smeared interface: 1 %
        // of the pressure drop (measured 0.5 %; the uniform coefficient is off by 30 %)
        assert!((harmonic - exact).abs() < 0.01, "harmonic: {harmonic} vs exact {exact}");
    }

    #[test]
    fn the_parallel_flag_gives_the_same_matrix() {
        let l0 = 0.0025;
        let scene = dam_break_2d(l0, 4);
        let p = &scene.particles;
        let kernel = KernelConstants::from_lattice(2, l0, 3.1 * l0);
        let mut list = NeighborList::default();
        list.build(&p.position, &scene.domain, 3.3 * l0, false);
        let given = vec![false; p.len()];
        let source = vec![1.0; p.len()];
        let build = |parallel| {
            let stencil = Stencil { positions: &p.position, kinds: &p.kind, domain: &scene.domain, neighbors: &list, parallel };
            assemble(&stencil, &kernel, &given, None, &source, 0.0)
        };
        let (a, b) = (build(false), build(true));
        assert_eq!(a.matrix, b.matrix);
        assert_eq!(a.particle_of, b.particle_of);
    }
}
