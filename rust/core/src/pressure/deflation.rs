//! Deflation of the pressure CG by a coarse space of aggregates: a two-level solver.
//!
//! An incomplete Cholesky factor removes the rough part of the error; the smooth part left over
//! converges at a rate set by the system's size (MIC(0)'s CG iterations grow as about N^0.3 in
//! 2-D). Deflation solves for the smooth part exactly on a coarse space:
//!
//! * the unknowns are grouped into aggregates, each a particle with its neighbours in the matrix
//!   graph (phase 1 of Vaněk, Mandel & Brezina 1996), the rest joining the aggregate they are most
//!   strongly coupled to (phase 2);
//! * `Z` holds the aggregates' indicator vectors (piecewise-constant deflation, Nicolaides 1987),
//!   `E = Zᵀ A Z` is the coarse matrix, factored with faer's sparse Cholesky;
//! * CG preconditioned by IC(0) runs on the deflated system `P A x̂ = P b`, `P = I − A Z E⁻¹ Zᵀ`, and the
//!   solution is `x = x̂ + Z E⁻¹ Zᵀ (b − A x̂)` ("DEF1" of Tang, Nabben, Vuik & Erlangga 2009,
//!   J. Sci. Comput. 39, 340).
//!
//! The residual of that solution, `b − A x = P (b − A x̂)`, is the residual CG updates, so the
//! stopping rule `‖b − A x‖ ≤ tol ‖b‖` means what it means without deflation.

use super::matrix::SymmetricCsr;
use crate::error::SolverError;
use crate::operators::{append_on_threads, append_row_ends};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization};
use faer::sparse::SparseColMatRef;
use faer::sparse::SymbolicSparseColMatRef;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::{Conj, MatMut, Par, Side};
use rayon::prelude::*;

const UNASSIGNED: u32 = u32::MAX;
/// Width of the fixed-width rows of `A Z` (see `Deflation::ell_idx`).
const ELL: usize = 4;

/// faer's work memory for the coarse factorisation and solves (a clone starts without one).
#[derive(Default)]
struct Buffer(Option<MemBuffer>);
impl Clone for Buffer {
    fn clone(&self) -> Self {
        Buffer(None)
    }
}
impl std::fmt::Debug for Buffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Buffer")
    }
}

/// The coarse space of one pressure matrix and its factored coarse matrix. Keeps its storage from
/// one matrix to the next ([`Deflation::rebuild`]).
#[derive(Debug, Clone, Default)]
pub struct Deflation {
    /// Aggregate of each unknown.
    aggregate: Vec<u32>,
    coarse_n: usize,
    /// Rows of `A Z`: row `i` holds `(k, Σ_{j ∈ k} a_ij)` for the aggregates `k` its couplings reach.
    az_ptr: Vec<usize>,
    az_idx: Vec<u32>,
    az_val: Vec<f64>,
    /// `A Z` again for its product: the first [`ELL`] entries of each row in fixed-width rows
    /// (padded with zeros), the rest as (row, aggregate, value). Rows hold 1–6 entries in 2-D,
    /// and a fixed-length inner loop does not pay a mispredicted loop exit per row.
    ell_idx: Vec<[u32; ELL]>,
    ell_val: Vec<[f64; ELL]>,
    overflow: Vec<(u32, u32, f64)>,
    /// The lower triangle of `E` by columns (faer's input).
    e_ptr: Vec<usize>,
    e_idx: Vec<usize>,
    e_val: Vec<f64>,
    symbolic: Option<std::sync::Arc<SymbolicCholesky<usize>>>,
    factor: Vec<f64>,
    /// A coarse vector: `Zᵀ v`, then `E⁻¹ Zᵀ v`.
    coarse: Vec<f64>,
    stack: Buffer,
    /// Work arrays of the aggregation and of `build_coarse_matrix`.
    scratch: Vec<u32>,
    slot: Vec<u32>,
    owner: Vec<u32>,
    member_ptr: Vec<usize>,
    touched: Vec<usize>,
    /// The chunks of `A Z`'s rows built on the threads ([`Deflation::rebuild_on`]).
    az_chunks: Vec<AzChunk>,
}

impl Deflation {
    /// Number of aggregates (the coarse system's size).
    pub fn coarse_size(&self) -> usize {
        self.coarse_n
    }

    /// Aggregates the unknowns of `a`, builds `A Z` and `E = Zᵀ A Z` and factors `E`.
    pub fn rebuild(&mut self, a: &SymmetricCsr) -> Result<(), SolverError> {
        self.rebuild_on(a, false)
    }

    /// [`Deflation::rebuild`], with the rows of `A Z` built on the threads of the caller's pool
    /// when `parallel` and `a` has at least [`PARALLEL_AZ_ROWS`] rows: the same coarse space, bit
    /// for bit (each row of `A Z` depends only on `a` and the aggregates).
    pub fn rebuild_on(&mut self, a: &SymmetricCsr, parallel: bool) -> Result<(), SolverError> {
        self.aggregate_unknowns(a);
        self.build_coarse_matrix(a, parallel && a.nrows() >= PARALLEL_AZ_ROWS);
        self.factor_coarse_matrix()
    }

    /// Phase 1: a particle none of whose neighbours is taken founds an aggregate with all of them.
    /// Phase 2: every particle left over (each has a neighbour taken in phase 1, or it would have
    /// founded one) joins the phase-1 aggregate it is most strongly coupled to (most negative
    /// `a_ij`; the first such in the row on ties).
    fn aggregate_unknowns(&mut self, a: &SymmetricCsr) {
        let n = a.nrows();
        let agg = &mut self.aggregate;
        agg.clear();
        agg.resize(n, UNASSIGNED);
        let mut m = 0u32;
        for i in 0..n {
            let (cols, _) = a.row(i);
            if agg[i] == UNASSIGNED && cols.iter().all(|&j| agg[j as usize] == UNASSIGNED) {
                for &j in cols {
                    agg[j as usize] = m;
                }
                m += 1;
            }
        }
        let join = &mut self.scratch;
        join.clear();
        join.extend((0..n).map(|i| {
            if agg[i] != UNASSIGNED {
                return agg[i];
            }
            let (cols, vals) = a.row(i);
            let mut best = (UNASSIGNED, 0.0);
            for (&j, &v) in cols.iter().zip(vals) {
                let k = agg[j as usize];
                if k != UNASSIGNED && (best.0 == UNASSIGNED || v < best.1) {
                    best = (k, v);
                }
            }
            best.0
        }));
        for (slot, &k) in agg.iter_mut().zip(join.iter()) {
            // a row without couplings (a lone particle among given pressures) founded its own
            // aggregate in phase 1, so every row has one here
            debug_assert_ne!(k, UNASSIGNED);
            *slot = k;
        }
        self.coarse_n = m as usize;
    }

    /// `A Z` by rows (on the threads when `parallel`), then the lower triangle of `E = Zᵀ (A Z)`
    /// by columns.
    fn build_coarse_matrix(&mut self, a: &SymmetricCsr, parallel: bool) {
        let (n, m) = (a.nrows(), self.coarse_n);
        // `slot[k]`: where aggregate k sits in the row being built (`owner[k]` = that row)
        let mut slot = std::mem::take(&mut self.slot);
        let mut owner = std::mem::take(&mut self.owner);
        slot.clear();
        slot.resize(m, 0);
        owner.clear();
        owner.resize(m, UNASSIGNED);
        let (mut az_ptr, mut az_idx, mut az_val) =
            (std::mem::take(&mut self.az_ptr), std::mem::take(&mut self.az_idx), std::mem::take(&mut self.az_val));
        az_ptr.clear();
        az_idx.clear();
        az_val.clear();
        az_ptr.push(0);
        let aggregate = &self.aggregate;
        if parallel {
            let mut chunks = std::mem::take(&mut self.az_chunks);
            let per = n.div_ceil(rayon::current_num_threads() * 4).max(PARALLEL_AZ_ROWS / 8);
            chunks.resize_with(n.div_ceil(per), AzChunk::default);
            chunks.par_iter_mut().enumerate().for_each(|(c, chunk)| {
                let AzChunk { slot, owner, idx, val, ends } = chunk;
                slot.clear();
                slot.resize(m, 0);
                owner.clear();
                owner.resize(m, UNASSIGNED);
                idx.clear();
                val.clear();
                ends.clear();
                for i in c * per..((c + 1) * per).min(n) {
                    append_az_row(a, aggregate, i, slot, owner, idx, val);
                    ends.push(idx.len());
                }
            });
            append_row_ends(&mut az_ptr, chunks.iter().map(|c| &c.ends[..]));
            append_on_threads(&mut az_idx, &chunks.iter().map(|c| &c.idx[..]).collect::<Vec<_>>());
            append_on_threads(&mut az_val, &chunks.iter().map(|c| &c.val[..]).collect::<Vec<_>>());
            self.az_chunks = chunks;
        } else {
            az_idx.reserve(a.nnz());
            az_val.reserve(a.nnz());
            for i in 0..n {
                append_az_row(a, aggregate, i, &mut slot, &mut owner, &mut az_idx, &mut az_val);
                az_ptr.push(az_idx.len());
            }
        }
        (self.az_ptr, self.az_idx, self.az_val) = (az_ptr, az_idx, az_val);
        // members of each aggregate (counting sort)
        let member_ptr = &mut self.member_ptr;
        member_ptr.clear();
        member_ptr.resize(m + 1, 0);
        for &k in &self.aggregate {
            member_ptr[k as usize + 1] += 1;
        }
        for k in 0..m {
            member_ptr[k + 1] += member_ptr[k];
        }
        let members = &mut self.scratch;
        members.clear();
        members.resize(n, 0);
        for k in 0..m {
            slot[k] = member_ptr[k] as u32;
        }
        for (i, &k) in self.aggregate.iter().enumerate() {
            members[slot[k as usize] as usize] = i as u32;
            slot[k as usize] += 1;
        }
        // column k of E's lower triangle: Σ over the members i of k of A Z's row i, entries l ≥ k
        let accumulated = &mut self.coarse;
        accumulated.clear();
        accumulated.resize(m, 0.0);
        owner.fill(UNASSIGNED);
        let mut touched = std::mem::take(&mut self.touched);
        self.e_ptr.clear();
        self.e_idx.clear();
        self.e_val.clear();
        self.e_ptr.push(0);
        for k in 0..m {
            touched.clear();
            for &i in &members[member_ptr[k]..member_ptr[k + 1]] {
                let i = i as usize;
                for q in self.az_ptr[i]..self.az_ptr[i + 1] {
                    let l = self.az_idx[q] as usize;
                    if l < k {
                        continue;
                    }
                    if owner[l] != k as u32 {
                        owner[l] = k as u32;
                        accumulated[l] = 0.0;
                        touched.push(l);
                    }
                    accumulated[l] += self.az_val[q];
                }
            }
            touched.sort_unstable();
            self.e_idx.extend_from_slice(&touched);
            self.e_val.extend(touched.iter().map(|&l| accumulated[l]));
            self.e_ptr.push(self.e_idx.len());
        }
        self.ell_idx.clear();
        self.ell_val.clear();
        self.overflow.clear();
        for i in 0..n {
            let (start, end) = (self.az_ptr[i], self.az_ptr[i + 1]);
            let (mut idx, mut val) = ([0u32; ELL], [0.0f64; ELL]);
            for (q, (&k, &v)) in self.az_idx[start..end].iter().zip(&self.az_val[start..end]).enumerate() {
                if q < ELL {
                    (idx[q], val[q]) = (k, v);
                } else {
                    self.overflow.push((i as u32, k, v));
                }
            }
            self.ell_idx.push(idx);
            self.ell_val.push(val);
        }
        self.slot = slot;
        self.owner = owner;
        self.touched = touched;
    }

    fn factor_coarse_matrix(&mut self) -> Result<(), SolverError> {
        let m = self.coarse_n;
        let pattern = SymbolicSparseColMatRef::new_checked(m, m, &self.e_ptr, None, &self.e_idx);
        let symbolic = factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, CholeskySymbolicParams::default())
            .map_err(|_| SolverError::CoarseAnalysisFailed { aggregates: m })?;
        self.factor.clear();
        self.factor.resize(symbolic.len_val(), 0.0);
        let scratch = symbolic
            .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
            .or(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq));
        let stack = self.stack.0.get_or_insert_with(|| MemBuffer::new(scratch));
        if stack.len() < scratch.unaligned_bytes_required() + scratch.align_bytes() {
            *stack = MemBuffer::new(scratch);
        }
        let e = SparseColMatRef::new(pattern, &self.e_val);
        symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.factor,
                e,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(stack),
                Default::default(),
            )
            .map_err(|LltError::NonPositivePivot { index }| {
                // faer counts the simplicial factorisation's pivots from 1, the supernodal one's
                // from 0, in the fill-reducing order: back to the aggregate
                let index = match symbolic.raw() {
                    SymbolicCholeskyRaw::Simplicial(_) => index.saturating_sub(1),
                    SymbolicCholeskyRaw::Supernodal(_) => index,
                };
                let aggregate = symbolic.perm().map_or(index, |perm| perm.arrays().0[index]);
                let row = self.aggregate.iter().position(|&k| k as usize == aggregate);
                SolverError::CoarseNotPositiveDefinite { aggregates: m, aggregate, row }
            })?;
        self.symbolic = Some(std::sync::Arc::new(symbolic));
        self.coarse.clear();
        self.coarse.resize(m, 0.0);
        Ok(())
    }

    /// `coarse = E⁻¹ Zᵀ v`.
    fn coarse_solve(&mut self, v: &[f64]) {
        self.coarse.fill(0.0);
        for (&k, &vi) in self.aggregate.iter().zip(v) {
            self.coarse[k as usize] += vi;
        }
        let symbolic = self.symbolic.as_ref().expect("rebuild first");
        let stack = self.stack.0.as_mut().expect("rebuild first");
        let m = self.coarse_n;
        LltRef::new(symbolic, &self.factor).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut self.coarse, m, 1),
            Par::Seq,
            MemStack::new(stack),
        );
    }

    /// `v ← P v = v − A Z E⁻¹ Zᵀ v`; returns `pᵀ (P v)` (the CG's `pᵀ P A p` when `v = A p`).
    pub fn project_dot(&mut self, v: &mut [f64], p: &[f64]) -> f64 {
        self.coarse_solve(v);
        let y = &self.coarse;
        for &(i, k, a) in &self.overflow {
            v[i as usize] -= a * y[k as usize];
        }
        let mut dot = 0.0;
        for (((vi, pi), idx), val) in v.iter_mut().zip(p).zip(&self.ell_idx).zip(&self.ell_val) {
            let mut s = 0.0;
            for q in 0..ELL {
                // SAFETY: every stored aggregate index is < coarse_n = y.len() (padding is 0)
                s += val[q] * unsafe { *y.get_unchecked(idx[q] as usize) };
            }
            *vi -= s;
            dot += pi * *vi;
        }
        dot
    }

    /// `x ← x + Z E⁻¹ Zᵀ r`: with `r = b − A x̂` this turns the deflated solution `x̂` into the
    /// solution of `A x = b`.
    pub fn correct(&mut self, x: &mut [f64], r: &[f64]) {
        self.coarse_solve(r);
        for (xi, &k) in x.iter_mut().zip(&self.aggregate) {
            *xi += self.coarse[k as usize];
        }
    }

    /// Aggregate of each unknown.
    pub fn aggregates(&self) -> &[u32] {
        &self.aggregate
    }
}

/// Fewest unknowns from which [`Deflation::rebuild_on`] builds `A Z`'s rows on the threads.
pub const PARALLEL_AZ_ROWS: usize = 8192;

/// One chunk of `A Z`'s rows built on a thread: its own aggregate slots, and its rows' entries.
#[derive(Debug, Clone, Default)]
struct AzChunk {
    slot: Vec<u32>,
    owner: Vec<u32>,
    idx: Vec<u32>,
    val: Vec<f64>,
    ends: Vec<usize>,
}

/// Appends row `i` of `A Z` to `idx`/`val`: `(k, Σ_{j ∈ k} a_ij)` for the aggregates `k` its
/// couplings reach, in the order they are first reached. `slot`/`owner` (one entry per
/// aggregate, `owner` never `i` on entry) say where each aggregate sits in the row.
///
/// Branch-free: each entry adds to its aggregate's slot, a new slot (at the row's end, zeroed
/// beforehand) when the aggregate is not in the row yet. The aggregates of a row change every few
/// entries, in no pattern a branch predictor learns.
#[inline]
fn append_az_row(
    a: &SymmetricCsr,
    aggregate: &[u32],
    i: usize,
    slot: &mut [u32],
    owner: &mut [u32],
    idx: &mut Vec<u32>,
    val: &mut Vec<f64>,
) {
    let (cols, vals) = a.row(i);
    idx.reserve(cols.len());
    val.reserve(cols.len());
    let mut len = idx.len();
    let (idx_buf, val_buf) = (idx.spare_capacity_mut(), val.spare_capacity_mut());
    let base = len;
    for (&j, &v) in cols.iter().zip(vals) {
        let k = aggregate[j as usize] as usize;
        let fresh = owner[k] != i as u32;
        let pos = if fresh { len } else { slot[k] as usize };
        owner[k] = i as u32;
        slot[k] = pos as u32;
        val_buf[len - base].write(0.0);
        // SAFETY: slots up to `len` are written (earlier entries of this row, and the line above)
        let current = unsafe { val_buf[pos - base].assume_init() };
        val_buf[pos - base].write(current + v);
        idx_buf[pos - base].write(k as u32);
        len += fresh as usize;
    }
    // SAFETY: the row's first `len - base` slots of both were written (at most cols.len(), reserved)
    unsafe {
        idx.set_len(len);
        val.set_len(len);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pressure::matrix::banded;

    #[test]
    fn aggregates_are_neighbourhoods_and_cover_every_unknown() {
        let a = banded(100, 3);
        let mut d = Deflation::default();
        d.rebuild(&a).unwrap();
        // phase 1 on a band of reach 3 takes 7 consecutive unknowns per aggregate
        assert_eq!(d.coarse_size(), 100_usize.div_ceil(7));
        assert!(d.aggregates().iter().all(|&k| (k as usize) < d.coarse_size()));
        // aggregates are contiguous here and each unknown is coupled to its aggregate's founder
        assert!(d.aggregates().windows(2).all(|w| w[1] == w[0] || w[1] == w[0] + 1));
    }

    /// `A Z` built on the threads is the sequential one bit for bit, and so is everything built
    /// from it (2-D dam break's pressure matrix, pools of 1–3 threads, chunks smaller than the
    /// rows so that there are several).
    #[test]
    fn the_coarse_space_built_on_the_threads_is_the_sequential_one() {
        let eq = crate::pressure::examples::first_step(&crate::scene::examples::dam_break_2d(0.0025, 4), 0.45e-9);
        let a = &eq.matrix;
        assert!(a.nrows() > PARALLEL_AZ_ROWS / 8 * 4, "{} rows: too few for several chunks", a.nrows());
        let mut sequential = Deflation::default();
        sequential.rebuild_on(a, false).unwrap();
        for threads in 1..=3 {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut d = Deflation::default();
            pool.install(|| {
                d.aggregate_unknowns(a);
                d.build_coarse_matrix(a, true);
                d.factor_coarse_matrix()
            })
            .unwrap();
            assert_eq!((&d.az_ptr, &d.az_idx, &d.az_val), (&sequential.az_ptr, &sequential.az_idx, &sequential.az_val), "{threads}");
            assert_eq!((&d.e_ptr, &d.e_idx, &d.e_val), (&sequential.e_ptr, &sequential.e_idx, &sequential.e_val), "{threads}");
            assert_eq!((&d.ell_idx, &d.ell_val, &d.overflow), (&sequential.ell_idx, &sequential.ell_val, &sequential.overflow));
            assert_eq!(d.factor, sequential.factor, "{threads} threads: the coarse factor");
        }
    }

    #[test]
    fn the_coarse_matrix_is_z_transpose_a_z() {
        let a = banded(40, 2);
        let mut d = Deflation::default();
        d.rebuild(&a).unwrap();
        let m = d.coarse_size();
        // dense Zᵀ A Z from the definition
        let mut e = vec![vec![0.0; m]; m];
        for i in 0..40 {
            let (cols, vals) = a.row(i);
            for (&j, &v) in cols.iter().zip(vals) {
                e[d.aggregates()[i] as usize][d.aggregates()[j as usize] as usize] += v;
            }
        }
        for k in 0..m {
            for q in d.e_ptr[k]..d.e_ptr[k + 1] {
                let l = d.e_idx[q];
                assert!((d.e_val[q] - e[l][k]).abs() <= 1e-12 * e[k][k].abs(), "E[{l},{k}]");
            }
            // every nonzero of the lower triangle is stored
            let stored = d.e_ptr[k + 1] - d.e_ptr[k];
            assert_eq!(stored, (k..m).filter(|&l| e[l][k] != 0.0).count());
        }
    }

    #[test]
    fn projection_removes_the_coarse_residual_and_correction_solves_the_coarse_problem() {
        // after x ← x + Z E⁻¹ Zᵀ r the new residual has no component in the coarse space:
        // Zᵀ (b − A x) = 0 (Galerkin condition), to rounding
        let a = banded(60, 2);
        let mut d = Deflation::default();
        d.rebuild(&a).unwrap();
        let b: Vec<f64> = (0..60).map(|i| ((i * 7 % 11) as f64 - 5.0) / 3.0).collect();
        let mut x = vec![0.0; 60];
        d.correct(&mut x, &b);
        let mut ax = vec![0.0; 60];
        a.multiply(&x, &mut ax, false);
        let mut zr = vec![0.0; d.coarse_size()];
        for i in 0..60 {
            zr[d.aggregates()[i] as usize] += b[i] - ax[i];
        }
        let scale = b.iter().map(|v| v.abs()).sum::<f64>();
        assert!(zr.iter().all(|v| v.abs() <= 1e-12 * scale), "{zr:?}");
        // and P (A x) with x = Z y is zero: P A Z = 0
        let mut azy = ax.clone();
        let p = vec![1.0; 60];
        let dot = d.project_dot(&mut azy, &p);
        let norm = ax.iter().map(|v| v.abs()).sum::<f64>();
        assert!(azy.iter().all(|v| v.abs() <= 1e-12 * norm), "{azy:?}");
        assert!(dot.abs() <= 1e-12 * norm);
    }
}
