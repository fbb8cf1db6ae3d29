//! Preconditioned conjugate gradients for the pressure equation, with faer's CG.

use super::block_ic0::{BLOCK_ROWS, BlockIncompleteCholesky};
use super::deflation::Deflation;
use super::ic0::{FactorArrays, IncompleteCholesky, column, column_mut};
use super::matrix::SymmetricCsr;
pub use crate::error::SolverError;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::matrix_free::conjugate_gradient::{CgError, CgParams, conjugate_gradient, conjugate_gradient_scratch};
use faer::matrix_free::{InitialGuessStatus, LinOp, Precond};
use faer::{MatMut, MatRef, Par};
use rayon::prelude::*;

/// Preconditioner of the CG solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Preconditioner {
    /// Diagonal scaling.
    Jacobi,
    /// Incomplete Cholesky IC(0): the paper's ICCG.
    IncompleteCholesky,
    /// Modified incomplete Cholesky MIC(0) with relaxation ω (Gustafsson 1978): IC(0) whose dropped
    /// fill-in goes to the diagonal, times ω.
    ModifiedIncompleteCholesky { omega: f64 },
    /// Two-level: IC(0) on the fine level, deflated by a coarse space of aggregates solved
    /// exactly ([`super::deflation`]). The CG iterations stay at ~20–25 whatever the size (2-D dam
    /// break, 7k to 110k unknowns), for a coarse solve and a projection in each.
    TwoLevel,
}

/// Fewest unknowns from which [`SolverOptions::two_level_above`]'s default switches MIC(0) to
/// the two-level solver: where the whole step breaks even. `python -m mpsflow.bench solver` (2-D
/// dam break, both stepped in one process in alternating order, median of 9 paired rounds):
/// two-level / MIC(0) 1.00 at 6.7k unknowns, 0.98 at 13k, 0.88 at 27k, 0.54 at 110k.
pub const DEFAULT_TWO_LEVEL_UNKNOWNS: usize = 15_000;

/// The two-level solver is chosen automatically only for matrices with at most this many entries
/// per row on average: 2-D stencils (~28). With 3-D rows (~90–120) the IC(0) factor and the coarse
/// matrix's assembly eat what the fewer iterations save (3-D dam break, 16.8k unknowns: the step
/// ×0.98 and ×1.10 in two runs of `python -m mpsflow.bench solver`).
pub const TWO_LEVEL_MAX_ROW: usize = 60;

/// Implementation of the CG iteration (the same method and stopping rule; the choice is for the
/// benchmark's before/after).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CgKernel {
    /// faer's `conjugate_gradient` (block CG with one right-hand side: its scalars through small
    /// dense factorisations, its vector updates through matrix products).
    Faer,
    /// This module's CG: the product with `A` returns `pᵀ A p` in the same pass, the update of
    /// `x` and `r` returns `‖r‖²`, the preconditioner returns `rᵀ z` (three passes over the
    /// vectors per iteration besides the product and the preconditioner).
    Fused,
}

/// Settings of the pressure solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    pub preconditioner: Preconditioner,
    /// Stop when `‖b − A p‖ ≤ rel_tolerance ‖b‖`.
    pub rel_tolerance: f64,
    pub max_iterations: usize,
    /// MIC(0) factors `A` with at most about this many of the strongest couplings per row, the
    /// others lumped into the diagonal (0: all). 2-D PPE rows have about 28 and are kept whole;
    /// 3-D rows have about 120, whose factorisation would cost more than the iterations it saves.
    /// IC(0) always factors all of `A`.
    pub mic_couplings: usize,
    pub kernel: CgKernel,
    /// With MIC(0), switch to [`Preconditioner::TwoLevel`] for systems of at least this many
    /// unknowns whose rows are short ([`TWO_LEVEL_MAX_ROW`]); `None`: never.
    pub two_level_above: Option<usize>,
    /// The two-level solver's fine level, IC(0), is factored in the block ordering of
    /// [`super::block_ic0`] (at most `block_rows` rows per block, the rows coupled across blocks
    /// last: the substitutions run on the threads, with the same result on any number of them)
    /// for systems of at least this many unknowns; `None`: never (the rows in cell order, the
    /// substitutions sequential). MIC(0) alone keeps the cell order (in the block ordering it needs
    /// 20–35 % more iterations).
    pub block_factor_above: Option<usize>,
    /// Most rows per block of the block factor.
    pub block_rows: usize,
    /// Solves that one IC(0)/MIC(0) factorisation serves ([`solve_reusing`]): 1 factors every
    /// system (the paper's ICCG); k > 1 keeps a factor for up to k solves of systems whose rows
    /// are known ([`RowIdentity`]), refactoring sooner when its iterations grow by a quarter.
    pub factor_reuse: usize,
}

impl SolverOptions {
    /// The preconditioner used for `a`: [`SolverOptions::preconditioner`], or the two-level one
    /// where [`SolverOptions::two_level_above`] asks for it.
    pub fn effective_preconditioner(&self, a: &SymmetricCsr) -> Preconditioner {
        let n = a.nrows();
        match (self.preconditioner, self.two_level_above) {
            (Preconditioner::ModifiedIncompleteCholesky { .. }, Some(min))
                if self.kernel == CgKernel::Fused && n >= min && a.nnz() <= TWO_LEVEL_MAX_ROW * n =>
            {
                Preconditioner::TwoLevel
            }
            (p, _) => p,
        }
    }
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            preconditioner: Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 },
            rel_tolerance: 1e-8,
            max_iterations: 2000,
            mic_couplings: 32,
            kernel: CgKernel::Fused,
            two_level_above: Some(DEFAULT_TWO_LEVEL_UNKNOWNS),
            // off: on one thread the ordering costs the 2-D dam break at 27k unknowns 5 % of the
            // step (19.0 → 19.9 CG iterations per step, and the reordering), and on this shared
            // 2-core machine a second thread was not measured to win that back (no spare core)
            block_factor_above: None,
            block_rows: BLOCK_ROWS,
            factor_reuse: 1,
        }
    }
}

/// What one solve did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolveStats {
    pub unknowns: usize,
    pub nonzeros: usize,
    pub iterations: usize,
    /// `‖b − A p‖ / ‖b‖`, computed after the solve (0 when `b = 0`).
    pub relative_residual: f64,
}

/// `y = A x` as faer's linear operator, in parallel when asked.
#[derive(Debug, Clone, Copy)]
struct Symmetric<'a> {
    a: &'a SymmetricCsr,
    parallel: bool,
}

impl LinOp<f64> for Symmetric<'_> {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.a.nrows()
    }
    fn ncols(&self) -> usize {
        self.a.ncols()
    }
    fn apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _par: Par, _stack: &mut MemStack) {
        assert_eq!(rhs.ncols(), 1, "one right-hand side");
        self.a.multiply(column(rhs), column_mut(out), self.parallel);
    }
    fn conj_apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, par: Par, stack: &mut MemStack) {
        self.apply(out, rhs, par, stack)
    }
}

/// Jacobi preconditioner: multiplies by the inverse diagonal.
#[derive(Debug, Clone)]
struct Jacobi(Vec<f64>);

impl LinOp<f64> for Jacobi {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.0.len()
    }
    fn ncols(&self) -> usize {
        self.0.len()
    }
    fn apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _par: Par, _stack: &mut MemStack) {
        let (out, rhs) = (column_mut(out), column(rhs));
        for ((o, r), d) in out.iter_mut().zip(rhs).zip(&self.0) {
            *o = r * d;
        }
    }
    fn conj_apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, par: Par, stack: &mut MemStack) {
        self.apply(out, rhs, par, stack)
    }
}
impl Precond<f64> for Jacobi {}

/// A preconditioner of the fused CG: `z = M⁻¹ r`, returning `rᵀ z`.
trait FusedPrecond {
    fn apply_dot(&mut self, r: &[f64], z: &mut [f64]) -> f64;
}

impl FusedPrecond for Jacobi {
    fn apply_dot(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
        let mut dot = 0.0;
        for ((zi, ri), d) in z.iter_mut().zip(r).zip(&self.0) {
            *zi = ri * d;
            dot += ri * *zi;
        }
        dot
    }
}

impl FusedPrecond for IncompleteCholesky<f32> {
    fn apply_dot(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
        self.solve_dot(r, z)
    }
}

impl FusedPrecond for BlockIncompleteCholesky {
    fn apply_dot(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
        self.solve_dot(r, z)
    }
}

/// What the solver keeps from one solve to the next so as not to allocate: the factor's storage
/// and the CG's vectors (the fused CG only; faer's allocates its own). Holds no state that changes
/// a result.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    factor: Option<IncompleteCholesky<f32>>,
    blocks: BlockIncompleteCholesky,
    vectors: [Vec<f64>; 4],
    deflation: Deflation,
    /// Whom the factor's rows belong to, for its reuse ([`SolverOptions::factor_reuse`]).
    kept: KeptFactor,
    /// The factor a solve replaced since the last [`Workspace::mark`], kept (with its rows, in
    /// `kept.spare_particle_of`) until the next mark so that [`Workspace::roll_back`] can put it
    /// back; also the storage the next factorisation fills. With factor reuse the workspace holds
    /// two factors.
    spare: Option<IncompleteCholesky<f32>>,
    undo: Undo,
}

/// What [`Workspace::roll_back`] returns to: the kept factor's bookkeeping at the last
/// [`Workspace::mark`], and whether a solve since made a new factor (the old one then waits in
/// the spare slot).
#[derive(Debug, Clone, Copy, Default)]
struct Undo {
    armed: bool,
    refactored: bool,
    book: FactorBook,
}

/// What is known of the kept factor besides its rows.
#[derive(Debug, Clone, Copy, Default)]
struct FactorBook {
    /// Whether the factor may serve another solve.
    valid: bool,
    epoch: u64,
    /// The relaxation and coupling budget it was made with.
    made_with: (f64, usize),
    /// Solves it has served, and the iterations of the first (its own system's).
    solves: usize,
    first_iterations: usize,
}

/// Who the rows of a system are, so that a factor of an earlier system can serve it
/// ([`SolverOptions::factor_reuse`]): the particle of each row, and the epoch of the particle
/// numbering (the caller changes it whenever particles are added, removed or renumbered).
#[derive(Debug, Clone, Copy)]
pub struct RowIdentity<'a> {
    pub particle_of: &'a [u32],
    pub epoch: u64,
}

/// The bookkeeping of a factor kept across solves.
#[derive(Debug, Clone, Default)]
struct KeptFactor {
    book: FactorBook,
    /// The factor's row of each particle ([`NO_FACTOR_ROW`] where none), and the particles of its rows.
    row_of_particle: Vec<u32>,
    particle_of: Vec<u32>,
    /// The rows of the factor in the spare slot ([`Workspace::roll_back`]).
    spare_particle_of: Vec<u32>,
    /// Per row of the system being solved: its row in the factor, and `1/a_ii` for the rows it lacks.
    map: Vec<u32>,
    inverse_diagonal: Vec<f64>,
    /// The residual and the preconditioned residual in the factor's rows.
    r: Vec<f64>,
    z: Vec<f64>,
}

/// A factor kept across solves ([`SolverOptions::factor_reuse`]) as plain data, so that a
/// checkpoint holds it and a resumed run solves with the same factor (bit for bit).
#[derive(Debug, Clone, PartialEq)]
pub struct KeptFactorState {
    pub factor: FactorArrays,
    /// The particle of each of its rows.
    pub particle_of: Vec<u32>,
    /// Solves it has served, and the CG iterations of the first.
    pub solves: u64,
    pub first_iterations: u64,
    /// The MIC(0) relaxation and the coupling budget it was made with.
    pub omega: f64,
    pub couplings: u64,
}

impl Workspace {
    /// The factor kept for the next solve, if one is ([`SolverOptions::factor_reuse`] > 1).
    pub fn kept_factor(&self) -> Option<KeptFactorState> {
        let (k, book) = (&self.kept, self.kept.book);
        let f = self.factor.as_ref().filter(|_| book.valid)?;
        Some(KeptFactorState {
            factor: f.to_arrays(),
            particle_of: k.particle_of.clone(),
            solves: book.solves as u64,
            first_iterations: book.first_iterations as u64,
            omega: book.made_with.0,
            couplings: book.made_with.1 as u64,
        })
    }

    /// Puts back a factor of [`Workspace::kept_factor`] (None: none is kept), for systems of the
    /// particle numbering `epoch`; an error saying what does not fit when it is not a factor of
    /// its rows.
    pub fn restore_kept_factor(&mut self, state: Option<KeptFactorState>, epoch: u64) -> Result<(), String> {
        let Some(state) = state else {
            self.kept.book.valid = false;
            return Ok(());
        };
        let factor = IncompleteCholesky::<f32>::from_arrays(state.factor)?;
        if factor.nrows() != state.particle_of.len() {
            return Err(format!("{} rows for {} particles", factor.nrows(), state.particle_of.len()));
        }
        self.factor = Some(factor);
        let rows = RowIdentity { particle_of: &state.particle_of, epoch };
        self.kept.record(&rows, (state.omega, state.couplings as usize), state.first_iterations as usize);
        self.kept.book.solves = state.solves as usize;
        self.undo.armed = false;
        Ok(())
    }

    /// Marks the state of the kept factor that [`Workspace::roll_back`] returns to (a simulation
    /// marks it before each step, whose one pressure solve may replace the factor).
    pub fn mark(&mut self) {
        self.undo = Undo { armed: true, refactored: false, book: self.kept.book };
    }

    /// Puts the kept factor back as it was at the last [`Workspace::mark`] (after a failed step):
    /// its bookkeeping, and the factor itself where a solve since made a new one. Without a mark,
    /// nothing.
    pub fn roll_back(&mut self) {
        let u = self.undo;
        if !u.armed {
            return;
        }
        if u.refactored {
            std::mem::swap(&mut self.factor, &mut self.spare);
            std::mem::swap(&mut self.kept.particle_of, &mut self.kept.spare_particle_of);
            self.kept.index_rows();
        }
        self.kept.book = u.book;
        self.undo.armed = false;
    }
}

/// The IC(0)/MIC(0) factor of `a` in `slot`: made in its storage where it holds one.
fn factor_into<'s>(
    slot: &'s mut Option<IncompleteCholesky<f32>>,
    a: &SymmetricCsr,
    omega: f64,
    couplings: usize,
) -> &'s mut IncompleteCholesky<f32> {
    match slot {
        Some(f) => {
            f.refactor(a, omega, couplings);
            f
        }
        none => none.insert(IncompleteCholesky::<f32>::with_couplings(a, omega, couplings)),
    }
}

/// A particle without a row in the kept factor.
const NO_FACTOR_ROW: u32 = u32::MAX;

impl KeptFactor {
    /// Records the rows of a fresh factor.
    fn record(&mut self, rows: &RowIdentity<'_>, made_with: (f64, usize), iterations: usize) {
        self.particle_of.clear();
        self.particle_of.extend_from_slice(rows.particle_of);
        self.index_rows();
        self.book = FactorBook { valid: true, epoch: rows.epoch, made_with, solves: 1, first_iterations: iterations };
    }

    /// The factor's row of each particle, from the particles of its rows.
    fn index_rows(&mut self) {
        let top = self.particle_of.iter().map(|&p| p as usize + 1).max().unwrap_or(0);
        self.row_of_particle.clear();
        self.row_of_particle.resize(top, NO_FACTOR_ROW);
        for (r, &p) in self.particle_of.iter().enumerate() {
            self.row_of_particle[p as usize] = r as u32;
        }
    }

    /// Whether the kept factor may serve a system of `rows` (then maps its rows to the factor's).
    fn serves(&mut self, a: &SymmetricCsr, rows: &RowIdentity<'_>, made_with: (f64, usize), reuse: usize) -> bool {
        let known = rows.particle_of.len() == a.nrows();
        let b = &self.book;
        if !(known && b.valid && b.epoch == rows.epoch && b.made_with == made_with && b.solves < reuse) {
            return false;
        }
        self.map.clear();
        self.map.extend(rows.particle_of.iter().map(|&p| self.row_of_particle.get(p as usize).copied().unwrap_or(NO_FACTOR_ROW)));
        self.inverse_diagonal.clear();
        self.inverse_diagonal.extend((0..a.nrows()).map(|i| 1.0 / a.row(i).1[a.diagonal_position(i)]));
        self.r.clear();
        self.r.resize(self.particle_of.len(), 0.0);
        self.z.clear();
        self.z.resize(self.particle_of.len(), 0.0);
        true
    }

    /// After a solve with the kept factor: counts it, and retires the factor when its iterations
    /// grew by more than a quarter (and two) over its own system's.
    fn served(&mut self, iterations: usize) {
        let b = &mut self.book;
        b.solves += 1;
        if 4 * iterations > 5 * b.first_iterations + 8 {
            b.valid = false;
        }
    }
}

/// A factor of an earlier system as the preconditioner of this one: `z = S M⁻¹ Sᵀ r` on the rows
/// the factor has (`S` picks them), `z_i = r_i / a_ii` on the others. Symmetric and positive
/// definite (a principal block of the SPD `M⁻¹`, and a positive diagonal), so CG converges with it.
struct StaleFactor<'w> {
    factor: &'w IncompleteCholesky<f32>,
    kept: &'w mut KeptFactor,
}

impl FusedPrecond for StaleFactor<'_> {
    fn apply_dot(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
        let k = &mut *self.kept;
        // the factor's rows no row of this system maps to stay 0 from `serves`; the others are
        // all written here
        for (&row, &ri) in k.map.iter().zip(r) {
            if row != NO_FACTOR_ROW {
                k.r[row as usize] = ri;
            }
        }
        self.factor.solve_dot(&k.r, &mut k.z);
        let mut dot = 0.0;
        for (i, (zi, &ri)) in z.iter_mut().zip(r).enumerate() {
            let row = k.map[i];
            *zi = if row == NO_FACTOR_ROW { ri * k.inverse_diagonal[i] } else { k.z[row as usize] };
            dot += ri * *zi;
        }
        dot
    }
}

/// How a CG iteration stopped without converging (turned into a [`SolverError`] by
/// [`solve_with`], which measures the residual).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Failure {
    /// The iteration limit was reached.
    NoConvergence,
    /// `pᵀ A p ≤ 0` (or NaN); `row`: the unknown of the most negative term `p_i (A p)_i`, where
    /// the iteration knows it.
    Curvature { row: Option<usize> },
    /// `rᵀ M⁻¹ r ≤ 0` (or NaN).
    Preconditioner,
}

impl From<CgError<f64>> for Failure {
    fn from(e: CgError<f64>) -> Self {
        match e {
            CgError::NoConvergence { .. } => Failure::NoConvergence,
            CgError::NonPositiveDefiniteOperator => Failure::Curvature { row: None },
            CgError::NonPositiveDefinitePreconditioner => Failure::Preconditioner,
        }
    }
}

/// The unknown `i` whose term `p_i q_i` of `pᵀ q` is the most negative (`None` if none is negative).
fn most_negative_term(p: &[f64], q: &[f64]) -> Option<usize> {
    let mut worst: Option<(usize, f64)> = None;
    for (i, (pi, qi)) in p.iter().zip(q).enumerate() {
        let term = pi * qi;
        if term < 0.0 && worst.is_none_or(|(_, w)| term < w) {
            worst = Some((i, term));
        }
    }
    worst.map(|(i, _)| i)
}

/// The first row of `a` whose diagonal is not positive (`e_iᵀ A e_i ≤ 0`: `A` is not positive
/// definite), if any.
fn non_positive_diagonal(a: &SymmetricCsr) -> Option<usize> {
    a.diagonal().iter().position(|&d| d <= 0.0 || d.is_nan())
}

/// Preconditioned CG (Hestenes–Stiefel with the Polak form of β), stopping when the updated
/// residual satisfies `‖r‖ < rel_tolerance ‖b‖` — faer's rule. Returns the iterations.
///
/// With `deflation` it iterates on the deflated system `P A x̂ = P b` from the `x` given; the
/// caller then turns `x̂` into the solution ([`Deflation::correct`]).
#[allow(clippy::too_many_arguments)]
fn fused_cg(
    a: &SymmetricCsr,
    b: &[f64],
    x: &mut [f64],
    m: &mut impl FusedPrecond,
    options: &SolverOptions,
    parallel: bool,
    vectors: &mut [Vec<f64>; 4],
    mut deflation: Option<&mut Deflation>,
    chunked: bool,
) -> Result<usize, Failure> {
    let n = b.len();
    let b_norm = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    if b_norm == 0.0 {
        x.fill(0.0);
        return Ok(0);
    }
    let threshold = options.rel_tolerance * b_norm;
    let threshold2 = threshold * threshold;
    for v in vectors.iter_mut() {
        v.clear();
        v.resize(n, 0.0);
    }
    let [r, z, p, q] = vectors;
    let (r, z, p, q) = (&mut r[..], &mut z[..], &mut p[..], &mut q[..]);
    a.multiply(x, r, parallel);
    for (ri, bi) in r.iter_mut().zip(b) {
        *ri = bi - *ri;
    }
    if let Some(d) = deflation.as_deref_mut() {
        d.project_dot(r, z);
    }
    let mut rr = r.iter().map(|v| v * v).sum::<f64>();
    if rr.sqrt() < threshold {
        return Ok(0);
    }
    let mut rz = m.apply_dot(r, p);
    if !(rz > 0.0) {
        return Err(Failure::Preconditioner);
    }
    for iteration in 0..options.max_iterations {
        let pq = match deflation.as_deref_mut() {
            None => a.multiply_dot(p, q, parallel),
            Some(d) => {
                a.multiply(p, q, parallel);
                d.project_dot(q, p)
            }
        };
        if !(pq > 0.0) {
            return Err(Failure::Curvature { row: most_negative_term(p, q) });
        }
        let alpha = rz / pq;
        rr = if chunked { update_chunked(x, r, p, q, alpha, parallel) } else { update(x, r, p, q, alpha) };
        if rr < threshold2 {
            return Ok(iteration + 1);
        }
        let rz_new = m.apply_dot(r, z);
        if !(rz_new > 0.0) {
            return Err(Failure::Preconditioner);
        }
        let beta = rz_new / rz;
        rz = rz_new;
        let direction = |(p, z): (&mut [f64], &[f64])| {
            for (pi, zi) in p.iter_mut().zip(z) {
                *pi = zi + beta * *pi;
            }
        };
        if chunked && parallel {
            p.par_chunks_mut(CHUNK).zip(z.par_chunks(CHUNK)).for_each(direction);
        } else {
            direction((p, z));
        }
    }
    Err(Failure::NoConvergence)
}

/// Rows per chunk of [`update_chunked`] (and of the parallel products, [`SymmetricCsr::multiply`]).
const CHUNK: usize = 4096;

/// `x += α p`, `r −= α q`; returns `‖r‖²` (summed in one running sum).
fn update(x: &mut [f64], r: &mut [f64], p: &[f64], q: &[f64], alpha: f64) -> f64 {
    let mut rr = 0.0;
    for (((xi, ri), pi), qi) in x.iter_mut().zip(r.iter_mut()).zip(p).zip(q) {
        *xi += alpha * pi;
        *ri -= alpha * qi;
        rr += *ri * *ri;
    }
    rr
}

/// [`update`] by chunks of [`CHUNK`] rows, on the threads when `parallel`: `‖r‖²` is summed per
/// chunk and the chunks' sums in order, the same with and without `parallel`.
fn update_chunked(x: &mut [f64], r: &mut [f64], p: &[f64], q: &[f64], alpha: f64, parallel: bool) -> f64 {
    /// One chunk of `x`, `r`, `p`, `q`, as the zipped iterators give it.
    type Chunk<'a> = (((&'a mut [f64], &'a mut [f64]), &'a [f64]), &'a [f64]);
    let chunk = |(((x, r), p), q): Chunk<'_>| update(x, r, p, q, alpha);
    if parallel {
        let partial: Vec<f64> =
            x.par_chunks_mut(CHUNK).zip(r.par_chunks_mut(CHUNK)).zip(p.par_chunks(CHUNK)).zip(q.par_chunks(CHUNK)).map(chunk).collect();
        partial.iter().fold(0.0, |s, v| s + v)
    } else {
        x.chunks_mut(CHUNK).zip(r.chunks_mut(CHUNK)).zip(p.chunks(CHUNK)).zip(q.chunks(CHUNK)).map(chunk).fold(0.0, |s, v| s + v)
    }
}

/// Solves `A x = b` by preconditioned CG, starting from the `x` given (warm start).
/// On failure `x` holds the last iterate and the error says why.
pub fn solve(a: &SymmetricCsr, b: &[f64], x: &mut [f64], options: &SolverOptions, parallel: bool) -> Result<SolveStats, SolverError> {
    solve_with(&mut Workspace::default(), a, b, x, options, parallel)
}

/// [`solve`] with the storage of `workspace` (kept between calls: no allocation once it has grown
/// to the size). The same results.
pub fn solve_with(
    workspace: &mut Workspace,
    a: &SymmetricCsr,
    b: &[f64],
    x: &mut [f64],
    options: &SolverOptions,
    parallel: bool,
) -> Result<SolveStats, SolverError> {
    solve_reusing(workspace, a, b, x, options, parallel, None)
}

/// [`solve_with`] for a system whose rows are known (`rows`): with
/// [`SolverOptions::factor_reuse`] > 1 the IC(0)/MIC(0) factor of an earlier system of the same
/// particle numbering serves it ([`StaleFactor`]) instead of a new factorisation, for up to that
/// many solves, and until its iterations grow by a quarter (the factor is made again when the kept
/// one fails to converge). The answer is the same to the tolerance, not to the bit. Without
/// `rows`, or with `factor_reuse` 1, every system is factored (and nothing is kept): the results
/// of [`solve_with`]. The two-level solver's fine-level factor is kept as MIC(0)'s is (its coarse
/// space is rebuilt for each system); the block-ordered factor is always made afresh.
pub fn solve_reusing(
    workspace: &mut Workspace,
    a: &SymmetricCsr,
    b: &[f64],
    x: &mut [f64],
    options: &SolverOptions,
    parallel: bool,
    rows: Option<RowIdentity<'_>>,
) -> Result<SolveStats, SolverError> {
    let n = b.len();
    assert_eq!(a.nrows(), n, "matrix and right-hand side differ in size");
    assert_eq!(x.len(), n, "matrix and solution differ in size");
    let op = Symmetric { a, parallel };
    let mut stats = SolveStats { unknowns: n, nonzeros: a.nnz(), ..Default::default() };
    if n == 0 {
        return Ok(stats);
    }
    let params = CgParams {
        initial_guess: InitialGuessStatus::MaybeNonZero,
        abs_tolerance: 0.0,
        rel_tolerance: options.rel_tolerance,
        max_iters: options.max_iterations,
        ..Default::default()
    };
    fn run(precond: impl Precond<f64>, op: Symmetric<'_>, x: &mut [f64], b: &[f64], params: CgParams<f64>) -> Result<usize, Failure> {
        let n = b.len();
        let rhs = MatRef::from_column_major_slice(b, n, 1);
        let out = MatMut::from_column_major_slice_mut(x, n, 1);
        let mut buffer = MemBuffer::new(conjugate_gradient_scratch(&precond, op, 1, Par::Seq));
        conjugate_gradient(out, &precond, op, rhs, params, |_| {}, Par::Seq, MemStack::new(&mut buffer))
            .map(|info| info.iter_count)
            .map_err(Failure::from)
    }
    let preconditioner = options.effective_preconditioner(a);
    let two_level = preconditioner == Preconditioner::TwoLevel;
    if two_level {
        if options.kernel == CgKernel::Faer {
            return Err(SolverError::TwoLevelNeedsFusedKernel);
        }
        workspace.deflation.rebuild_on(a, parallel)?;
    }
    let result = match (options.kernel, preconditioner) {
        (CgKernel::Faer, Preconditioner::Jacobi) => run(Jacobi(a.diagonal().iter().map(|d| 1.0 / d).collect()), op, x, b, params),
        (CgKernel::Faer, Preconditioner::IncompleteCholesky) => run(IncompleteCholesky::<f32>::new(a, 0.0), op, x, b, params),
        (CgKernel::Faer, Preconditioner::ModifiedIncompleteCholesky { omega }) => {
            run(IncompleteCholesky::<f32>::with_couplings(a, omega, options.mic_couplings), op, x, b, params)
        }
        (CgKernel::Faer, Preconditioner::TwoLevel) => unreachable!("refused above"),
        (CgKernel::Fused, Preconditioner::Jacobi) => fused_cg(
            a,
            b,
            x,
            &mut Jacobi(a.diagonal().iter().map(|d| 1.0 / d).collect()),
            options,
            parallel,
            &mut workspace.vectors,
            None,
            false,
        ),
        (CgKernel::Fused, preconditioner) => {
            // IC(0) factors all of A (no coupling budget), as `IncompleteCholesky::new`
            let (omega, couplings) = match preconditioner {
                Preconditioner::ModifiedIncompleteCholesky { omega } => (omega, options.mic_couplings),
                // IC(0) within the coupling budget (2-D rows are kept whole)
                Preconditioner::TwoLevel => (0.0, options.mic_couplings),
                _ => (0.0, 0),
            };
            let deflation = two_level.then_some(&mut workspace.deflation);
            if two_level && options.block_factor_above.is_some_and(|min| n >= min) {
                workspace.blocks.refactor(a, options.block_rows, omega, couplings, parallel);
                fused_cg(a, b, x, &mut workspace.blocks, options, parallel, &mut workspace.vectors, deflation, true)
            } else {
                let reuse = rows.filter(|_| options.factor_reuse > 1);
                let Workspace { factor, vectors, kept, deflation: coarse, spare, undo, .. } = workspace;
                let mut deflation = two_level.then_some(coarse);
                let mut stale = None;
                if let (Some(rows), Some(f)) = (&reuse, factor.as_ref()) {
                    if kept.serves(a, rows, (omega, couplings), options.factor_reuse) {
                        let precond = &mut StaleFactor { factor: f, kept };
                        let outcome = fused_cg(a, b, x, precond, options, parallel, vectors, deflation.as_deref_mut(), false);
                        match outcome {
                            Ok(iterations) => kept.served(iterations),
                            Err(_) => kept.book.valid = false, // factored afresh below, from where it stopped
                        }
                        stale = outcome.ok().map(Ok);
                    }
                }
                match stale {
                    Some(done) => done,
                    None => {
                        // the factor a mark may need back waits in the spare slot; the new one is
                        // made in the spare's storage
                        let keep_old = reuse.is_some() && undo.armed && !undo.refactored && factor.is_some();
                        if keep_old {
                            // the new factor in the spare's storage, with the old one's work arrays
                            let old = factor.as_mut().expect("kept above");
                            spare.get_or_insert_with(IncompleteCholesky::empty).take_scratch(old);
                            factor_into(spare, a, omega, couplings);
                            std::mem::swap(factor, spare);
                            std::mem::swap(&mut kept.particle_of, &mut kept.spare_particle_of);
                            undo.refactored = true;
                        }
                        let factor = if keep_old { factor.as_mut().expect("made above") } else { factor_into(factor, a, omega, couplings) };
                        let outcome = fused_cg(a, b, x, factor, options, parallel, vectors, deflation, false);
                        match (&reuse, &outcome) {
                            // kept only for a system whose every row names its particle
                            (Some(rows), Ok(iterations)) if rows.particle_of.len() == n => {
                                kept.record(rows, (omega, couplings), *iterations)
                            }
                            _ => kept.book.valid = false,
                        }
                        outcome
                    }
                }
            }
        }
    };
    let ax = &mut workspace.vectors[0];
    ax.clear();
    ax.resize(n, 0.0);
    if two_level {
        // the deflated solution x̂ → x = x̂ + Z E⁻¹ Zᵀ (b − A x̂)
        a.multiply(x, ax, parallel);
        for (ri, bi) in ax.iter_mut().zip(b) {
            *ri = bi - *ri;
        }
        workspace.deflation.correct(x, ax);
    }
    // faer reports the initial residual on non-convergence (0.24.4): measure it ourselves
    a.multiply(x, ax, parallel);
    let b_norm = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    let r_norm = b.iter().zip(ax.iter()).map(|(bi, ai)| (bi - ai).powi(2)).sum::<f64>().sqrt();
    stats.relative_residual = if b_norm > 0.0 { r_norm / b_norm } else { r_norm };
    let failure = match result {
        Ok(iterations) => {
            stats.iterations = iterations;
            return Ok(stats);
        }
        Err(failure) => failure,
    };
    // classified after the fact, from the last iterate: nothing here changes a converged solve
    let residual = |i: usize| b[i] - ax[i];
    // the first non-finite entry of b where there is one: the two-level correction spreads it
    // over its aggregate
    if let Some(row) = (0..n).find(|&i| !b[i].is_finite()).or_else(|| (0..n).find(|&i| !residual(i).is_finite())) {
        return Err(SolverError::NonFiniteResidual { row, unknowns: n });
    }
    Err(match failure {
        Failure::NoConvergence => {
            let row = (0..n).fold(0, |worst, i| if residual(i).abs() > residual(worst).abs() { i } else { worst });
            SolverError::NotConverged {
                iterations: options.max_iterations,
                tolerance: options.rel_tolerance,
                relative_residual: stats.relative_residual,
                unknowns: n,
                row,
            }
        }
        Failure::Curvature { row } => SolverError::NotPositiveDefinite { row: non_positive_diagonal(a).or(row), unknowns: n },
        Failure::Preconditioner => SolverError::PreconditionerNotPositiveDefinite { row: non_positive_diagonal(a) },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pressure::examples::first_step;
    use crate::pressure::matrix::banded;
    use crate::scene::examples::{dam_break_2d, dam_break_3d};
    use faer::Side;
    use faer::prelude::Solve;

    /// The PPE of the first step of a 2-D dam break (free surface, walls).
    fn real_ppe(compressibility: f64) -> (SymmetricCsr, Vec<f64>) {
        let eq = first_step(&dam_break_2d(0.005, 4), compressibility);
        (eq.matrix, eq.rhs)
    }

    #[test]
    fn cg_matches_sparse_cholesky_on_a_real_pressure_matrix() {
        let (a, b) = real_ppe(0.45e-9);
        let exact = a.to_faer().sp_cholesky(Side::Lower).expect("SPD").solve(faer::col::ColRef::from_slice(&b));
        for (kernel, preconditioner) in [CgKernel::Faer, CgKernel::Fused]
            .into_iter()
            .flat_map(|k| {
                [Preconditioner::Jacobi, Preconditioner::IncompleteCholesky, Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 }]
                    .map(|p| (k, p))
            })
            .chain([(CgKernel::Fused, Preconditioner::TwoLevel)])
        {
            let options = SolverOptions { preconditioner, kernel, rel_tolerance: 1e-10, max_iterations: 5000, ..Default::default() };
            let mut x = vec![0.0; b.len()];
            let stats = solve(&a, &b, &mut x, &options, false).expect("converges");
            assert!(stats.relative_residual <= 1e-10, "{stats:?}");
            // the error is bounded by κ · residual; 1e-6 relative is far above rounding and far below
            // any physical significance
            let err = x.iter().zip(exact.iter()).map(|(u, v)| (u - v).powi(2)).sum::<f64>().sqrt();
            let scale = exact.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!(err <= 1e-6 * scale, "{kernel:?} {preconditioner:?}: error {err:e} vs {scale:e}");
        }
    }

    /// A 3-D pressure matrix (about 90 couplings per row, so MIC(0) keeps the strongest 32).
    fn real_ppe_3d() -> (SymmetricCsr, Vec<f64>) {
        let eq = first_step(&dam_break_3d(0.02, 4, 0.1), 0.45e-9);
        (eq.matrix, eq.rhs)
    }

    /// The first-step PPE of the 2-D dam break, and of the same particles moved by up to
    /// `jitter` l0 (a later step: other weights, maybe other free-surface rows).
    fn moved_ppe(jitter: f64) -> crate::pressure::PressureEquation {
        let mut scene = dam_break_2d(0.005, 4);
        let l0 = scene.spacing;
        let p = &mut scene.particles;
        for i in 0..p.len() {
            if p.kind[i].moves() {
                let s = (i as f64 * 0.618).fract() - 0.5;
                p.position[i] += nalgebra::Vector2::new(jitter * l0 * s, jitter * l0 * (i as f64 * 0.382).fract() - 0.5 * jitter * l0);
            }
        }
        first_step(&scene, 0.45e-9)
    }

    /// With `factor_reuse` a factor serves the later systems of the same particles (moved, with
    /// other weights and other rows): each solve meets the tolerance, only the first factors, and
    /// the pressures agree with a fresh factorisation's to the tolerance. A new particle
    /// numbering (epoch) factors again; `factor_reuse` 1 keeps nothing and gives `solve_with`'s
    /// answer bit for bit.
    #[test]
    fn a_kept_factor_serves_later_systems_of_the_same_particles() {
        let systems: Vec<_> = [0.0, 0.02, 0.04, 0.06].iter().map(|&j| moved_ppe(j)).collect();
        assert!(systems.windows(2).any(|w| w[0].particle_of != w[1].particle_of), "the rows change between the systems");
        // the two-level solver keeps its fine level's factor too
        for preconditioner in [Preconditioner::TwoLevel, Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 }] {
            let options = SolverOptions { preconditioner, rel_tolerance: 1e-8, factor_reuse: 4, ..SolverOptions::default() };
            let mut workspace = Workspace::default();
            for (k, eq) in systems.iter().enumerate() {
                let rows = RowIdentity { particle_of: &eq.particle_of, epoch: 7 };
                let mut x = vec![0.0; eq.rhs.len()];
                let stats = solve_reusing(&mut workspace, &eq.matrix, &eq.rhs, &mut x, &options, false, Some(rows)).expect("converges");
                // the stopping rule is on the updated residual; the true one is within a hair of it
                assert!(stats.relative_residual <= 1.5e-8, "system {k}: {stats:?}");
                assert_eq!(workspace.kept.book.solves, k + 1, "system {k} was served by the first factor");
                let mut fresh = vec![0.0; eq.rhs.len()];
                solve(&eq.matrix, &eq.rhs, &mut fresh, &options, false).expect("converges");
                let scale = fresh.iter().map(|v| v * v).sum::<f64>().sqrt();
                let diff = x.iter().zip(&fresh).map(|(u, v)| (u - v).powi(2)).sum::<f64>().sqrt();
                // both within 1e-8 of the solution in the residual; the matrix's condition (~1e4)
                // takes that to ~1e-4 in the solution at most
                assert!(diff <= 1e-4 * scale, "{preconditioner:?}, system {k}: {diff:e} of {scale:e}");
            }
        }
        let options = SolverOptions { rel_tolerance: 1e-8, factor_reuse: 4, ..SolverOptions::default() };
        let mut workspace = Workspace::default();
        let eq = &systems[0];
        let mut x = vec![0.0; eq.rhs.len()];
        let rows = RowIdentity { particle_of: &eq.particle_of, epoch: 7 };
        solve_reusing(&mut workspace, &eq.matrix, &eq.rhs, &mut x, &options, false, Some(rows)).expect("converges");
        // another numbering: factored afresh
        let eq = &systems[1];
        let rows = RowIdentity { particle_of: &eq.particle_of, epoch: 8 };
        let mut x = vec![0.0; eq.rhs.len()];
        solve_reusing(&mut workspace, &eq.matrix, &eq.rhs, &mut x, &options, false, Some(rows)).expect("converges");
        assert_eq!(workspace.kept.book.solves, 1);
        // factor_reuse 1: solve_with's answer, bit for bit, and nothing kept
        let once = SolverOptions { factor_reuse: 1, ..options };
        let (mut a, mut b) = (vec![0.0; eq.rhs.len()], vec![0.0; eq.rhs.len()]);
        solve_reusing(&mut workspace, &eq.matrix, &eq.rhs, &mut a, &once, false, Some(rows)).expect("converges");
        solve_with(&mut Workspace::default(), &eq.matrix, &eq.rhs, &mut b, &once, false).expect("converges");
        assert_eq!(a, b);
        assert!(workspace.kept_factor().is_none());
    }

    /// [`Workspace::roll_back`] returns the kept factor to the last [`Workspace::mark`], whether
    /// the solves since served from it or replaced it (a new numbering forces a new factor), and
    /// the next solve then gives what it gives after the mark, bit for bit.
    #[test]
    fn a_rolled_back_workspace_keeps_the_factor_of_its_mark() {
        let (first, next) = (moved_ppe(0.0), moved_ppe(0.03));
        let options = SolverOptions { rel_tolerance: 1e-8, factor_reuse: 4, ..SolverOptions::default() };
        let solve_one = |w: &mut Workspace, eq: &crate::pressure::PressureEquation, epoch: u64| {
            let mut x = vec![0.0; eq.rhs.len()];
            let rows = RowIdentity { particle_of: &eq.particle_of, epoch };
            let stats = solve_reusing(w, &eq.matrix, &eq.rhs, &mut x, &options, false, Some(rows)).expect("converges");
            (x, stats.iterations)
        };
        let mut w = Workspace::default();
        w.mark();
        solve_one(&mut w, &first, 1);
        let at_mark = w.kept_factor().expect("kept");
        for epoch in [1, 2] {
            // served from the kept factor (epoch 1) or replaced by a new one (epoch 2)
            w.mark();
            solve_one(&mut w, &next, epoch);
            assert_eq!(w.kept.book.solves == 2, epoch == 1);
            w.roll_back();
            assert_eq!(w.kept_factor().as_ref(), Some(&at_mark), "epoch {epoch}");
        }
        let mut fresh = Workspace::default();
        fresh.restore_kept_factor(Some(at_mark), 1).expect("a factor");
        assert_eq!(solve_one(&mut w, &next, 1), solve_one(&mut fresh, &next, 1));
    }

    /// A kept factor taken out ([`Workspace::kept_factor`]) and put back into another workspace
    /// solves the next system bit for bit as the first workspace does; arrays that are not a
    /// factor's are refused, naming what does not fit.
    #[test]
    fn a_kept_factor_put_back_solves_bit_for_bit() {
        let (first, next) = (moved_ppe(0.0), moved_ppe(0.03));
        let options = SolverOptions { rel_tolerance: 1e-8, factor_reuse: 4, ..SolverOptions::default() };
        let mut one = Workspace::default();
        let mut x = vec![0.0; first.rhs.len()];
        solve_reusing(
            &mut one,
            &first.matrix,
            &first.rhs,
            &mut x,
            &options,
            false,
            Some(RowIdentity { particle_of: &first.particle_of, epoch: 1 }),
        )
        .expect("converges");
        let kept = one.kept_factor().expect("a factor is kept");
        let mut two = Workspace::default();
        two.restore_kept_factor(Some(kept.clone()), 1).expect("a factor");
        let solve_next = |w: &mut Workspace| {
            let mut x = vec![0.0; next.rhs.len()];
            let rows = RowIdentity { particle_of: &next.particle_of, epoch: 1 };
            let stats = solve_reusing(w, &next.matrix, &next.rhs, &mut x, &options, false, Some(rows)).expect("converges");
            (x, stats.iterations)
        };
        assert_eq!(solve_next(&mut one), solve_next(&mut two));
        assert_eq!(one.kept_factor(), two.kept_factor());
        let mut bad = kept.clone();
        bad.factor.lower_idx[0] = u32::MAX;
        assert!(two.restore_kept_factor(Some(bad), 1).unwrap_err().contains("lower: row"));
        let mut bad = kept;
        bad.particle_of.pop();
        assert!(two.restore_kept_factor(Some(bad), 1).unwrap_err().contains("rows for"));
    }

    #[test]
    fn cg_matches_sparse_cholesky_in_three_dimensions() {
        let (a, b) = real_ppe_3d();
        assert!(a.nnz() > 60 * a.nrows(), "{} entries in {} rows", a.nnz(), a.nrows());
        let exact = a.to_faer().sp_cholesky(Side::Lower).expect("SPD").solve(faer::col::ColRef::from_slice(&b));
        let scale = exact.iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut iterations = vec![];
        for mic_couplings in [0, 32] {
            for preconditioner in
                [Preconditioner::IncompleteCholesky, Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 }, Preconditioner::TwoLevel]
            {
                let options =
                    SolverOptions { preconditioner, rel_tolerance: 1e-10, max_iterations: 5000, mic_couplings, ..Default::default() };
                let mut x = vec![0.0; b.len()];
                let stats = solve(&a, &b, &mut x, &options, false).expect("converges");
                assert!(stats.relative_residual <= 1e-10, "{stats:?}");
                let err = x.iter().zip(exact.iter()).map(|(u, v)| (u - v).powi(2)).sum::<f64>().sqrt();
                assert!(err <= 1e-6 * scale, "{preconditioner:?}, {mic_couplings}: error {err:e} vs {scale:e}");
                iterations.push(stats.iterations);
            }
        }
        // IC(0) ignores the budget; MIC(0) on the lumped matrix needs more iterations, not many more
        assert_eq!(iterations[0], iterations[3]);
        assert!(iterations[4] >= iterations[1] && iterations[4] <= 3 * iterations[1], "{iterations:?}");
        // the two-level solver needs fewer iterations than IC(0) alone, and with the coupling
        // budget (its fine level is then IC(0) of the lumped matrix) fewer than MIC(0)
        assert!(iterations[2] < iterations[0] && iterations[5] < iterations[4], "{iterations:?}");
        println!(
            "3-D, {} unknowns: IC(0) {}, MIC(0) {}, two-level {}; with 32 couplings: MIC(0) {}, two-level {}",
            b.len(),
            iterations[0],
            iterations[1],
            iterations[2],
            iterations[4],
            iterations[5]
        );
    }

    /// The fused CG is faer's method with the same stopping rule: the same iterations (to one, for
    /// rounding in the last), the same answer to the tolerance, from zero and from a warm start.
    #[test]
    fn fused_cg_agrees_with_faers() {
        let (a, b) = real_ppe(0.45e-9);
        let exact = a.to_faer().sp_cholesky(Side::Lower).expect("SPD").solve(faer::col::ColRef::from_slice(&b));
        let scale = exact.iter().map(|v| v * v).sum::<f64>().sqrt();
        let warm: Vec<f64> = exact.iter().enumerate().map(|(i, v)| v * (1.0 + 0.01 * (i as f64).sin())).collect();
        for start in [vec![0.0; b.len()], warm] {
            for preconditioner in [Preconditioner::Jacobi, Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 }] {
                let mut runs = vec![];
                for kernel in [CgKernel::Faer, CgKernel::Fused] {
                    let options = SolverOptions { preconditioner, kernel, rel_tolerance: 1e-8, max_iterations: 5000, ..Default::default() };
                    let mut x = start.clone();
                    let stats = solve(&a, &b, &mut x, &options, false).expect("converges");
                    assert!(stats.relative_residual <= 1e-8 * 1.5, "{kernel:?}: {stats:?}");
                    runs.push((stats.iterations, x));
                }
                assert!(runs[0].0.abs_diff(runs[1].0) <= 1, "{preconditioner:?}: {} vs {} iterations", runs[0].0, runs[1].0);
                let diff = runs[0].1.iter().zip(&runs[1].1).map(|(u, v)| (u - v).powi(2)).sum::<f64>().sqrt();
                assert!(diff <= 1e-5 * scale, "{preconditioner:?}: {diff:e} vs {scale:e}");
            }
        }
        // the product's fused dot product is xᵀ A x
        let x: Vec<f64> = (0..b.len()).map(|i| (i as f64 * 0.3).cos()).collect();
        let (mut y, mut y2) = (vec![0.0; b.len()], vec![0.0; b.len()]);
        a.multiply(&x, &mut y, false);
        let dot = a.multiply_dot(&x, &mut y2, false);
        assert_eq!(y, y2);
        let expected: f64 = x.iter().zip(&y).map(|(u, v)| u * v).sum();
        assert!((dot - expected).abs() <= 1e-12 * expected.abs());
    }

    /// A workspace kept from solves of other systems (another size, another preconditioner)
    /// changes nothing: bit for bit the fresh solve.
    #[test]
    fn a_kept_workspace_gives_the_same_solve() {
        let (a, b) = real_ppe(0.45e-9);
        let (a3, b3) = real_ppe_3d();
        let mut workspace = Workspace::default();
        for (a, b, preconditioner) in [
            (&a3, &b3, Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 }),
            (&a, &b, Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 }),
            (&a, &b, Preconditioner::IncompleteCholesky),
            (&a3, &b3, Preconditioner::Jacobi),
            (&a, &b, Preconditioner::ModifiedIncompleteCholesky { omega: 0.9 }),
            (&a, &b, Preconditioner::TwoLevel),
            (&a3, &b3, Preconditioner::TwoLevel),
            (&a, &b, Preconditioner::TwoLevel),
        ] {
            let options = SolverOptions { preconditioner, max_iterations: 5000, ..Default::default() };
            let (mut x1, mut x2) = (vec![0.0; b.len()], vec![0.0; b.len()]);
            let kept = solve_with(&mut workspace, a, b, &mut x1, &options, false).unwrap();
            let fresh = solve(a, b, &mut x2, &options, false).unwrap();
            assert_eq!(kept, fresh);
            assert_eq!(x1, x2);
        }
    }

    #[test]
    fn incomplete_cholesky_needs_fewer_iterations_than_jacobi() {
        for compressibility in [0.0, 0.45e-9] {
            let (a, b) = real_ppe(compressibility);
            let iterations = |preconditioner| {
                let mut x = vec![0.0; b.len()];
                let options = SolverOptions { preconditioner, rel_tolerance: 1e-8, max_iterations: 5000, ..Default::default() };
                solve(&a, &b, &mut x, &options, false).expect("converges").iterations
            };
            let (jacobi, ic0) = (iterations(Preconditioner::Jacobi), iterations(Preconditioner::IncompleteCholesky));
            let mic0 = iterations(Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 });
            assert!(ic0 < jacobi, "IC(0) {ic0} vs Jacobi {jacobi} iterations");
            assert!(mic0 < ic0, "MIC(0) {mic0} vs IC(0) {ic0} iterations");
            println!(
                "compressibility {compressibility:e}: Jacobi {jacobi}, IC(0) {ic0}, MIC(0) {mic0} iterations for {} unknowns",
                b.len()
            );
        }
    }

    /// The point of the two-level solver: its iterations grow far more slowly with the system's
    /// size than MIC(0)'s, which grow as about N^0.27 (the first step of the dam break at three
    /// spacings, 1.7k to 27k unknowns).
    #[test]
    fn two_level_iterations_barely_grow_with_the_size() {
        let mut rows = vec![];
        for l0 in [0.005, 0.0025, 0.00125] {
            let eq = first_step(&dam_break_2d(l0, 4), 0.45e-9);
            let iterations = |preconditioner| {
                let mut x = vec![0.0; eq.rhs.len()];
                let options = SolverOptions { preconditioner, rel_tolerance: 1e-8, two_level_above: None, ..Default::default() };
                let stats = solve(&eq.matrix, &eq.rhs, &mut x, &options, false).expect("converges");
                assert!(stats.relative_residual <= 1e-8 * 1.5, "{stats:?}");
                stats.iterations
            };
            rows.push((
                eq.rhs.len(),
                iterations(Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 }),
                iterations(Preconditioner::TwoLevel),
            ));
        }
        println!("unknowns, MIC(0), two-level iterations: {rows:?}");
        let growth = |k: usize, a: usize, b: usize| [rows[b].1, rows[b].2][k] as f64 / [rows[a].1, rows[a].2][k] as f64;
        // 16× the unknowns: MIC(0) needs 2.1× the iterations (21 → 45, N^0.27), the two-level
        // solver 1.4× (17 → 24, N^0.12; the smallest system has few aggregates); the bounds lie
        // between the two behaviours
        assert!(growth(0, 0, 2) >= 1.8, "{rows:?}");
        assert!(growth(1, 0, 2) <= 1.6, "{rows:?}");
        // over the last 4×: MIC(0) 1.55× (29 → 45), two-level 1.09× (22 → 24)
        assert!(growth(0, 1, 2) >= 1.35 && growth(1, 1, 2) <= 1.2, "{rows:?}");
        assert!(rows.iter().all(|r| r.2 < r.1), "{rows:?}");
    }

    #[test]
    fn the_default_switches_to_two_level_for_large_2d_systems_only() {
        let options = SolverOptions::default();
        let mic0 = options.preconditioner;
        // 2-D rows hold ~28 entries
        assert_eq!(options.effective_preconditioner(&banded(DEFAULT_TWO_LEVEL_UNKNOWNS - 1, 14)), mic0);
        let large = banded(DEFAULT_TWO_LEVEL_UNKNOWNS, 14);
        assert_eq!(options.effective_preconditioner(&large), Preconditioner::TwoLevel);
        // not with faer's CG, not when switched off, not for other preconditioners
        for other in [
            SolverOptions { kernel: CgKernel::Faer, ..options },
            SolverOptions { two_level_above: None, ..options },
            SolverOptions { preconditioner: Preconditioner::IncompleteCholesky, ..options },
        ] {
            assert_eq!(other.effective_preconditioner(&large), other.preconditioner);
        }
        // nor for 3-D rows (~90 entries in this 3-D dam break), whatever the size
        let (a3, _) = real_ppe_3d();
        assert_eq!(SolverOptions { two_level_above: Some(1), ..options }.effective_preconditioner(&a3), mic0);
        // the faer kernel refuses the two-level preconditioner when it is asked for by name
        let (a, b) = real_ppe(0.45e-9);
        let mut x = vec![0.0; b.len()];
        let err =
            solve(&a, &b, &mut x, &SolverOptions { preconditioner: Preconditioner::TwoLevel, kernel: CgKernel::Faer, ..options }, false)
                .unwrap_err();
        assert!(err.to_string().contains("fused"), "{err}");
    }

    #[test]
    fn warm_start_from_the_solution_needs_no_iteration() {
        let (a, b) = real_ppe(0.45e-9);
        let options = SolverOptions::default();
        let mut x = vec![0.0; b.len()];
        solve(&a, &b, &mut x, &options, false).unwrap();
        let again = solve(&a, &b, &mut x, &options, false).unwrap();
        assert!(again.iterations <= 1, "{again:?}");
    }

    #[test]
    fn non_convergence_is_reported_with_the_measured_residual() {
        let (a, b) = real_ppe(0.45e-9);
        let mut x = vec![0.0; b.len()];
        let options =
            SolverOptions { preconditioner: Preconditioner::Jacobi, rel_tolerance: 1e-12, max_iterations: 3, ..Default::default() };
        let err = solve(&a, &b, &mut x, &options, false).unwrap_err();
        assert!(err.to_string().contains("did not reach"), "{err}");
    }

    /// `A` with the given diagonal and symmetric couplings `(i, j, a_ij)`, `i < j`.
    fn matrix(diagonal: &[f64], couplings: &[(usize, usize, f64)]) -> SymmetricCsr {
        let n = diagonal.len();
        let mut rows: Vec<Vec<(u32, f64)>> = diagonal.iter().enumerate().map(|(i, &d)| vec![(i as u32, d)]).collect();
        for &(i, j, v) in couplings {
            rows[i].push((j as u32, v));
            rows[j].push((i as u32, v));
        }
        let (mut ptr, mut idx, mut val) = (vec![0], vec![], vec![]);
        for mut row in rows {
            row.sort_by_key(|e| e.0);
            idx.extend(row.iter().map(|e| e.0));
            val.extend(row.iter().map(|e| e.1));
            ptr.push(idx.len());
        }
        SymmetricCsr::from_parts(n, ptr, idx, val)
    }

    /// One iteration allowed: not converged, with the limit, the tolerance, the residual measured
    /// after the solve (as in the stats of a converged one) and the unknown of the largest residual.
    #[test]
    fn one_iteration_does_not_converge_and_names_the_largest_residual() {
        let (a, b) = real_ppe(0.45e-9);
        for kernel in [CgKernel::Fused, CgKernel::Faer] {
            let options = SolverOptions { max_iterations: 1, rel_tolerance: 1e-12, kernel, two_level_above: None, ..Default::default() };
            let mut x = vec![0.0; b.len()];
            let err = solve(&a, &b, &mut x, &options, false).unwrap_err();
            let mut ax = vec![0.0; b.len()];
            a.multiply(&x, &mut ax, false);
            let r: Vec<f64> = b.iter().zip(&ax).map(|(bi, ai)| bi - ai).collect();
            let norm = |v: &[f64]| v.iter().map(|v| v * v).sum::<f64>().sqrt();
            let worst = (0..r.len()).fold(0, |w, i| if r[i].abs() > r[w].abs() { i } else { w });
            assert_eq!(
                err,
                SolverError::NotConverged {
                    iterations: 1,
                    tolerance: 1e-12,
                    relative_residual: norm(&r) / norm(&b),
                    unknowns: b.len(),
                    row: worst
                },
                "{kernel:?}"
            );
            assert!(norm(&r) / norm(&b) > 1e-3, "one iteration is far from the tolerance");
            assert_eq!(err.row(), Some(worst));
        }
    }

    /// A negative diagonal entry (row 13 of a 1-D Laplacian): the CG breaks down, naming that row,
    /// in its curvature with IC(0) (whose pivots stay positive) and, with the fused kernel, in the
    /// preconditioner with Jacobi (its entry 1/a_ii < 0).
    #[test]
    fn a_negative_diagonal_breaks_down_naming_its_row() {
        let mut diagonal = vec![2.01; 20];
        diagonal[13] = -10.0;
        let a = matrix(&diagonal, &(0..19).map(|i| (i, i + 1, -1.0)).collect::<Vec<_>>());
        let mut b = vec![0.0; 20];
        b[13] = 1.0;
        for kernel in [CgKernel::Fused, CgKernel::Faer] {
            let solve_with = |preconditioner| {
                let mut x = vec![0.0; 20];
                let options = SolverOptions { preconditioner, kernel, ..Default::default() };
                solve(&a, &b, &mut x, &options, false).unwrap_err()
            };
            assert_eq!(
                solve_with(Preconditioner::IncompleteCholesky),
                SolverError::NotPositiveDefinite { row: Some(13), unknowns: 20 },
                "{kernel:?}"
            );
            // faer's CG tests the curvature before the preconditioner
            let jacobi = match kernel {
                CgKernel::Fused => SolverError::PreconditionerNotPositiveDefinite { row: Some(13) },
                CgKernel::Faer => SolverError::NotPositiveDefinite { row: Some(13), unknowns: 20 },
            };
            assert_eq!(solve_with(Preconditioner::Jacobi), jacobi, "{kernel:?}");
        }
    }

    /// An indefinite matrix with a positive diagonal (rows 2 and 3 coupled by 2 > 1: eigenvalues 3
    /// and −1): no diagonal entry witnesses it, and the fused CG names the unknown whose term of
    /// `pᵀ A p` is negative. With b = (0, 0, 2, −1, 0) and Jacobi (z = r): p = b, A p = (0, 0, 0, 3, 0),
    /// pᵀ A p = −3 from row 3 alone. faer's CG does not say where.
    #[test]
    fn an_indefinite_matrix_breaks_down_at_its_negative_curvature() {
        let a = matrix(&[1.0; 5], &[(2, 3, 2.0)]);
        let b = [0.0, 0.0, 2.0, -1.0, 0.0];
        for (kernel, row) in [(CgKernel::Fused, Some(3)), (CgKernel::Faer, None)] {
            let mut x = vec![0.0; 5];
            let options = SolverOptions { preconditioner: Preconditioner::Jacobi, kernel, ..Default::default() };
            assert_eq!(solve(&a, &b, &mut x, &options, false), Err(SolverError::NotPositiveDefinite { row, unknowns: 5 }), "{kernel:?}");
        }
    }

    /// A NaN in the right-hand side: the residual is not finite at that unknown (before the enum
    /// this read "the preconditioner is not positive definite").
    #[test]
    fn a_non_finite_right_hand_side_is_named() {
        let a = banded(10, 1);
        let mut b = vec![1.0; 10];
        b[4] = f64::NAN;
        for preconditioner in [Preconditioner::Jacobi, Preconditioner::IncompleteCholesky, Preconditioner::TwoLevel] {
            let mut x = vec![0.0; 10];
            let options = SolverOptions { preconditioner, ..Default::default() };
            assert_eq!(
                solve(&a, &b, &mut x, &options, false),
                Err(SolverError::NonFiniteResidual { row: 4, unknowns: 10 }),
                "{preconditioner:?}"
            );
        }
    }

    /// The two-level solver on a 1-D Laplacian with one uncoupled row of negative diagonal: that row
    /// is an aggregate of its own whose coarse pivot `e_kk = a_ii < 0` stops the coarse
    /// factorisation, which names the aggregate and the row (wherever the fill-reducing ordering
    /// puts it).
    #[test]
    fn a_negative_coarse_pivot_names_its_aggregate_and_row() {
        for lone in [0, 4, 7, 10, 15, 23] {
            let mut diagonal = vec![2.01; 24];
            diagonal[lone] = -1.0;
            let couplings: Vec<_> = (0..23).filter(|&i| i + 1 != lone && i != lone).map(|i| (i, i + 1, -1.0)).collect();
            let a = matrix(&diagonal, &couplings);
            let mut workspace = Workspace::default();
            let mut x = vec![0.0; 24];
            let options = SolverOptions { preconditioner: Preconditioner::TwoLevel, ..Default::default() };
            let err = solve_with(&mut workspace, &a, &[1.0; 24], &mut x, &options, false).unwrap_err();
            let aggregates = workspace.deflation.aggregates();
            let aggregate = aggregates[lone] as usize;
            assert_eq!(aggregates.iter().filter(|&&k| k as usize == aggregate).count(), 1, "row {lone} alone");
            assert_eq!(
                err,
                SolverError::CoarseNotPositiveDefinite { aggregates: workspace.deflation.coarse_size(), aggregate, row: Some(lone) }
            );
            assert!(err.to_string().starts_with("the deflation's coarse matrix is not positive definite"), "{err}");
        }
    }

    /// As above with the negative row coupled to its neighbours: its aggregate is coupled to
    /// others, the fill-reducing ordering moves it, and the failure still names it (the other
    /// aggregates are diagonally dominant, so their pivots stay positive).
    #[test]
    fn a_negative_coarse_pivot_is_found_through_the_ordering() {
        for lone in [3, 11, 20, 28, 36] {
            let mut diagonal = vec![2.01; 40];
            diagonal[lone] = -10.0;
            let a = matrix(&diagonal, &(0..39).map(|i| (i, i + 1, -1.0)).collect::<Vec<_>>());
            assert_coarse_pivot_named(&a, &[1.0; 40], lone);
        }
    }

    /// Solves `a x = b` with the two-level preconditioner and checks that it fails at the coarse
    /// pivot of the aggregate of row `lone`, naming that aggregate and its first row.
    fn assert_coarse_pivot_named(a: &SymmetricCsr, b: &[f64], lone: usize) {
        let mut workspace = Workspace::default();
        let mut x = vec![0.0; b.len()];
        let options = SolverOptions { preconditioner: Preconditioner::TwoLevel, ..Default::default() };
        let err = solve_with(&mut workspace, a, b, &mut x, &options, false).unwrap_err();
        let aggregates = workspace.deflation.aggregates();
        let aggregate = aggregates[lone] as usize;
        let first = aggregates.iter().position(|&k| k as usize == aggregate);
        assert_eq!(
            err,
            SolverError::CoarseNotPositiveDefinite { aggregates: workspace.deflation.coarse_size(), aggregate, row: first },
            "row {lone}"
        );
    }

    /// The same on a 2-D five-point Laplacian of 120 × 120 unknowns (a coarse matrix of thousands
    /// of aggregates).
    #[test]
    fn a_negative_coarse_pivot_is_found_in_a_large_coarse_matrix() {
        let side = 120;
        let n = side * side;
        let mut couplings = vec![];
        for i in 0..side {
            for j in 0..side {
                let k = i * side + j;
                if j + 1 < side {
                    couplings.push((k, k + 1, -1.0));
                }
                if i + 1 < side {
                    couplings.push((k, k + side, -1.0));
                }
            }
        }
        for lone in [0, 61 * side + 17, n - 1] {
            let mut diagonal = vec![4.01; n];
            diagonal[lone] = -40.0;
            let a = matrix(&diagonal, &couplings);
            assert_coarse_pivot_named(&a, &vec![1.0; n], lone);
        }
    }

    /// The same in a 3-D pressure matrix made indefinite at one row (its coarse matrix is denser;
    /// faer still factors it simplicially, so the supernodal factorisation's pivot, counted from 0,
    /// is not exercised here).
    #[test]
    fn a_negative_coarse_pivot_is_found_in_a_3d_pressure_matrix() {
        let (a3, b3) = real_ppe_3d();
        let n = b3.len();
        for lone in [0, n / 3, n - 1] {
            let (ptr, idx, mut val) = a3.clone().into_parts();
            let at = ptr[lone] + a3.diagonal_position(lone);
            val[at] = -1e3 * val[at].abs();
            let a = SymmetricCsr::from_parts(n, ptr, idx, val);
            assert_coarse_pivot_named(&a, &b3, lone);
        }
    }

    /// The two-level solver with its fine level factored in blocks (of at most 400 rows: 5 blocks
    /// here) converges to faer's sparse Cholesky solution, as the other preconditioners do.
    #[test]
    fn block_factored_two_level_matches_sparse_cholesky() {
        let (a, b) = real_ppe(0.45e-9);
        let exact = a.to_faer().sp_cholesky(Side::Lower).expect("SPD").solve(faer::col::ColRef::from_slice(&b));
        let scale = exact.iter().map(|v| v * v).sum::<f64>().sqrt();
        let options = SolverOptions {
            preconditioner: Preconditioner::TwoLevel,
            rel_tolerance: 1e-10,
            block_factor_above: Some(0),
            block_rows: 400,
            ..Default::default()
        };
        let mut workspace = Workspace::default();
        let mut x = vec![0.0; b.len()];
        let stats = solve_with(&mut workspace, &a, &b, &mut x, &options, false).expect("converges");
        assert_eq!(workspace.blocks.blocks(), b.len().div_ceil(400));
        assert!(workspace.blocks.blocks() >= 4, "{} unknowns", b.len());
        assert!(stats.relative_residual <= 1e-10, "{stats:?}");
        let err = x.iter().zip(exact.iter()).map(|(u, v)| (u - v).powi(2)).sum::<f64>().sqrt();
        assert!(err <= 1e-6 * scale, "error {err:e} vs {scale:e}");
        // the option is for the two-level solver: MIC(0) alone stays whole
        let mic = SolverOptions { preconditioner: Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 }, ..options };
        let mut kept = Workspace::default();
        let (mut x1, mut x2) = (vec![0.0; b.len()], vec![0.0; b.len()]);
        let s1 = solve_with(&mut kept, &a, &b, &mut x1, &mic, false).unwrap();
        let s2 = solve(&a, &b, &mut x2, &SolverOptions { block_factor_above: None, ..mic }, false).unwrap();
        assert_eq!((s1, x1), (s2, x2));
        assert_eq!(kept.blocks.blocks(), 0);
    }

    /// With the block factor the solve is the same, bit for bit, sequential or on a pool of 1, 2
    /// or 3 threads (a 2-D dam break of 27k unknowns: the products and vector updates run in
    /// chunks on the threads too).
    #[test]
    fn block_factored_solve_does_not_depend_on_the_threads() {
        let eq = first_step(&dam_break_2d(0.00125, 4), 0.45e-9);
        let (a, b) = (&eq.matrix, &eq.rhs);
        assert!(b.len() > 4 * 4096, "{} unknowns: the parallel products need 16384", b.len());
        let options = SolverOptions { block_factor_above: Some(0), two_level_above: Some(0), ..Default::default() };
        assert_eq!(options.effective_preconditioner(a), Preconditioner::TwoLevel);
        let run = |threads: usize, parallel: bool| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut workspace = Workspace::default();
                let mut x = vec![0.0; b.len()];
                let stats = solve_with(&mut workspace, a, b, &mut x, &options, parallel).expect("converges");
                assert!(workspace.blocks.blocks() >= 4);
                (stats, x)
            })
        };
        let sequential = run(1, false);
        assert!(sequential.0.relative_residual <= 1e-8 * 1.5, "{:?}", sequential.0);
        for (threads, parallel) in [(1, true), (2, true), (3, true), (2, false)] {
            assert!(run(threads, parallel) == sequential, "{threads} threads, parallel {parallel}");
        }
    }

    #[test]
    fn the_two_level_preconditioner_with_faers_kernel_is_refused() {
        let a = banded(10, 1);
        let mut x = vec![0.0; 10];
        let options = SolverOptions { preconditioner: Preconditioner::TwoLevel, kernel: CgKernel::Faer, ..Default::default() };
        assert_eq!(solve(&a, &[1.0; 10], &mut x, &options, false), Err(SolverError::TwoLevelNeedsFusedKernel));
    }
}
