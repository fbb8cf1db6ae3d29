//! A compact symmetric sparse matrix for the pressure equation.
//!
//! The CG spends its time streaming the matrix: faer's `SparseColMat<usize, f64>` moves 16 bytes per
//! nonzero, this one 12 (`u32` column indices, `f64` values). The matrix is symmetric, so its rows
//! are its columns and one compressed-row array serves both. Row `i` holds its column indices in
//! ascending order, the diagonal included.

use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use rayon::prelude::*;

/// Symmetric sparse matrix in compressed rows with sorted `u32` column indices.
///
/// Invariants (checked by [`SymmetricCsr::from_parts`]): `row_ptr` has `n + 1` non-decreasing entries
/// from 0 to `nnz`; every column index is `< n`; indices are strictly ascending within a row; every
/// row stores its diagonal. Symmetry of the values is the caller's promise (checked in debug builds).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SymmetricCsr {
    n: usize,
    row_ptr: Vec<usize>,
    col_idx: Vec<u32>,
    values: Vec<f64>,
}

impl SymmetricCsr {
    /// Builds the matrix from its compressed rows, checking the invariants (panics otherwise).
    pub fn from_parts(n: usize, row_ptr: Vec<usize>, col_idx: Vec<u32>, values: Vec<f64>) -> Self {
        assert!(n < i32::MAX as usize, "{n} rows do not fit 31-bit indices");
        assert_eq!(row_ptr.len(), n + 1, "row_ptr must have n + 1 entries");
        assert_eq!(row_ptr[0], 0);
        assert_eq!(row_ptr[n], col_idx.len(), "row_ptr must end at nnz");
        assert_eq!(col_idx.len(), values.len());
        for i in 0..n {
            let (start, end) = (row_ptr[i], row_ptr[i + 1]);
            assert!(start <= end, "row_ptr must not decrease (row {i})");
            let row = &col_idx[start..end];
            assert!(row.windows(2).all(|w| w[0] < w[1]), "column indices of row {i} must be strictly ascending");
            assert!(row.last().is_none_or(|&j| (j as usize) < n), "column index out of range in row {i}");
            assert!(row.binary_search(&(i as u32)).is_ok(), "row {i} must store its diagonal");
        }
        let a = SymmetricCsr { n, row_ptr, col_idx, values };
        debug_assert!(a.is_symmetric(), "the matrix must be symmetric");
        a
    }

    /// [`SymmetricCsr::from_parts`] for the assembly, which builds sorted rows with their diagonal:
    /// checks in release builds only what memory safety needs (the shape of `row_ptr`, indices
    /// `< n`), the rest in debug builds.
    pub(crate) fn from_sorted_rows(n: usize, row_ptr: Vec<usize>, col_idx: Vec<u32>, values: Vec<f64>) -> Self {
        if cfg!(debug_assertions) {
            return Self::from_parts(n, row_ptr, col_idx, values);
        }
        assert!(n < i32::MAX as usize, "{n} rows do not fit 31-bit indices");
        assert!(row_ptr.len() == n + 1 && row_ptr[0] == 0 && row_ptr[n] == col_idx.len() && col_idx.len() == values.len());
        assert!(row_ptr.windows(2).all(|w| w[0] <= w[1]), "row_ptr must not decrease");
        assert!(col_idx.iter().fold(0, |m, &j| m.max(j)) < n.max(1) as u32, "column index out of range");
        SymmetricCsr { n, row_ptr, col_idx, values }
    }

    /// The compressed rows (`row_ptr`, `col_idx`, `values`), to reuse their storage.
    pub fn into_parts(self) -> (Vec<usize>, Vec<u32>, Vec<f64>) {
        (self.row_ptr, self.col_idx, self.values)
    }

    pub fn nrows(&self) -> usize {
        self.n
    }
    pub fn ncols(&self) -> usize {
        self.n
    }
    /// Stored entries, both triangles and the diagonal.
    pub fn nnz(&self) -> usize {
        self.col_idx.len()
    }
    pub fn row_ptr(&self) -> &[usize] {
        &self.row_ptr
    }
    pub fn col_idx(&self) -> &[u32] {
        &self.col_idx
    }
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Column indices and values of row `i` (= column `i`).
    #[inline]
    pub fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let (start, end) = (self.row_ptr[i], self.row_ptr[i + 1]);
        (&self.col_idx[start..end], &self.values[start..end])
    }

    /// Position of the diagonal within row `i` (relative to the row's start).
    #[inline]
    pub fn diagonal_position(&self, i: usize) -> usize {
        self.row(i).0.partition_point(|&j| (j as usize) < i)
    }

    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.n).map(|i| self.row(i).1[self.diagonal_position(i)]).collect()
    }

    fn is_symmetric(&self) -> bool {
        (0..self.n).all(|i| {
            let (cols, vals) = self.row(i);
            cols.iter().zip(vals).all(|(&j, &v)| {
                let (cj, vj) = self.row(j as usize);
                cj.binary_search(&(i as u32)).is_ok_and(|k| vj[k] == v)
            })
        })
    }

    /// The same matrix as faer's CSC type (row indices sorted within columns), e.g. for
    /// `sp_cholesky`.
    pub fn to_faer(&self) -> SparseColMat<usize, f64> {
        let row_idx = self.col_idx.iter().map(|&j| j as usize).collect();
        let symbolic = SymbolicSparseColMat::new_checked(self.n, self.n, self.row_ptr.clone(), None, row_idx);
        SparseColMat::new(symbolic, self.values.clone())
    }

    /// `y = A x`, by rows, in parallel when asked and the matrix is large enough to pay.
    pub fn multiply(&self, x: &[f64], y: &mut [f64], parallel: bool) {
        assert_eq!(x.len(), self.n);
        assert_eq!(y.len(), self.n);
        if parallel && self.n >= PARALLEL_PRODUCT_ROWS {
            self.multiply_on_threads(x, y);
        } else {
            self.multiply_rows(0, x, y);
        }
    }

    /// `y = A x` on the threads of the caller's pool, in pieces of rows a few per thread (each row
    /// is computed alone, so any cut gives the same `y`): pieces of fixed length left one thread
    /// with 3 of 5 (3-D, 20k rows) or 4 of 7 (2-D, 27k).
    fn multiply_on_threads(&self, x: &[f64], y: &mut [f64]) {
        let piece = self.n.div_ceil(4 * rayon::current_num_threads()).max(1024);
        y.par_chunks_mut(piece).enumerate().for_each(|(c, ys)| self.multiply_rows(c * piece, x, ys));
    }

    /// `y = A x` and returns `xᵀ A x`: the product of a CG iteration and its dot product. The dot
    /// product is summed per chunk of [`DOT_CHUNK`] rows, the chunks' sums in order, so it is the
    /// same with and without `parallel`: on one thread in the product's pass, on the threads in a
    /// pass of its own after the product (the same sums in the same order).
    pub fn multiply_dot(&self, x: &[f64], y: &mut [f64], parallel: bool) -> f64 {
        assert_eq!(x.len(), self.n);
        assert_eq!(y.len(), self.n);
        if parallel && self.n >= PARALLEL_PRODUCT_ROWS {
            self.multiply_on_threads(x, y);
            let partial: Vec<f64> = y.par_chunks(DOT_CHUNK).zip(x.par_chunks(DOT_CHUNK)).map(|(ys, xs)| rows_dot(xs, ys)).collect();
            partial.iter().sum()
        } else {
            y.chunks_mut(DOT_CHUNK).enumerate().map(|(c, ys)| self.multiply_rows_dot(c * DOT_CHUNK, x, ys)).sum()
        }
    }

    /// `y[k] = (A x)[first + k]`, returns `Σ_k x[first + k] y[k]`.
    fn multiply_rows_dot(&self, first: usize, x: &[f64], y: &mut [f64]) -> f64 {
        assert!(first + y.len() <= self.n && x.len() == self.n);
        #[cfg(target_arch = "x86_64")]
        if simd::has_avx2() {
            // SAFETY: the CPU has AVX2 and FMA; the invariants are those of the scalar loop below
            return unsafe {
                simd::multiply_rows_dot_avx2(
                    &self.row_ptr[first..first + y.len() + 1],
                    &self.col_idx,
                    &self.values,
                    x,
                    &x[first..first + y.len()],
                    y,
                )
            };
        }
        let ptr = &self.row_ptr[first..first + y.len() + 1];
        let mut dot = 0.0;
        for (k, yk) in y.iter_mut().enumerate() {
            let (start, end) = (ptr[k], ptr[k + 1]);
            // SAFETY: as in `multiply_rows`
            *yk = unsafe { sparse_dot(self.col_idx.get_unchecked(start..end), self.values.get_unchecked(start..end), x) };
            dot += *yk * x[first + k];
        }
        dot
    }

    /// `y[k] = (A x)[first + k]`.
    fn multiply_rows(&self, first: usize, x: &[f64], y: &mut [f64]) {
        assert!(first + y.len() <= self.n && x.len() == self.n);
        #[cfg(target_arch = "x86_64")]
        if simd::has_avx2() {
            // SAFETY: the CPU has AVX2 and FMA; the invariants are those of the scalar loop below
            return unsafe { simd::multiply_rows_avx2(&self.row_ptr[first..first + y.len() + 1], &self.col_idx, &self.values, x, y) };
        }
        let ptr = &self.row_ptr[first..first + y.len() + 1];
        for (k, yk) in y.iter_mut().enumerate() {
            let (start, end) = (ptr[k], ptr[k + 1]);
            // SAFETY: `from_parts` checked `row_ptr` (monotone, ends at nnz) and that every column
            // index is below n = x.len()
            *yk = unsafe { sparse_dot(self.col_idx.get_unchecked(start..end), self.values.get_unchecked(start..end), x) };
        }
    }
}

/// Rows per partial sum of [`SymmetricCsr::multiply_dot`]'s dot product.
const DOT_CHUNK: usize = 4096;
/// Fewest rows from which a product asked to run in parallel does.
const PARALLEL_PRODUCT_ROWS: usize = 4 * DOT_CHUNK;

/// `Σ_k x_k y_k` over one chunk of rows, summed as `multiply_rows_dot` sums it in the product's
/// pass (two running sums by the parity of the row with AVX2, one without), so bit for bit.
fn rows_dot(x: &[f64], y: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if simd::has_avx2() {
        let (mut d0, mut d1) = (0.0, 0.0);
        for (k, (&v, &o)) in y.iter().zip(x).enumerate() {
            if k % 2 == 0 {
                d0 += v * o;
            } else {
                d1 += v * o;
            }
        }
        return d0 + d1;
    }
    y.iter().zip(x).fold(0.0, |dot, (&v, &o)| dot + v * o)
}

/// AVX2 kernels (4-wide gathers), chosen at run time.
#[cfg(target_arch = "x86_64")]
pub(crate) mod simd {
    use std::arch::x86_64::*;

    /// Whether the CPU has AVX2 and FMA (cached by std).
    #[inline]
    pub fn has_avx2() -> bool {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }

    /// `Σ_k values[k] · x[indices[k]]` with 4-wide gathers and two vector accumulators.
    ///
    /// # Safety
    /// AVX2 and FMA present; every index `< x.len() < 2³¹`; `values.len() >= indices.len()`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn dot(indices: &[u32], values: &[f64], x: &[f64]) -> f64 {
        let n = indices.len();
        let (ip, vp, xp) = (indices.as_ptr(), values.as_ptr(), x.as_ptr());
        let mut k = 0;
        unsafe {
            let (mut a0, mut a1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
            while k + 8 <= n {
                let i0 = _mm_loadu_si128(ip.add(k) as *const __m128i);
                let i1 = _mm_loadu_si128(ip.add(k + 4) as *const __m128i);
                a0 = _mm256_fmadd_pd(_mm256_loadu_pd(vp.add(k)), _mm256_i32gather_pd::<8>(xp, i0), a0);
                a1 = _mm256_fmadd_pd(_mm256_loadu_pd(vp.add(k + 4)), _mm256_i32gather_pd::<8>(xp, i1), a1);
                k += 8;
            }
            if k + 4 <= n {
                let i0 = _mm_loadu_si128(ip.add(k) as *const __m128i);
                a0 = _mm256_fmadd_pd(_mm256_loadu_pd(vp.add(k)), _mm256_i32gather_pd::<8>(xp, i0), a0);
                k += 4;
            }
            let a = _mm256_add_pd(a0, a1);
            let h = _mm_add_pd(_mm256_castpd256_pd128(a), _mm256_extractf128_pd::<1>(a));
            let mut s = _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)));
            while k < n {
                s += *vp.add(k) * *xp.add(*ip.add(k) as usize);
                k += 1;
            }
            s
        }
    }

    /// `Σ_k values[k] · x[indices[k]]` for `f32` values (widened to `f64`), as [`dot`].
    ///
    /// # Safety
    /// AVX2 and FMA present; every index `< x.len() < 2³¹`; `values.len() >= indices.len()`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn dot_f32(indices: &[u32], values: &[f32], x: &[f64]) -> f64 {
        // SAFETY: the caller's promise
        unsafe { dot_f32_at(indices, values, x.as_ptr()) }
    }

    /// [`dot_f32`] reading `x` through a raw pointer (for substitutions that share a vector
    /// between threads, each writing its own entries).
    ///
    /// # Safety
    /// AVX2 and FMA present; `x` valid for reads at every index (`< 2³¹`), not written meanwhile
    /// at those indices; `values.len() >= indices.len()`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn dot_f32_at(indices: &[u32], values: &[f32], xp: *const f64) -> f64 {
        let n = indices.len();
        let (ip, vp) = (indices.as_ptr(), values.as_ptr());
        let mut k = 0;
        unsafe {
            let (mut a0, mut a1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
            while k + 8 <= n {
                let i0 = _mm_loadu_si128(ip.add(k) as *const __m128i);
                let i1 = _mm_loadu_si128(ip.add(k + 4) as *const __m128i);
                a0 = _mm256_fmadd_pd(_mm256_cvtps_pd(_mm_loadu_ps(vp.add(k))), _mm256_i32gather_pd::<8>(xp, i0), a0);
                a1 = _mm256_fmadd_pd(_mm256_cvtps_pd(_mm_loadu_ps(vp.add(k + 4))), _mm256_i32gather_pd::<8>(xp, i1), a1);
                k += 8;
            }
            if k + 4 <= n {
                let i0 = _mm_loadu_si128(ip.add(k) as *const __m128i);
                a0 = _mm256_fmadd_pd(_mm256_cvtps_pd(_mm_loadu_ps(vp.add(k))), _mm256_i32gather_pd::<8>(xp, i0), a0);
                k += 4;
            }
            let a = _mm256_add_pd(a0, a1);
            let h = _mm_add_pd(_mm256_castpd256_pd128(a), _mm256_extractf128_pd::<1>(a));
            let mut s = _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)));
            while k < n {
                s += *vp.add(k) as f64 * *xp.add(*ip.add(k) as usize);
                k += 1;
            }
            s
        }
    }

    /// [`multiply_rows_avx2`] that also returns `Σ_k own[k] y[k]` (`own`: the rows' own entries of `x`).
    ///
    /// # Safety
    /// As [`multiply_rows_avx2`]; `own.len() == y.len()`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn multiply_rows_dot_avx2(ptr: &[usize], idx: &[u32], val: &[f64], x: &[f64], own: &[f64], y: &mut [f64]) -> f64 {
        assert_eq!(own.len(), y.len());
        let (mut d0, mut d1) = (0.0, 0.0);
        let mut k = 0;
        while k < y.len() {
            unsafe {
                let (start, end) = (*ptr.get_unchecked(k), *ptr.get_unchecked(k + 1));
                let v = dot(idx.get_unchecked(start..end), val.get_unchecked(start..end), x);
                *y.get_unchecked_mut(k) = v;
                if k % 2 == 0 {
                    d0 += v * *own.get_unchecked(k);
                } else {
                    d1 += v * *own.get_unchecked(k);
                }
            }
            k += 1;
        }
        d0 + d1
    }

    /// The rows `ptr.len() - 1` rows whose pointers are `ptr` of `y = A x`.
    ///
    /// # Safety
    /// AVX2 and FMA present; `ptr` monotone within `idx`/`val`; every index `< x.len() < 2³¹`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn multiply_rows_avx2(ptr: &[usize], idx: &[u32], val: &[f64], x: &[f64], y: &mut [f64]) {
        for (k, yk) in y.iter_mut().enumerate() {
            unsafe {
                let (start, end) = (*ptr.get_unchecked(k), *ptr.get_unchecked(k + 1));
                *yk = dot(idx.get_unchecked(start..end), val.get_unchecked(start..end), x);
            }
        }
    }
}

/// `Σ_k values[k] · x[indices[k]]` with four independent accumulators (a single running sum is a
/// chain of dependent additions, and rows are short).
///
/// # Safety
/// Every index must be `< x.len()`, and `values.len() >= indices.len()`.
#[inline(always)]
pub(crate) unsafe fn sparse_dot<T: Copy + Into<f64>>(indices: &[u32], values: &[T], x: &[f64]) -> f64 {
    // SAFETY: the caller's promise
    unsafe { sparse_dot_at(indices, values, x.as_ptr()) }
}

/// [`sparse_dot`] reading `x` through a raw pointer (see [`simd::dot_f32_at`]).
///
/// # Safety
/// `x` valid for reads at every index, not written meanwhile at those indices;
/// `values.len() >= indices.len()`.
#[inline(always)]
pub(crate) unsafe fn sparse_dot_at<T: Copy + Into<f64>>(indices: &[u32], values: &[T], x: *const f64) -> f64 {
    let n = indices.len();
    let (mut s0, mut s1, mut s2, mut s3) = (0.0, 0.0, 0.0, 0.0);
    let mut k = 0;
    unsafe {
        let g = |k: usize| -> f64 { (*values.get_unchecked(k)).into() * *x.add(*indices.get_unchecked(k) as usize) };
        while k + 4 <= n {
            s0 += g(k);
            s1 += g(k + 1);
            s2 += g(k + 2);
            s3 += g(k + 3);
            k += 4;
        }
        if k < n {
            s0 += g(k);
        }
        if k + 1 < n {
            s1 += g(k + 1);
        }
        if k + 2 < n {
            s2 += g(k + 2);
        }
    }
    (s0 + s1) + (s2 + s3)
}

/// A symmetric banded test matrix: `n` rows, couplings −1 to the `reach` nearest unknowns on each
/// side, diagonal `2 reach + 0.01` (a 1-D Dirichlet Laplacian, strictly diagonally dominant).
#[cfg(test)]
pub(crate) fn banded(n: usize, reach: usize) -> SymmetricCsr {
    let (mut ptr, mut idx, mut val) = (vec![0], Vec::new(), Vec::new());
    for i in 0..n {
        for j in i.saturating_sub(reach)..(i + reach + 1).min(n) {
            idx.push(j as u32);
            val.push(if i == j { 2.0 * reach as f64 + 0.01 } else { -1.0 });
        }
        ptr.push(idx.len());
    }
    SymmetricCsr::from_parts(n, ptr, idx, val)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tridiagonal(n: usize) -> SymmetricCsr {
        let (mut ptr, mut idx, mut val) = (vec![0], vec![], vec![]);
        for i in 0..n {
            if i > 0 {
                idx.push(i as u32 - 1);
                val.push(-1.0);
            }
            idx.push(i as u32);
            val.push(2.0 + i as f64 * 0.01);
            if i + 1 < n {
                idx.push(i as u32 + 1);
                val.push(-1.0);
            }
            ptr.push(idx.len());
        }
        SymmetricCsr::from_parts(n, ptr, idx, val)
    }

    #[test]
    fn product_matches_faer() {
        for n in [1, 2, 5, 9, 40] {
            let a = tridiagonal(n);
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
            let mut y = vec![0.0; n];
            a.multiply(&x, &mut y, false);
            let expected = &a.to_faer() * faer::col::ColRef::from_slice(&x);
            for i in 0..n {
                assert!((y[i] - expected[i]).abs() < 1e-14, "{n} {i}");
            }
            assert_eq!(a.diagonal()[n - 1], 2.0 + (n - 1) as f64 * 0.01);
        }
    }

    /// The products on the threads are the sequential ones bit for bit, the dot product of
    /// `multiply_dot` included (sizes that are and are not multiples of the dot's chunk, pools of
    /// 1–3 threads).
    #[test]
    fn products_on_the_threads_are_the_sequential_ones() {
        for n in [PARALLEL_PRODUCT_ROWS, 5 * DOT_CHUNK + 1234] {
            let a = tridiagonal(n);
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin() * (1.0 + i as f64 * 1e-3)).collect();
            let (mut y, mut yd) = (vec![0.0; n], vec![0.0; n]);
            a.multiply(&x, &mut y, false);
            let dot = a.multiply_dot(&x, &mut yd, false);
            assert_eq!(y, yd);
            for threads in 1..=3 {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let (mut y2, mut yd2) = (vec![0.0; n], vec![0.0; n]);
                let dot2 = pool.install(|| {
                    a.multiply(&x, &mut y2, true);
                    a.multiply_dot(&x, &mut yd2, true)
                });
                assert_eq!((&y2, &yd2), (&y, &y), "{n} rows, {threads} threads");
                assert_eq!(dot2.to_bits(), dot.to_bits(), "{n} rows, {threads} threads: {dot2} against {dot}");
            }
        }
    }

    #[test]
    #[should_panic(expected = "ascending")]
    fn unsorted_rows_are_rejected() {
        SymmetricCsr::from_parts(2, vec![0, 2, 4], vec![1, 0, 0, 1], vec![-1.0, 2.0, -1.0, 2.0]);
    }
}
