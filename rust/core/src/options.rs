//! The options of a simulation, defined once: one table ([`Parameters::OPTIONS`]) with each
//! option's name (the flat keyword of `mpsflow.Simulation`), group, type, allowed values, one-line
//! doc, and its getter and setter on [`Parameters`]. [`Parameters::from_options`] applies a
//! preset and overrides through it, [`Parameters::to_options`] reads them back; the binding only
//! converts values, the scene-file reader, the API docs and the tests read the table.
//!
//! Adding an option is one entry of [`Parameters::OPTIONS`] (and a check in
//! [`Parameters::validate`] where its range is not a type's).

use crate::effects::collision::Collision;
use crate::effects::porous::Resistance;
use crate::error::{MpsError, Result};
use crate::health::LostParticles;
use crate::operators::GradientReference;
use crate::parameters::{MAX_CG_ITERATIONS, MAX_THREADS, Parameters};
use crate::pressure::solver::{CgKernel, DEFAULT_TWO_LEVEL_UNKNOWNS, Preconditioner};
use crate::pressure::{ConstraintWeight, DEFAULT_LAPLACIAN_BLEND, PorousPressure, PressureModel, SourceTerm};
use nalgebra::SVector;

/// The weight of the density deviation in the mixed source term (Tanaka & Masunaga 2010) unless
/// one is chosen with `mixed_source_weight`.
pub const DEFAULT_MIXED_SOURCE_WEIGHT: f64 = 0.01;

/// The relaxation ω of MIC(0) that `preconditioner = 'auto'` and `'mic0'` choose.
pub const DEFAULT_MIC_OMEGA: f64 = 0.97;

/// The presets of `formulation`, the first the default, with what each is.
pub const FORMULATIONS: &[(&str, &str)] = &[
    ("standard", "mps_basic plus particle shifting (A = 2) and the porous pressure equation in divergence form"),
    ("mps_basic", "the Koshizuka lab's reference practice (MPS-Basic)"),
    ("paper", "exactly Izumi & Mizuta (2018)"),
];

/// A value of an option as it crosses from a caller (the Python binding converts to it).
#[derive(Debug, Clone, PartialEq)]
pub enum OptionValue {
    Bool(bool),
    Int(i64),
    Float(f64),
    Text(String),
    /// One float per axis.
    Vector(Vec<f64>),
    /// A value of none of the types above, as the caller shows it (for the error message).
    Other(String),
}

/// Python's `repr` of a float (shortest round trip; exponent form below 1e-4 and from 1e16), so
/// that a message shows a value as the user wrote it.
pub(crate) fn python_float(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.into();
    }
    let sci = format!("{x:e}");
    let (mantissa, exponent) = sci.split_once('e').expect("{:e} writes an exponent");
    let exponent: i32 = exponent.parse().expect("{:e} writes an integer exponent");
    let (sign, mantissa) = mantissa.strip_prefix('-').map_or(("", mantissa), |m| ("-", m));
    let digits: String = mantissa.chars().filter(|c| *c != '.').collect();
    if (-4..16).contains(&exponent) {
        let point = exponent + 1;
        if point <= 0 {
            format!("{sign}0.{}{digits}", "0".repeat((-point) as usize))
        } else if digits.len() as i32 <= point {
            format!("{sign}{digits}{}.0", "0".repeat((point - digits.len() as i32) as usize))
        } else {
            let (a, b) = digits.split_at(point as usize);
            format!("{sign}{a}.{b}")
        }
    } else {
        let (first, rest) = digits.split_at(1);
        let rest = if rest.is_empty() { String::new() } else { format!(".{rest}") };
        format!("{sign}{first}{rest}e{}{:02}", if exponent < 0 { '-' } else { '+' }, exponent.abs())
    }
}

/// Shown as Python shows the value (`True`, `1e-07`, `[0.0, -9.81]`).
impl std::fmt::Display for OptionValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OptionValue::Bool(b) => write!(f, "{}", if *b { "True" } else { "False" }),
            OptionValue::Int(i) => write!(f, "{i}"),
            OptionValue::Float(x) => write!(f, "{}", python_float(*x)),
            OptionValue::Text(s) | OptionValue::Other(s) => write!(f, "{s}"),
            OptionValue::Vector(v) => write!(f, "[{}]", v.iter().map(|x| python_float(*x)).collect::<Vec<_>>().join(", ")),
        }
    }
}

impl OptionValue {
    /// A float: floats, integers and booleans (as Python's `float()` takes them).
    pub fn float(&self, name: &str) -> Result<f64> {
        match *self {
            OptionValue::Float(x) => Ok(x),
            OptionValue::Int(i) => Ok(i as f64),
            OptionValue::Bool(b) => Ok(if b { 1.0 } else { 0.0 }),
            _ => Err(MpsError::invalid(name, self, "a value of type f64")),
        }
    }

    /// A count ≥ 0: integers and booleans (as Python's `operator.index()` takes them).
    pub fn count(&self, name: &str) -> Result<usize> {
        match *self {
            OptionValue::Int(i) if i >= 0 => Ok(i as usize),
            OptionValue::Bool(b) => Ok(b as usize),
            _ => Err(MpsError::invalid(name, self, "a value of type usize")),
        }
    }

    /// A boolean (an integer is not one).
    pub fn flag(&self, name: &str) -> Result<bool> {
        match *self {
            OptionValue::Bool(b) => Ok(b),
            _ => Err(MpsError::invalid(name, self, "a value of type bool")),
        }
    }

    /// A string.
    pub fn text(&self, name: &str) -> Result<&str> {
        match self {
            OptionValue::Text(s) => Ok(s),
            _ => Err(MpsError::invalid(name, self, "a string (one of the names listed in help(mpsflow.Simulation))")),
        }
    }

    /// A vector of `D` floats.
    pub fn vector<const D: usize>(&self, name: &str) -> Result<SVector<f64, D>> {
        match self {
            OptionValue::Vector(v) if v.len() == D => Ok(SVector::from_column_slice(v)),
            OptionValue::Vector(v) => Err(MpsError::invalid(name, format!("{v:?}"), format!("{D} components"))),
            _ => Err(MpsError::invalid(name, self, "a vector of floats")),
        }
    }
}

/// The type of an option.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OptionKind {
    Float,
    /// An integer ≥ 0.
    Count,
    Bool,
    /// One of these names, each with what it means (shown in the message that refuses another).
    Choice(&'static [(&'static str, &'static str)]),
    /// One float per axis.
    Vector,
}

impl OptionKind {
    /// Its name in the published schema.
    pub fn name(&self) -> &'static str {
        match self {
            OptionKind::Float => "float",
            OptionKind::Count => "int",
            OptionKind::Bool => "bool",
            OptionKind::Choice(_) => "choice",
            OptionKind::Vector => "vector",
        }
    }

    /// The message of an unknown name: `'a' (what), 'b' or 'c' (what)`.
    pub fn choices_text(names: &[(&str, &str)]) -> String {
        let one = |(name, what): &(&str, &str)| if what.is_empty() { format!("'{name}'") } else { format!("'{name}' ({what})") };
        let all: Vec<String> = names.iter().map(one).collect();
        match all.split_last() {
            Some((last, [])) => last.clone(),
            Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
            None => String::new(),
        }
    }

    /// Checks that `v` is of this type (and a choice one of the names); the error names the
    /// option, the value and what is allowed.
    pub fn check<const D: usize>(&self, name: &str, v: &OptionValue) -> Result<()> {
        match self {
            OptionKind::Float => v.float(name).map(|_| ()),
            OptionKind::Count => v.count(name).map(|_| ()),
            OptionKind::Bool => v.flag(name).map(|_| ()),
            OptionKind::Vector => v.vector::<D>(name).map(|_| ()),
            OptionKind::Choice(names) => {
                let t = v.text(name)?;
                if names.iter().any(|(n, _)| *n == t) { Ok(()) } else { Err(MpsError::invalid(name, t, Self::choices_text(names))) }
            }
        }
    }
}

/// An option that applies only while another has a value (`pressure_model = 'constraint'`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Requires {
    pub option: &'static str,
    /// The value as [`OptionValue`]'s `Display` shows it (`constraint`, `True`).
    pub value: &'static str,
    /// `Some(allowed)`: giving the option otherwise is an error with this text; `None`: it is
    /// ignored.
    pub otherwise: Option<&'static str>,
}

/// An interval of numbers, each end open or closed; a value in it is finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub lo_closed: bool,
    pub hi: f64,
    pub hi_closed: bool,
}

impl Interval {
    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64) -> Self {
        Interval { lo, lo_closed: true, hi, hi_closed: true }
    }
    /// `(lo, hi)`.
    pub const fn open(lo: f64, hi: f64) -> Self {
        Interval { lo, lo_closed: false, hi, hi_closed: false }
    }
    /// `(lo, hi]`.
    pub const fn open_closed(lo: f64, hi: f64) -> Self {
        Interval { lo, lo_closed: false, hi, hi_closed: true }
    }
    /// `(0, ∞)`: finite and > 0.
    pub const POSITIVE: Interval = Interval { lo: 0.0, lo_closed: false, hi: f64::INFINITY, hi_closed: false };
    /// `[0, ∞)`: finite and ≥ 0.
    pub const NON_NEGATIVE: Interval = Interval { lo: 0.0, lo_closed: true, hi: f64::INFINITY, hi_closed: false };

    /// Whether `x` is finite and inside.
    pub fn contains(&self, x: f64) -> bool {
        x.is_finite()
            && (if self.lo_closed { x >= self.lo } else { x > self.lo })
            && (if self.hi_closed { x <= self.hi } else { x < self.hi })
    }
}

/// `o` with the range `r` (for the entries the macros make).
const fn ranged<const D: usize>(mut o: OptionSpec<D>, r: Interval) -> OptionSpec<D> {
    o.range = Some(r);
    o
}

/// One option: the schema's entry, with its getter and setter on [`Parameters`].
pub struct OptionSpec<const D: usize> {
    /// The flat keyword (`Simulation(**options)`, `[numerics]` of a scene file).
    pub name: &'static str,
    /// The group it belongs to (the scene file's `[numerics.<group>]` table).
    pub group: &'static str,
    pub kind: OptionKind,
    /// The allowed values of a number, as the message that refuses another says it (choices:
    /// their names).
    pub allowed: &'static str,
    /// One line on what it sets.
    pub doc: &'static str,
    pub requires: Option<Requires>,
    /// The interval a number must lie in ([`Parameters::validate`] checks it and refuses a value
    /// outside with `allowed` as the message); `None` for options without a range.
    pub range: Option<Interval>,
    /// Its value in `p` (`None`: not in use, e.g. the mixed weight of another source term).
    get: fn(&Parameters<D>) -> Option<OptionValue>,
    /// Sets it in `p`; `v` is of the option's type (see [`OptionSpec::set`]).
    put: fn(&mut Parameters<D>, &OptionValue) -> Result<()>,
}

impl<const D: usize> OptionSpec<D> {
    /// The option's value in `p`, `None` where it is not in use.
    pub fn get(&self, p: &Parameters<D>) -> Option<OptionValue> {
        (self.get)(p)
    }

    /// Sets the option in `p` after checking the value's type (not its range: that is
    /// [`Parameters::validate`]'s) and, with `requires`, that its switch is on.
    pub fn set(&self, p: &mut Parameters<D>, v: &OptionValue) -> Result<()> {
        self.kind.check::<D>(self.name, v)?;
        if let Some(r) = self.requires {
            let on = Parameters::<D>::option(r.option).and_then(|s| s.get(p)).is_some_and(|x| x.to_string() == r.value);
            if !on {
                return match r.otherwise {
                    Some(allowed) => Err(MpsError::invalid(self.name, v, allowed)),
                    None => Ok(()),
                };
            }
        }
        (self.put)(p, v)
    }

    /// The option's default under a preset: its value there, or where it is not in use there,
    /// its value once its `requires` switch is on; `None` if it has none (`mic_omega` with IC(0)).
    pub fn default_in(&self, formulation: &str) -> Option<OptionValue> {
        if self.name == "formulation" {
            return Some(OptionValue::Text(formulation.into()));
        }
        let mut p = Parameters::<D>::preset(formulation, 1.0)?;
        if let Some(v) = self.get(&p) {
            return Some(v);
        }
        let r = self.requires?;
        let switch = Parameters::<D>::option(r.option)?;
        let on = if switch.kind == OptionKind::Bool { OptionValue::Bool(r.value == "True") } else { OptionValue::Text(r.value.into()) };
        switch.set(&mut p, &on).ok()?;
        self.get(&p)
    }
}

/// A rule between options applied after all of them ([`Parameters::from_options`]).
pub struct CrossRule<const D: usize> {
    /// What it does, one line.
    pub doc: &'static str,
    /// Applies it to `p`, given the names of the options the caller gave.
    pub apply: fn(&mut Parameters<D>, &[&str]),
}

fn count_value(n: usize) -> OptionValue {
    OptionValue::Int(i64::try_from(n).unwrap_or(i64::MAX))
}

macro_rules! float_option {
    ($name:literal, $group:literal, $allowed:expr, $doc:literal, $($field:ident).+) => {
        OptionSpec {
            name: $name,
            group: $group,
            kind: OptionKind::Float,
            allowed: $allowed,
            doc: $doc,
            requires: None,
            range: None,
            get: |p| Some(OptionValue::Float(p.$($field).+)),
            put: |p, v| {
                p.$($field).+ = v.float($name)?;
                Ok(())
            },
        }
    };
}

macro_rules! count_option {
    ($name:literal, $group:literal, $allowed:expr, $doc:literal, $($field:ident).+) => {
        OptionSpec {
            name: $name,
            group: $group,
            kind: OptionKind::Count,
            allowed: $allowed,
            doc: $doc,
            requires: None,
            range: None,
            get: |p| Some(count_value(p.$($field).+)),
            put: |p, v| {
                p.$($field).+ = v.count($name)?;
                Ok(())
            },
        }
    };
}

macro_rules! bool_option {
    ($name:literal, $group:literal, $doc:literal, $($field:ident).+) => {
        OptionSpec {
            name: $name,
            group: $group,
            kind: OptionKind::Bool,
            allowed: "True or False",
            doc: $doc,
            requires: None,
            range: None,
            get: |p| Some(OptionValue::Bool(p.$($field).+)),
            put: |p, v| {
                p.$($field).+ = v.flag($name)?;
                Ok(())
            },
        }
    };
}

macro_rules! vector_option {
    ($name:literal, $group:literal, $doc:literal, $($field:ident).+) => {
        OptionSpec {
            name: $name,
            group: $group,
            kind: OptionKind::Vector,
            allowed: "finite components, one per axis",
            doc: $doc,
            requires: None,
            range: None,
            get: |p| Some(OptionValue::Vector(p.$($field).+.as_slice().to_vec())),
            put: |p, v| {
                p.$($field).+ = v.vector($name)?;
                Ok(())
            },
        }
    };
}

/// The text of a choice in `p`.
fn name(s: &str) -> Option<OptionValue> {
    Some(OptionValue::Text(s.into()))
}

const RADIUS: &str = "a radius in spacings within [1, 6] (it must reach the nearest neighbours)";
const COLLISION_DISTANCE: &str = "a multiple of the spacing in (0, 1)";
const WITH_CONSTRAINT: &str = "only with pressure_model='constraint'";
const WITH_COLLISION: Option<Requires> = Some(Requires { option: "collision", value: "True", otherwise: None });

/// The names of `preconditioner`. (Its message states [`DEFAULT_TWO_LEVEL_UNKNOWNS`]; a test
/// checks the number.)
const PRECONDITIONERS: &[(&str, &str)] = &[
    ("auto", "default: 'mic0', and 'two_level' from 15000 unknowns in 2-D"),
    ("mic0", ""),
    ("two_level", "IC(0) with aggregate deflation"),
    ("ic0", "the paper's ICCG"),
    ("jacobi", ""),
];

/// The collision model in `p`, MPS-Basic's where there is none.
fn collision_or_default<const D: usize>(p: &Parameters<D>) -> Collision {
    p.stabilisation.collision.unwrap_or_default()
}

impl<const D: usize> Parameters<D> {
    /// Every option, in the order [`Parameters::from_options`] applies them and
    /// [`Parameters::to_options`] lists them (`formulation` first: the preset comes before the
    /// overrides; an option's `requires` switch before it).
    pub const OPTIONS: &'static [OptionSpec<D>] = &[
        OptionSpec {
            name: "formulation",
            group: "preset",
            kind: OptionKind::Choice(FORMULATIONS),
            allowed: "",
            doc: "The preset the other options change: its values are the defaults.",
            requires: None,
            range: None,
            get: |_| None,
            put: |p, v| {
                *p = Parameters::preset(v.text("formulation")?, p.time.dt).expect("a name of FORMULATIONS");
                Ok(())
            },
        },
        ranged(float_option!("density", "fluid", "a finite value > 0", "Water density ρ [kg/m³].", fluid.density), Interval::POSITIVE),
        ranged(
            float_option!("viscosity", "fluid", "a finite value ≥ 0", "Kinematic viscosity ν [m²/s].", fluid.viscosity),
            Interval::NON_NEGATIVE,
        ),
        vector_option!("gravity", "fluid", "Gravitational acceleration [m/s², one component per axis].", fluid.gravity),
        vector_option!("body_force", "fluid", "Body force per unit mass [m/s²] (drives periodic flows: f = g i).", fluid.body_force),
        ranged(
            float_option!(
                "number_density_radius",
                "radii",
                RADIUS,
                "Effective radius of number density and gradient [spacings].",
                radii.number_density_radius
            ),
            Interval::closed(1.0, 6.0),
        ),
        ranged(
            float_option!(
                "laplacian_radius",
                "radii",
                RADIUS,
                "Effective radius of the pressure equation's Laplacian [spacings].",
                radii.laplacian_radius
            ),
            Interval::closed(1.0, 6.0),
        ),
        ranged(
            float_option!(
                "viscosity_radius",
                "radii",
                RADIUS,
                "Effective radius of the viscous term's Laplacian [spacings].",
                radii.viscosity_radius
            ),
            Interval::closed(1.0, 6.0),
        ),
        ranged(
            float_option!(
                "surface_threshold",
                "pressure",
                "β in (0, 1)",
                "β of eq. (13): free surface where n* < β n0.",
                pressure.surface_threshold
            ),
            Interval::open(0.0, 1.0),
        ),
        ranged(
            float_option!(
                "relaxation",
                "pressure",
                "a value in (0, 1]",
                "Relaxation coefficient of eq. (12)'s source term.",
                pressure.relaxation
            ),
            Interval::open_closed(0.0, 1.0),
        ),
        ranged(
            float_option!(
                "compressibility",
                "pressure",
                "a finite value ≥ 0",
                "Compressibility α [1/Pa], ρα/Δt² on the pressure equation's diagonal.",
                pressure.compressibility
            ),
            Interval::NON_NEGATIVE,
        ),
        OptionSpec {
            name: "source_term",
            group: "pressure",
            kind: OptionKind::Choice(&[
                ("number_density", "paper"),
                ("mixed", "Tanaka & Masunaga 2010"),
                ("ecs", "Khayyer & Gotoh 2011, error-compensating"),
            ]),
            allowed: "",
            doc: "Source of the pressure equation: eq. (12)'s number density, mixed with the velocity divergence, or the divergence with the error-compensating source.",
            requires: None,
            range: None,
            get: |p| match p.pressure.source_term {
                SourceTerm::NumberDensity => name("number_density"),
                SourceTerm::Mixed { .. } => name("mixed"),
                SourceTerm::ErrorCompensating => name("ecs"),
            },
            put: |p, v| {
                p.pressure.source_term = match v.text("source_term")? {
                    "mixed" => match p.pressure.source_term {
                        SourceTerm::Mixed { weight } => SourceTerm::Mixed { weight },
                        SourceTerm::NumberDensity | SourceTerm::ErrorCompensating => {
                            SourceTerm::Mixed { weight: DEFAULT_MIXED_SOURCE_WEIGHT }
                        }
                    },
                    "ecs" => SourceTerm::ErrorCompensating,
                    _ => SourceTerm::NumberDensity,
                };
                Ok(())
            },
        },
        OptionSpec {
            name: "mixed_source_weight",
            group: "pressure",
            kind: OptionKind::Float,
            allowed: "a value in [0, 1]",
            doc: "Weight of the density deviation in the mixed source term (ignored with another source term).",
            requires: Some(Requires { option: "source_term", value: "mixed", otherwise: None }),
            range: Some(Interval::closed(0.0, 1.0)),
            get: |p| match p.pressure.source_term {
                SourceTerm::Mixed { weight } => Some(OptionValue::Float(weight)),
                SourceTerm::NumberDensity | SourceTerm::ErrorCompensating => None,
            },
            put: |p, v| {
                if let SourceTerm::Mixed { weight } = &mut p.pressure.source_term {
                    *weight = v.float("mixed_source_weight")?;
                }
                Ok(())
            },
        },
        bool_option!(
            "clip_negative_pressure",
            "pressure",
            "Set negative pressures to zero after the solve.",
            pressure.clip_negative_pressure
        ),
        OptionSpec {
            name: "gradient",
            group: "pressure",
            kind: OptionKind::Choice(&[("own", "paper"), ("min", "Koshizuka & Oka 1996")]),
            allowed: "",
            doc: "φ̂_i of the gradient model, eq. (5): the particle's own pressure or its neighbours' minimum.",
            requires: None,
            range: None,
            get: |p| name(if p.pressure.gradient == GradientReference::Own { "own" } else { "min" }),
            put: |p, v| {
                p.pressure.gradient =
                    if v.text("gradient")? == "own" { GradientReference::Own } else { GradientReference::NeighborMinimum };
                Ok(())
            },
        },
        bool_option!(
            "gradient_correction",
            "pressure",
            "Correct the pressure gradient with the matrix of Khayyer & Gotoh (2011).",
            pressure.gradient_correction
        ),
        OptionSpec {
            name: "pressure_model",
            group: "pressure",
            kind: OptionKind::Choice(&[
                ("laplacian", "the paper's eqs. 5 and 12"),
                ("constraint", "the number-density constraint's projection"),
            ]),
            allowed: "",
            doc: "The pressure equation and force (with 'constraint' the preconditioner is IC(0) unless one is chosen).",
            requires: None,
            range: None,
            get: |p| match p.pressure.pressure_model {
                PressureModel::Laplacian => name("laplacian"),
                PressureModel::Constraint { .. } => name("constraint"),
            },
            put: |p, v| {
                p.pressure.pressure_model = match v.text("pressure_model")? {
                    "constraint" => match p.pressure.pressure_model {
                        m @ PressureModel::Constraint { .. } => m,
                        PressureModel::Laplacian => {
                            PressureModel::Constraint { laplacian_blend: DEFAULT_LAPLACIAN_BLEND, weight: Default::default() }
                        }
                    },
                    _ => PressureModel::Laplacian,
                };
                Ok(())
            },
        },
        OptionSpec {
            name: "laplacian_blend",
            group: "pressure",
            kind: OptionKind::Float,
            allowed: "a fraction in (0, 1] (0 would leave the constraint's odd-even pressure mode without stiffness)",
            doc: "Share of eq. (12)'s Laplacian in the constraint model's pressure equation.",
            requires: Some(Requires {
                option: "pressure_model",
                value: "constraint",
                otherwise: Some("only with pressure_model='constraint' (the Laplacian model has no blend)"),
            }),
            range: Some(Interval::open_closed(0.0, 1.0)),
            get: |p| match p.pressure.pressure_model {
                PressureModel::Constraint { laplacian_blend, .. } => Some(OptionValue::Float(laplacian_blend)),
                PressureModel::Laplacian => None,
            },
            put: |p, v| {
                if let PressureModel::Constraint { laplacian_blend, .. } = &mut p.pressure.pressure_model {
                    *laplacian_blend = v.float("laplacian_blend")?;
                }
                Ok(())
            },
        },
        OptionSpec {
            name: "constraint_weight",
            group: "pressure",
            kind: OptionKind::Choice(&[("mps", "eq. 7"), ("smooth", "r_e/r + r/r_e − 2, no slope at r_e")]),
            allowed: "",
            doc: "Weight of the constraint's number density.",
            requires: Some(Requires { option: "pressure_model", value: "constraint", otherwise: Some(WITH_CONSTRAINT) }),
            range: None,
            get: |p| match p.pressure.pressure_model {
                PressureModel::Constraint { weight, .. } => name(if weight == ConstraintWeight::Smooth { "smooth" } else { "mps" }),
                PressureModel::Laplacian => None,
            },
            put: |p, v| {
                let smooth = v.text("constraint_weight")? == "smooth";
                if let PressureModel::Constraint { weight, .. } = &mut p.pressure.pressure_model {
                    *weight = if smooth { ConstraintWeight::Smooth } else { ConstraintWeight::Mps };
                }
                Ok(())
            },
        },
        OptionSpec {
            name: "collision",
            group: "stabilisation",
            kind: OptionKind::Bool,
            allowed: "True or False",
            doc: "Collision model between close particles (MPS-Basic).",
            requires: None,
            range: None,
            get: |p| Some(OptionValue::Bool(p.stabilisation.collision.is_some())),
            put: |p, v| {
                p.stabilisation.collision = v.flag("collision")?.then(|| collision_or_default(p));
                Ok(())
            },
        },
        OptionSpec {
            name: "collision_distance",
            group: "stabilisation",
            kind: OptionKind::Float,
            allowed: COLLISION_DISTANCE,
            doc: "Collision distance between fluid particles [spacings].",
            requires: WITH_COLLISION,
            range: Some(Interval::open(0.0, 1.0)),
            get: |p| p.stabilisation.collision.map(|c| OptionValue::Float(c.distance_ratio)),
            put: |p, v| {
                let d = v.float("collision_distance")?;
                p.stabilisation.collision = p.stabilisation.collision.map(|c| Collision { distance_ratio: d, ..c });
                Ok(())
            },
        },
        OptionSpec {
            name: "wall_collision_distance",
            group: "stabilisation",
            kind: OptionKind::Float,
            allowed: COLLISION_DISTANCE,
            doc: "Collision distance between water and wall particles [spacings].",
            requires: WITH_COLLISION,
            range: Some(Interval::open(0.0, 1.0)),
            get: |p| p.stabilisation.collision.map(|c| OptionValue::Float(c.wall_distance_ratio)),
            put: |p, v| {
                let d = v.float("wall_collision_distance")?;
                p.stabilisation.collision = p.stabilisation.collision.map(|c| Collision { wall_distance_ratio: d, ..c });
                Ok(())
            },
        },
        OptionSpec {
            name: "restitution",
            group: "stabilisation",
            kind: OptionKind::Float,
            allowed: "a value in [0, 1]",
            doc: "Coefficient of restitution of a collision.",
            requires: WITH_COLLISION,
            range: Some(Interval::closed(0.0, 1.0)),
            get: |p| p.stabilisation.collision.map(|c| OptionValue::Float(c.restitution)),
            put: |p, v| {
                let e = v.float("restitution")?;
                p.stabilisation.collision = p.stabilisation.collision.map(|c| Collision { restitution: e, ..c });
                Ok(())
            },
        },
        ranged(
            float_option!(
                "shifting",
                "stabilisation",
                "a coefficient A in [0, 100] (0: off)",
                "Particle shifting coefficient A of Lind et al. (2012).",
                stabilisation.shifting
            ),
            Interval::closed(0.0, 100.0),
        ),
        ranged(
            float_option!(
                "dynamic_stabilisation",
                "stabilisation",
                "a coefficient α in [0, 1) (0: off; below 1 a lattice at rest is untouched)",
                "Dynamic stabilisation (Tsuruta, Khayyer & Gotoh 2013): fluid pairs closer than α l0 are pushed back to α l0.",
                stabilisation.dynamic_stabilisation
            ),
            Interval { lo: 0.0, lo_closed: true, hi: 1.0, hi_closed: false },
        ),
        OptionSpec {
            name: "preconditioner",
            group: "solver",
            kind: OptionKind::Choice(PRECONDITIONERS),
            allowed: "",
            doc: "Preconditioner of the pressure solver's CG.",
            requires: None,
            range: None,
            get: |p| match p.solver.preconditioner {
                Preconditioner::Jacobi => name("jacobi"),
                Preconditioner::IncompleteCholesky => name("ic0"),
                Preconditioner::ModifiedIncompleteCholesky { .. } => name(if p.solver.two_level_above.is_some() { "auto" } else { "mic0" }),
                Preconditioner::TwoLevel => name("two_level"),
            },
            put: |p, v| {
                let mic = Preconditioner::ModifiedIncompleteCholesky { omega: DEFAULT_MIC_OMEGA };
                match v.text("preconditioner")? {
                    "auto" => (p.solver.preconditioner, p.solver.two_level_above) = (mic, Some(DEFAULT_TWO_LEVEL_UNKNOWNS)),
                    "mic0" => (p.solver.preconditioner, p.solver.two_level_above) = (mic, None),
                    "ic0" => p.solver.preconditioner = Preconditioner::IncompleteCholesky,
                    "two_level" => p.solver.preconditioner = Preconditioner::TwoLevel,
                    _ => p.solver.preconditioner = Preconditioner::Jacobi,
                }
                Ok(())
            },
        },
        OptionSpec {
            name: "mic_omega",
            group: "solver",
            kind: OptionKind::Float,
            allowed: "a relaxation ω in [0, 1]",
            doc: "Relaxation ω of MIC(0); given, it makes the preconditioner MIC(0) whatever the preconditioner.",
            requires: None,
            range: Some(Interval::closed(0.0, 1.0)),
            get: |p| match p.solver.preconditioner {
                Preconditioner::ModifiedIncompleteCholesky { omega } => Some(OptionValue::Float(omega)),
                _ => None,
            },
            put: |p, v| {
                let omega = v.float("mic_omega")?;
                p.solver.preconditioner = Preconditioner::ModifiedIncompleteCholesky { omega };
                Ok(())
            },
        },
        ranged(
            float_option!(
                "cg_tolerance",
                "solver",
                "a relative tolerance in (0, 1)",
                "CG stops when ‖b − A p‖ ≤ tolerance ‖b‖.",
                solver.rel_tolerance
            ),
            Interval::open(0.0, 1.0),
        ),
        ranged(
            count_option!(
                "cg_max_iterations",
                "solver",
                "from 1 to 100000",
                "The most CG iterations per pressure solve.",
                solver.max_iterations
            ),
            Interval::closed(1.0, MAX_CG_ITERATIONS as f64),
        ),
        ranged(
            count_option!(
                "factor_reuse",
                "solver",
                "from 1 to 1000",
                "Pressure solves one IC(0)/MIC(0) factorisation serves (1: factor every step).",
                solver.factor_reuse
            ),
            Interval::closed(1.0, 1000.0),
        ),
        OptionSpec {
            name: "cg_kernel",
            group: "solver",
            kind: OptionKind::Choice(&[("fused", "default"), ("faer", "faer's conjugate_gradient")]),
            allowed: "",
            doc: "Implementation of the CG iteration (the same method).",
            requires: None,
            range: None,
            get: |p| name(if p.solver.kernel == CgKernel::Faer { "faer" } else { "fused" }),
            put: |p, v| {
                p.solver.kernel = if v.text("cg_kernel")? == "faer" { CgKernel::Faer } else { CgKernel::Fused };
                Ok(())
            },
        },
        OptionSpec {
            name: "resistance",
            group: "porous",
            kind: OptionKind::Choice(&[("semi_implicit", "default"), ("explicit", "the paper's eq. 10")]),
            allowed: "",
            doc: "Integration of the Forchheimer resistance.",
            requires: None,
            range: None,
            get: |p| name(if p.porous.resistance == Resistance::Explicit { "explicit" } else { "semi_implicit" }),
            put: |p, v| {
                p.porous.resistance = if v.text("resistance")? == "explicit" { Resistance::Explicit } else { Resistance::SemiImplicit };
                Ok(())
            },
        },
        bool_option!("porosity_smoothing", "porous", "Smooth porosity and resistance over r_e at zone edges.", porous.porosity_smoothing),
        OptionSpec {
            name: "porous_pressure",
            group: "porous",
            kind: OptionKind::Choice(&[("local", "the paper's eq. 12"), ("harmonic", "divergence form, harmonic mean per pair")]),
            allowed: "",
            doc: "Form of the pressure equation in porous zones.",
            requires: None,
            range: None,
            get: |p| name(if p.porous.porous_pressure == PorousPressure::HarmonicMean { "harmonic" } else { "local" }),
            put: |p, v| {
                p.porous.porous_pressure =
                    if v.text("porous_pressure")? == "harmonic" { PorousPressure::HarmonicMean } else { PorousPressure::LocalSource };
                Ok(())
            },
        },
        ranged(
            float_option!(
                "resistance_gravity",
                "porous",
                "a finite value > 0",
                "g in the resistance terms a g u + b g u|u| [m/s²].",
                porous.resistance_gravity
            ),
            Interval::POSITIVE,
        ),
        ranged(
            float_option!(
                "speed_limit",
                "health",
                "a finite value ≥ 0",
                "Largest healthy speed [m/s] (0: 10× the scene's velocity scale).",
                health.speed_limit
            ),
            Interval::NON_NEGATIVE,
        ),
        ranged(
            float_option!(
                "max_courant",
                "health",
                "a finite value > 0",
                "Largest healthy displacement in one step [spacings].",
                health.max_courant
            ),
            Interval::POSITIVE,
        ),
        OptionSpec {
            name: "lost_particles",
            group: "health",
            kind: OptionKind::Choice(&[
                ("remove", "default: removed after the step and counted in sim.lost, with a LostParticleWarning"),
                ("error", "the run stops with an UnstableError (cause 'out_of_domain')"),
            ]),
            allowed: "",
            doc: "What becomes of a water particle that leaves the domain (over the top of an open tank).",
            requires: None,
            range: None,
            get: |p| name(if p.health.lost_particles == LostParticles::Error { "error" } else { "remove" }),
            put: |p, v| {
                p.health.lost_particles = if v.text("lost_particles")? == "error" { LostParticles::Error } else { LostParticles::Remove };
                Ok(())
            },
        },
        ranged(
            float_option!(
                "neighbor_skin",
                "parallel",
                "a value in spacings within [0, 2]",
                "Extra radius of the neighbour lists [spacings].",
                parallel.neighbor_skin
            ),
            Interval::closed(0.0, 2.0),
        ),
        bool_option!(
            "neighbor_reuse",
            "parallel",
            "Keep the neighbour list across steps while no particle moved more than half the skin (a Verlet list).",
            parallel.neighbor_reuse
        ),
        ranged(
            count_option!(
                "threads",
                "parallel",
                "a number of worker threads from 0 (all cores) to 1024",
                "Worker threads (0: all cores).",
                parallel.threads
            ),
            Interval::closed(0.0, MAX_THREADS as f64),
        ),
        count_option!(
            "parallel_threshold",
            "parallel",
            "an integer ≥ 0",
            "Loops run in parallel only above this particle count.",
            parallel.parallel_threshold
        ),
        ranged(
            float_option!(
                "courant",
                "time",
                "a Courant number in (0, 1] for an adaptive step, or 0 for a fixed Δt",
                "Adaptive time step's Courant number C (0: Δt fixed).",
                time.courant
            ),
            Interval::closed(0.0, 1.0),
        ),
    ];

    /// The rules between options, applied after all of them (each a row of the tests).
    pub const RULES: &'static [CrossRule<D>] = &[CrossRule {
        doc: "pressure_model='constraint' makes the preconditioner IC(0) (MIC(0) breaks down on its matrix) unless preconditioner or mic_omega is given",
        apply: |p, given| {
            if matches!(p.pressure.pressure_model, PressureModel::Constraint { .. })
                && given.contains(&"pressure_model")
                && !given.contains(&"preconditioner")
                && !given.contains(&"mic_omega")
            {
                p.solver.preconditioner = Preconditioner::IncompleteCholesky;
            }
        },
    }];

    /// The schema's entry of an option.
    pub fn option(name: &str) -> Option<&'static OptionSpec<D>> {
        Self::OPTIONS.iter().find(|o| o.name == name)
    }

    /// A preset by its name in [`FORMULATIONS`].
    pub fn preset(formulation: &str, dt: f64) -> Option<Self> {
        match formulation {
            "standard" => Some(Self::standard(dt)),
            "mps_basic" => Some(Self::mps_basic(dt)),
            "paper" => Some(Self::paper(dt)),
            _ => None,
        }
    }

    /// The parameters of `dt` and options: the preset (`formulation`, default "standard"), then
    /// the others in the order of [`Parameters::OPTIONS`] (whatever their order in `options`),
    /// then [`Parameters::RULES`], then [`Parameters::validate`]. An unknown name, a value of the
    /// wrong type or out of range is an error naming the option, the value and what is allowed.
    pub fn from_options<S: AsRef<str>>(dt: f64, options: &[(S, OptionValue)]) -> Result<Self> {
        let names: Vec<&str> = options.iter().map(|(n, _)| n.as_ref()).collect();
        for (k, name) in names.iter().enumerate() {
            if Self::option(name).is_none() {
                let all: Vec<&str> = Self::OPTIONS.iter().map(|o| o.name).collect();
                return Err(MpsError::invalid("option", name, format!("one of {}", all.join(", "))));
            }
            if names[..k].contains(name) {
                return Err(MpsError::invalid(*name, "given twice", "each option once"));
            }
        }
        let mut p = Self::standard(dt);
        for spec in Self::OPTIONS {
            if let Some((_, v)) = options.iter().find(|(n, _)| n.as_ref() == spec.name) {
                spec.set(&mut p, v)?;
            }
        }
        for rule in Self::RULES {
            (rule.apply)(&mut p, &names);
        }
        p.validate()?;
        Ok(p)
    }

    /// The parameters as options: `dt`, then every option in use, in the order of
    /// [`Parameters::OPTIONS`] (what `mpsflow.Simulation.parameters` returns).
    pub fn to_options(&self) -> Vec<(&'static str, OptionValue)> {
        let mut out = vec![("dt", OptionValue::Float(self.time.dt))];
        out.extend(Self::OPTIONS.iter().filter_map(|o| o.get(self).map(|v| (o.name, v))));
        out
    }
}

// the limits the texts above state
const _: () = assert!(MAX_CG_ITERATIONS == 100_000 && MAX_THREADS == 1024);

#[cfg(test)]
mod tests {
    use super::*;

    type P = Parameters<2>;

    /// Every ranged option, set just outside its interval (and at a closed end), is refused by
    /// `validate` naming it with the schema's `allowed` (and a closed end is accepted): the
    /// ranges in the schema are the ranges the engine enforces.
    #[test]
    fn validate_enforces_each_options_interval() {
        for o in P::OPTIONS.iter().filter(|o| o.range.is_some()) {
            let r = o.range.unwrap();
            let mut base = P::standard(1e-3);
            // switch on what the option needs (collision is on in "standard")
            match o.name {
                "mixed_source_weight" => base.pressure.source_term = SourceTerm::Mixed { weight: 0.01 },
                "laplacian_blend" => base.use_constraint_pressure(DEFAULT_LAPLACIAN_BLEND),
                "mic_omega" => base.solver.preconditioner = Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 },
                _ => {}
            }
            assert!(o.get(&base).is_some(), "{} is in use", o.name);
            let value = |x: f64| if o.kind == OptionKind::Count { OptionValue::Int(x as i64) } else { OptionValue::Float(x) };
            let outside = [r.lo - 1.0, if r.hi.is_finite() { r.hi + 1.0 } else { f64::NAN }];
            for x in outside.into_iter().chain((!r.lo_closed).then_some(r.lo)).filter(|x| o.kind != OptionKind::Count || x.is_finite()) {
                let mut p = base.clone();
                if o.set(&mut p, &value(x)).is_err() {
                    continue; // refused by its type already (a negative count)
                }
                match p.validate() {
                    Err(MpsError::InvalidParameter { name, allowed, .. }) => {
                        assert_eq!((name.as_str(), allowed.as_str()), (o.name, o.allowed))
                    }
                    other => panic!("{} = {x}: {other:?}", o.name),
                }
            }
            if r.lo_closed {
                let mut p = base.clone();
                o.set(&mut p, &value(r.lo)).unwrap();
                assert!(p.validate().is_ok(), "{} = {} (its closed end)", o.name, r.lo);
            }
        }
    }

    fn opts(list: &[(&str, OptionValue)]) -> Result<P> {
        P::from_options(1e-3, list)
    }
    fn text(s: &str) -> OptionValue {
        OptionValue::Text(s.into())
    }
    fn allowed(e: MpsError) -> (String, String, String) {
        match e {
            MpsError::InvalidParameter { name, value, allowed } => (name, value, allowed),
            other => panic!("{other}"),
        }
    }

    #[test]
    fn no_options_give_the_standard_preset_and_each_formulation_its_preset() {
        assert_eq!(opts(&[]).unwrap(), P::standard(1e-3));
        for (f, _) in FORMULATIONS {
            assert_eq!(opts(&[("formulation", text(f))]).unwrap(), P::preset(f, 1e-3).unwrap());
        }
    }

    /// A value of each option other than its standard default, in its type.
    fn other_value(o: &OptionSpec<2>) -> OptionValue {
        match o.kind {
            OptionKind::Float => OptionValue::Float(match o.name {
                "number_density_radius" | "laplacian_radius" => 2.5,
                "density" | "resistance_gravity" => 997.0,
                "speed_limit" => 3.0,
                _ => 0.45,
            }),
            OptionKind::Count => OptionValue::Int(7),
            OptionKind::Bool => OptionValue::Bool(!o.default_in("standard").unwrap().flag(o.name).unwrap()),
            OptionKind::Vector => OptionValue::Vector(vec![0.25, -9.5]),
            OptionKind::Choice(names) => {
                let now = o.default_in("standard").unwrap().to_string();
                text(names.iter().map(|(n, _)| *n).find(|n| *n != now).unwrap())
            }
        }
    }

    #[test]
    fn every_option_round_trips_set_then_get() {
        for o in P::OPTIONS.iter().filter(|o| o.name != "formulation") {
            let v = other_value(o);
            let mut p = P::standard(1e-3);
            if let Some(r) = o.requires {
                let switch = P::option(r.option).unwrap();
                let on = if switch.kind == OptionKind::Bool { OptionValue::Bool(true) } else { text(r.value) };
                switch.set(&mut p, &on).unwrap();
            }
            o.set(&mut p, &v).unwrap();
            assert_eq!(o.get(&p), Some(v.clone()), "{}", o.name);
            assert_ne!(o.default_in("standard"), Some(v), "{}: the test must change it", o.name);
        }
    }

    #[test]
    fn to_options_then_from_options_gives_the_same_parameters() {
        for (f, _) in FORMULATIONS {
            let p = P::preset(f, 2e-3).unwrap();
            let back: Vec<_> = p.to_options().into_iter().filter(|(n, _)| *n != "dt").collect();
            assert_eq!(P::from_options(2e-3, &back).unwrap(), p, "{f}");
        }
        let q =
            opts(&[("pressure_model", text("constraint")), ("constraint_weight", text("smooth")), ("source_term", text("mixed"))]).unwrap();
        let back: Vec<_> = q.to_options().into_iter().filter(|(n, _)| *n != "dt").collect();
        assert_eq!(P::from_options(1e-3, &back).unwrap(), q);
    }

    #[test]
    fn the_preset_comes_first_then_the_overrides_in_the_schemas_order() {
        let a = opts(&[("laplacian_radius", OptionValue::Float(2.5)), ("formulation", text("paper"))]).unwrap();
        assert_eq!(a.radii.laplacian_radius, 2.5);
        assert_eq!(a.pressure.relaxation, 1.0);
        // the weight given before its source term still applies
        let b = opts(&[("mixed_source_weight", OptionValue::Float(0.2)), ("source_term", text("mixed"))]).unwrap();
        assert_eq!(b.pressure.source_term, SourceTerm::Mixed { weight: 0.2 });
        let c = opts(&[("preconditioner", text("ic0")), ("mic_omega", OptionValue::Float(0.5))]).unwrap();
        let d = opts(&[("mic_omega", OptionValue::Float(0.5)), ("preconditioner", text("ic0"))]).unwrap();
        assert_eq!(c, d);
        assert_eq!(c.solver.preconditioner, Preconditioner::ModifiedIncompleteCholesky { omega: 0.5 });
        let e = opts(&[
            ("collision_distance", OptionValue::Float(0.4)),
            ("formulation", text("paper")),
            ("collision", OptionValue::Bool(true)),
        ])
        .unwrap();
        assert_eq!(e.stabilisation.collision, Some(Collision { distance_ratio: 0.4, ..Collision::default() }));
    }

    #[test]
    fn each_cross_option_rule() {
        use PressureModel::Constraint;
        let f = OptionValue::Float;
        const IC0: Preconditioner = Preconditioner::IncompleteCholesky;
        fn mic(omega: f64) -> Preconditioner {
            Preconditioner::ModifiedIncompleteCholesky { omega }
        }
        // (options, check) — one row per rule
        type Row = (Vec<(&'static str, OptionValue)>, Box<dyn Fn(&P) -> bool>);
        let rows: Vec<Row> = vec![
            // the mixed source term's weight: 0.01 unless given; ignored with another source term
            (vec![("source_term", text("mixed"))], Box::new(|p| p.pressure.source_term == SourceTerm::Mixed { weight: 0.01 })),
            (vec![("mixed_source_weight", f(0.5))], Box::new(|p| p.pressure.source_term == SourceTerm::NumberDensity)),
            // 'auto': MIC(0.97) with the two-level solver above DEFAULT_TWO_LEVEL_UNKNOWNS; 'mic0' without
            (
                vec![("formulation", text("paper")), ("preconditioner", text("auto"))],
                Box::new(|p| p.solver.preconditioner == mic(0.97) && p.solver.two_level_above == Some(15_000)),
            ),
            (
                vec![("preconditioner", text("mic0"))],
                Box::new(|p| p.solver.preconditioner == mic(0.97) && p.solver.two_level_above.is_none()),
            ),
            // mic_omega turns another preconditioner into MIC(ω)
            (vec![("formulation", text("paper")), ("mic_omega", f(0.8))], Box::new(|p| p.solver.preconditioner == mic(0.8))),
            // the constraint model: IC(0) unless a preconditioner is chosen
            (
                vec![("pressure_model", text("constraint"))],
                Box::new(|p| {
                    p.solver.preconditioner == IC0
                        && p.pressure.pressure_model == Constraint { laplacian_blend: 0.3, weight: ConstraintWeight::Mps }
                }),
            ),
            (
                vec![("pressure_model", text("constraint")), ("preconditioner", text("jacobi"))],
                Box::new(|p| p.solver.preconditioner == Preconditioner::Jacobi),
            ),
            (vec![("pressure_model", text("constraint")), ("mic_omega", f(0.9))], Box::new(|p| p.solver.preconditioner == mic(0.9))),
            // collision distances apply only with the collision model
            (vec![("collision", OptionValue::Bool(false)), ("restitution", f(0.9))], Box::new(|p| p.stabilisation.collision.is_none())),
        ];
        for (k, (list, check)) in rows.iter().enumerate() {
            assert!(check(&opts(list).unwrap()), "row {k}: {list:?}");
        }
        // constraint_weight and laplacian_blend need pressure_model='constraint'
        for (key, v, msg) in [
            ("constraint_weight", text("smooth"), "only with pressure_model='constraint'"),
            ("laplacian_blend", f(0.5), "only with pressure_model='constraint' (the Laplacian model has no blend)"),
        ] {
            assert_eq!(
                allowed(opts(&[(key, v)]).unwrap_err()),
                (key.to_string(), if key == "laplacian_blend" { "0.5" } else { "smooth" }.into(), msg.into())
            );
        }
    }

    #[test]
    fn unknown_options_and_wrong_types_are_refused_naming_them() {
        let (name, value, all) = allowed(opts(&[("no_such_option", OptionValue::Int(1))]).unwrap_err());
        assert_eq!((name.as_str(), value.as_str()), ("option", "no_such_option"));
        let listed: Vec<&str> = all.strip_prefix("one of ").unwrap().split(", ").collect();
        assert_eq!(listed, P::OPTIONS.iter().map(|o| o.name).collect::<Vec<_>>());
        let rows = [
            ("density", text("x"), "x", "a value of type f64"),
            ("threads", OptionValue::Float(1.5), "1.5", "a value of type usize"),
            ("threads", OptionValue::Int(-1), "-1", "a value of type usize"),
            ("collision", OptionValue::Int(1), "1", "a value of type bool"),
            ("formulation", OptionValue::Int(1), "1", "a string (one of the names listed in help(mpsflow.Simulation))"),
            ("gravity", OptionValue::Float(1.0), "1.0", "a vector of floats"),
            ("gravity", OptionValue::Vector(vec![0.0, 1.0, 2.0]), "[0.0, 1.0, 2.0]", "2 components"),
            ("density", OptionValue::Other("None".into()), "None", "a value of type f64"),
            ("gradient", text("x"), "x", "'own' (paper) or 'min' (Koshizuka & Oka 1996)"),
            (
                "preconditioner",
                text("ilu"),
                "ilu",
                "'auto' (default: 'mic0', and 'two_level' from 15000 unknowns in 2-D), 'mic0', 'two_level' (IC(0) with aggregate deflation), 'ic0' (the paper's ICCG) or 'jacobi'",
            ),
        ];
        for (key, v, shown, msg) in rows {
            assert_eq!(allowed(opts(&[(key, v)]).unwrap_err()), (key.to_string(), shown.to_string(), msg.to_string()));
        }
        assert!(PRECONDITIONERS[0].1.contains(&DEFAULT_TWO_LEVEL_UNKNOWNS.to_string()));
        // Python's True is an int, but not a bool option's value; as a number it is 1
        assert_eq!(opts(&[("cg_max_iterations", OptionValue::Bool(true))]).unwrap().solver.max_iterations, 1);
        assert!(opts(&[("threads", OptionValue::Int(1)), ("threads", OptionValue::Int(2))]).is_err());
    }

    #[test]
    fn the_schemas_allowed_text_is_what_validate_says() {
        let f = OptionValue::Float;
        for (key, bad) in [
            ("density", f(0.0)),
            ("viscosity", f(-1.0)),
            ("number_density_radius", f(0.5)),
            ("laplacian_radius", f(7.0)),
            ("surface_threshold", f(1.0)),
            ("relaxation", f(2.0)),
            ("compressibility", f(-1.0)),
            ("shifting", f(-1.0)),
            ("collision_distance", f(1.5)),
            ("wall_collision_distance", f(0.0)),
            ("restitution", f(2.0)),
            ("mic_omega", f(1.5)),
            ("cg_tolerance", f(0.0)),
            ("cg_max_iterations", OptionValue::Int(0)),
            ("resistance_gravity", f(0.0)),
            ("speed_limit", f(-1.0)),
            ("max_courant", f(0.0)),
            ("neighbor_skin", f(3.0)),
            ("threads", OptionValue::Int(100_000)),
            ("courant", f(2.0)),
        ] {
            let (name, _, msg) = allowed(opts(&[(key, bad)]).unwrap_err());
            assert_eq!((name.as_str(), msg.as_str()), (key, P::option(key).unwrap().allowed));
        }
        let (_, _, msg) = allowed(opts(&[("source_term", text("mixed")), ("mixed_source_weight", f(2.0))]).unwrap_err());
        assert_eq!(msg, P::option("mixed_source_weight").unwrap().allowed);
        let (_, _, msg) = allowed(opts(&[("pressure_model", text("constraint")), ("laplacian_blend", f(0.0))]).unwrap_err());
        assert_eq!(msg, P::option("laplacian_blend").unwrap().allowed);
    }

    #[test]
    fn defaults_per_formulation_and_dimension() {
        let d2 = |n: &str, f: &str| P::option(n).unwrap().default_in(f);
        let d3 = |n: &str, f: &str| Parameters::<3>::option(n).unwrap().default_in(f);
        assert_eq!(d2("laplacian_radius", "standard"), Some(OptionValue::Float(3.1)));
        assert_eq!(d2("laplacian_radius", "paper"), Some(OptionValue::Float(2.1)));
        assert_eq!(d2("mixed_source_weight", "standard"), Some(OptionValue::Float(0.01)));
        assert_eq!(d2("laplacian_blend", "paper"), Some(OptionValue::Float(0.3)));
        assert_eq!(d2("collision_distance", "paper"), Some(OptionValue::Float(0.5)));
        assert_eq!(d2("mic_omega", "paper"), None);
        assert_eq!(d2("formulation", "mps_basic"), Some(text("mps_basic")));
        assert_eq!(d3("wall_collision_distance", "standard"), Some(OptionValue::Float(0.8)));
        assert_eq!(d3("wall_collision_distance", "mps_basic"), Some(OptionValue::Float(0.5)));
        assert_eq!(d3("gravity", "standard"), Some(OptionValue::Vector(vec![0.0, 0.0, -9.81])));
    }

    #[test]
    fn values_are_shown_as_python_shows_them() {
        for (x, shown) in [
            (1e-7, "1e-07"),
            (1e16, "1e+16"),
            (1.5e-5, "1.5e-05"),
            (1e-4, "0.0001"),
            (123.0, "123.0"),
            (1e15, "1000000000000000.0"),
            (-2.5, "-2.5"),
            (0.0, "0.0"),
            (4.5e-10, "4.5e-10"),
            (1.2345e20, "1.2345e+20"),
            (0.97, "0.97"),
        ] {
            assert_eq!(OptionValue::Float(x).to_string(), shown);
        }
        assert_eq!(OptionValue::Vector(vec![0.0, -9.81]).to_string(), "[0.0, -9.81]");
        assert_eq!(OptionValue::Bool(true).to_string(), "True");
    }
}
