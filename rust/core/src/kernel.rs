//! The MPS weight function and the model constants n0 and λ of a full lattice.

/// Weight function, eq. (7): `w(r) = r_e/r − 1` for `0 < r ≤ r_e`, else 0.
#[inline]
pub fn weight(r: f64, re: f64) -> f64 {
    if r > 0.0 && r <= re { re / r - 1.0 } else { 0.0 }
}

/// Constants of one effective radius, computed on a full square/cubic lattice of spacing `l0`.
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
}

/// Derivative of the weight function (7): `w'(r) = −r_e/r²` for `0 < r ≤ r_e`, else 0.
#[inline]
pub fn weight_derivative(r: f64, re: f64) -> f64 {
    if r > 0.0 && r <= re { -re / (r * r) } else { 0.0 }
}

impl KernelConstants {
    /// n0 and λ at an interior particle of a full lattice in `dim` dimensions.
    pub fn from_lattice(dim: usize, l0: f64, re: f64) -> Self {
        let m = (re / l0).ceil() as i64 + 1;
        let (mut n0, mut sum_r2w, mut constraint_sum) = (0.0, 0.0, 0.0);
        let mut offset = vec![-m; dim];
        loop {
            let r2: f64 = offset.iter().map(|&k| (k as f64 * l0).powi(2)).sum();
            let w = weight(r2.sqrt(), re);
            n0 += w;
            sum_r2w += r2 * w;
            constraint_sum += -weight_derivative(r2.sqrt(), re) * r2.sqrt();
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
        KernelConstants { re, n0, lambda: sum_r2w / n0, constraint_sum }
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
    fn lambda_scales_with_spacing_squared() {
        let a = KernelConstants::from_lattice(3, 1.0, 3.1);
        let b = KernelConstants::from_lattice(3, 0.01, 0.031);
        assert!((a.n0 - b.n0).abs() < 1e-9);
        assert!((a.lambda * 1e-4 - b.lambda).abs() < 1e-15);
    }
}
