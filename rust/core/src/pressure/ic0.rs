//! Incomplete Cholesky factorisation with zero fill-in, IC(0), as a CG preconditioner.
//!
//! `A ≈ L Lᵀ` with `L` restricted to the lower-triangular pattern of `A` (Meijerink & van der Vorst
//! 1977). The paper's solver is ICCG; faer has no incomplete factorisation, so it is written here.
//! The PPE matrix is a symmetric M-matrix (positive diagonal, non-positive off-diagonal, weakly
//! diagonally dominant), for which IC(0) exists without breakdown.
//!
//! The factor is applied as `M⁻¹ = U⁻ᵀ D⁻¹ U⁻¹` with `L = U D^½`, `U` unit lower triangular: the
//! forward and the backward substitution then read the same values of `U` (so `M` is exactly
//! symmetric even when they are rounded to `f32`) and need no division. Both substitutions read
//! compressed rows (a sparse dot product per row, no scatter): the forward one the rows of `U`, the
//! backward one the rows of `Uᵀ`.

use super::matrix::{SymmetricCsr, sparse_dot};
use faer::dyn_stack::{MemStack, StackReq};
use faer::matrix_free::{LinOp, Precond};
use faer::{MatMut, MatRef, Par};

/// Storage type of the factor's off-diagonal values: `f32` halves the bytes the substitutions
/// stream; the preconditioner stays symmetric positive definite whatever the rounding.
pub trait FactorValue: Copy + Into<f64> + Send + Sync + std::fmt::Debug + 'static {
    fn from_f64(v: f64) -> Self;
    /// The values as `f32` if they are (for the AVX2 substitutions).
    fn as_f32(v: &[Self]) -> Option<&[f32]>;
}
impl FactorValue for f32 {
    #[inline]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn as_f32(v: &[Self]) -> Option<&[f32]> {
        Some(v)
    }
}
impl FactorValue for f64 {
    #[inline]
    fn from_f64(v: f64) -> Self {
        v
    }
    fn as_f32(_: &[Self]) -> Option<&[f32]> {
        None
    }
}

/// Strictly triangular rows: row `i` is `idx/val[ptr[i] + skip..ptr[i + 1]]`, indices ascending
/// (`skip` = 1 where each row's storage starts with a slot that is not part of it).
#[derive(Debug, Clone)]
struct Rows<T> {
    ptr: Vec<usize>,
    skip: usize,
    idx: Vec<u32>,
    val: Vec<T>,
}

/// The factor of IC(0) / MIC(0) as `U` (unit lower triangular, by rows and by columns) and `D⁻¹`.
#[derive(Debug, Clone)]
pub struct IncompleteCholesky<T: FactorValue = f32> {
    n: usize,
    /// `1 / l_ii²`.
    inv_diag: Vec<f64>,
    /// Rows of `U` without the unit diagonal: `u_ij`, `j < i`.
    lower: Rows<T>,
    /// Rows of `Uᵀ` without the unit diagonal: `u_ji`, `j > i`.
    upper: Rows<T>,
    nnz: usize,
    /// Work arrays of the factorisation, kept for [`IncompleteCholesky::refactor`].
    scratch: Scratch,
}

/// Work arrays of the factorisation (see `refactor`).
#[derive(Debug, Clone, Default)]
struct Scratch {
    largest: Vec<f64>,
    values: Vec<f64>,
    original: Vec<f64>,
    lo_pos: Vec<u32>,
    target: Vec<u32>,
    targets: Vec<u32>,
    next: Vec<usize>,
}

/// An f32 factor as plain arrays, to be kept in a checkpoint ([`IncompleteCholesky::to_arrays`],
/// [`IncompleteCholesky::from_arrays`]): `1/l_ii²`, and the rows of `U` and of `Uᵀ` as stored.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FactorArrays {
    pub inv_diag: Vec<f64>,
    pub lower_ptr: Vec<u64>,
    pub lower_idx: Vec<u32>,
    pub lower_val: Vec<f32>,
    pub upper_ptr: Vec<u64>,
    pub upper_idx: Vec<u32>,
    pub upper_val: Vec<f32>,
    pub nnz: u64,
}

impl IncompleteCholesky<f32> {
    /// The factor as plain arrays.
    pub fn to_arrays(&self) -> FactorArrays {
        let ptr = |r: &Rows<f32>| r.ptr.iter().map(|&p| p as u64).collect();
        FactorArrays {
            inv_diag: self.inv_diag.clone(),
            lower_ptr: ptr(&self.lower),
            lower_idx: self.lower.idx.clone(),
            lower_val: self.lower.val.clone(),
            upper_ptr: ptr(&self.upper),
            upper_idx: self.upper.idx.clone(),
            upper_val: self.upper.val.clone(),
            nnz: self.nnz as u64,
        }
    }

    /// The factor of [`IncompleteCholesky::to_arrays`], bit for bit; an error saying what does not
    /// fit where the arrays are not a factor's (offsets not ascending or out of range, a column
    /// out of range or not below its row in `U`, not above it in `Uᵀ`).
    pub fn from_arrays(a: FactorArrays) -> std::result::Result<Self, String> {
        let n = a.inv_diag.len();
        let rows = |name: &str, ptr: Vec<u64>, idx: Vec<u32>, val: Vec<f32>, skip: usize| -> std::result::Result<Rows<f32>, String> {
            if ptr.len() != n + 1 || idx.len() != val.len() || ptr[0] != 0 || ptr[n] as usize != idx.len() {
                return Err(format!("{name}: {} offsets for {n} rows and {} entries", ptr.len(), idx.len()));
            }
            let ptr: Vec<usize> = ptr.iter().map(|&p| p as usize).collect();
            for i in 0..n {
                if ptr[i] > ptr[i + 1] || ptr[i] + skip > ptr[i + 1] {
                    return Err(format!("{name}: row {i}'s offsets {}..{}", ptr[i], ptr[i + 1]));
                }
                let upper = skip == 1;
                if let Some(&j) =
                    idx[ptr[i] + skip..ptr[i + 1]].iter().find(|&&j| (j as usize >= n) || (upper != (j as usize > i)) || j as usize == i)
                {
                    return Err(format!("{name}: row {i} has column {j}"));
                }
            }
            Ok(Rows { ptr, skip, idx, val })
        };
        let lower = rows("lower", a.lower_ptr, a.lower_idx, a.lower_val, 0)?;
        let upper = rows("upper", a.upper_ptr, a.upper_idx, a.upper_val, 1)?;
        if a.inv_diag.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
            return Err("a pivot that is not positive".into());
        }
        Ok(IncompleteCholesky { n, inv_diag: a.inv_diag, lower, upper, nnz: a.nnz as usize, scratch: Scratch::default() })
    }
}

impl<T: FactorValue> IncompleteCholesky<T> {
    /// Factors `a`. A pivot that is not positive (impossible for an M-matrix, possible for other
    /// input) is replaced by the original diagonal, which keeps the preconditioner positive
    /// definite.
    ///
    /// `modification` ω ∈ [0, 1] makes it the modified (relaxed) factorisation MIC(0) of Gustafsson
    /// (1978): the fill-in that IC(0) drops is, times ω, subtracted from the diagonal instead, so
    /// that `L Lᵀ` keeps the row sums of `A` (ω = 1). For Poisson matrices this cuts the CG
    /// iterations from O(h⁻¹) to about O(h^-½); ω = 0 is plain IC(0).
    pub fn new(a: &SymmetricCsr, modification: f64) -> Self {
        Self::with_couplings(a, modification, 0)
    }

    /// [`IncompleteCholesky::new`] of `A` with at most about `couplings` off-diagonal entries per
    /// row (0: all of them). Where `A`'s rows hold more on average (3-D stencils: about 120), only
    /// the strongest are kept, by `|a_ij| / √(m_i m_j)` with `m_i` the largest off-diagonal of row
    /// `i`; the others are lumped into the diagonal (`a_ii += a_ij`, which keeps the row sums, as
    /// MIC does with the fill-in). The factorisation costs about the square of the row length, so
    /// in 3-D this trades a few more iterations for a much cheaper factor.
    pub fn with_couplings(a: &SymmetricCsr, modification: f64, couplings: usize) -> Self {
        let mut factor = Self::empty();
        factor.refactor(a, modification, couplings);
        factor
    }

    /// The factor of no rows, whose storage a [`IncompleteCholesky::refactor`] fills.
    pub fn empty() -> Self {
        let empty = |skip| Rows { ptr: Vec::new(), skip, idx: Vec::new(), val: Vec::new() };
        IncompleteCholesky { n: 0, inv_diag: Vec::new(), lower: empty(0), upper: empty(1), nnz: 0, scratch: Scratch::default() }
    }

    /// Takes the work arrays of `other`'s factorisation for this factor's next one (they hold
    /// nothing between factorisations): two factors kept side by side then hold one set of them
    /// (in 3-D about a sixth of a factor's memory). The factors themselves are unchanged.
    pub fn take_scratch(&mut self, other: &mut Self) {
        self.scratch = std::mem::take(&mut other.scratch);
    }

    /// [`IncompleteCholesky::with_couplings`] into this factor's storage: the same factor, without
    /// allocating once the arrays have grown to the size (a fresh factor per time step cost page
    /// faults on ~3 MB of new memory at 7k unknowns).
    pub fn refactor(&mut self, a: &SymmetricCsr, modification: f64, couplings: usize) {
        let n = a.nrows();
        let mut scratch = std::mem::take(&mut self.scratch);
        let mut largest = std::mem::take(&mut scratch.largest);
        largest.clear();
        if couplings > 0 && a.nnz() - n > couplings * n {
            largest.extend((0..n).map(|i| {
                let (cols, vals) = a.row(i);
                cols.iter().zip(vals).filter(|(j, _)| **j as usize != i).fold(0.0f64, |m, (_, v)| m.max(v.abs()))
            }));
        }
        let threshold = if largest.is_empty() { None } else { coupling_threshold(a, &largest, couplings) };
        // symmetric: a_ij = a_ji exactly, and the product of the two row maxima commutes
        let keep = |v: f64, i: usize, j: usize| threshold.is_none_or(|t| v * v >= t * (largest[i] * largest[j]));
        // the columns of L are the upper halves of A's rows (A is symmetric), diagonal first
        let nnz_l = (a.nnz() + n) / 2;
        let reuse = |mut v: Vec<u32>, capacity: usize| {
            v.clear();
            v.reserve(capacity);
            v
        };
        let mut col_ptr = std::mem::take(&mut self.upper.ptr);
        col_ptr.clear();
        col_ptr.push(0usize);
        let mut row_idx = reuse(std::mem::take(&mut self.upper.idx), nnz_l);
        let mut values = std::mem::take(&mut scratch.values);
        values.clear();
        values.reserve(nnz_l);
        let mut original = std::mem::take(&mut scratch.original);
        original.clear();
        // rows of U: the pattern of A's strict lower triangle
        let mut lo_ptr = std::mem::take(&mut self.lower.ptr);
        lo_ptr.clear();
        lo_ptr.push(0usize);
        let mut lo_idx = reuse(std::mem::take(&mut self.lower.idx), nnz_l - n);
        for j in 0..n {
            let (cols, vals) = a.row(j);
            let d = a.diagonal_position(j);
            if threshold.is_none() {
                row_idx.extend_from_slice(&cols[d..]);
                values.extend_from_slice(&vals[d..]);
                original.push(vals[d]);
                lo_idx.extend_from_slice(&cols[..d]);
            } else {
                let mut diagonal = vals[d];
                for (&k, &v) in cols[..d].iter().zip(&vals[..d]) {
                    if keep(v, j, k as usize) {
                        lo_idx.push(k);
                    } else {
                        diagonal += v;
                    }
                }
                let slot = values.len();
                row_idx.push(j as u32);
                values.push(0.0);
                for (&i, &v) in cols[d + 1..].iter().zip(&vals[d + 1..]) {
                    if keep(v, j, i as usize) {
                        row_idx.push(i);
                        values.push(v);
                    } else {
                        diagonal += v;
                    }
                }
                values[slot] = diagonal;
                original.push(diagonal);
            }
            col_ptr.push(row_idx.len());
            lo_ptr.push(lo_idx.len());
        }
        // where each entry of U's rows sits in the column storage (found during the elimination)
        let mut lo_pos = std::mem::take(&mut scratch.lo_pos);
        lo_pos.clear();
        lo_pos.resize(lo_idx.len(), 0);
        // Left-looking elimination restricted to the pattern: column j receives the updates of
        // the columns k < j with l_jk ≠ 0 (the lower pattern of A's row j), each read from its row
        // j on (`next[k]`; rows of a column are visited in ascending order). While column j is
        // built, `target[r]` is the storage index of row r in column j, or, for rows outside
        // column j's pattern, the index of r's own diagonal (where MIC puts the dropped fill-in)
        // with the high bit set; it is reset afterwards.
        // the high bit of a target marks a row outside the pattern (its target is its diagonal)
        const OUTSIDE: u32 = 1 << 31;
        assert!(values.len() < OUTSIDE as usize, "factor too large for 31-bit positions");
        let mut target = reuse(std::mem::take(&mut scratch.target), n);
        target.extend(col_ptr[..n].iter().map(|&p| p as u32 | OUTSIDE));
        let mut next = std::mem::take(&mut scratch.next);
        next.clear();
        next.extend(col_ptr[..n].iter().map(|&p| p + 1));
        // the targets of one column's updates, gathered before the updates: the chain of
        // dependent loads (row index → target → value) no longer sits in the loop that updates
        // the values, which the CPU then overlaps (the same operations: the same factor; the
        // factor of the dam break's 3.5k unknowns in 0.93-1.00 ms instead of 1.26-1.28,
        // `cargo run --release --example precond -- factor`)
        let longest = col_ptr.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0);
        let mut targets = std::mem::take(&mut scratch.targets);
        targets.clear();
        targets.resize(longest, 0);
        for j in 0..n {
            let (js, je) = (col_ptr[j], col_ptr[j + 1]);
            for (q, &r) in row_idx[js + 1..je].iter().enumerate() {
                target[r as usize] = (js + 1 + q) as u32;
            }
            let mut dropped = 0.0;
            for q in lo_ptr[j]..lo_ptr[j + 1] {
                let k = lo_idx[q] as usize;
                let p = next[k];
                debug_assert_eq!(row_idx[p] as usize, j);
                next[k] = p + 1;
                lo_pos[q] = p as u32;
                let ljk = values[p];
                values[js] -= ljk * ljk;
                let end = col_ptr[k + 1];
                debug_assert!(end <= values.len() && p < end);
                // the targets first (independent loads), then the updates
                for (slot, p2) in (p + 1..end).enumerate() {
                    // SAFETY: p2 < values.len() = row_idx.len(); row indices are < n; the buffer
                    // holds the longest column
                    unsafe { *targets.get_unchecked_mut(slot) = *target.get_unchecked(*row_idx.get_unchecked(p2) as usize) };
                }
                for (slot, p2) in (p + 1..end).enumerate() {
                    // SAFETY: p2 < col_ptr[n] = values.len() = row_idx.len(); row indices are < n
                    // (from the checked matrix); targets are storage indices (< values.len())
                    unsafe {
                        let update = *values.get_unchecked(p2) * ljk;
                        let t = *targets.get_unchecked(slot);
                        let outside = (t >> 31) as f64;
                        let t = (t & !OUTSIDE) as usize;
                        *values.get_unchecked_mut(t) -= (1.0 - outside * (1.0 - modification)) * update;
                        dropped += outside * update;
                    }
                }
            }
            values[js] -= modification * dropped;
            for &r in &row_idx[js + 1..je] {
                target[r as usize] = col_ptr[r as usize] as u32 | OUTSIDE;
            }
            let pivot = if values[js] > 0.0 { values[js] } else { original[j].abs().max(f64::MIN_POSITIVE) };
            let d = pivot.sqrt();
            values[js] = d;
            let inv = 1.0 / d;
            for v in &mut values[js + 1..je] {
                *v *= inv;
            }
        }
        // U = L D^-½ (u_ij = l_ij / l_jj): by columns (the rows of Uᵀ) in the column storage, its
        // diagonal slots skipped; by rows gathered from there
        let mut inv_diag = std::mem::take(&mut self.inv_diag);
        inv_diag.clear();
        let mut up_val = std::mem::take(&mut self.upper.val);
        up_val.clear();
        for j in 0..n {
            let (start, end) = (col_ptr[j], col_ptr[j + 1]);
            let inv = 1.0 / values[start];
            inv_diag.push(inv * inv);
            up_val.push(T::from_f64(0.0));
            up_val.extend(values[start + 1..end].iter().map(|&v| T::from_f64(v * inv)));
        }
        let mut lo_val = std::mem::take(&mut self.lower.val);
        lo_val.clear();
        lo_val.extend(lo_pos.iter().map(|&p| up_val[p as usize]));
        self.n = n;
        self.nnz = lo_idx.len();
        self.inv_diag = inv_diag;
        self.lower = Rows { ptr: lo_ptr, skip: 0, idx: lo_idx, val: lo_val };
        self.upper = Rows { ptr: col_ptr, skip: 1, idx: row_idx, val: up_val };
        self.scratch = Scratch { largest, values, original, lo_pos, target, targets, next };
    }

    /// `x ← (L Lᵀ)⁻¹ x`: `x ← U⁻¹ x`, then `x ← U⁻ᵀ D⁻¹ x`.
    ///
    /// Each row's dot product leaves out its most recently computed unknown and adds it last, so
    /// that the chain from one row to the next is one multiply-subtract.
    pub fn solve_in_place(&self, x: &mut [f64]) {
        assert_eq!(x.len(), self.n);
        let (lo, up) = (&self.lower, &self.upper);
        // SAFETY: the factor's indices come from a checked `SymmetricCsr` of order n = x.len(), its
        // row pointers are monotone and end at the arrays' lengths (built by `new`)
        unsafe {
            for i in 0..self.n {
                let (s, e) = (*lo.ptr.get_unchecked(i) + lo.skip, *lo.ptr.get_unchecked(i + 1));
                if s == e {
                    continue;
                }
                let rest = sparse_dot(lo.idx.get_unchecked(s..e - 1), lo.val.get_unchecked(s..e - 1), x);
                let last = (*lo.val.get_unchecked(e - 1)).into() * *x.get_unchecked(*lo.idx.get_unchecked(e - 1) as usize);
                let xi = x.get_unchecked_mut(i);
                *xi = (*xi - rest) - last;
            }
            for i in (0..self.n).rev() {
                let (s, e) = (*up.ptr.get_unchecked(i) + up.skip, *up.ptr.get_unchecked(i + 1));
                let scaled = *x.get_unchecked(i) * *self.inv_diag.get_unchecked(i);
                let xi = if s == e {
                    scaled
                } else {
                    let rest = sparse_dot(up.idx.get_unchecked(s + 1..e), up.val.get_unchecked(s + 1..e), x);
                    let first = (*up.val.get_unchecked(s)).into() * *x.get_unchecked(*up.idx.get_unchecked(s) as usize);
                    (scaled - rest) - first
                };
                *x.get_unchecked_mut(i) = xi;
            }
        }
    }

    /// `z = (L Lᵀ)⁻¹ r`, returns `rᵀ z`: [`IncompleteCholesky::solve_in_place`] without the copy,
    /// the dot product taken in the backward substitution; with an `f32` factor on a CPU with
    /// AVX2 the rows' sparse dot products use 4-wide gathers (summed in another order: the same to
    /// rounding).
    pub fn solve_dot(&self, r: &[f64], z: &mut [f64]) -> f64 {
        assert_eq!(r.len(), self.n);
        assert_eq!(z.len(), self.n);
        #[cfg(target_arch = "x86_64")]
        if let (Some(lo), Some(up)) = (T::as_f32(&self.lower.val), T::as_f32(&self.upper.val)) {
            if super::matrix::simd::has_avx2() {
                // SAFETY: AVX2 and FMA present; the factor's invariants as in `solve_in_place`
                return unsafe { self.solve_dot_avx2(lo, up, r, z) };
            }
        }
        // SAFETY: as in `solve_in_place`, and r.len() = z.len() = n
        unsafe { self.solve_dot_with(&self.lower.val, &self.upper.val, r, z, |i, v, x| sparse_dot(i, v, x)) }
    }

    /// [`IncompleteCholesky::solve_dot`] with AVX2 sparse dot products.
    ///
    /// # Safety
    /// AVX2 and FMA present; `lo`/`up` are the factor's values; `r.len() = z.len() = n`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn solve_dot_avx2(&self, lo: &[f32], up: &[f32], r: &[f64], z: &mut [f64]) -> f64 {
        // SAFETY: the caller's promise
        unsafe { self.solve_dot_with(lo, up, r, z, |i, v, x| super::matrix::simd::dot_f32(i, v, x)) }
    }

    /// The substitutions of [`IncompleteCholesky::solve_dot`] with the factor's values `lo_val`,
    /// `up_val` (those of `lower`, `upper`, possibly reinterpreted) and a sparse dot product `dot`.
    ///
    /// # Safety
    /// `r.len() = z.len() = n`; `lo_val`/`up_val` as long as the factor's; `dot` reads `x` at the
    /// indices given (all `< n`).
    #[inline(always)]
    unsafe fn solve_dot_with<V: Copy + Into<f64>>(
        &self,
        lo_val: &[V],
        up_val: &[V],
        r: &[f64],
        z: &mut [f64],
        dot: impl Fn(&[u32], &[V], &[f64]) -> f64,
    ) -> f64 {
        let (lo, up) = (&self.lower, &self.upper);
        debug_assert!(lo_val.len() == lo.val.len() && up_val.len() == up.val.len() && r.len() == self.n && z.len() == self.n);
        let mut rz = 0.0;
        unsafe {
            for i in 0..self.n {
                let (s, e) = (*lo.ptr.get_unchecked(i) + lo.skip, *lo.ptr.get_unchecked(i + 1));
                let ri = *r.get_unchecked(i);
                *z.get_unchecked_mut(i) = if s == e {
                    ri
                } else {
                    let rest = dot(lo.idx.get_unchecked(s..e - 1), lo_val.get_unchecked(s..e - 1), z);
                    let last = (*lo_val.get_unchecked(e - 1)).into() * *z.get_unchecked(*lo.idx.get_unchecked(e - 1) as usize);
                    (ri - rest) - last
                };
            }
            for i in (0..self.n).rev() {
                let (s, e) = (*up.ptr.get_unchecked(i) + up.skip, *up.ptr.get_unchecked(i + 1));
                let scaled = *z.get_unchecked(i) * *self.inv_diag.get_unchecked(i);
                let zi = if s == e {
                    scaled
                } else {
                    let rest = dot(up.idx.get_unchecked(s + 1..e), up_val.get_unchecked(s + 1..e), z);
                    let first = (*up_val.get_unchecked(s)).into() * *z.get_unchecked(*up.idx.get_unchecked(s) as usize);
                    (scaled - rest) - first
                };
                *z.get_unchecked_mut(i) = zi;
                rz += zi * *r.get_unchecked(i);
            }
        }
        rz
    }

    /// The forward substitution of [`IncompleteCholesky::solve_dot`], `x ← U⁻¹ x`, for `rows` only,
    /// in place (row `i` reads the `x_j` of its row of `U`, `j < i`): the same operations, so the
    /// rows of a partition substituted in an order that respects those reads give `solve_dot`'s
    /// forward result bit for bit.
    ///
    /// # Safety
    /// `x` is valid for reads and writes of `n` entries; while this runs no other thread writes
    /// the entries it reads or touches those of `rows`.
    pub(crate) unsafe fn forward_rows(&self, x: *mut f64, rows: std::ops::Range<usize>) {
        assert!(rows.end <= self.n);
        #[cfg(target_arch = "x86_64")]
        if let Some(lo) = T::as_f32(&self.lower.val) {
            if super::matrix::simd::has_avx2() {
                // SAFETY: AVX2 and FMA present; the caller's promise
                return unsafe { self.forward_rows_avx2(lo, x, rows) };
            }
        }
        // SAFETY: the caller's promise; the factor's indices are < n
        unsafe { self.forward_rows_with(&self.lower.val, x, rows, |i, v, x| super::matrix::sparse_dot_at(i, v, x)) }
    }

    /// The backward substitution of [`IncompleteCholesky::solve_dot`], `x ← U⁻ᵀ D⁻¹ x`, for `rows`
    /// only (row `i` reads the `x_j` of its row of `Uᵀ`, `j > i`), as [`IncompleteCholesky::forward_rows`].
    ///
    /// # Safety
    /// As [`IncompleteCholesky::forward_rows`].
    pub(crate) unsafe fn backward_rows(&self, x: *mut f64, rows: std::ops::Range<usize>) {
        assert!(rows.end <= self.n);
        #[cfg(target_arch = "x86_64")]
        if let Some(up) = T::as_f32(&self.upper.val) {
            if super::matrix::simd::has_avx2() {
                // SAFETY: AVX2 and FMA present; the caller's promise
                return unsafe { self.backward_rows_avx2(up, x, rows) };
            }
        }
        // SAFETY: the caller's promise; the factor's indices are < n
        unsafe { self.backward_rows_with(&self.upper.val, x, rows, |i, v, x| super::matrix::sparse_dot_at(i, v, x)) }
    }

    /// # Safety
    /// AVX2 and FMA present; as [`IncompleteCholesky::forward_rows`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn forward_rows_avx2(&self, lo: &[f32], x: *mut f64, rows: std::ops::Range<usize>) {
        // SAFETY: the caller's promise
        unsafe { self.forward_rows_with(lo, x, rows, |i, v, x| super::matrix::simd::dot_f32_at(i, v, x)) }
    }

    /// # Safety
    /// AVX2 and FMA present; as [`IncompleteCholesky::forward_rows`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn backward_rows_avx2(&self, up: &[f32], x: *mut f64, rows: std::ops::Range<usize>) {
        // SAFETY: the caller's promise
        unsafe { self.backward_rows_with(up, x, rows, |i, v, x| super::matrix::simd::dot_f32_at(i, v, x)) }
    }

    /// # Safety
    /// As [`IncompleteCholesky::forward_rows`]; `lo_val` as long as the factor's; `dot` reads
    /// `x` at the indices given.
    #[inline(always)]
    unsafe fn forward_rows_with<V: Copy + Into<f64>>(
        &self,
        lo_val: &[V],
        x: *mut f64,
        rows: std::ops::Range<usize>,
        dot: impl Fn(&[u32], &[V], *const f64) -> f64,
    ) {
        let lo = &self.lower;
        debug_assert_eq!(lo_val.len(), lo.val.len());
        unsafe {
            for i in rows {
                let (s, e) = (*lo.ptr.get_unchecked(i) + lo.skip, *lo.ptr.get_unchecked(i + 1));
                if s == e {
                    continue;
                }
                let rest = dot(lo.idx.get_unchecked(s..e - 1), lo_val.get_unchecked(s..e - 1), x);
                let last = (*lo_val.get_unchecked(e - 1)).into() * *x.add(*lo.idx.get_unchecked(e - 1) as usize);
                *x.add(i) = (*x.add(i) - rest) - last;
            }
        }
    }

    /// # Safety
    /// As [`IncompleteCholesky::forward_rows_with`], with `up_val`.
    #[inline(always)]
    unsafe fn backward_rows_with<V: Copy + Into<f64>>(
        &self,
        up_val: &[V],
        x: *mut f64,
        rows: std::ops::Range<usize>,
        dot: impl Fn(&[u32], &[V], *const f64) -> f64,
    ) {
        let up = &self.upper;
        debug_assert_eq!(up_val.len(), up.val.len());
        unsafe {
            for i in rows.rev() {
                let (s, e) = (*up.ptr.get_unchecked(i) + up.skip, *up.ptr.get_unchecked(i + 1));
                let scaled = *x.add(i) * *self.inv_diag.get_unchecked(i);
                *x.add(i) = if s == e {
                    scaled
                } else {
                    let rest = dot(up.idx.get_unchecked(s + 1..e), up_val.get_unchecked(s + 1..e), x);
                    let first = (*up_val.get_unchecked(s)).into() * *x.add(*up.idx.get_unchecked(s) as usize);
                    (scaled - rest) - first
                };
            }
        }
    }

    /// Off-diagonal entries of `U`.
    pub fn nnz(&self) -> usize {
        self.nnz
    }
}

/// The strength `a_ij² / (m_i m_j)` from which on at most `couplings` off-diagonal entries per row
/// remain on average (a histogram of the strengths, which lie in [0, 1]); `None` if all remain.
fn coupling_threshold(a: &SymmetricCsr, largest: &[f64], couplings: usize) -> Option<f64> {
    const BINS: usize = 4096;
    let mut histogram = vec![0usize; BINS];
    for i in 0..a.nrows() {
        let (cols, vals) = a.row(i);
        for (&j, &v) in cols.iter().zip(vals) {
            if j as usize != i {
                let s = v * v / (largest[i] * largest[j as usize]);
                histogram[((s * BINS as f64) as usize).min(BINS - 1)] += 1;
            }
        }
    }
    let wanted = couplings * a.nrows();
    let mut count = 0;
    for b in (0..BINS).rev() {
        if count + histogram[b] > wanted {
            return Some((b + 1) as f64 / BINS as f64);
        }
        count += histogram[b];
    }
    None
}

pub(crate) fn column(m: MatRef<'_, f64>) -> &[f64] {
    m.col(0).try_as_col_major().expect("contiguous column").as_slice()
}

pub(crate) fn column_mut(m: MatMut<'_, f64>) -> &mut [f64] {
    m.col_mut(0).try_as_col_major_mut().expect("contiguous column").as_slice_mut()
}

impl<T: FactorValue> LinOp<f64> for IncompleteCholesky<T> {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.n
    }
    fn ncols(&self) -> usize {
        self.n
    }
    fn apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _par: Par, _stack: &mut MemStack) {
        assert_eq!(rhs.ncols(), 1, "one right-hand side");
        let out = column_mut(out);
        out.copy_from_slice(column(rhs));
        self.solve_in_place(out);
    }
    fn conj_apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, par: Par, stack: &mut MemStack) {
        self.apply(out, rhs, par, stack) // real and symmetric
    }
}

impl<T: FactorValue> Precond<f64> for IncompleteCholesky<T> {}

#[cfg(test)]
mod tests {
    use super::*;

    /// 5-point Laplacian on an m × m grid plus a small shift.
    fn laplacian(m: usize) -> SymmetricCsr {
        let n = m * m;
        let (mut ptr, mut idx, mut val) = (vec![0], vec![], vec![]);
        for i in 0..n {
            let (x, y) = (i % m, i / m);
            let mut row = vec![(i, 4.01)];
            if y > 0 {
                row.push((i - m, -1.0));
            }
            if x > 0 {
                row.push((i - 1, -1.0));
            }
            if x + 1 < m {
                row.push((i + 1, -1.0));
            }
            if y + 1 < m {
                row.push((i + m, -1.0));
            }
            row.sort_by_key(|e| e.0);
            for (j, v) in row {
                idx.push(j as u32);
                val.push(v);
            }
            ptr.push(idx.len());
        }
        SymmetricCsr::from_parts(n, ptr, idx, val)
    }

    /// On a tridiagonal matrix IC(0) drops nothing: it is the exact Cholesky factor.
    #[test]
    fn exact_on_a_tridiagonal_matrix() {
        let n: usize = 30;
        let (mut ptr, mut idx, mut val) = (vec![0], vec![], vec![]);
        for i in 0..n {
            for j in i.saturating_sub(1)..(i + 2).min(n) {
                idx.push(j as u32);
                val.push(if i == j { 2.5 } else { -1.0 });
            }
            ptr.push(idx.len());
        }
        let a = SymmetricCsr::from_parts(n, ptr, idx, val);
        let ic = IncompleteCholesky::<f64>::new(&a, 0.0);
        let b: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
        let mut x = b.clone();
        ic.solve_in_place(&mut x);
        let mut ax = vec![0.0; n];
        a.multiply(&x, &mut ax, false);
        for i in 0..n {
            assert!((ax[i] - b[i]).abs() < 1e-12, "{i}: {} vs {}", ax[i], b[i]);
        }
    }

    /// MIC(0) with ω = 1 keeps the row sums: `L Lᵀ 1 = A 1`, i.e. `M⁻¹ (A 1) = 1`.
    #[test]
    fn modified_factor_keeps_row_sums() {
        let a = laplacian(12);
        let n = a.nrows();
        let mut a1 = vec![0.0; n];
        a.multiply(&vec![1.0; n], &mut a1, false);
        let ic = IncompleteCholesky::<f64>::new(&a, 1.0);
        ic.solve_in_place(&mut a1);
        for v in a1 {
            assert!((v - 1.0).abs() < 1e-10, "{v}");
        }
    }

    /// 27-point stencil on an m³ grid (26 couplings per interior row), weights falling with distance.
    fn box_stencil(m: usize) -> SymmetricCsr {
        let n = m * m * m;
        let (mut ptr, mut idx, mut val) = (vec![0], vec![], vec![]);
        for i in 0..n {
            let (x, y, z) = ((i % m) as i64, ((i / m) % m) as i64, (i / (m * m)) as i64);
            let mut row = vec![];
            let mut diagonal = 0.01;
            for dz in -1..=1i64 {
                for dy in -1..=1i64 {
                    for dx in -1..=1i64 {
                        let (a, b, c) = (x + dx, y + dy, z + dz);
                        let d2 = dx * dx + dy * dy + dz * dz;
                        if d2 == 0 || a < 0 || b < 0 || c < 0 || a >= m as i64 || b >= m as i64 || c >= m as i64 {
                            continue;
                        }
                        let w = 1.0 / d2 as f64;
                        diagonal += w;
                        row.push(((a + b * m as i64 + c * (m * m) as i64) as u32, -w));
                    }
                }
            }
            row.push((i as u32, diagonal));
            row.sort_by_key(|e| e.0);
            for (j, v) in row {
                idx.push(j);
                val.push(v);
            }
            ptr.push(idx.len());
        }
        SymmetricCsr::from_parts(n, ptr, idx, val)
    }

    /// With couplings dropped the lumping keeps the row sums, and MIC(0) with ω = 1 keeps those:
    /// `M⁻¹ (A 1) = 1` still; and the factor holds fewer entries.
    #[test]
    fn fewer_couplings_keep_the_row_sums() {
        let a = box_stencil(7);
        let n = a.nrows();
        let mut a1 = vec![0.0; n];
        a.multiply(&vec![1.0; n], &mut a1, false);
        let full = IncompleteCholesky::<f64>::new(&a, 1.0);
        let lumped = IncompleteCholesky::<f64>::with_couplings(&a, 1.0, 8);
        assert!(lumped.nnz() < full.nnz() / 2, "{} vs {}", lumped.nnz(), full.nnz());
        assert!(lumped.nnz() <= 8 * n / 2, "{} entries for {n} rows", lumped.nnz());
        lumped.solve_in_place(&mut a1);
        for v in a1 {
            assert!((v - 1.0).abs() < 1e-10, "{v}");
        }
        // a budget above the rows' length changes nothing
        let same = IncompleteCholesky::<f64>::with_couplings(&a, 1.0, 30);
        assert_eq!(same.nnz(), full.nnz());
    }

    /// A factor rebuilt in the storage of another (larger, then smaller matrix) is the fresh one.
    #[test]
    fn refactor_reuses_storage_and_gives_the_same_factor() {
        let (small, large) = (laplacian(6), box_stencil(5));
        let mut reused = IncompleteCholesky::<f32>::with_couplings(&large, 0.97, 8);
        for (a, couplings) in [(&small, 0), (&large, 8), (&small, 0), (&large, 0)] {
            reused.refactor(a, 0.97, couplings);
            let fresh = IncompleteCholesky::<f32>::with_couplings(a, 0.97, couplings);
            assert_eq!(reused.nnz(), fresh.nnz());
            let x: Vec<f64> = (0..a.nrows()).map(|i| (i as f64 * 0.37).sin()).collect();
            let (mut y1, mut y2) = (x.clone(), x.clone());
            reused.solve_in_place(&mut y1);
            fresh.solve_in_place(&mut y2);
            assert_eq!(y1, y2);
        }
    }

    /// The f32 factor is the f64 one to f32 precision, and exactly symmetric: xᵀ M⁻¹ y = yᵀ M⁻¹ x.
    #[test]
    fn single_precision_factor_is_symmetric_and_close() {
        let a = laplacian(10);
        let n = a.nrows();
        let (ic32, ic64) = (IncompleteCholesky::<f32>::new(&a, 0.97), IncompleteCholesky::<f64>::new(&a, 0.97));
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let y: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
        let (mut mx, mut my, mut mx64) = (x.clone(), y.clone(), x.clone());
        ic32.solve_in_place(&mut mx);
        ic32.solve_in_place(&mut my);
        ic64.solve_in_place(&mut mx64);
        let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
        assert!((dot(&y, &mx) - dot(&x, &my)).abs() < 1e-12 * dot(&x, &mx).abs());
        let err = mx.iter().zip(&mx64).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        assert!(err < 1e-5 * dot(&mx64, &mx64).sqrt(), "{err}");
        assert!(dot(&x, &mx) > 0.0);
        // solve_dot is solve_in_place into another vector (to rounding: AVX2 sums in another
        // order), with rᵀ z
        let mut z = vec![0.0; n];
        let rz = ic32.solve_dot(&x, &mut z);
        let diff = z.iter().zip(&mx).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        assert!(diff <= 1e-13 * dot(&mx, &mx).sqrt(), "{diff}");
        assert!((rz - dot(&x, &z)).abs() <= 1e-12 * rz.abs());
        let mut z64 = vec![0.0; n];
        ic64.solve_dot(&x, &mut z64);
        assert_eq!(z64, mx64);
    }
}
