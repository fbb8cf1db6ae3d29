//! The phases of the semi-implicit step, in the order of the paper's Fig. 2: predict (explicit
//! step, eqs. 10–11), neighbour search at r*, collide, number density and free surface (eqs. 9,
//! 13), pressure (eq. 12: source, assembly, solve), correct (eq. 11 with the pressure force, eq. 5),
//! shift; after the health check, the open boundaries.
//!
//! Each phase reads and writes the simulation's grouped state; a phase that can fail returns the
//! particle and cause.

use super::{Simulation, stencil_of};
use crate::boundaries::free_surface::detect_free_surface;
use crate::boundaries::open::Inflow;
use crate::domain::Domain;
use crate::effects::collision::velocity_after_collision;
use crate::effects::dynamic_stabilisation::dynamic_stabilisation_velocity;
use crate::effects::porous::{assign_media, temporary_velocity};
use crate::effects::shifting::{MAX_SHIFT, NEAR_SURFACE_RADIUS, near_surface, shift};
use crate::effects::viscous_acceleration;
use crate::error::Cause;
use crate::health;
use crate::kernel::weight;
use crate::neighbors::NeighborList;
use crate::particles::{Kind, Particles};
use crate::pressure::scheme::System;
use crate::pressure::solver::{RowIdentity, solve_reusing};
use crate::pressure::source::SourceCoefficients;
use crate::pressure::{NO_ROW, PorousPressure};
use nalgebra::SVector;
use rayon::prelude::*;
use std::time::Instant;

/// A phase's outcome: the particle and cause of a failure.
pub(super) type PhaseResult = std::result::Result<(), (usize, Cause)>;

impl<const D: usize> Simulation<D> {
    /// The step of Fig. 2, phase by phase, and the health check of its outcome; returns the
    /// particle and cause if it cannot go on.
    /// `parallel`: the loops run in parallel (on the pool this is called in).
    pub(super) fn run_phases(&mut self, parallel: bool) -> PhaseResult {
        self.fit_work_arrays();
        self.predict(parallel)?;
        self.find_neighbors(parallel);
        self.collide(parallel);
        self.number_density_and_free_surface(parallel);
        self.pressure(parallel)?;
        let t = Instant::now();
        self.correct(parallel);
        self.stabilise(parallel);
        self.shift(parallel);
        self.timers.phases.correction += t.elapsed();
        self.check_health(parallel)
    }

    /// The health check of the step's outcome ([`health::check`]), against the positions
    /// before the step.
    fn check_health(&self, parallel: bool) -> PhaseResult {
        let (p, limits) = (&self.particles, &self.params.health);
        match health::check(p, &self.rollback.position, &self.domain, &self.solids, self.spacing, limits, parallel) {
            Some(failure) => Err(failure),
            None => Ok(()),
        }
    }

    /// Resizes the work arrays to the particle count (it changes with open boundaries).
    fn fit_work_arrays(&mut self) {
        let n = self.particles.len();
        self.buffers.fit(n);
        if self.effects.porous {
            // walls and inflow particles keep nΔt/C_r of their medium (no drag: they do not move)
            self.porous.correction_step.resize(n, 0.0);
        }
    }

    /// Predict, eqs. (10)–(11): the temporary velocity and position
    /// `u* = u + (nΔt/C_r)((ν/n)∇²u − a g u − b g u|u| + g + f)`, `r* = r + Δt u*` (in free water
    /// n = C_r = 1, a = b = 0; the resistance explicit as in eq. 10 or semi-implicit,
    /// [`temporary_velocity`]), with the local medium of every particle and the neighbour list of
    /// the last step's r* — searched again first if a particle moved more than half the skin.
    /// Fails on a non-finite position (a runaway step), before the search would see it.
    fn predict(&mut self, parallel: bool) -> PhaseResult {
        let dt = self.params.time.dt;
        let l0 = self.spacing;
        let t = Instant::now();
        let smoothing = self.effects.porous && self.params.porous.porosity_smoothing;
        let needs_list = self.effects.viscosity || smoothing;
        // one pass over the displacements serves the list's validity and the porous loop's reach
        let mut drift2 = if needs_list || self.effects.porous { self.largest_drift_squared(parallel) } else { None };
        if needs_list && !self.within_skin(drift2) {
            self.build_neighbors(parallel);
            self.counters.extra_neighbor_searches += 1;
            drift2 = Some(0.0);
        }
        self.timers.phases.neighbors += t.elapsed();
        let t = Instant::now();
        if self.effects.porous {
            let t = Instant::now();
            self.set_drift(drift2);
            let porous = &mut self.porous;
            assign_media(&self.particles.position, &porous.zones, &mut self.particles.medium);
            let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
            let re = self.kernel_density.re;
            let smoothing = smoothing.then(|| (re, weight(l0, re)));
            porous.local.update(&stencil, &porous.media, &self.particles.medium, smoothing);
            for i in 0..porous.correction_step.len() {
                porous.correction_step[i] = porous.local.factor(i) * dt;
            }
            self.timers.effects.porous += t.elapsed();
        }
        if self.effects.viscosity {
            let t = Instant::now();
            let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
            viscous_acceleration(
                &stencil,
                &self.kernel_viscosity,
                &self.particles.velocity,
                self.params.fluid.viscosity,
                &mut self.buffers.acceleration,
            );
            self.timers.effects.viscosity += t.elapsed();
        }
        let body = self.params.fluid.gravity + self.params.fluid.body_force;
        let g = self.params.porous.resistance_gravity;
        let (porous, viscosity, resistance) = (self.effects.porous, self.effects.viscosity, self.params.porous.resistance);
        let (local, correction_step) = (&self.porous.local, &mut self.porous.correction_step);
        let (acceleration, domain) = (&self.buffers.acceleration, &self.domain);
        let Particles { position, velocity, kind, .. } = &mut self.particles;
        // u*, r* of particle i; its nΔt/C_r (over 1 + drag when semi-implicit) in a medium
        let advance = |i: usize, u: &mut SVector<f64, D>, x: &mut SVector<f64, D>| -> Option<f64> {
            if !kind[i].moves() {
                return None;
            }
            let viscous = if viscosity { acceleration[i] } else { SVector::zeros() };
            let mut h = None;
            *u = if porous {
                let (n, a, b) = (local.porosity[i], local.a[i], local.b[i]);
                let drag = g * (a + b * u.norm());
                let (u, step) = temporary_velocity(u, local.factor(i), dt, &(viscous / n + body), drag, resistance);
                h = Some(step);
                u
            } else {
                *u + (viscous + body) * dt
            };
            *x += *u * dt;
            domain.wrap(x);
            h
        };
        if porous {
            update_each3(velocity, position, correction_step, parallel, |i, u, x, h| {
                if let Some(step) = advance(i, u, x) {
                    *h = step;
                }
            });
        } else {
            update_each(velocity, position, parallel, |i, u, x| {
                advance(i, u, x);
            });
        }
        self.timers.phases.explicit += t.elapsed();

        // a runaway step (Δt far too large) can fling particles to infinity: stop before the search
        let runaway = |x: &SVector<f64, D>| x.iter().any(|v| !v.is_finite());
        let first = if parallel { position.par_iter().position_first(runaway) } else { position.iter().position(runaway) };
        if let Some(i) = first {
            return Err((i, Cause::NonFinite { quantity: "position" }));
        }
        Ok(())
    }

    /// The neighbour search at r*: one per step serves the collision, the number density, the
    /// pressure equation and the pressure force (and the next step's viscous term, thanks to the
    /// skin). With [`crate::parameters::Parallel::neighbor_reuse`] only where the list no longer
    /// holds every pair (a particle moved more than half the skin since it was built).
    fn find_neighbors(&mut self, parallel: bool) {
        let t = Instant::now();
        let drift2 = self.largest_drift_squared(parallel);
        if self.params.parallel.neighbor_reuse && self.within_skin(drift2) {
            self.set_drift(drift2); // the kept list's inner list serves the radii it still holds
        } else {
            self.build_neighbors(parallel);
        }
        self.timers.phases.neighbors += t.elapsed();
    }

    /// Collide (MPS-Basic's collision model, [`velocity_after_collision`]): fluid particles closer
    /// than the collision distance that approach each other, or a wall, lose the normal part of
    /// their approach velocity inelastically; the position follows the change of velocity.
    fn collide(&mut self, parallel: bool) {
        let t = Instant::now();
        if let Some(c) = self.params.stabilisation.collision {
            let t = Instant::now();
            let (dt, l0) = (self.params.time.dt, self.spacing);
            let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
            let work = &mut self.buffers.work;
            velocity_after_collision(
                &stencil,
                &self.particles.velocity,
                c.distance_ratio * l0,
                c.wall_distance_ratio * l0,
                c.restitution,
                work,
            );
            let (work, domain) = (&*work, &self.domain);
            let Particles { position, velocity, kind, .. } = &mut self.particles;
            update_each(velocity, position, parallel, |i, u, x| {
                if kind[i].moves() {
                    *x += (work[i] - *u) * dt;
                    *u = work[i];
                    domain.wrap(x);
                }
            });
            self.timers.effects.collision += t.elapsed();
        }
        self.timers.phases.explicit += t.elapsed();
    }

    /// The number density n* at r*, eq. (9), and the free surface, eq. (13): particles that carry
    /// pressure with `n* < β n0` get `p = 0`.
    fn number_density_and_free_surface(&mut self, parallel: bool) {
        let t = Instant::now();
        self.track_drift(parallel); // the collision moved particles
        let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
        stencil.number_density(&self.kernel_density, &mut self.buffers.number_density);
        if self.effects.free_surface {
            let b = &mut self.buffers;
            detect_free_surface(
                &b.number_density,
                &self.particles.kind,
                self.params.pressure.surface_threshold,
                self.kernel_density.n0,
                &mut b.on_surface,
            );
        }
        self.timers.phases.assembly += t.elapsed();
    }

    /// The pressure, eq. (12), through the pressure model: what it builds at r* (the constraint's
    /// Jacobian), the right-hand side ([`crate::pressure::source`], with eq. 12's porous `C_r/n`
    /// where the model takes the local source), the Dirichlet conditions (free surface p = 0,
    /// inflow particles their given pressure), the assembly (the medium's `h/Δt` as the
    /// coefficient in divergence form), then the preconditioned CG solve, warm-started from the
    /// last pressure. Stores `p^{k+1}` (negative pressures clipped when asked; 0 off the system
    /// but at inflow particles). Fails if the solver does.
    fn pressure(&mut self, parallel: bool) -> PhaseResult {
        let t = Instant::now();
        let dt = self.params.time.dt;
        let rho = self.params.fluid.density;
        let coefficients = SourceCoefficients::new(self.params.pressure.source_term, self.params.pressure.relaxation, rho, dt);
        let porous_pressure = self.effects.porous.then(|| self.pressure_model.porous_pressure());
        {
            let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
            let b = &mut self.buffers;
            let rate = coefficients.needs_rate().then_some(&mut b.divergence[..]);
            self.pressure_model.prepare(&stencil, &self.kernel_density, &b.number_density, &self.particles.velocity, rate);
            let local = (porous_pressure == Some(PorousPressure::LocalSource)).then_some(&self.porous.correction_step[..]);
            self.pressure_model.source(&coefficients, &b.number_density, self.kernel_density.n0, &b.divergence, local, &mut b.source);
        }
        self.buffers.given.clone_from(&self.buffers.on_surface);
        if let Some(Inflow::Buffer(b)) = self.open.inflow {
            // inflow particles: given hydrostatic pressure (a Dirichlet condition)
            b.give_pressure(&mut self.particles, rho, self.params.fluid.gravity.norm(), self.open.rows.rise, &mut self.buffers.given);
        }
        let mut equation = std::mem::take(&mut self.buffers.equation);
        {
            // h/Δt per particle: the coefficient of the divergence form (and of the constraint
            // model's J H Jᵀ) in porous scenes
            let divergence_form = porous_pressure == Some(PorousPressure::HarmonicMean);
            let b = &mut self.buffers;
            if divergence_form {
                b.coefficient.clear();
                b.coefficient.extend(self.porous.correction_step.iter().map(|h| h / dt));
            }
            let system = System {
                stencil: stencil_of(&self.particles, &self.domain, &self.neighbors, parallel),
                kernel: &self.kernel_laplacian,
                given: &b.given,
                given_pressure: matches!(self.open.inflow, Some(Inflow::Buffer(_))).then_some(&self.particles.pressure[..]),
                source: &b.source,
                diagonal_shift: rho * self.params.pressure.compressibility / (dt * dt),
                coefficient: divergence_form.then_some(&b.coefficient[..]),
            };
            self.pressure_model.assemble(&mut equation, &system);
        }
        self.timers.phases.assembly += t.elapsed();

        // solve by preconditioned CG, warm-started from the last pressure
        let t = Instant::now();
        let x = &mut self.buffers.unknowns;
        x.clear();
        x.extend(equation.particle_of.iter().map(|&i| self.particles.pressure[i as usize]));
        let rows = RowIdentity { particle_of: &equation.particle_of, epoch: self.counters.particle_epoch };
        let workspace = &mut self.buffers.solver_workspace;
        let result = solve_reusing(workspace, &equation.matrix, &equation.rhs, x, &self.params.solver, parallel, Some(rows));
        match result {
            Ok(stats) => {
                self.counters.last_solve = stats;
                self.counters.cg_iterations += stats.iterations as u64;
            }
            Err(error) => {
                // the particle of the row the failure is about (of the first unknown where none is)
                let row = error.row().unwrap_or(0);
                let particle = equation.particle_of.get(row).copied().unwrap_or(0) as usize;
                self.buffers.equation = equation;
                self.timers.phases.solve += t.elapsed();
                return Err((particle, Cause::Solver(error)));
            }
        }
        let clip = self.params.pressure.clip_negative_pressure;
        let x = &self.buffers.unknowns;
        for (i, p) in self.particles.pressure.iter_mut().enumerate() {
            let row = equation.row_of[i];
            *p = if row == NO_ROW {
                if self.particles.kind[i] == Kind::Inflow { *p } else { 0.0 }
            } else if clip {
                x[row as usize].max(0.0)
            } else {
                x[row as usize]
            };
        }
        self.buffers.equation = equation; // its storage serves the next step's assembly
        self.timers.phases.solve += t.elapsed();
        Ok(())
    }

    /// Correct, eq. (11) with the pressure force of the model (eq. 5's gradient, or the
    /// constraint's): `u^{k+1} = u* − (h/ρ) ∇p^{k+1}`, `r^{k+1} = r* + (u^{k+1} − u*) Δt`, with
    /// `h = Δt` in free water and `h = nΔt/C_r` (over `1 + drag` when semi-implicit) in a medium.
    fn correct(&mut self, parallel: bool) {
        let dt = self.params.time.dt;
        let rho = self.params.fluid.density;
        // no particle moved since the number density's drift (the pressure moves none)
        let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
        let work = &mut self.buffers.work;
        self.pressure_model.pressure_gradient(&stencil, &self.kernel_density, &self.particles.pressure, work);
        let (work, domain, porous, correction_step) = (&*work, &self.domain, self.effects.porous, &self.porous.correction_step);
        let Particles { position, velocity, kind, .. } = &mut self.particles;
        update_each(velocity, position, parallel, |i, u, x| {
            if kind[i].moves() {
                let h = if porous { correction_step[i] } else { dt };
                let du = work[i] * (-h / rho);
                *u += du;
                *x += du * dt;
                domain.wrap(x);
            }
        });
    }

    /// Dynamic stabilisation after the correction (Tsuruta et al. 2013,
    /// [`dynamic_stabilisation_velocity`]): `u += u^DS`, `r += Δt u^DS`; off when α = 0.
    fn stabilise(&mut self, parallel: bool) {
        let alpha = self.params.stabilisation.dynamic_stabilisation;
        if alpha == 0.0 {
            return;
        }
        self.track_drift(parallel); // the correction moved particles
        let (dt, l0) = (self.params.time.dt, self.spacing);
        let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
        let work = &mut self.buffers.work;
        dynamic_stabilisation_velocity(&stencil, alpha * l0, dt, work);
        let (work, domain) = (&*work, &self.domain);
        let Particles { position, velocity, kind, .. } = &mut self.particles;
        update_each(velocity, position, parallel, |i, u, x| {
            if kind[i].moves() {
                *u += work[i];
                *x += work[i] * dt;
                domain.wrap(x);
            }
        });
    }

    /// Shift (Lind et al. 2012, [`shift`]): each fluid particle not at or next to the free surface
    /// (within [`NEAR_SURFACE_RADIUS`] of a surface particle) moves down its concentration gradient,
    /// by at most [`MAX_SHIFT`] l0.
    fn shift(&mut self, parallel: bool) {
        if !self.effects.shifting {
            return;
        }
        let t = Instant::now();
        self.track_drift(parallel); // the correction moved particles
        let b = &mut self.buffers;
        let stencil = stencil_of(&self.particles, &self.domain, &self.neighbors, parallel);
        // particles within NEAR_SURFACE_RADIUS of the free surface are not shifted
        near_surface(&stencil, &b.on_surface, NEAR_SURFACE_RADIUS * self.spacing, &mut b.near_surface);
        let (dt, l0) = (self.params.time.dt, self.spacing);
        shift(
            &stencil,
            &self.kernel_density,
            &self.particles.velocity,
            &b.near_surface,
            self.params.stabilisation.shifting,
            dt,
            l0,
            MAX_SHIFT,
            &mut b.work,
        );
        let (work, domain) = (&b.work, &self.domain);
        let Particles { position, kind, .. } = &mut self.particles;
        let move_by = |(i, x): (usize, &mut SVector<f64, D>)| {
            if kind[i].moves() {
                *x += work[i];
                domain.wrap(x);
            }
        };
        if parallel {
            position.par_iter_mut().enumerate().for_each(move_by);
        } else {
            position.iter_mut().enumerate().for_each(move_by);
        }
        self.timers.effects.shifting += t.elapsed();
    }

    /// Open boundaries, after a step that passed its health check: the outflow removes the water
    /// that passed it, the inflow tops its reservoir up or moves its buffer (particles that
    /// crossed the face become fluid). Changed particle indices make the neighbour list stale.
    pub(super) fn open_boundaries(&mut self) {
        let t = Instant::now();
        let o = &mut self.open;
        let before = (o.removed, o.generated, o.absorbed);
        if let Some(outflow) = o.outflow {
            o.removed += outflow.remove(&mut self.particles) as u64;
        }
        match o.inflow {
            Some(Inflow::Reservoir(r)) => o.generated += r.top_up(&mut self.particles, &o.generation_points, self.spacing) as u64,
            Some(Inflow::Buffer(b)) => {
                let done = b.update(&mut self.particles, self.params.time.dt, o.rows);
                o.generated += done.entered as u64;
                o.absorbed += done.absorbed as u64;
            }
            None => {}
        }
        if before != (o.removed, o.generated, o.absorbed) {
            self.build_position.clear(); // indices changed: the neighbour list is stale
            self.counters.particle_epoch += 1;
        }
        if self.effects.inflow || self.effects.outflow {
            self.timers.effects.open_boundaries += t.elapsed();
        }
    }

    /// Whether a largest squared displacement since the search ([`Simulation::largest_drift_squared`])
    /// is within half the skin: then the neighbour list still holds every pair within the
    /// effective radii.
    fn within_skin(&self, drift2: Option<f64>) -> bool {
        drift2.is_some_and(|d2| d2 <= (0.5 * self.params.parallel.neighbor_skin * self.spacing).powi(2))
    }

    /// The largest squared displacement of any particle since the neighbour list was built (walls
    /// do not move), or None where the particles are no longer those it was built for. One pass
    /// serves both the list's validity and its inner list's reach; on the pool when `parallel` (a
    /// largest value is the same in any order).
    fn largest_drift_squared(&self, parallel: bool) -> Option<f64> {
        let p = &self.particles;
        (self.build_position.len() == p.len()).then(|| {
            // the largest, or NaN if any is (a NaN position is no valid list)
            let largest = |m: f64, d: f64| if m.is_nan() || d <= m { m } else { d };
            let drift2 = |i: usize| self.domain.displacement(&self.build_position[i], &p.position[i]).norm_squared();
            if parallel {
                (0..p.len()).into_par_iter().map(drift2).reduce(|| 0.0, largest)
            } else {
                (0..p.len()).map(drift2).fold(0.0, largest)
            }
        })
    }

    /// The neighbour list at the current positions, and its inner list of the number-density
    /// radius plus the same skin (where that is shorter) for the operators of the short radius.
    fn build_neighbors(&mut self, parallel: bool) {
        let radii = self.list_radii();
        let p = &self.particles;
        search_neighbors(&mut self.neighbors, &p.position, &p.kind, &self.domain, radii, parallel);
        self.build_position.clone_from(&p.position);
        self.counters.neighbor_searches += 1;
    }

    /// The radius of the neighbour list and of its inner list (the number-density radius plus the
    /// skin, where that is shorter).
    pub(super) fn list_radii(&self) -> (f64, Option<f64>) {
        let radius = self.neighbor_radius();
        let inner = (self.params.radii.number_density_radius + self.params.parallel.neighbor_skin) * self.spacing;
        (radius, (inner < radius).then_some(inner))
    }

    /// Tells the neighbour list how far particles moved since it was built (the largest
    /// displacement of any particle), so that its inner list serves only the radii it still
    /// holds every pair of ([`crate::neighbors::NeighborList::set_inner_drift`]).
    fn track_drift(&mut self, parallel: bool) {
        self.set_drift(self.largest_drift_squared(parallel));
    }

    /// [`Simulation::track_drift`] with the largest squared displacement known.
    fn set_drift(&mut self, drift2: Option<f64>) {
        let drift = drift2.filter(|_| self.neighbors.inner_radius() > 0.0).map(f64::sqrt);
        self.neighbors.set_inner_drift(drift);
    }
}

/// Runs `f(i, &mut a[i], &mut b[i])` for every particle, on the pool when `parallel` (each
/// particle's update reads and writes only its own entries, so the results are those of one thread).
fn update_each<A: Send, B: Send>(a: &mut [A], b: &mut [B], parallel: bool, f: impl Fn(usize, &mut A, &mut B) + Sync) {
    debug_assert_eq!(a.len(), b.len());
    if parallel {
        a.par_iter_mut().zip(b.par_iter_mut()).enumerate().for_each(|(i, (a, b))| f(i, a, b));
    } else {
        a.iter_mut().zip(b.iter_mut()).enumerate().for_each(|(i, (a, b))| f(i, a, b));
    }
}

/// [`update_each`] over three per-particle arrays.
fn update_each3<A: Send, B: Send, C: Send>(
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    parallel: bool,
    f: impl Fn(usize, &mut A, &mut B, &mut C) + Sync,
) {
    debug_assert!(a.len() == b.len() && b.len() == c.len());
    if parallel {
        a.par_iter_mut().zip(b.par_iter_mut()).zip(c.par_iter_mut()).enumerate().for_each(|(i, ((a, b), c))| f(i, a, b, c));
    } else {
        a.iter_mut().zip(b.iter_mut()).zip(c.iter_mut()).enumerate().for_each(|(i, ((a, b), c))| f(i, a, b, c));
    }
}

/// The neighbour list at `positions` of the `radii` of [`Simulation::list_radii`] (the list's and
/// its inner list's), with a row for every particle whose kind needs one
/// ([`Kind::needs_neighbors`]: not the dummies).
pub(super) fn search_neighbors<const D: usize>(
    list: &mut NeighborList,
    positions: &[SVector<f64, D>],
    kind: &[Kind],
    domain: &Domain<D>,
    (radius, inner): (f64, Option<f64>),
    parallel: bool,
) {
    list.build_with_inner(positions, domain, radius, inner, &|i| kind[i].needs_neighbors(), parallel);
}

#[cfg(test)]
mod tests {
    use crate::scene::examples::dam_break_2d;
    use crate::{Parameters, Simulation};

    /// A list kept across steps (`neighbor_reuse`) still holds, after every step, every pair within
    /// the Laplacian radius at the particles' current positions (against a brute-force search),
    /// and its inner list every pair within the number-density radius (dummies have no row); it is
    /// searched less often than the steps while the water starts to fall, and every step without
    /// the reuse.
    #[test]
    fn a_kept_neighbor_list_holds_every_pair_within_the_radii() {
        let l0 = 0.02;
        let steps = 80;
        for reuse in [true, false] {
            let mut params = Parameters::<2>::standard(1e-3);
            params.parallel.neighbor_reuse = reuse;
            let mut sim = Simulation::new(dam_break_2d(l0, 4), params).unwrap();
            for _ in 0..steps {
                sim.step().unwrap();
                sim.track_drift(false);
                let p = &sim.particles.position;
                let (re_l, re_n) = (sim.params.radii.laplacian_radius * l0, sim.params.radii.number_density_radius * l0);
                for i in 0..p.len() {
                    let (full, inner) = (sim.neighbors.of(i), sim.neighbors.within(i, re_n));
                    if !sim.particles.kind[i].needs_neighbors() {
                        assert!(full.is_empty(), "dummy {i} has a row");
                        continue;
                    }
                    for j in (0..p.len()).filter(|&j| j != i) {
                        let r = sim.domain.displacement(&p[i], &p[j]).norm();
                        assert!(r > re_l || full.contains(&(j as u32)), "pair {i}-{j} at {r} missing (reuse {reuse})");
                        assert!(r > re_n || inner.contains(&(j as u32)), "pair {i}-{j} at {r} missing inside (reuse {reuse})");
                    }
                }
            }
            let searches = sim.counters.neighbor_searches;
            if reuse {
                assert!(searches > 1 && searches < steps / 2, "{searches} searches in {steps} steps");
            } else {
                assert!(searches >= steps, "{searches} searches in {steps} steps");
            }
        }
    }
}
