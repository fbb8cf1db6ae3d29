//! Measurements on the fluid particles: velocity profiles, section means, the surge front.

use crate::error::{MpsError, Result};
use crate::particles::Particles;

/// The most bins of a velocity profile.
pub const MAX_BINS: usize = 1_000_000;

/// Fluid particles within half a `width` of the plane `x[axis] = position`.
fn in_section<const D: usize>(p: &Particles<D>, axis: usize, position: f64, width: f64) -> impl Iterator<Item = usize> + '_ {
    (0..p.len()).filter(move |&i| p.kind[i].moves() && (p.position[i][axis] - position).abs() <= 0.5 * width)
}

/// Velocity profile across the section `x[axis] = position`: fluid particles within `width/2` of it,
/// binned along `across` into bins of height `bin`, returned as (bin centre, mean velocity
/// component along `axis`, particle count) for the non-empty bins, bottom to top. An error when
/// the axes are not two different axes below `D`, `bin` is not a finite length > 0 or the section
/// would need more than [`MAX_BINS`] bins.
pub fn velocity_profile<const D: usize>(
    p: &Particles<D>,
    axis: usize,
    position: f64,
    width: f64,
    across: usize,
    bin: f64,
) -> Result<Vec<(f64, f64, usize)>> {
    if axis >= D || across >= D || axis == across {
        return Err(MpsError::invalid("axis, across", format!("{axis}, {across}"), format!("two different axes below {D}")));
    }
    if !(bin.is_finite() && bin > 0.0) {
        return Err(MpsError::invalid("bin", bin, "a finite bin height > 0 m"));
    }
    let members: Vec<usize> = in_section(p, axis, position, width).collect();
    if members.is_empty() {
        return Ok(Vec::new());
    }
    let zmin = members.iter().map(|&i| p.position[i][across]).fold(f64::INFINITY, f64::min);
    let zmax = members.iter().map(|&i| p.position[i][across]).fold(f64::NEG_INFINITY, f64::max);
    let bins = (zmax - zmin) / bin;
    if bins.is_nan() || bins >= MAX_BINS as f64 {
        return Err(MpsError::invalid(
            "bin",
            bin,
            format!("a bin height giving at most {MAX_BINS} bins over the section's {:.3e} m", zmax - zmin),
        ));
    }
    let bins_of = |z: f64| ((z - zmin) / bin + 0.5).floor() as usize; // bins centred on zmin + k·bin
    let nbins = members.iter().map(|&i| bins_of(p.position[i][across])).max().unwrap() + 1;
    let mut sum = vec![0.0; nbins];
    let mut count = vec![0usize; nbins];
    for &i in &members {
        let b = bins_of(p.position[i][across]);
        sum[b] += p.velocity[i][axis];
        count[b] += 1;
    }
    Ok((0..nbins).filter(|&b| count[b] > 0).map(|b| (zmin + b as f64 * bin, sum[b] / count[b] as f64, count[b])).collect())
}

/// Mean velocity component along `axis` of the fluid particles within `width/2` of the section
/// (None when the section holds no fluid); an error for an axis not below `D`.
pub fn mean_velocity<const D: usize>(p: &Particles<D>, axis: usize, position: f64, width: f64) -> Result<Option<f64>> {
    check_axis::<D>(axis)?;
    let (mut sum, mut n) = (0.0, 0usize);
    for i in in_section(p, axis, position, width) {
        sum += p.velocity[i][axis];
        n += 1;
    }
    Ok((n > 0).then(|| sum / n as f64))
}

/// Surge front: the largest coordinate along `axis` of the fluid particles (None without fluid);
/// an error for an axis not below `D`.
pub fn surge_front<const D: usize>(p: &Particles<D>, axis: usize) -> Result<Option<f64>> {
    check_axis::<D>(axis)?;
    Ok((0..p.len()).filter(|&i| p.kind[i].moves()).map(|i| p.position[i][axis]).reduce(f64::max))
}

fn check_axis<const D: usize>(axis: usize) -> Result<()> {
    if axis < D { Ok(()) } else { Err(MpsError::invalid("axis", axis, format!("an axis index below {D}"))) }
}
