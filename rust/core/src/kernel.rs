//! The MPS weight function and the model constants n0 and λ of a full lattice.

/// Weight function, eq. (7): `w(r) = r_e/r − 1` for `0 < r ≤ r_e`, else 0.
#[inline]
pub fn weight(r: f64, re: f64) -> f64 {
    if r > 0.0 && r <= re { re / r - 1.0 } else { 0.0 }
}

/// How a scene's particles are packed at the start: the lattice the model constants n0 and λ
/// belong to.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Packing {
    /// The square (cubic) lattice of spacing l0 — the paper's.
    #[default]
    Square,
    /// 2-D only: rows `b` apart, particles `a` apart along a row, every other row shifted by `a/2`
    /// ([`Packing::hexagonal`]). Unlike the square lattice it is the densest arrangement for a
    /// given number density, so a pressure force that does no work cannot make it collapse
    /// (docs/stability/tank_instability.md).
    Hexagonal { a: f64, b: f64 },
    /// 3-D only: the face-centred cubic lattice (cubic close packing) of nearest-neighbour
    /// distance `a = 2^⅙ l0 = 1.12 l0` (one particle per l0³; [`Packing::face_centred_cubic`]).
    /// Like the hexagonal lattice in 2-D it is the densest packing; scenes lay its close-packed
    /// layers horizontal (hexagonal layers `a √(2/3) = 0.92 l0` apart, stacked ABC).
    FaceCentredCubic { a: f64 },
}

impl Packing {
    /// The regular hexagonal packing with one particle per l0² (`a = l0 (2/√3)^½`, `b = a √3/2`),
    /// its `a` stretched to fit `period` (a periodic x-range) with a whole number of particles.
    pub fn hexagonal(l0: f64, period: Option<f64>) -> Packing {
        let regular = l0 * (2.0 / 3f64.sqrt()).sqrt();
        let a = period.map_or(regular, |p| p / (p / regular).round().max(1.0));
        Packing::Hexagonal { a, b: l0 * l0 / regular }
    }

    /// The face-centred cubic packing with one particle per l0³: `a = 2^⅙ l0` (its cube, of side
    /// `√2 a`, holds four sites).
    pub fn face_centred_cubic(l0: f64) -> Packing {
        Packing::FaceCentredCubic { a: 2f64.powf(1.0 / 6.0) * l0 }
    }

    /// The offsets of a site's neighbours within `radius` (the site itself excluded).
    fn offsets(&self, dim: usize, l0: f64, radius: f64) -> Vec<Vec<f64>> {
        let mut out = Vec::new();
        match *self {
            Packing::Square => {
                let m = (radius / l0).ceil() as i64 + 1;
                let mut offset = vec![-m; dim];
                loop {
                    if offset.iter().any(|&k| k != 0) {
                        out.push(offset.iter().map(|&k| k as f64 * l0).collect());
                    }
                    // odometer over [-m, m]^dim
                    let mut axis = 0;
                    while axis < dim {
                        offset[axis] += 1;
                        if offset[axis] <= m {
                            break;
                        }
                        offset[axis] = -m;
                        axis += 1;
                    }
                    if axis == dim {
                        break;
                    }
                }
            }
            Packing::Hexagonal { a, b } => {
                let (mi, mj) = ((radius / a).ceil() as i64 + 1, (radius / b).ceil() as i64 + 1);
                for j in -mj..=mj {
                    for i in -mi..=mi {
                        if (i, j) != (0, 0) {
                            out.push(vec![(i as f64 + 0.5 * j.rem_euclid(2) as f64) * a, j as f64 * b]);
                        }
                    }
                }
            }
            Packing::FaceCentredCubic { a } => {
                // n0 and λ do not depend on the lattice's orientation: the cube's axes here, the
                // sites `h (i, j, k)` with `i + j + k` even and `h = a/√2`
                let h = a / 2f64.sqrt();
                let m = (radius / h).ceil() as i64 + 1;
                for k in -m..=m {
                    for j in -m..=m {
                        for i in -m..=m {
                            if (i + j + k).rem_euclid(2) == 0 && (i, j, k) != (0, 0, 0) {
                                out.push(vec![i as f64 * h, j as f64 * h, k as f64 * h]);
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// Constants of one effective radius, computed on a full lattice of the scene's packing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KernelConstants {
    /// Effective radius r_e [m].
    pub re: f64,
    /// Particle number density of the full lattice, eq. (9).
    pub n0: f64,
    /// λ of eq. (8): Σ r² w / Σ w over the full lattice [m²].
    pub lambda: f64,
    /// `Σ_j |w'(r_j)| r_j = Σ_j r_e/r_j` over the full lattice (≈ d n0): the scale of the
    /// number-density constraint's gradient ([`crate::pressure::constraint`]).
    pub constraint_sum: f64,
    /// n0 and `Σ_j r_j |w_s'(r_j)|` of [`smooth_weight`] over the full lattice.
    pub smooth_n0: f64,
    pub smooth_constraint_sum: f64,
}

/// Derivative of the weight function (7): `w'(r) = −r_e/r²` for `0 < r ≤ r_e`, else 0.
#[inline]
pub fn weight_derivative(r: f64, re: f64) -> f64 {
    if r > 0.0 && r <= re { -re / (r * r) } else { 0.0 }
}

/// A weight of the shape of eq. (7) whose slope also vanishes at `r_e` (Shakibaeinia & Jin 2010):
/// `w_s(r) = r_e/r + r/r_e − 2` for `0 < r ≤ r_e`, else 0. A force built from `w'` (the
/// constraint's gradient) is then continuous where a neighbour crosses `r_e`; with eq. (7),
/// whose slope there is `−1/r_e`, it jumps.
#[inline]
pub fn smooth_weight(r: f64, re: f64) -> f64 {
    if r > 0.0 && r <= re { re / r + r / re - 2.0 } else { 0.0 }
}

/// Derivative of [`smooth_weight`]: `−r_e/r² + 1/r_e`, zero at `r_e`.
#[inline]
pub fn smooth_weight_derivative(r: f64, re: f64) -> f64 {
    if r > 0.0 && r <= re { -re / (r * r) + 1.0 / re } else { 0.0 }
}

impl KernelConstants {
    /// n0 and λ at an interior particle of a full square lattice in `dim` dimensions.
    pub fn from_lattice(dim: usize, l0: f64, re: f64) -> Self {
        Self::from_packing(Packing::Square, dim, l0, re)
    }

    /// n0 and λ at an interior particle of a full lattice of `packing`.
    pub fn from_packing(packing: Packing, dim: usize, l0: f64, re: f64) -> Self {
        let (mut n0, mut sum_r2w, mut constraint_sum, mut smooth_n0, mut smooth_constraint_sum) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for offset in packing.offsets(dim, l0, re) {
            let r2: f64 = offset.iter().map(|x| x * x).sum();
            let r = r2.sqrt();
            let w = weight(r, re);
            n0 += w;
            sum_r2w += r2 * w;
            constraint_sum += -weight_derivative(r, re) * r;
            smooth_n0 += smooth_weight(r, re);
            smooth_constraint_sum += -smooth_weight_derivative(r, re) * r;
        }
        KernelConstants { re, n0, lambda: sum_r2w / n0, constraint_sum, smooth_n0, smooth_constraint_sum }
    }

    /// Coefficient `2d/(n0 λ)` of the Laplacian model, eq. (6).
    pub fn laplacian_coefficient(&self, dim: usize) -> f64 {
        2.0 * dim as f64 / (self.n0 * self.lambda)
    }

    /// Coefficient `d/n0` of the gradient model, eq. (5).
    pub fn gradient_coefficient(&self, dim: usize) -> f64 {
        dim as f64 / self.n0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weight_is_zero_outside_and_positive_inside() {
        assert_eq!(weight(2.1, 2.1), 0.0);
        assert_eq!(weight(2.2, 2.1), 0.0);
        assert!((weight(1.0, 2.1) - 1.1).abs() < 1e-15);
    }

    #[test]
    fn lattice_constants_2d_re_2_1() {
        // Neighbours within 2.1 l0 on a square lattice: 4 at 1, 4 at √2, 4 at 2.
        let k = KernelConstants::from_lattice(2, 1.0, 2.1);
        let w = |r: f64| 2.1 / r - 1.0;
        let n0 = 4.0 * w(1.0) + 4.0 * w(2f64.sqrt()) + 4.0 * w(2.0);
        let lam = (4.0 * w(1.0) + 4.0 * 2.0 * w(2f64.sqrt()) + 4.0 * 4.0 * w(2.0)) / n0;
        assert!((k.n0 - n0).abs() < 1e-12);
        assert!((k.lambda - lam).abs() < 1e-12);
    }

    #[test]
    fn the_smooth_weight_has_no_slope_at_re_and_its_derivative_is_exact() {
        let re = 2.1;
        assert_eq!(smooth_weight(re, re), 0.0);
        assert!(smooth_weight_derivative(re, re).abs() < 1e-15);
        assert!(weight_derivative(re, re) < -0.4, "eq. (7) has the slope −1/r_e there");
        for r in [0.5, 1.0, 1.7, 2.05] {
            let h = 1e-6;
            let fd = (smooth_weight(r + h, re) - smooth_weight(r - h, re)) / (2.0 * h);
            assert!((smooth_weight_derivative(r, re) - fd).abs() < 1e-8, "at {r}");
            let fd = (weight(r + h, re) - weight(r - h, re)) / (2.0 * h);
            assert!((weight_derivative(r, re) - fd).abs() < 1e-8, "at {r}");
        }
    }

    /// The hexagonal lattice's constants: the first ring of six at a, … computed by hand for
    /// r_e = 2.1 l0 (rings at a, √3 a; 2a = 2.15 l0 lies outside).
    #[test]
    fn hexagonal_constants_by_hand() {
        let l0 = 1.0;
        let Packing::Hexagonal { a, b } = Packing::hexagonal(l0, None) else { panic!() };
        assert!((b - a * 3f64.sqrt() / 2.0).abs() < 1e-12);
        let k = KernelConstants::from_packing(Packing::Hexagonal { a, b }, 2, l0, 2.1);
        let w = |r: f64| 2.1 / r - 1.0;
        assert!(2.0 * a > 2.1 && 3f64.sqrt() * a < 2.1);
        let n0 = 6.0 * w(a) + 6.0 * w(3f64.sqrt() * a);
        assert!((k.n0 - n0).abs() < 1e-12, "{} vs {n0}", k.n0);
        let lam = (6.0 * a * a * w(a) + 6.0 * 3.0 * a * a * w(3f64.sqrt() * a)) / n0;
        assert!((k.lambda - lam).abs() < 1e-12);
    }

    /// The face-centred cubic lattice's constants by hand for r_e = 2.1 l0 (in the cube's axes,
    /// `h = a/√2`): shells of 12 at √2 h,
    /// 6 at 2h, 24 at √6 h (2.1 l0 = 2.65 h; the next shell, 12 at √8 h = 2.83 h, lies outside).
    #[test]
    fn face_centred_cubic_constants_by_hand() {
        let l0 = 1.0;
        let packing = Packing::face_centred_cubic(l0);
        let Packing::FaceCentredCubic { a } = packing else { panic!() };
        let h = a / 2f64.sqrt();
        assert!((2.0 * h * h * h - l0).abs() < 1e-12, "one particle per l0³");
        let k = KernelConstants::from_packing(packing, 3, l0, 2.1);
        let w = |r: f64| 2.1 / r - 1.0;
        let shells = [(12.0, 2f64.sqrt() * h), (6.0, 2.0 * h), (24.0, 6f64.sqrt() * h)];
        assert!(8f64.sqrt() * h > 2.1 && 6f64.sqrt() * h < 2.1);
        let n0: f64 = shells.iter().map(|&(c, r)| c * w(r)).sum();
        assert!((k.n0 - n0).abs() < 1e-12, "{} vs {n0}", k.n0);
        let lam = shells.iter().map(|&(c, r)| c * r * r * w(r)).sum::<f64>() / n0;
        assert!((k.lambda - lam).abs() < 1e-12);
    }

    #[test]
    fn lambda_scales_with_spacing_squared() {
        let a = KernelConstants::from_lattice(3, 1.0, 3.1);
        let b = KernelConstants::from_lattice(3, 0.01, 0.031);
        assert!((a.n0 - b.n0).abs() < 1e-9);
        assert!((a.lambda * 1e-4 - b.lambda).abs() < 1e-15);
    }
}
