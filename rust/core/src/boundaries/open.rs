//! Open boundaries: inflows that hold a water depth — a buffer of moving inflow particles (the
//! paper's form) or a constant-head reservoir — and an outflow that removes water.
//!
//! **Inflow buffer** (the paper: "an inflow boundary is represented as moving particles;
//! velocities and pressures are given to the particles at the boundary"). A layer of
//! [`Kind::Inflow`] particles, `length` thick (at least the largest effective radius), lies behind
//! the inlet face `x[axis] = face`, from the floor up to the held level. Each step:
//! * their **pressure** is given, as MPS water at rest carries it below a surface at `level`:
//!   `p = ρ g (level − z)` (the hydrostatic tank test measures this within 3 %), except on the top
//!   row, which is on the free surface and has `p = 0` like the surface water beside it — a
//!   Dirichlet condition in the pressure equation, used by the gradient of the fluid in front;
//! * their **velocity** is given: normal to the face, either a fixed inflow speed or (default)
//!   extrapolated from the water in front — each row moves so as to stay one spacing behind the
//!   first water particle of its row (a zero-gradient condition on the motion: the buffer follows
//!   the water, a lattice spacing behind it, and never crowds it — crowding gives MPS pressure
//!   spikes; an earlier form that took the mean velocity of the water in front let the two drift
//!   together, and the inlet pulsed); they move along the axis only, so each row stays a row;
//! * a particle that crosses the face becomes fluid, and a new inflow particle takes its place at
//!   the back of the buffer (one buffer length behind, same row and velocity): the buffer stays full
//!   and the depth at the face stays at the level. A particle that drifts out of the back (reverse
//!   flow) re-enters at the front; fluid that enters the buffer is absorbed (counted).
//!
//! The paper's inflow holds the water depth h2 at the upstream face of the porous block ("water is
//! poured into the right hand side of soil layer to keep water depth h2 constant"). It is modelled
//! as in the experiment: a reservoir of free water against that face, topped up so that its free
//! surface stays at h2 — whenever a lattice point of the reservoir's top row (half a spacing below
//! h2) has no fluid particle closer than one spacing (its lattice neighbours stand exactly one
//! spacing away), a particle is generated there. The water then
//! enters the block driven by its own hydrostatic pressure. Fluid that passes the outflow plane
//! is removed.

use crate::domain::Aabb;
use crate::kernel::Packing;
use crate::particles::{Kind, Particles};
use nalgebra::SVector;

/// The share of the gap error a buffer row closes per step ([`InflowBuffer::speed_at`]): a
/// 10-step time constant, far shorter than the time the water takes to move a spacing, and long
/// against the step-to-step jitter of single particles. A row that follows water moving at U
/// trails it by `U Δt / FOLLOW_GAIN` beyond its spacing, a gap that costs the water next to the
/// face number density and so head: in the Darcy box (h2 = 0.25 m, l0 = 0.01 m) the discharge is
/// −4.3 % of Charnyi's exact value with the 20-step constant of 0.05 and −1.5 % with 0.1; 0.15
/// gives −0.7 % but leaves the shallowest seepage run (h2 = 0.04 m) unsteady by 40 s, and
/// following the water's velocity as well (no lag: +0.1 %) crowds it (10 particles absorbed in
/// 20 s of the steepest seepage run, against 1).
pub const FOLLOW_GAIN: f64 = 0.1;

/// The inflow of a scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inflow<const D: usize> {
    /// Moving inflow particles with given velocity and pressure (the paper's form).
    Buffer(InflowBuffer),
    /// A reservoir of free water topped up to a level.
    Reservoir(Reservoir<D>),
}

/// A buffer of inflow particles behind the face `x[axis] = face`, on `side` (+1: at larger
/// coordinates, so the water flows towards −x), `length` thick, holding the free surface at
/// `level` (the last axis is vertical).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InflowBuffer {
    pub axis: usize,
    pub face: f64,
    pub side: f64,
    pub length: f64,
    pub level: f64,
    /// Given inflow speed into the domain [m/s]; `None`: extrapolated from the fluid in front.
    pub speed: Option<f64>,
}

/// How a buffer's particles lie in rows, from the scene's packing ([`BufferRows::of`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BufferRows {
    /// Spacing along a row (l0; the hexagonal lattice's `a`): a row keeps it behind the water.
    pub pitch: f64,
    /// Spacing between rows (l0; the hexagonal lattice's `b`): only the top row, within it of the
    /// level, is on the free surface.
    pub rise: f64,
    /// Whether a particle that enters the domain is replaced as many pitches behind as its row
    /// has particles (the hexagonal lattice: the row stays on the lattice whatever the buffer's
    /// length), rather than one buffer length behind (the square lattice).
    pub own_period: bool,
}

impl BufferRows {
    /// The rows of a buffer on `packing` at spacing `l0` (the face-centred cubic packing takes no
    /// inflow; the square lattice's rows serve it).
    pub fn of(packing: Packing, l0: f64) -> Self {
        match packing {
            Packing::Hexagonal { a, b } => BufferRows { pitch: a, rise: b, own_period: true },
            _ => BufferRows { pitch: l0, rise: l0, own_period: false },
        }
    }
}

/// What one update of the buffer did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BufferUpdate {
    /// Inflow particles that crossed the face and became fluid.
    pub entered: usize,
    /// Fluid particles that went into the buffer and were absorbed.
    pub absorbed: usize,
}

impl InflowBuffer {
    /// Given pressure of an inflow particle at height `z`: `ρ g (level − z)`, and 0 on the top row
    /// (`z > level − rise`, the free surface; `rise` the spacing of the rows, [`BufferRows`]).
    pub fn pressure(&self, z: f64, density: f64, gravity: f64, rise: f64) -> f64 {
        if z > self.level - rise { 0.0 } else { density * gravity * (self.level - z) }
    }

    /// The Dirichlet rows of the pressure equation: every inflow particle gets its given pressure
    /// ([`InflowBuffer::pressure`], `rise` the spacing of its rows) and is marked in `given` (no
    /// unknown).
    pub fn give_pressure<const D: usize>(&self, particles: &mut Particles<D>, density: f64, gravity: f64, rise: f64, given: &mut [bool]) {
        let p = &mut *particles;
        for (((x, k), pressure), given) in p.position.iter().zip(&p.kind).zip(p.pressure.iter_mut()).zip(given.iter_mut()) {
            if *k == Kind::Inflow {
                *pressure = self.pressure(x[D - 1], density, gravity, rise);
                *given = true;
            }
        }
    }

    /// Signed distance behind the face (> 0 inside the buffer, < 0 in the domain).
    fn behind<const D: usize>(&self, x: &SVector<f64, D>) -> f64 {
        (x[self.axis] - self.face) * self.side
    }

    /// Inflow speed (into the domain) of the row at height `z` whose front particle is `front`
    /// behind the face: the given speed, or (extrapolated) the speed that keeps the row one
    /// spacing behind the first fluid particle in front of it — the front closes [`FOLLOW_GAIN`]
    /// of the difference per step, at most 0.05 l0 per step. NaN where the row has no fluid within
    /// 2 l0 in front. `ahead`: the fluid particles within 2 l0 in front of the face (the only ones
    /// it looks at).
    pub fn speed_at<const D: usize>(&self, particles: &Particles<D>, ahead: &[usize], z: f64, front: f64, dt: f64, spacing: f64) -> f64 {
        if let Some(s) = self.speed {
            return s;
        }
        let mut nearest = f64::INFINITY;
        for &i in ahead {
            let x = &particles.position[i];
            let distance = -self.behind(x);
            if distance > -spacing && distance <= 2.0 * spacing && (x[D - 1] - z).abs() < 0.5 * spacing {
                nearest = nearest.min(distance);
            }
        }
        if !nearest.is_finite() {
            return f64::NAN;
        }
        let target = spacing - nearest; // where the front should stand, behind the face
        let step = (FOLLOW_GAIN * (front - target)).clamp(-0.05 * spacing, 0.05 * spacing);
        step / dt
    }

    /// Sets the inflow particles' velocity, moves them by `dt`, wraps those that left at the back
    /// to the front, turns those that crossed the face into fluid (with a new inflow particle one
    /// buffer length behind each), and absorbs fluid that went into the buffer or closer than
    /// `spacing / 2` (the collision distance) to an inflow particle — two particles that close
    /// would give a pressure spike. An inflow particle that crosses the face with fluid closer than
    /// `spacing / 2` merges into it (the fluid already stands for that water; counted as absorbed
    /// fluid would double-count, so neither count changes). Rows are the heights of the inflow
    /// particles, to `spacing / 4`.
    pub fn update<const D: usize>(&self, particles: &mut Particles<D>, dt: f64, rows_of: BufferRows) -> BufferUpdate {
        let spacing = rows_of.pitch;
        // (height, front behind the face, speed, particles in the row)
        let mut rows: Vec<(f64, f64, f64, usize)> = Vec::new();
        for i in 0..particles.len() {
            if particles.kind[i] == Kind::Inflow {
                let z = particles.position[i][D - 1];
                let behind = self.behind(&particles.position[i]);
                match rows.iter_mut().find(|r| (r.0 - z).abs() < 0.25 * spacing) {
                    Some(r) => {
                        r.1 = r.1.min(behind);
                        r.3 += 1;
                    }
                    None => rows.push((z, behind, 0.0, 1)),
                }
            }
        }
        // the water in front of the face, found once: the rows' speeds and the crowding check use it
        let ahead: Vec<usize> = (0..particles.len())
            .filter(|&i| particles.kind[i] == Kind::Fluid && self.behind(&particles.position[i]) >= -2.0 * spacing)
            .collect();
        for r in rows.iter_mut() {
            r.2 = self.speed_at(particles, &ahead, r.0, r.1, dt, spacing);
        }
        // rows with no fluid in front (a dip of the surface at the face) move with the others
        if self.speed.is_none() && !rows.is_empty() {
            let known: Vec<f64> = rows.iter().map(|r| r.2).filter(|v| !v.is_nan()).collect();
            let mean = if known.is_empty() { 0.0 } else { known.iter().sum::<f64>() / known.len() as f64 };
            for r in rows.iter_mut() {
                if r.2.is_nan() {
                    r.2 = mean;
                }
            }
        }
        let close = 0.5 * spacing;
        let n = particles.len();
        // fluid just in front of the face: the only fluid an inflow particle can come close to
        let front: Vec<usize> = ahead.into_iter().filter(|&i| self.behind(&particles.position[i]) > -spacing).collect();
        let mut done = BufferUpdate::default();
        let mut keep = vec![true; n];
        for i in 0..n {
            if particles.kind[i] != Kind::Inflow {
                continue;
            }
            let z = particles.position[i][D - 1];
            let row = rows.iter().find(|r| (r.0 - z).abs() < 0.25 * spacing);
            let speed = row.map_or(0.0, |r| r.2);
            // how far behind a particle's successor comes: the buffer's length, or the row's own
            // period
            let length = match row {
                Some(r) if rows_of.own_period => r.3 as f64 * spacing,
                _ => self.length,
            };
            let mut u = SVector::<f64, D>::zeros();
            u[self.axis] = -self.side * speed;
            particles.velocity[i] = u;
            particles.position[i][self.axis] += u[self.axis] * dt;
            let behind = self.behind(&particles.position[i]);
            if behind > length {
                particles.position[i][self.axis] -= self.side * length;
            } else if behind < 0.0 {
                let mut back = particles.position[i];
                back[self.axis] += self.side * length;
                let x = particles.position[i];
                if front.iter().any(|&j| (particles.position[j] - x).norm() < close) {
                    keep[i] = false; // merges into the fluid beside it
                } else {
                    particles.kind[i] = Kind::Fluid;
                    done.entered += 1;
                }
                particles.push(back, Kind::Inflow);
                let last = particles.len() - 1;
                particles.velocity[last] = u;
                particles.pressure[last] = particles.pressure[i];
            }
        }
        // fluid inside the buffer, or too close to an inflow particle, is absorbed
        let buffer_front: Vec<SVector<f64, D>> = (0..particles.len())
            .filter(|&i| {
                particles.kind[i] == Kind::Inflow && keep.get(i).copied().unwrap_or(true) && self.behind(&particles.position[i]) < spacing
            })
            .map(|i| particles.position[i])
            .collect();
        for &j in &front {
            let x = particles.position[j];
            let behind = self.behind(&x);
            let inside = behind >= 0.0 && behind <= self.length && x[D - 1] < self.level;
            if inside || buffer_front.iter().any(|b| (b - x).norm() < close) {
                keep[j] = false;
                done.absorbed += 1;
            }
        }
        if keep.iter().any(|&k| !k) {
            keep.resize(particles.len(), true);
            particles.retain(&keep);
        }
        done
    }
}

/// A region of free water whose surface is held at `level` (the last axis is vertical).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reservoir<const D: usize> {
    pub region: Aabb<D>,
    pub level: f64,
}

/// Fluid beyond the plane `x[axis] = position` on `side` (−1: at smaller x) is removed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outflow {
    pub axis: usize,
    pub position: f64,
    pub side: f64,
}

impl<const D: usize> Reservoir<D> {
    /// The lattice points of the top row, half a spacing below the level.
    pub fn generation_points(&self, spacing: f64) -> Vec<SVector<f64, D>> {
        let counts: Vec<usize> =
            (0..D - 1).map(|k| ((self.region.hi[k] - self.region.lo[k]) / spacing - 1e-9).ceil().max(0.0) as usize).collect();
        let total: usize = counts.iter().product();
        (0..total)
            .map(|flat| {
                let mut rest = flat;
                let mut x = SVector::<f64, D>::zeros();
                for k in 0..D - 1 {
                    x[k] = self.region.lo[k] + ((rest % counts[k]) as f64 + 0.5) * spacing;
                    rest /= counts[k];
                }
                x[D - 1] = self.level - 0.5 * spacing;
                x
            })
            .collect()
    }

    /// Tops the reservoir up: a particle at each generation point with no fluid particle within
    /// one spacing (to rounding), moving with the mean velocity of the fluid within two spacings
    /// (or at rest). A smaller distance tops up while the surface merely bobs and lifts the level.
    pub fn top_up(&self, particles: &mut Particles<D>, points: &[SVector<f64, D>], spacing: f64) -> usize {
        let mut added = 0;
        for q in points {
            let (mut nearest, mut sum, mut count) = (f64::INFINITY, SVector::<f64, D>::zeros(), 0usize);
            for i in 0..particles.len() {
                if particles.kind[i] != Kind::Fluid {
                    continue;
                }
                let d = (particles.position[i] - q).norm();
                nearest = nearest.min(d);
                if d < 2.0 * spacing {
                    sum += particles.velocity[i];
                    count += 1;
                }
            }
            if nearest >= (1.0 - 1e-9) * spacing {
                particles.push(*q, Kind::Fluid);
                let last = particles.len() - 1;
                if count > 0 {
                    particles.velocity[last] = sum / count as f64;
                }
                added += 1;
            }
        }
        added
    }
}

impl Outflow {
    /// Removes the fluid particles beyond the plane; returns how many.
    pub fn remove<const D: usize>(&self, particles: &mut Particles<D>) -> usize {
        let keep: Vec<bool> = (0..particles.len())
            .map(|i| particles.kind[i] != Kind::Fluid || (particles.position[i][self.axis] - self.position) * self.side <= 0.0)
            .collect();
        let before = particles.len();
        particles.retain(&keep);
        before - particles.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    /// A buffer 4 l0 thick behind x = 0 (at x > 0), two rows, and fluid in front moving at −0.1 m/s.
    fn buffer_scene(l0: f64) -> (InflowBuffer, Particles<2>) {
        let buffer = InflowBuffer { axis: 0, face: 0.0, side: 1.0, length: 4.0 * l0, level: 2.0 * l0, speed: None };
        let mut p = Particles::<2>::default();
        for row in 0..2 {
            let z = (row as f64 + 0.5) * l0;
            for k in 0..4 {
                p.push(Vector2::new((k as f64 + 0.5) * l0, z), Kind::Inflow);
            }
            for k in 0..3 {
                p.push(Vector2::new(-(k as f64 + 0.5) * l0, z), Kind::Fluid);
                let last = p.len() - 1;
                p.velocity[last] = Vector2::new(-0.1, 0.0);
            }
        }
        (buffer, p)
    }

    /// Moves the fluid off towards −x at 0.01 m/s for `steps` steps of 1 ms, updating the buffer
    /// after each (no fluid may be absorbed); returns how many inflow particles entered.
    fn water_moves_off(buffer: &InflowBuffer, p: &mut Particles<2>, steps: usize, rows: BufferRows) -> usize {
        let dt = 1e-3;
        let mut entered = 0;
        for _ in 0..steps {
            for i in 0..p.len() {
                if p.kind[i] == Kind::Fluid {
                    p.position[i][0] -= 0.01 * dt;
                }
            }
            let done = buffer.update(p, dt, rows);
            assert_eq!(done.absorbed, 0);
            entered += done.entered;
        }
        entered
    }

    /// On the hexagonal lattice (a = 1.07 l0 along a row, rows b apart, every other one shifted by
    /// a/2) a buffer 4 l0 long holds rows of 4 and of 3 particles: each row keeps a behind the water
    /// in front of it and renews itself on its own period, so after the water has moved off by
    /// several pitches every row is still one lattice row, a apart, buffer and water alike.
    #[test]
    fn a_hexagonal_buffer_keeps_each_row_on_the_lattice() {
        let l0 = 0.01;
        let packing = Packing::hexagonal(l0, None);
        let Packing::Hexagonal { a, b } = packing else { panic!() };
        let length = 4.0 * l0;
        let buffer = InflowBuffer { axis: 0, face: 0.0, side: 1.0, length, level: 2.0 * b, speed: None };
        let rows = BufferRows::of(packing, l0);
        let mut p = Particles::<2>::default();
        let mut counts = Vec::new();
        for row in 0..2 {
            let (z, shift) = ((row as f64 + 0.5) * b, 0.25 + 0.5 * row as f64);
            let inside: Vec<f64> = (0..6).map(|k| (k as f64 + shift) * a).filter(|&x| x < length).collect();
            counts.push(inside.len());
            for x in inside {
                p.push(Vector2::new(x, z), Kind::Inflow);
            }
            for k in 1..4 {
                p.push(Vector2::new((shift - k as f64) * a, z), Kind::Fluid);
            }
        }
        assert_ne!(counts[0], counts[1], "rows of different lengths");
        let entered = water_moves_off(&buffer, &mut p, 3000, rows);
        assert!(entered >= 4, "{entered} entered: 3 cm is 2.8 pitches per row");
        for (row, &count) in counts.iter().enumerate() {
            let z = (row as f64 + 0.5) * b;
            let in_row = |i: usize| (p.position[i][1] - z).abs() < 1e-9;
            assert_eq!((0..p.len()).filter(|&i| in_row(i) && p.kind[i] == Kind::Inflow).count(), count, "row {row} stays full");
            let mut xs: Vec<f64> = (0..p.len()).filter(|&i| in_row(i)).map(|i| p.position[i][0]).collect();
            xs.sort_by(f64::total_cmp);
            // a apart, to the follower's lag (0.01 m/s × its 10-step time constant = 0.01 l0)
            for w in xs.windows(2) {
                assert!((w[1] - w[0] - a).abs() < 0.03 * l0, "row {row}: {xs:?}");
            }
        }
        // the top row is on the free surface, the one below carries ρ g (level − z)
        assert_eq!(buffer.pressure(1.5 * b, 1000.0, 9.81, rows.rise), 0.0);
        assert!((buffer.pressure(0.5 * b, 1000.0, 9.81, rows.rise) - 1000.0 * 9.81 * 1.5 * b).abs() < 1e-9);
    }

    #[test]
    fn inflow_buffer_follows_the_fluid_a_spacing_behind_and_regenerates() {
        let l0 = 0.01;
        let (buffer, mut p) = buffer_scene(l0);
        // the water moves off at 0.01 m/s for 2 s (2 spacings); the buffer follows
        let entered = water_moves_off(&buffer, &mut p, 2000, BufferRows::of(Packing::Square, l0));
        assert_eq!(entered, 4, "two particles per row entered");
        assert_eq!(p.count(Kind::Inflow), 8, "the buffer stays full");
        for row in 0..2 {
            let z = (row as f64 + 0.5) * l0;
            let mut xs: Vec<f64> = (0..p.len()).filter(|&i| (p.position[i][1] - z).abs() < 1e-9).map(|i| p.position[i][0]).collect();
            xs.sort_by(f64::total_cmp);
            // one lattice row again: fluid and buffer a spacing apart, to the follower's lag
            // (speed × its 10-step time constant = 0.01 m/s × 0.01 s = 0.01 l0)
            for w in xs.windows(2) {
                assert!((w[1] - w[0] - l0).abs() < 0.03 * l0, "row {row}: {xs:?}");
            }
        }
    }

    #[test]
    fn an_inflow_particle_crossing_onto_fluid_merges_into_it() {
        let l0 = 0.01;
        let (mut buffer, mut p) = buffer_scene(l0);
        buffer.speed = Some(0.1); // a given speed pushes the buffer onto water at rest
        let done = buffer.update(&mut p, 0.06, BufferRows::of(Packing::Square, l0));
        assert_eq!(done, BufferUpdate { entered: 0, absorbed: 0 });
        assert_eq!(p.count(Kind::Fluid), 6);
        assert_eq!(p.count(Kind::Inflow), 8, "the buffer stays full");
    }

    #[test]
    fn inflow_buffer_pressure_is_hydrostatic_from_the_level() {
        let b = InflowBuffer { axis: 0, face: 0.0, side: 1.0, length: 0.04, level: 0.2, speed: Some(0.0) };
        assert_eq!(b.pressure(0.195, 1000.0, 9.81, 0.01), 0.0, "top row: on the free surface");
        assert!((b.pressure(0.185, 1000.0, 9.81, 0.01) - 1000.0 * 9.81 * 0.015).abs() < 1e-9);
        assert!((b.pressure(0.005, 1000.0, 9.81, 0.01) - 1000.0 * 9.81 * 0.195).abs() < 1e-9);
        assert_eq!(b.pressure(0.3, 1000.0, 9.81, 0.01), 0.0);
    }

    #[test]
    fn fluid_entering_the_buffer_is_absorbed_and_back_drift_wraps() {
        let l0 = 0.01;
        let (mut buffer, mut p) = buffer_scene(l0);
        buffer.speed = Some(-0.1); // reverse flow: out of the domain
        p.push(Vector2::new(0.2 * l0, 0.5 * l0), Kind::Fluid); // a fluid particle inside the buffer
        let done = buffer.update(&mut p, 0.06, BufferRows::of(Packing::Square, l0));
        assert_eq!(done, BufferUpdate { entered: 0, absorbed: 1 });
        assert_eq!(p.count(Kind::Inflow), 8);
        assert!((0..p.len()).filter(|&i| p.kind[i] == Kind::Inflow).all(|i| p.position[i][0] >= 0.0 && p.position[i][0] <= 4.0 * l0));
    }

    #[test]
    fn reservoir_tops_up_only_where_the_surface_dropped() {
        let l0 = 0.01;
        let r = Reservoir::<2> { region: Aabb::new(Vector2::new(0.0, 0.0), Vector2::new(0.04, 0.1)), level: 0.1 };
        let points = r.generation_points(l0);
        assert_eq!(points.len(), 4);
        assert!(points.iter().all(|p| (p[1] - 0.095).abs() < 1e-12));
        let mut p = Particles::<2>::default();
        p.push(Vector2::new(0.005, 0.095), Kind::Fluid); // the first column is full
        p.push(Vector2::new(0.025, 0.080), Kind::Fluid); // the third has dropped 1.5 l0
        assert_eq!(r.top_up(&mut p, &points, l0), 3);
        assert_eq!(p.count(Kind::Fluid), 5);
        assert_eq!(r.top_up(&mut p, &points, l0), 0); // now full
    }

    #[test]
    fn outflow_removes_only_fluid_beyond_the_plane() {
        let mut p = Particles::<2>::default();
        p.push(Vector2::new(-0.2, 0.0), Kind::Fluid);
        p.push(Vector2::new(-0.2, -0.1), Kind::Wall);
        p.push(Vector2::new(0.1, 0.0), Kind::Fluid);
        let out = Outflow { axis: 0, position: -0.1, side: -1.0 };
        assert_eq!(out.remove(&mut p), 1);
        assert_eq!(p.len(), 2);
        assert_eq!(p.kind, vec![Kind::Wall, Kind::Fluid]);
    }
}
