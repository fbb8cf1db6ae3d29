//! Physical and numerical parameters of a simulation, with the paper's formulation and the
//! reference practice of the Koshizuka lab (MPS-Basic) as presets. The options that set them by
//! name (Python keywords, scene files) are the schema of [`crate::options`].

use crate::effects::collision::Collision;
use crate::effects::porous::Resistance;
use crate::error::{MpsError, Result};
use crate::health::HealthLimits;
use crate::operators::GradientReference;
use crate::options::OptionValue;
use crate::pressure::solver::{CgKernel, Preconditioner, SolverOptions};
use crate::pressure::{PorousPressure, PressureModel, SourceTerm};
use nalgebra::SVector;

/// The most worker threads a simulation may ask for.
pub const MAX_THREADS: usize = 1024;

/// The most CG iterations per pressure solve (a bound, so that a solve that cannot converge
/// stops in reasonable time).
pub const MAX_CG_ITERATIONS: usize = 100_000;

/// All parameters, in the groups of the option schema ([`crate::options`]); each group has its
/// `Default` (the "standard" formulation's values) and the presets below compose them. Field names
/// are the options' names (the keywords of `mpsflow.Simulation`).
#[derive(Debug, Clone, PartialEq)]
pub struct Parameters<const D: usize> {
    pub time: TimeStep,
    pub fluid: Fluid<D>,
    pub radii: Radii,
    pub pressure: PressureParameters,
    pub solver: SolverOptions,
    pub porous: PorousParameters,
    pub stabilisation: Stabilisation,
    /// Health limits; `speed_limit` ≤ 0 means "derive it from the scene" (see `Simulation::new`).
    pub health: HealthLimits,
    pub parallel: Parallel,
}

/// The time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeStep {
    /// Time step Δt [s] (the largest step when it is adaptive).
    pub dt: f64,
    /// Adaptive time step: 0 keeps Δt fixed; C > 0 takes each step as the smallest of Δt (then the
    /// largest step), the Courant limit `C l0 / max|u|`, the body-force limit `C √(l0/|g + f|)`,
    /// the viscous limit `l0² / (8 ν)` and, with the explicit resistance, the drag limit
    /// `C_r / (n g (a + b|u|))` (half the explicit integration's stability bound) — see
    /// `Simulation::step_size`.
    pub courant: f64,
}

impl Default for TimeStep {
    /// Δt = 1e-3 s (the paper's at l0 = 0.01 m), fixed.
    fn default() -> Self {
        TimeStep { dt: 1e-3, courant: 0.0 }
    }
}

/// The water and the forces on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fluid<const D: usize> {
    /// Water density ρ [kg/m³].
    pub density: f64,
    /// Kinematic viscosity ν [m²/s].
    pub viscosity: f64,
    /// Gravitational acceleration vector [m/s²].
    pub gravity: SVector<f64, D>,
    /// Body force per unit mass [m/s²] (drives periodic flows: `f = g i` for a hydraulic gradient i).
    pub body_force: SVector<f64, D>,
}

impl<const D: usize> Default for Fluid<D> {
    /// Water at 20 °C under g = 9.81 m/s² along −(last axis), no body force.
    fn default() -> Self {
        let mut gravity = SVector::zeros();
        gravity[D - 1] = -9.81;
        Fluid { density: 1000.0, viscosity: 1e-6, gravity, body_force: SVector::zeros() }
    }
}

/// The effective radii, in spacings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Radii {
    /// Effective radius of number density and gradient (paper 2.1).
    pub number_density_radius: f64,
    /// Effective radius of the pressure equation's Laplacian (paper 2.1, MPS-Basic 3.1).
    pub laplacian_radius: f64,
    /// Effective radius of the viscous term's Laplacian, eq. (6) on the velocity (paper 2.1,
    /// MPS-Basic 3.1: one Laplacian radius for both). A per-problem choice, as the accuracy study
    /// shows (`mpsflow study accuracy --quick`, its `viscosity_radius` ladder): with
    /// zero-velocity walls the dummy layers within 3.1 l0 drag the flow, and start-up Poiseuille
    /// flow at l0 = L/20 is 4.20 % of u_max off the series solution with 3.1 l0 and 0.56 % with
    /// 2.1 l0, whatever the pressure equation's radius; but the porous dam break's surge then
    /// peaks at 1.008 of Ritter's front celerity and its pressure's 99th percentile at 0.97–1.02
    /// of 2 ρgH (0.968 and 0.852 with 3.1 l0; `tests/test_porous.py`'s bounds), so the default
    /// stays MPS-Basic's.
    pub viscosity_radius: f64,
}

impl Radii {
    /// The largest effective radius [spacings]: what the neighbour list and the wall layers must
    /// cover.
    pub fn largest(&self) -> f64 {
        self.number_density_radius.max(self.laplacian_radius).max(self.viscosity_radius)
    }
}

impl Default for Radii {
    /// MPS-Basic's 2.1 and 3.1 l0 (3.1 for both Laplacians).
    fn default() -> Self {
        Radii { number_density_radius: 2.1, laplacian_radius: 3.1, viscosity_radius: 3.1 }
    }
}

/// The pressure equation and force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureParameters {
    /// β of eq. (13) (paper 0.97).
    pub surface_threshold: f64,
    /// Relaxation coefficient of the number-density source term (paper 1, MPS-Basic 0.2).
    pub relaxation: f64,
    /// Compressibility α [1/Pa] added to the pressure equation's diagonal as ρα/Δt² (paper 0,
    /// MPS-Basic 0.45e-9).
    pub compressibility: f64,
    pub source_term: SourceTerm,
    /// Set negative pressures to zero after the solve.
    pub clip_negative_pressure: bool,
    pub gradient: GradientReference,
    /// Correct the pressure gradient with the matrix of Khayyer & Gotoh (2011) so that it is exact
    /// for linear pressure fields on any arrangement ([`crate::operators::Stencil::gradient_correction`]).
    pub gradient_correction: bool,
    /// The pressure equation and force: eqs. (12) and (5) (paper), or the number-density
    /// constraint's projection and gradient ([`crate::pressure::constraint`]).
    pub pressure_model: PressureModel,
}

impl Default for PressureParameters {
    /// MPS-Basic's: β 0.97, relaxation 0.2, compressibility 0.45e-9 1/Pa, clipping, φ̂ = min,
    /// eqs. (12) and (5).
    fn default() -> Self {
        PressureParameters {
            surface_threshold: 0.97,
            relaxation: 0.2,
            compressibility: 0.45e-9,
            source_term: SourceTerm::NumberDensity,
            clip_negative_pressure: true,
            gradient: GradientReference::NeighborMinimum,
            gradient_correction: false,
            pressure_model: PressureModel::Laplacian,
        }
    }
}

/// The porous model (used only in scenes with porous zones).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PorousParameters {
    /// Integration of the porous resistance (paper: explicit).
    pub resistance: Resistance,
    /// Smooth porosity and resistance coefficients over the number-density radius at zone edges.
    pub porosity_smoothing: bool,
    /// Form of the pressure equation in porous zones (paper: eq. 12's local source).
    pub porous_pressure: PorousPressure,
    /// g in the resistance terms `a g u + b g u|u|` [m/s²] (a and b are per unit hydraulic gradient).
    pub resistance_gravity: f64,
}

impl Default for PorousParameters {
    /// The "standard" porous model: semi-implicit resistance, smoothed edges, the pressure
    /// equation in divergence form ([`PorousPressure::HarmonicMean`]).
    fn default() -> Self {
        PorousParameters {
            resistance: Resistance::SemiImplicit,
            porosity_smoothing: true,
            porous_pressure: PorousPressure::HarmonicMean,
            resistance_gravity: 9.81,
        }
    }
}

/// What keeps particles apart and the lattice regular.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stabilisation {
    pub collision: Option<Collision>,
    /// Particle shifting coefficient A of Lind et al. (2012) (0: off; they use 2).
    pub shifting: f64,
    /// The threshold α of the dynamic stabilisation (Tsuruta et al. 2013), in spacings (0: off),
    /// [`crate::effects::dynamic_stabilisation`].
    pub dynamic_stabilisation: f64,
}

impl Default for Stabilisation {
    /// MPS-Basic's collision (2-D: 0.5 l0 for every pair; the "standard" preset closes 3-D walls'
    /// holes with [`Collision::closing_walls`]) and shifting A = 2.
    fn default() -> Self {
        Stabilisation { collision: Some(Collision::default()), shifting: 2.0, dynamic_stabilisation: 0.0 }
    }
}

/// Neighbour-list reuse and threads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parallel {
    /// Neighbour lists are built at r* with this extra radius (in spacings) so that the same list
    /// serves the viscous term of the next step; searched again when a particle moved more than
    /// half of it in between.
    pub neighbor_skin: f64,
    /// Keep the list across steps (a Verlet list) while no particle moved more than half the skin
    /// since it was built, instead of searching at r* every step ([`STANDARD_NEIGHBOR_REUSE`]).
    pub neighbor_reuse: bool,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Loops over particles run in parallel only above this particle count.
    pub parallel_threshold: usize,
}

impl Default for Parallel {
    /// A skin of 0.2 l0 searched every step, one thread, parallel loops from 4000 particles.
    fn default() -> Self {
        Parallel { neighbor_skin: 0.2, neighbor_reuse: false, threads: 1, parallel_threshold: 4000 }
    }
}

/// The default scheme keeps its neighbour list across steps while no particle moved more than
/// half the skin (0.1 l0) since the search: the list then still holds every pair within the
/// radii, and the operators, which screen the pairs by distance, see the same pairs (in the
/// list's order, so the sums differ from a fresh search's at the last bit). In the paper's
/// seepage box (gravel 1, Δt = 1e-3 s) the search then runs on about one step in four (its inflow
/// and outflow add and remove particles every few steps, which renumbers them and forces a
/// search), and the step costs 7 % less (0.448 → 0.416 ms, `python -m mpsflow.bench small`,
/// paired); MPS-Basic's dam break at the Courant rule's 0.2 l0 per step searches on nearly every
/// step and costs the same. MPS-Basic's and the paper's formulations search every step.
pub const STANDARD_NEIGHBOR_REUSE: bool = true;

/// The default scheme's CG tolerance, `‖b − A p‖ ≤ 1e-6 ‖b‖`: the accuracy study (`python -m
/// mpsflow.bench accuracy --quick`, docs/study/) turns it from 1e-4 to 1e-8 in every case, and
/// from 1e-8 to 1e-6 no error moves by more than its run-to-run noise (dam-break front, Poiseuille
/// and porous start-up to four digits, the seepage discharge 3.25 → 3.34 % with the steady state
/// reached on the same step, the churning tank 3.19 → 3.03 %) while the iterations fall by a
/// fifth to a third (dam break 14.1 → 11.0, tank 17.7 → 13.5, seepage 11.5 → 8.4 per step). 1e-4
/// also kept every error within a tenth, but with two decades of margin for the hard cases the
/// study does not run. The paper's and MPS-Basic's formulations keep 1e-8.
pub const STANDARD_CG_TOLERANCE: f64 = 1e-6;

/// The default scheme's factor reuse: one MIC(0) factorisation serves up to 4 pressure solves
/// (refactored sooner when the iterations grow by a quarter, and whenever particles are added or
/// removed; [`crate::pressure::solver::solve_reusing`]). On MPS-Basic's dam break (l0 = 6.25 mm,
/// 0.3 s) the factorisation was 16 % of the step; reusing it for 4 solves takes the CG iterations
/// from 17.5 to 19.8 per step and the solve from 2.63 to 2.16–2.22 ms (the step ×0.91), 8 solves
/// only a little further (2.11–2.15 ms), with the surge front unchanged to the millimetre. 4, not
/// 8: the quiet periodic tank of the constraint pressure (`tests/test_stability.py`) is chaotic,
/// and over 5 runs each (CG tolerances 5e-7 … 1e-5) its RMS speed from 0.5 to 2 s fell to
/// 0.34–0.85 of its start with a factorisation per step, 0.38–0.48 with 2–4 solves per factor,
/// 0.48–1.24 with 8. MPS-Basic's and the paper's formulations factor every step.
pub const STANDARD_FACTOR_REUSE: usize = 4;

impl<const D: usize> Parameters<D> {
    /// The default: [`Parameters::mps_basic`] plus particle shifting (A = 2, Lind et al. 2012),
    /// which takes a third off the spurious speeds of a tank at rest and the 2.5 % bias off its
    /// pressure (see docs/validation.md), and the porous pressure equation in
    /// divergence form ([`PorousPressure::HarmonicMean`]), which keeps a surge's pressure at a
    /// porosity jump into fine sand under 2 ρgH (eq. 12's local source: 2.16 ρgH).
    /// In 3-D its fluid–wall collision distance is 0.8 l0 ([`Collision::closing_walls`]).
    /// Its CG stops at [`STANDARD_CG_TOLERANCE`] and reuses its factor ([`STANDARD_FACTOR_REUSE`])
    /// and its neighbour list ([`STANDARD_NEIGHBOR_REUSE`]).
    /// Each other group is its `Default`.
    pub fn standard(dt: f64) -> Self {
        Parameters {
            time: TimeStep { dt, ..TimeStep::default() },
            fluid: Fluid::default(),
            radii: Radii::default(),
            pressure: PressureParameters::default(),
            solver: SolverOptions { rel_tolerance: STANDARD_CG_TOLERANCE, factor_reuse: STANDARD_FACTOR_REUSE, ..SolverOptions::default() },
            porous: PorousParameters::default(),
            stabilisation: Stabilisation { collision: Some(Collision::closing_walls(D)), ..Stabilisation::default() },
            health: HealthLimits::default(),
            parallel: Parallel { neighbor_reuse: STANDARD_NEIGHBOR_REUSE, ..Parallel::default() },
        }
    }

    /// The reference practice of the Koshizuka lab's MPS-Basic: r_e 2.1/3.1 l0, relaxation 0.2,
    /// compressibility 0.45e-9 1/Pa, clipping, φ̂ = min, collision 0.5 l0 / 0.2; solved here by
    /// CG with MIC(0) (same answer, fewer iterations than ICCG) to a relative tolerance of 1e-8
    /// (MPS-Basic solves to machine precision).
    pub fn mps_basic(dt: f64) -> Self {
        let standard = Self::standard(dt);
        Parameters {
            solver: SolverOptions { rel_tolerance: SolverOptions::default().rel_tolerance, factor_reuse: 1, ..standard.solver },
            porous: PorousParameters { porous_pressure: PorousPressure::LocalSource, ..standard.porous },
            stabilisation: Stabilisation { collision: Some(Collision::default()), shifting: 0.0, dynamic_stabilisation: 0.0 },
            parallel: Parallel { neighbor_reuse: false, ..standard.parallel },
            ..standard
        }
    }

    /// Exactly the paper's formulation (Izumi & Mizuta 2018, eqs. 5–13): one radius 2.1 l0, the
    /// incompressible number-density source without relaxation, φ̂ = φ_i, no clipping, no collision,
    /// ICCG.
    pub fn paper(dt: f64) -> Self {
        let basic = Self::mps_basic(dt);
        Parameters {
            radii: Radii { laplacian_radius: 2.1, viscosity_radius: 2.1, ..basic.radii },
            pressure: PressureParameters {
                relaxation: 1.0,
                compressibility: 0.0,
                clip_negative_pressure: false,
                gradient: GradientReference::Own,
                ..basic.pressure
            },
            porous: PorousParameters { resistance: Resistance::Explicit, porosity_smoothing: false, ..basic.porous },
            stabilisation: Stabilisation { collision: None, ..basic.stabilisation },
            solver: SolverOptions { preconditioner: Preconditioner::IncompleteCholesky, ..basic.solver },
            ..basic
        }
    }

    /// Switches to the number-density constraint's pressure ([`PressureModel::Constraint`]) with
    /// its preconditioner, IC(0): its matrix is not an M-matrix (positive off-diagonal entries),
    /// and MIC(0), which keeps the row sums, breaks down on it (in 3-D in the first 20 steps of a
    /// dam break); IC(0) took 20.4 CG iterations per step where MIC(0) took 18.8 in 2-D.
    pub fn use_constraint_pressure(&mut self, laplacian_blend: f64) {
        self.pressure.pressure_model = PressureModel::Constraint { laplacian_blend, weight: Default::default() };
        self.solver.preconditioner = Preconditioner::IncompleteCholesky;
    }

    /// Checks every parameter; the error names it, its value and what is allowed. Each number
    /// with a range is checked against its option's [`crate::options::Interval`] (in the order of
    /// [`Parameters::OPTIONS`], the message the schema's `allowed`); what remains here are the
    /// rules no single option's range states.
    pub fn validate(&self) -> Result<()> {
        if !(self.time.dt.is_finite() && self.time.dt > 0.0) {
            return Err(MpsError::invalid("dt", self.time.dt, "a finite value > 0"));
        }
        for o in Self::OPTIONS {
            let (Some(range), Some(value)) = (o.range, o.get(self)) else { continue };
            let x = match value {
                OptionValue::Float(x) => x,
                OptionValue::Int(i) => i as f64,
                _ => continue,
            };
            if !range.contains(x) {
                return Err(MpsError::invalid(o.name, value, o.allowed));
            }
        }
        for (name, v) in [("gravity", &self.fluid.gravity), ("body_force", &self.fluid.body_force)] {
            if v.iter().any(|x| !x.is_finite()) {
                return Err(MpsError::invalid(name, format!("{:?}", v.as_slice()), "finite components"));
            }
        }
        if matches!(self.pressure.pressure_model, PressureModel::Constraint { .. }) && self.pressure.gradient_correction {
            return Err(MpsError::invalid(
                "gradient_correction",
                "True",
                "False with pressure_model='constraint' (its force is the constraint's gradient, which a correction would no longer be)",
            ));
        }
        if matches!(self.pressure.pressure_model, PressureModel::Constraint { .. })
            && self.pressure.source_term == SourceTerm::ErrorCompensating
        {
            return Err(MpsError::invalid(
                "source_term",
                "ecs",
                "'number_density' or 'mixed' with pressure_model='constraint' (the error-compensating source is written for eq. 12's normalised deviation)",
            ));
        }
        if self.solver.preconditioner == Preconditioner::TwoLevel && self.solver.kernel == CgKernel::Faer {
            return Err(MpsError::invalid("cg_kernel", "faer", "'fused' with preconditioner='two_level' (faer's CG has no deflation)"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod validate_tests {
    use super::*;

    type Spoil = fn(&mut Parameters<2>);

    /// One row per rule of [`Parameters::validate`]: what is spoiled, and the name the error must
    /// carry. Every row starts from the default, which is valid.
    const RULES: &[(&str, Spoil)] = &[
        ("dt", |p| p.time.dt = 0.0),
        ("dt", |p| p.time.dt = f64::NAN),
        ("density", |p| p.fluid.density = -1000.0),
        ("viscosity", |p| p.fluid.viscosity = -1e-6),
        ("gravity", |p| p.fluid.gravity[0] = f64::NAN),
        ("body_force", |p| p.fluid.body_force[1] = f64::INFINITY),
        ("number_density_radius", |p| p.radii.number_density_radius = 0.9),
        ("laplacian_radius", |p| p.radii.laplacian_radius = 6.5),
        ("surface_threshold", |p| p.pressure.surface_threshold = 1.0),
        ("relaxation", |p| p.pressure.relaxation = 0.0),
        ("compressibility", |p| p.pressure.compressibility = -1e-9),
        ("resistance_gravity", |p| p.porous.resistance_gravity = 0.0),
        ("courant", |p| p.time.courant = 1.5),
        ("shifting", |p| p.stabilisation.shifting = 101.0),
        ("dynamic_stabilisation", |p| p.stabilisation.dynamic_stabilisation = 1.0),
        ("dynamic_stabilisation", |p| p.stabilisation.dynamic_stabilisation = -0.1),
        ("source_term", |p| {
            p.use_constraint_pressure(0.3);
            p.pressure.source_term = SourceTerm::ErrorCompensating;
        }),
        ("mixed_source_weight", |p| p.pressure.source_term = SourceTerm::Mixed { weight: 1.5 }),
        ("laplacian_blend", |p| p.use_constraint_pressure(0.0)),
        ("gradient_correction", |p| {
            p.use_constraint_pressure(0.3);
            p.pressure.gradient_correction = true;
        }),
        ("collision_distance", |p| p.stabilisation.collision = Some(Collision { distance_ratio: 1.0, ..Collision::default() })),
        ("wall_collision_distance", |p| p.stabilisation.collision = Some(Collision { wall_distance_ratio: 0.0, ..Collision::default() })),
        ("restitution", |p| p.stabilisation.collision = Some(Collision { restitution: 1.2, ..Collision::default() })),
        ("cg_tolerance", |p| p.solver.rel_tolerance = 1.0),
        ("cg_kernel", |p| {
            p.solver.preconditioner = Preconditioner::TwoLevel;
            p.solver.kernel = CgKernel::Faer;
        }),
        ("cg_max_iterations", |p| p.solver.max_iterations = 0),
        ("cg_max_iterations", |p| p.solver.max_iterations = MAX_CG_ITERATIONS + 1),
        ("speed_limit", |p| p.health.speed_limit = -1.0),
        ("max_courant", |p| p.health.max_courant = 0.0),
        ("threads", |p| p.parallel.threads = MAX_THREADS + 1),
        ("neighbor_skin", |p| p.parallel.neighbor_skin = 2.5),
    ];

    #[test]
    fn the_presets_are_valid() {
        for p in [Parameters::<2>::standard(1e-3), Parameters::mps_basic(1e-3), Parameters::paper(1e-3)] {
            p.validate().unwrap();
        }
        let mut c = Parameters::<3>::standard(1e-3);
        c.use_constraint_pressure(DEFAULT_BLEND);
        c.validate().unwrap();
    }

    const DEFAULT_BLEND: f64 = crate::pressure::DEFAULT_LAPLACIAN_BLEND;

    #[test]
    fn each_rule_names_its_parameter() {
        for (row, (name, spoil)) in RULES.iter().enumerate() {
            let mut p = Parameters::<2>::standard(1e-3);
            spoil(&mut p);
            match p.validate() {
                Err(MpsError::InvalidParameter { name: n, .. }) => assert_eq!(n, *name, "row {row}"),
                other => panic!("row {row} ({name}): expected an error naming {name}, got {other:?}"),
            }
        }
    }

    /// The bounds themselves are allowed where the rule says so (closed ends).
    #[test]
    fn the_closed_ends_of_the_ranges_are_allowed() {
        let allowed: &[Spoil] = &[
            |p| p.fluid.viscosity = 0.0,
            |p| p.radii.number_density_radius = 1.0,
            |p| p.radii.laplacian_radius = 6.0,
            |p| p.pressure.relaxation = 1.0,
            |p| p.time.courant = 1.0,
            |p| p.stabilisation.shifting = 100.0,
            |p| p.stabilisation.dynamic_stabilisation = 0.0,
            |p| p.pressure.source_term = SourceTerm::ErrorCompensating,
            |p| p.pressure.source_term = SourceTerm::Mixed { weight: 0.0 },
            |p| p.use_constraint_pressure(1.0),
            |p| p.stabilisation.collision = Some(Collision { restitution: 1.0, ..Collision::default() }),
            |p| p.solver.max_iterations = MAX_CG_ITERATIONS,
            |p| p.parallel.threads = MAX_THREADS,
            |p| p.parallel.neighbor_skin = 2.0,
        ];
        for (row, spoil) in allowed.iter().enumerate() {
            let mut p = Parameters::<2>::standard(1e-3);
            spoil(&mut p);
            assert!(p.validate().is_ok(), "row {row}: {:?}", p.validate());
        }
    }
}
