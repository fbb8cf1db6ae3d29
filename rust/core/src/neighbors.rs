//! Cell-list neighbour search.
//!
//! Particles are counting-sorted into cells of at least `radius / SUBDIVISION` (a copy of their
//! positions is kept in that order, axis by axis, so candidates are read contiguously). For each
//! particle, the cells that can hold a neighbour are visited as runs of consecutive cells along
//! axis 0 (their particles are contiguous in the sorted order): one run per row of cells across
//! the other axes, trimmed to the part of the row within the radius of the particle and skipped
//! where the row lies entirely outside. The candidates are tested four at a time (AVX2, where the
//! CPU has it) and the neighbours packed without a branch into one flat CSR buffer (`offsets`,
//! `indices`). Cost and memory are O(N) at fixed density. The same pass can also pack the pairs
//! within a shorter radius into an inner list ([`NeighborList::build_with_inner`]), which the
//! operators of that radius read instead ([`NeighborList::within`]): in 2-D the step's list of
//! 3.3 l0 has ~34 neighbours per particle, the inner one of 2.3 l0 ~16.
//!
//! Measured choices: cells of the radius check about 2.4× (2-D) and 3.8× (3-D) as many candidates
//! as there are neighbours, cells of half the radius 1.6× and 2.2×, but with three times as many
//! runs (5^D−1 rows instead of 3^D−1), whose overhead then costs more than the candidates saved
//! (3-D dam break, 23k particles: 9.5 ms against 13.6 ms per search).

use crate::domain::Domain;
use crate::operators::append_on_threads;
use nalgebra::SVector;
use rayon::prelude::*;

/// Particles from which a search asked to run in parallel does.
const PARALLEL_MIN: usize = 30_000;
/// Cells per search radius along each axis.
const SUBDIVISION: usize = 1;
/// The most cells along one axis within the radius of a point: the radius spans SUBDIVISION cells
/// (plus the rounding margin), so 2·SUBDIVISION + 2 at most.
const MAX_SPAN: usize = 2 * SUBDIVISION + 3;

/// Neighbours of every particle within `radius`, in CSR form: the neighbours of `i` are
/// `indices[offsets[i]..offsets[i + 1]]` (never `i` itself). Symmetric, `j ∈ N(i) ⇔ i ∈ N(j)`,
/// among the particles that have a row ([`NeighborList::build_with_inner`]'s `listed`); a
/// particle without one is still the neighbour of those with one, and its own row is empty.
#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    pub radius: f64,
    pub offsets: Vec<u32>,
    pub indices: Vec<u32>,
    // reusable buffers of the cell list
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    sorted: Vec<u32>,
    /// positions in `sorted` order, by axis: axis k of the particle at sorted position p is at
    /// `k * n + p`
    sorted_position: Vec<f64>,
    /// The pairs within a shorter radius, found in the same search ([`NeighborList::build_with_inner`]).
    inner: InnerList,
    /// The parallel search's chunks (each chunk's list ends and pairs), kept between searches so
    /// that a search allocates nothing once their sizes have settled.
    chunks: Vec<(Vec<[u32; 2]>, Found)>,
}

/// The pairs of a [`NeighborList`] within a shorter radius, in the same order, for the operators of
/// the short radius (eq. 9's number density, eq. 5's gradient, the collision, the shifting): in
/// 2-D a list of 3.3 l0 holds about 34 neighbours per particle, one of 2.3 l0 about 16.
///
/// It holds every pair within `radius` at the positions it was built at; once particles have moved
/// (at most `drift` each), every pair within `reach = radius − 2 drift` at the new positions
/// ([`NeighborList::set_inner_drift`]). An operator whose radius is beyond the reach reads the full
/// list, so an operator sees the same pairs, in the same order, from either list.
#[derive(Debug, Clone, Default)]
struct InnerList {
    radius: f64,
    /// The radius within which the list holds every pair now (0: not to be used).
    reach: f64,
    offsets: Vec<u32>,
    indices: Vec<u32>,
}

/// The cell grid: origin, cell size and number of cells along each axis.
#[derive(Debug, Clone, Copy)]
struct Grid<const D: usize> {
    origin: SVector<f64, D>,
    size: SVector<f64, D>,
    inverse_size: SVector<f64, D>,
    count: [usize; D],
    periodic: [bool; D],
}

/// The most cells of a grid over `n` particles (see `Grid::new`).
fn max_cells(n: usize) -> f64 {
    (8 * n).max(1 << 16) as f64
}

/// The cells along one axis that a search visits, before wrapping: `lo..=hi` (`full`: every cell
/// of a periodic axis once, no culling along it).
#[derive(Debug, Clone, Copy)]
struct Span {
    lo: i64,
    hi: i64,
    full: bool,
}

impl<const D: usize> Grid<D> {
    /// Cells at least `cell` wide; along periodic axes they tile the period exactly. A grid of more
    /// than `max_cells(n)` cells (a huge domain, particles far apart) gets wider cells instead, so
    /// that its memory stays O(N): the search is slower then, never wrong.
    fn new(positions: &[SVector<f64, D>], domain: &Domain<D>, cell: f64) -> Self {
        let mut origin = SVector::<f64, D>::zeros();
        let mut size = SVector::<f64, D>::zeros();
        let mut count = [1usize; D];
        let mut periodic = [false; D];
        let mut extent = [0.0f64; D];
        for k in 0..D {
            if domain.periodic[k] {
                origin[k] = domain.bounds.lo[k];
                extent[k] = domain.length(k);
                periodic[k] = true;
            } else {
                let (lo, hi) = positions
                    .iter()
                    .filter(|x| x[k].is_finite())
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x[k]), hi.max(x[k])));
                let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 0.0) };
                origin[k] = lo;
                extent[k] = if (hi - lo).is_finite() { hi - lo } else { 0.0 };
            }
        }
        let cells = |c: f64, k: usize| if periodic[k] { (extent[k] / c).floor().max(1.0) } else { (extent[k] / c).floor() + 1.0 };
        let limit = max_cells(positions.len());
        let mut cell = cell;
        while (0..D).map(|k| cells(cell, k)).product::<f64>() > limit {
            cell *= 2.0;
        }
        for k in 0..D {
            count[k] = cells(cell, k) as usize;
            size[k] = if periodic[k] { extent[k] / count[k] as f64 } else { cell };
        }
        let inverse_size = size.map(|s| 1.0 / s);
        Grid { origin, size, inverse_size, count, periodic }
    }

    fn total(&self) -> usize {
        self.count.iter().product()
    }

    /// Cell of a coordinate along `k`, unclamped and unwrapped.
    #[inline]
    fn cell(&self, k: usize, x: f64) -> i64 {
        // floor without a libm call (baseline x86-64 has no rounding instruction)
        let v = (x - self.origin[k]) * self.inverse_size[k];
        let t = v as i64;
        t - ((t as f64) > v) as i64
    }

    /// Linear cell index of a position (clamped into the grid); axis 0 varies fastest.
    fn linear_of(&self, x: &SVector<f64, D>) -> usize {
        let mut idx = 0;
        for k in (0..D).rev() {
            let c = self.cell(k, x[k]).clamp(0, self.count[k] as i64 - 1) as usize;
            idx = idx * self.count[k] + c;
        }
        idx
    }

    /// The cells along `k` within `reach` of `x`.
    #[inline]
    fn span(&self, k: usize, x: f64, reach: f64) -> Span {
        let (lo, hi) = (self.cell(k, x - reach), self.cell(k, x + reach));
        let n = self.count[k] as i64;
        if self.periodic[k] {
            if hi - lo + 1 >= n { Span { lo: 0, hi: n - 1, full: true } } else { Span { lo, hi, full: false } }
        } else {
            Span { lo: lo.max(0), hi: hi.min(n - 1), full: false }
        }
    }

    /// Distance along `k` from `x` to cell `c` (unwrapped), 0 inside it.
    #[inline]
    fn gap(&self, k: usize, x: f64, c: i64) -> f64 {
        let lo = self.origin[k] + c as f64 * self.size[k];
        (lo - x).max(x - (lo + self.size[k])).max(0.0)
    }

    #[inline]
    fn wrap(&self, k: usize, c: i64) -> usize {
        c.rem_euclid(self.count[k] as i64) as usize
    }
}

impl NeighborList {
    /// Number of neighbours of particle `i`.
    pub fn count(&self, i: usize) -> usize {
        (self.offsets[i + 1] - self.offsets[i]) as usize
    }

    /// The particles sorted by cell, as of the last build: particles near in space are near in this
    /// order. The neighbours of each particle are listed in ascending position in this order
    /// (except across a periodic boundary).
    pub fn cell_order(&self) -> &[u32] {
        &self.sorted
    }

    /// Neighbours of particle `i`.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Neighbours of particle `i` in the shortest list that holds every pair within `re` of it at
    /// the current positions: the inner list's ([`NeighborList::build_with_inner`]) where `re` is
    /// within its reach, else this list's. Either way in the same order, so that an operator that
    /// screens them by distance sees the same pairs in the same order.
    #[inline]
    pub fn within(&self, i: usize, re: f64) -> &[u32] {
        let inner = &self.inner;
        if re <= inner.reach { &inner.indices[inner.offsets[i] as usize..inner.offsets[i + 1] as usize] } else { self.of(i) }
    }

    /// The radius of the inner list, 0 if there is none.
    pub fn inner_radius(&self) -> f64 {
        self.inner.radius
    }

    /// Tells the inner list how far particles have moved since it was built: `drift` bounds every
    /// particle's displacement (None: unknown, e.g. particles added or removed), so the list holds
    /// every pair within `radius − 2 drift` (less a relative 1e-9 against rounding) and serves the
    /// operators of a radius up to that.
    pub fn set_inner_drift(&mut self, drift: Option<f64>) {
        let inner = &mut self.inner;
        inner.reach = match drift {
            Some(d) if inner.radius > 0.0 && d.is_finite() => (inner.radius * (1.0 - 1e-9) - 2.0 * d).max(0.0),
            _ => 0.0,
        };
    }

    /// Rebuilds the list for `positions`: all pairs with `|x_j − x_i| ≤ radius` (nearest periodic image).
    /// Runs in parallel when `parallel` is set and there are at least 30 000 particles.
    pub fn build<const D: usize>(&mut self, positions: &[SVector<f64, D>], domain: &Domain<D>, radius: f64, parallel: bool) {
        self.build_with_inner(positions, domain, radius, None, &|_| true, parallel);
    }

    /// [`NeighborList::build`], and with `inner` (a radius below `radius`) the inner list of the
    /// pairs within it, in the same pass and the same order (a pair is in it where the search's
    /// squared distance is at most `inner²`). Its reach is then `inner`, until
    /// [`NeighborList::set_inner_drift`] lowers it. Only the particles `i` with `listed(i)` get a
    /// row (the others' rows are empty), but every particle is a candidate neighbour.
    pub fn build_with_inner<const D: usize>(
        &mut self,
        positions: &[SVector<f64, D>],
        domain: &Domain<D>,
        radius: f64,
        inner: Option<f64>,
        listed: &(dyn Fn(usize) -> bool + Sync),
        parallel: bool,
    ) {
        let n = positions.len();
        assert!(n < i32::MAX as usize, "too many particles for 31-bit indices");
        assert!(inner.is_none_or(|r| r <= radius), "the inner radius exceeds the list's {radius}");
        self.radius = radius;
        self.inner.radius = inner.unwrap_or(0.0);
        self.inner.reach = self.inner.radius;
        // no inner list: a bound no squared distance meets (NaN compares false too)
        let inner_r2 = inner.map_or(-1.0, |r| r * r);
        let grid = Grid::new(positions, domain, radius / SUBDIVISION as f64);
        // counting sort of the particles into cells (stable: by index within a cell)
        self.cell_of.clear();
        self.cell_of.extend(positions.iter().map(|x| grid.linear_of(x) as u32));
        self.cell_start.clear();
        self.cell_start.resize(grid.total() + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..grid.total() {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.sorted.clear();
        self.sorted.resize(n, 0);
        {
            // cell_start[c] serves as the fill pointer of cell c, then is shifted back
            let fill = &mut self.cell_start;
            for (i, &c) in self.cell_of.iter().enumerate() {
                self.sorted[fill[c as usize] as usize] = i as u32;
                fill[c as usize] += 1;
            }
            for c in (1..fill.len()).rev() {
                fill[c] = fill[c - 1];
            }
            fill[0] = 0;
        }
        self.sorted_position.clear();
        for k in 0..D {
            self.sorted_position.extend(self.sorted.iter().map(|&i| positions[i as usize][k]));
        }

        let r2 = radius * radius;
        let (cell_start, sorted, sorted_position) = (&self.cell_start, &self.sorted, &self.sorted_position);
        let search = |i: usize, found: &mut Found| {
            if listed(i) {
                Self::neighbors_of(i, positions, domain, &grid, radius, r2, inner_r2, cell_start, sorted, sorted_position, found)
            }
        };

        // in parallel only for large sets: on two cores chunks in parallel (then concatenated) were
        // slower at 8.6k particles, even at 23k and faster at 31k
        let chunk = 4096;
        if parallel && n >= PARALLEL_MIN {
            self.chunks.resize_with(n.div_ceil(chunk), Default::default);
            self.chunks.par_iter_mut().enumerate().for_each(|(c, (ends, found))| {
                ends.clear();
                found.all.clear();
                found.inner.clear();
                for i in c * chunk..((c + 1) * chunk).min(n) {
                    search(i, found);
                    ends.push([found.all.len() as u32, found.inner.len() as u32]);
                }
            });
            self.offsets.clear();
            self.offsets.reserve(n + 1);
            self.offsets.push(0);
            self.indices.clear();
            let list = &mut self.inner;
            list.offsets.clear();
            list.offsets.push(0);
            list.indices.clear();
            for (ends, found) in &self.chunks {
                let (base, inner_base) = (self.offsets.last().copied().unwrap_or(0), list.offsets.last().copied().unwrap_or(0));
                self.offsets.extend(ends.iter().map(|e| base + e[0]));
                if inner.is_some() {
                    list.offsets.extend(ends.iter().map(|e| inner_base + e[1]));
                }
                debug_assert!(found.all.len() as u32 == ends.last().map_or(0, |e| e[0]));
            }
            // the pairs copied into place on the threads (tens of MB in 3-D)
            append_on_threads(&mut self.indices, &self.chunks.iter().map(|(_, f)| &f.all[..]).collect::<Vec<_>>());
            if inner.is_some() {
                append_on_threads(&mut list.indices, &self.chunks.iter().map(|(_, f)| &f.inner[..]).collect::<Vec<_>>());
            }
            assert!(self.indices.len() < u32::MAX as usize, "too many neighbour pairs for u32 offsets");
            return;
        }
        let mut found = Found { all: std::mem::take(&mut self.indices), inner: std::mem::take(&mut self.inner.indices) };
        found.all.clear();
        found.inner.clear();
        self.offsets.clear();
        self.offsets.reserve(n + 1);
        self.offsets.push(0);
        let inner_offsets = &mut self.inner.offsets;
        inner_offsets.clear();
        inner_offsets.push(0);
        if inner.is_some() {
            inner_offsets.reserve(n);
        }
        for i in 0..n {
            search(i, &mut found);
            self.offsets.push(found.all.len() as u32);
            if inner.is_some() {
                inner_offsets.push(found.inner.len() as u32);
            }
        }
        assert!(found.all.len() < u32::MAX as usize, "too many neighbour pairs for u32 offsets");
        self.indices = found.all;
        self.inner.indices = found.inner;
    }

    /// Appends the neighbours of particle `i` to `found` (those within `inner_r2` to its inner
    /// list too), in ascending cell order.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn neighbors_of<const D: usize>(
        i: usize,
        positions: &[SVector<f64, D>],
        domain: &Domain<D>,
        grid: &Grid<D>,
        radius: f64,
        r2: f64,
        inner_r2: f64,
        cell_start: &[u32],
        sorted: &[u32],
        sorted_position: &[f64],
        found: &mut Found,
    ) {
        let xi = &positions[i];
        let n = positions.len();
        let periodic = grid.periodic.iter().any(|&p| p);
        #[cfg(target_arch = "x86_64")]
        let simd_available = simd::available();
        // a margin against rounding in the cell arithmetic: only decides which cells are read
        let reach = radius * (1.0 + 1e-9);
        let reach2 = reach * reach;
        // along each axis k ≥ 1: the cells in reach, as offsets into the linear index (wrapped)
        // and squared distances from xi
        let mut offset = [[0usize; MAX_SPAN]; D];
        let mut gap2 = [[0.0f64; MAX_SPAN]; D];
        let mut len = [1usize; D];
        let mut stride = grid.count[0];
        for k in 1..D {
            let span = grid.span(k, xi[k], reach);
            len[k] = (span.hi - span.lo + 1) as usize;
            assert!(len[k] <= MAX_SPAN, "cell span {} along axis {k}", len[k]);
            for m in 0..len[k] {
                let c = span.lo + m as i64;
                let wrapped = if grid.periodic[k] { grid.wrap(k, c) } else { c as usize };
                offset[k][m] = wrapped * stride;
                gap2[k][m] = if span.full { 0.0 } else { grid.gap(k, xi[k], c).powi(2) };
            }
            stride *= grid.count[k];
        }
        // odometer over the rows of cells (axes 1..D), each a run along axis 0
        let mut m = [0usize; D];
        loop {
            let (mut g2, mut base) = (0.0, 0usize);
            for k in 1..D {
                g2 += gap2[k][m[k]];
                base += offset[k][m[k]];
            }
            if g2 <= reach2 {
                let along = grid.span(0, xi[0], (reach2 - g2).sqrt());
                let mut visit = |a: usize, b: usize| {
                    // cells a..=b of this row: their particles are contiguous
                    let (s, e) = (cell_start[base + a] as usize, cell_start[base + b + 1] as usize);
                    let coordinates = |k: usize| &sorted_position[k * n + s..k * n + e];
                    if periodic {
                        scan::<D, true>(i, xi, domain, r2, inner_r2, &sorted[s..e], coordinates, found);
                    } else {
                        #[cfg(target_arch = "x86_64")]
                        if (D == 2 || D == 3) && simd_available {
                            // SAFETY: AVX2 and POPCNT are present; the coordinate runs are as long as
                            // the candidates; i < n < 2³¹ (asserted in `build`)
                            unsafe { simd::scan(i, xi, r2, inner_r2, &sorted[s..e], coordinates, found) };
                            return;
                        }
                        scan::<D, false>(i, xi, domain, r2, inner_r2, &sorted[s..e], coordinates, found);
                    }
                };
                if along.full || !grid.periodic[0] {
                    visit(along.lo as usize, along.hi as usize);
                } else {
                    // a run across the periodic boundary is two runs
                    let (a, b) = (grid.wrap(0, along.lo), grid.wrap(0, along.hi));
                    if a <= b {
                        visit(a, b);
                    } else {
                        visit(0, b);
                        visit(a, grid.count[0] - 1);
                    }
                }
            }
            let mut axis = 1;
            while axis < D {
                m[axis] += 1;
                if m[axis] < len[axis] {
                    break;
                }
                m[axis] = 0;
                axis += 1;
            }
            if axis >= D {
                break;
            }
        }
    }
}

/// The neighbours found by a search: all, and those within the inner radius.
#[derive(Debug, Clone, Default)]
struct Found {
    all: Vec<u32>,
    inner: Vec<u32>,
}

/// Appends the candidates within `r2` of `xi` (other than `i` itself) to `found.all`, those within
/// `inner_r2` to `found.inner` too; `coordinates(k)` are the candidates' coordinates along axis `k`.
///
/// Branch-free: every candidate is written, the length advances only for neighbours (whether a
/// candidate is in is a coin flip for the branch predictor).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn scan<'c, const D: usize, const PERIODIC: bool>(
    i: usize,
    xi: &SVector<f64, D>,
    domain: &Domain<D>,
    r2: f64,
    inner_r2: f64,
    candidates: &[u32],
    coordinates: impl Fn(usize) -> &'c [f64],
    found: &mut Found,
) {
    found.all.reserve(candidates.len());
    found.inner.reserve(candidates.len());
    let (out, mut len) = (found.all.as_mut_ptr(), found.all.len());
    let (inner_out, mut inner_len) = (found.inner.as_mut_ptr(), found.inner.len());
    let axes: [&[f64]; D] = std::array::from_fn(&coordinates);
    for (t, &j) in candidates.iter().enumerate() {
        // the same arithmetic as `Domain::displacement(..).norm_squared()`: xj − xi along bounded
        // axes, the squares summed from 0 in axis order
        let d2 = if PERIODIC {
            domain.displacement(xi, &SVector::<f64, D>::from_fn(|k, _| axes[k][t])).norm_squared()
        } else {
            let mut d2 = 0.0;
            for k in 0..D {
                let d = axes[k][t] - xi[k];
                d2 += d * d;
            }
            d2
        };
        let other = j as usize != i;
        // SAFETY: `reserve` made room for all candidates in both; each length grows at most once
        // per candidate
        unsafe {
            out.add(len).write(j);
            inner_out.add(inner_len).write(j);
        }
        len += ((d2 <= r2) & other) as usize;
        inner_len += ((d2 <= inner_r2) & other) as usize;
    }
    // SAFETY: the first len (inner_len) elements are initialised (written above or before)
    unsafe {
        found.all.set_len(len);
        found.inner.set_len(inner_len);
    }
}

/// The candidate test four at a time with AVX2 (bounded axes only).
#[cfg(target_arch = "x86_64")]
mod simd {
    use nalgebra::SVector;
    use std::arch::x86_64::*;

    /// Byte shuffles that move the 32-bit lanes selected by a 4-bit mask to the front.
    static PACK: [[u8; 16]; 16] = {
        let mut table = [[0x80u8; 16]; 16];
        let mut mask = 0;
        while mask < 16 {
            let mut to = 0;
            let mut lane = 0;
            while lane < 4 {
                if mask & (1 << lane) != 0 {
                    let mut b = 0;
                    while b < 4 {
                        table[mask][4 * to + b] = (4 * lane + b) as u8;
                        b += 1;
                    }
                    to += 1;
                }
                lane += 1;
            }
            mask += 1;
        }
        table
    };

    /// Whether the CPU has what [`scan`] needs (cached by std).
    #[inline]
    pub fn available() -> bool {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("popcnt")
    }

    /// [`super::scan`] for D = 2 or 3 without periodic axes, with the same arithmetic (products and
    /// sums, no fused multiply-add), so the same pairs.
    ///
    /// # Safety
    /// AVX2 and POPCNT present; `coordinates(k)` as long as `candidates` for every axis k < D; D is
    /// 2 or 3; `i < 2³¹`.
    #[target_feature(enable = "avx2,popcnt")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn scan<'c, const D: usize>(
        i: usize,
        xi: &SVector<f64, D>,
        r2: f64,
        inner_r2: f64,
        candidates: &[u32],
        coordinates: impl Fn(usize) -> &'c [f64],
        found: &mut super::Found,
    ) {
        let m = candidates.len();
        // the packed stores write four lanes wherever they start
        found.all.reserve(m + 3);
        found.inner.reserve(m + 3);
        let (out, mut len) = (found.all.as_mut_ptr(), found.all.len());
        let (inner_out, mut inner_len) = (found.inner.as_mut_ptr(), found.inner.len());
        let (x, y) = (coordinates(0).as_ptr(), coordinates(1).as_ptr());
        let z = if D == 3 { coordinates(2).as_ptr() } else { x };
        let cp = candidates.as_ptr();
        let mut t = 0;
        unsafe {
            let (cx, cy, cz) = (_mm256_set1_pd(xi[0]), _mm256_set1_pd(xi[1]), _mm256_set1_pd(if D == 3 { xi[D - 1] } else { 0.0 }));
            let limit = _mm256_set1_pd(r2);
            let inner_limit = _mm256_set1_pd(inner_r2);
            let own = _mm_set1_epi32(i as i32);
            while t + 4 <= m {
                let dx = _mm256_sub_pd(_mm256_loadu_pd(x.add(t)), cx);
                let dy = _mm256_sub_pd(_mm256_loadu_pd(y.add(t)), cy);
                let mut d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
                if D == 3 {
                    let dz = _mm256_sub_pd(_mm256_loadu_pd(z.add(t)), cz);
                    d2 = _mm256_add_pd(d2, _mm256_mul_pd(dz, dz));
                }
                let within = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(d2, limit)) as usize;
                let within_inner = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(d2, inner_limit)) as usize;
                // the four candidates' indices, those within (and not i itself) packed to the front
                let j4 = _mm_loadu_si128(cp.add(t) as *const __m128i);
                let itself = _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(j4, own))) as usize;
                let mask = within & !itself;
                let packed = _mm_shuffle_epi8(j4, _mm_loadu_si128(PACK[mask].as_ptr() as *const __m128i));
                _mm_storeu_si128(out.add(len) as *mut __m128i, packed);
                len += (mask as u32).count_ones() as usize;
                let mask = within_inner & !itself;
                let packed = _mm_shuffle_epi8(j4, _mm_loadu_si128(PACK[mask].as_ptr() as *const __m128i));
                _mm_storeu_si128(inner_out.add(inner_len) as *mut __m128i, packed);
                inner_len += (mask as u32).count_ones() as usize;
                t += 4;
            }
            while t < m {
                let j = *cp.add(t);
                let dx = *x.add(t) - xi[0];
                let dy = *y.add(t) - xi[1];
                let mut d2 = 0.0 + dx * dx + dy * dy;
                if D == 3 {
                    let dz = *z.add(t) - xi[D - 1];
                    d2 += dz * dz;
                }
                out.add(len).write(j);
                inner_out.add(inner_len).write(j);
                len += ((d2 <= r2) & (j as usize != i)) as usize;
                inner_len += ((d2 <= inner_r2) & (j as usize != i)) as usize;
                t += 1;
            }
            found.all.set_len(len);
            found.inner.set_len(inner_len);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Aabb;
    use nalgebra::Vector2;

    /// Deterministic pseudo-random numbers in [0, 1) (no dependency needed).
    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    fn brute_force<const D: usize>(x: &[SVector<f64, D>], domain: &Domain<D>, r: f64) -> Vec<Vec<u32>> {
        (0..x.len())
            .map(|i| {
                (0..x.len()).filter(|&j| j != i && domain.displacement(&x[i], &x[j]).norm_squared() <= r * r).map(|j| j as u32).collect()
            })
            .collect()
    }

    fn check<const D: usize>(x: &[SVector<f64, D>], domain: &Domain<D>, r: f64) {
        let expected = brute_force(x, domain, r);
        for parallel in [false, true] {
            let mut list = NeighborList::default();
            list.build(x, domain, r, parallel);
            for i in 0..x.len() {
                let mut got = list.of(i).to_vec();
                got.sort_unstable();
                assert_eq!(got, expected[i], "particle {i}, parallel {parallel}");
            }
        }
    }

    /// Particles without a row (`listed` false: the dummies of a simulation) have an empty one, and
    /// are still in the rows of the others, as the brute-force search finds them, on one thread
    /// and on several.
    #[test]
    fn particles_without_a_row_are_still_neighbours() {
        let mut seed = 11;
        let x: Vec<Vector2<f64>> = (0..40_000).map(|_| Vector2::new(lcg(&mut seed), 0.5 * lcg(&mut seed))).collect();
        let domain = Domain::new(Aabb::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.5)), [false, false]);
        let (r, inner) = (0.0066, 0.0046);
        let expected = brute_force(&x, &domain, r);
        let listed = |i: usize| i % 3 != 0;
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let mut unlisted_neighbours = 0;
        for parallel in [false, true] {
            let mut list = NeighborList::default();
            pool.install(|| list.build_with_inner(&x, &domain, r, Some(inner), &listed, parallel));
            for i in 0..x.len() {
                let mut got = list.of(i).to_vec();
                got.sort_unstable();
                let mut got_inner = list.within(i, inner).to_vec();
                got_inner.sort_unstable();
                if listed(i) {
                    assert_eq!(got, expected[i], "particle {i}, parallel {parallel}");
                    unlisted_neighbours += expected[i].iter().filter(|&&j| !listed(j as usize)).count();
                    let near: Vec<u32> = expected[i]
                        .iter()
                        .copied()
                        .filter(|&j| domain.displacement(&x[i], &x[j as usize]).norm_squared() <= inner * inner)
                        .collect();
                    assert_eq!(got_inner, near, "particle {i} inside, parallel {parallel}");
                } else {
                    assert!(got.is_empty() && got_inner.is_empty(), "particle {i} has a row, parallel {parallel}");
                }
            }
        }
        assert!(unlisted_neighbours > 10_000, "the rows hold particles without one: {unlisted_neighbours}");
    }

    #[test]
    fn random_cloud_matches_brute_force() {
        let mut seed = 7;
        let x: Vec<Vector2<f64>> = (0..3000).map(|_| Vector2::new(lcg(&mut seed), 0.5 * lcg(&mut seed))).collect();
        let domain = Domain::new(Aabb::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.5)), [false, false]);
        check(&x, &domain, 0.021);
    }

    #[test]
    fn grids_too_large_get_wider_cells_and_stay_exact() {
        // two clouds 1e9 apart (bounded axes) and a periodic axis of 1e9: cells of the radius would
        // number ~1e20; the grid is capped at max_cells and the lists still match brute force
        let mut seed = 11;
        let mut x: Vec<Vector2<f64>> = (0..400).map(|_| Vector2::new(0.2 * lcg(&mut seed), 0.2 * lcg(&mut seed))).collect();
        x.extend((0..400).map(|_| Vector2::new(1e9 + 0.2 * lcg(&mut seed), 1e9 + 0.2 * lcg(&mut seed))));
        let bounded = Domain::new(Aabb::new(Vector2::new(-1.0, -1.0), Vector2::new(2e9, 2e9)), [false, false]);
        let grid = Grid::new(&x, &bounded, 0.021);
        assert!((grid.total() as f64) <= max_cells(x.len()) && grid.count.iter().all(|&c| c >= 1));
        check(&x, &bounded, 0.021);
        let periodic = Domain::new(Aabb::new(Vector2::new(0.0, -1.0), Vector2::new(1e9, 1.0)), [true, false]);
        let y: Vec<Vector2<f64>> = x[..400].iter().map(|p| Vector2::new(p[0] * 1e9 / 0.2 * 0.999, p[1])).collect();
        check(&y, &periodic, 0.021);
        assert!((Grid::new(&y, &periodic, 0.021).total() as f64) <= max_cells(y.len()));
    }

    #[test]
    fn pairs_at_the_radius_are_decided_like_brute_force() {
        // particles placed at r_e (1 ± 1e-9) from a centre particle, in many directions
        let re = 0.021;
        let mut x = vec![Vector2::new(0.5, 0.5)];
        for k in 0..64 {
            let a = k as f64 * 0.0981;
            for f in [1.0 - 1e-9, 1.0, 1.0 + 1e-9] {
                x.push(Vector2::new(0.5 + f * re * a.cos(), 0.5 + f * re * a.sin()));
            }
        }
        let domain = Domain::new(Aabb::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 1.0)), [false, false]);
        check(&x, &domain, re);
        let mut list = NeighborList::default();
        list.build(&x, &domain, re, false);
        // the ones at 1 − 1e-9 must be in; those at 1 + 1e-9 must be out
        let inside = list.of(0).len();
        assert!((64..=128).contains(&inside), "{inside}");
    }

    #[test]
    fn periodic_axes_match_brute_force_including_narrow_periods() {
        let mut seed = 11;
        for (lx, n) in [(1.0, 2000), (0.05, 200), (0.03, 100)] {
            let x: Vec<Vector2<f64>> = (0..n).map(|_| Vector2::new(lx * lcg(&mut seed), 0.3 * lcg(&mut seed))).collect();
            let domain = Domain::new(Aabb::new(Vector2::new(0.0, 0.0), Vector2::new(lx, 0.3)), [true, false]);
            check(&x, &domain, 0.021);
        }
    }

    #[test]
    fn periodic_axes_in_three_dimensions_including_narrow_periods() {
        // periods of 2.4 and 1.4 radii along x and y: few cells, runs wrap or cover the period
        let mut seed = 5;
        for (lx, ly) in [(0.05, 0.03), (0.2, 0.1)] {
            let x: Vec<nalgebra::Vector3<f64>> =
                (0..800).map(|_| nalgebra::Vector3::new(lx * lcg(&mut seed), ly * lcg(&mut seed), 0.1 * lcg(&mut seed))).collect();
            let domain = Domain::new(Aabb::new(nalgebra::Vector3::zeros(), nalgebra::Vector3::new(lx, ly, 0.1)), [true, true, false]);
            check(&x, &domain, 0.021);
        }
    }

    #[test]
    fn clustered_and_coincident_particles_match_brute_force() {
        // a dense cluster, a sparse cloud and particles at the same place
        let mut seed = 13;
        let mut x: Vec<Vector2<f64>> = (0..600).map(|_| Vector2::new(0.3 + 0.02 * lcg(&mut seed), 0.2 + 0.02 * lcg(&mut seed))).collect();
        x.extend((0..300).map(|_| Vector2::new(lcg(&mut seed), 0.5 * lcg(&mut seed))));
        x.extend([Vector2::new(0.7, 0.1); 3]);
        let domain = Domain::new(Aabb::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.5)), [false, false]);
        check(&x, &domain, 0.021);
    }

    #[test]
    fn parallel_search_of_a_large_set_equals_the_sequential_one() {
        let mut seed = 19;
        let n = PARALLEL_MIN + 5000;
        let x: Vec<Vector2<f64>> = (0..n).map(|_| Vector2::new(2.0 * lcg(&mut seed), lcg(&mut seed))).collect();
        let domain = Domain::new(Aabb::new(Vector2::new(0.0, 0.0), Vector2::new(2.0, 1.0)), [true, false]);
        let (mut a, mut b) = (NeighborList::default(), NeighborList::default());
        a.build(&x, &domain, 0.012, false);
        b.build(&x, &domain, 0.012, true);
        assert!(a.indices.len() > 5 * n);
        assert_eq!(a.offsets, b.offsets);
        assert_eq!(a.indices, b.indices);
    }

    /// The inner list holds the full list's pairs within its radius, in the full list's order, in
    /// 2-D and 3-D, bounded and periodic, sequential and parallel (SIMD and scalar scans); `within`
    /// serves it while `re` is within its reach and the full list beyond, and after a drift `d`
    /// only up to `radius − 2d`.
    #[test]
    fn the_inner_list_is_the_full_list_filtered_to_its_radius_in_order() {
        fn filtered<const D: usize>(x: &[SVector<f64, D>], domain: &Domain<D>, list: &NeighborList, r: f64) -> Vec<Vec<u32>> {
            (0..x.len())
                .map(|i| {
                    list.of(i).iter().copied().filter(|&j| domain.displacement(&x[i], &x[j as usize]).norm_squared() <= r * r).collect()
                })
                .collect()
        }
        fn check_inner<const D: usize>(x: &[SVector<f64, D>], domain: &Domain<D>, radius: f64, inner: f64) {
            for parallel in [false, true] {
                let mut list = NeighborList::default();
                list.build_with_inner(x, domain, radius, Some(inner), &|_| true, parallel);
                let mut plain = NeighborList::default();
                plain.build(x, domain, radius, parallel);
                assert_eq!((&list.offsets, &list.indices), (&plain.offsets, &plain.indices), "the full list is unchanged");
                let expected = filtered(x, domain, &list, inner);
                let total: usize = expected.iter().map(Vec::len).sum();
                assert!(total > 0 && total < list.indices.len(), "a proper subset: {total} of {}", list.indices.len());
                for i in 0..x.len() {
                    assert_eq!(list.within(i, inner), &expected[i][..], "particle {i}");
                    assert_eq!(list.within(i, 1.0001 * inner), list.of(i), "beyond the reach: the full list");
                }
                let mut sets: Vec<Vec<u32>> = expected.clone();
                // a search at the inner radius (checked against brute force above)
                let mut short = NeighborList::default();
                short.build(x, domain, inner, false);
                let mut truth: Vec<Vec<u32>> = (0..x.len()).map(|i| short.of(i).to_vec()).collect();
                sets.iter_mut().for_each(|v| v.sort());
                truth.iter_mut().for_each(|v| v.sort());
                assert_eq!(sets, truth, "the pairs within the inner radius");
                list.set_inner_drift(Some(0.1 * inner));
                assert_eq!(list.within(0, 0.79 * inner), &expected[0][..]);
                assert_eq!(list.within(0, 0.81 * inner), list.of(0));
                list.set_inner_drift(None);
                assert_eq!(list.within(0, 0.1 * inner), list.of(0));
                plain.set_inner_drift(Some(0.0));
                assert_eq!(plain.within(0, 0.1 * inner), plain.of(0), "no inner list: the full list");
            }
        }
        let mut seed = 23;
        let n = PARALLEL_MIN + 3000;
        let x: Vec<Vector2<f64>> = (0..n).map(|_| Vector2::new(2.0 * lcg(&mut seed), lcg(&mut seed))).collect();
        for periodic in [[false, false], [true, false]] {
            let domain = Domain::new(Aabb::new(Vector2::new(0.0, 0.0), Vector2::new(2.0, 1.0)), periodic);
            check_inner(&x, &domain, 0.012, 0.008);
        }
        let x: Vec<nalgebra::Vector3<f64>> =
            (0..4000).map(|_| nalgebra::Vector3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed))).collect();
        for periodic in [[false; 3], [false, true, false]] {
            let domain = Domain::new(Aabb::new(nalgebra::Vector3::zeros(), nalgebra::Vector3::new(1.0, 1.0, 1.0)), periodic);
            check_inner(&x, &domain, 0.1, 0.07);
        }
    }

    #[test]
    fn neighbours_come_in_cell_order() {
        let mut seed = 17;
        let x: Vec<nalgebra::Vector3<f64>> =
            (0..1500).map(|_| nalgebra::Vector3::new(0.2 * lcg(&mut seed), 0.1 * lcg(&mut seed), 0.1 * lcg(&mut seed))).collect();
        let domain = Domain::new(Aabb::new(nalgebra::Vector3::zeros(), nalgebra::Vector3::new(0.2, 0.1, 0.1)), [false; 3]);
        let mut list = NeighborList::default();
        list.build(&x, &domain, 0.021, false);
        let mut rank = vec![0usize; x.len()];
        for (k, &i) in list.cell_order().iter().enumerate() {
            rank[i as usize] = k;
        }
        let mut sorted = list.cell_order().to_vec();
        sorted.sort_unstable();
        assert!(sorted.iter().enumerate().all(|(k, &i)| i as usize == k), "cell order is a permutation");
        for i in 0..x.len() {
            assert!(list.of(i).windows(2).all(|w| rank[w[0] as usize] < rank[w[1] as usize]), "particle {i}");
        }
    }

    #[test]
    fn three_dimensions_match_brute_force() {
        let mut seed = 3;
        let x: Vec<nalgebra::Vector3<f64>> =
            (0..1500).map(|_| nalgebra::Vector3::new(0.2 * lcg(&mut seed), 0.1 * lcg(&mut seed), 0.1 * lcg(&mut seed))).collect();
        for periodic in [[false, true, false], [false; 3]] {
            let domain = Domain::new(Aabb::new(nalgebra::Vector3::zeros(), nalgebra::Vector3::new(0.2, 0.1, 0.1)), periodic);
            check(&x, &domain, 0.021);
        }
    }
}
