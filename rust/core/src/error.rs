//! The one error type of the engine, the cause of an instability and the pressure solver's failures.
//!
//! Each [`Cause`] and [`SolverError`] variant has a stable short name ([`Cause::kind`],
//! [`SolverError::kind`]) and its fields as name–value pairs ([`Cause::fields`]), so that a binding
//! can hand them on as typed values instead of a message to match.

use thiserror::Error;

/// The value of one field of a [`Cause`] or [`SolverError`], for bindings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Field {
    /// A count or an index (an iteration count, a row, an axis, a solid).
    Index(usize),
    /// A physical or numerical value.
    Number(f64),
    /// A name (a quantity, a nested kind).
    Name(&'static str),
    /// Not known in this case (e.g. the row of a breakdown that no row witnesses).
    Unknown,
}

impl From<Option<usize>> for Field {
    fn from(v: Option<usize>) -> Self {
        v.map_or(Field::Unknown, Field::Index)
    }
}

/// Why the pressure solver (preconditioned CG, [`crate::pressure::solver`]) failed. Rows are the
/// unknowns of the pressure equation (`PressureEquation::particle_of` maps them to particles).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SolverError {
    /// CG did not reach the relative tolerance within the iteration limit.
    #[error(
        "CG did not reach the relative tolerance {tolerance:.1e} in {iterations} iterations (relative residual {relative_residual:.2e}, {unknowns} unknowns)"
    )]
    NotConverged {
        /// The iteration limit, all used.
        iterations: usize,
        tolerance: f64,
        /// `‖b − A x‖ / ‖b‖` of the last iterate.
        relative_residual: f64,
        unknowns: usize,
        /// The unknown with the largest residual `|b − A x|ᵢ` in the last iterate.
        row: usize,
    },
    /// Breakdown: a search direction of non-positive curvature `pᵀ A p ≤ 0`, so the matrix is not
    /// positive definite.
    #[error("the pressure matrix is not positive definite ({unknowns} unknowns)")]
    NotPositiveDefinite {
        /// The first row whose diagonal `a_ii ≤ 0` (`e_iᵀ A e_i ≤ 0` witnesses the indefiniteness);
        /// else, with the fused CG, the unknown whose term `p_i (A p)_i` of the curvature is the most
        /// negative; else unknown.
        row: Option<usize>,
        unknowns: usize,
    },
    /// Breakdown: `rᵀ M⁻¹ r ≤ 0`, so the preconditioner `M` is not positive definite.
    #[error("the preconditioner is not positive definite")]
    PreconditionerNotPositiveDefinite {
        /// The first row whose diagonal `a_ii ≤ 0` (a Jacobi preconditioner's non-positive entry).
        row: Option<usize>,
    },
    /// The residual `b − A x` became NaN or infinite (a non-finite right-hand side, matrix entry or
    /// warm start).
    #[error("the residual is not finite at unknown {row} ({unknowns} unknowns)")]
    NonFiniteResidual {
        /// The first unknown whose residual is not finite.
        row: usize,
        unknowns: usize,
    },
    /// The two-level solver's coarse matrix `E = Zᵀ A Z` could not be analysed (its symbolic
    /// Cholesky factorisation ran out of memory or of index range).
    #[error("the deflation's coarse matrix could not be analysed ({aggregates} aggregates)")]
    CoarseAnalysisFailed { aggregates: usize },
    /// The two-level solver's coarse matrix `E = Zᵀ A Z` has a non-positive pivot.
    #[error("the deflation's coarse matrix is not positive definite ({aggregates} aggregates)")]
    CoarseNotPositiveDefinite {
        aggregates: usize,
        /// The aggregate (a coarse unknown) at whose pivot the factorisation stopped.
        aggregate: usize,
        /// A fine unknown of that aggregate (its first).
        row: Option<usize>,
    },
    /// The options ask for the two-level preconditioner with faer's CG kernel.
    #[error("the two-level preconditioner needs the fused CG kernel")]
    TwoLevelNeedsFusedKernel,
}

impl SolverError {
    /// A stable short name of the variant.
    pub fn kind(&self) -> &'static str {
        match self {
            SolverError::NotConverged { .. } => "not_converged",
            SolverError::NotPositiveDefinite { .. } => "not_positive_definite",
            SolverError::PreconditionerNotPositiveDefinite { .. } => "preconditioner_not_positive_definite",
            SolverError::NonFiniteResidual { .. } => "non_finite_residual",
            SolverError::CoarseAnalysisFailed { .. } => "coarse_analysis_failed",
            SolverError::CoarseNotPositiveDefinite { .. } => "coarse_not_positive_definite",
            SolverError::TwoLevelNeedsFusedKernel => "two_level_needs_fused_kernel",
        }
    }

    /// The unknown (row of the pressure matrix) the failure is about, where one is known.
    pub fn row(&self) -> Option<usize> {
        match *self {
            SolverError::NotConverged { row, .. } | SolverError::NonFiniteResidual { row, .. } => Some(row),
            SolverError::NotPositiveDefinite { row, .. }
            | SolverError::PreconditionerNotPositiveDefinite { row }
            | SolverError::CoarseNotPositiveDefinite { row, .. } => row,
            SolverError::CoarseAnalysisFailed { .. } | SolverError::TwoLevelNeedsFusedKernel => None,
        }
    }

    /// The variant's fields, by name.
    pub fn fields(&self) -> Vec<(&'static str, Field)> {
        use Field::{Index, Number};
        match *self {
            SolverError::NotConverged { iterations, tolerance, relative_residual, unknowns, row } => vec![
                ("iterations", Index(iterations)),
                ("tolerance", Number(tolerance)),
                ("relative_residual", Number(relative_residual)),
                ("unknowns", Index(unknowns)),
                ("row", Index(row)),
            ],
            SolverError::NotPositiveDefinite { row, unknowns } => vec![("row", row.into()), ("unknowns", Index(unknowns))],
            SolverError::PreconditionerNotPositiveDefinite { row } => vec![("row", row.into())],
            SolverError::NonFiniteResidual { row, unknowns } => vec![("row", Index(row)), ("unknowns", Index(unknowns))],
            SolverError::CoarseAnalysisFailed { aggregates } => vec![("aggregates", Index(aggregates))],
            SolverError::CoarseNotPositiveDefinite { aggregates, aggregate, row } => {
                vec![("aggregates", Index(aggregates)), ("aggregate", Index(aggregate)), ("row", row.into())]
            }
            SolverError::TwoLevelNeedsFusedKernel => vec![],
        }
    }
}

/// Why a health check stopped a run.
#[derive(Debug, Clone, PartialEq)]
pub enum Cause {
    /// A position, velocity or pressure became NaN or infinite.
    NonFinite { quantity: &'static str },
    /// A particle moves far faster than the scene's physical velocity scale.
    TooFast { speed: f64, limit: f64 },
    /// A particle moved more than `limit` spacings in one step (Courant number above the limit).
    CourantExceeded { courant: f64, limit: f64 },
    /// A fluid particle went into a solid (through a wall).
    ThroughWall { solid: usize },
    /// A particle left the domain along a non-periodic axis (a failure only with
    /// `lost_particles = "error"`; by default the particle is removed and counted, see
    /// [`crate::health::LostParticles`]).
    OutOfDomain { axis: usize, coordinate: f64 },
    /// The pressure solver failed.
    Solver(SolverError),
}

impl Cause {
    /// A stable short name of the variant: `"non_finite"`, `"too_fast"`, `"courant"`,
    /// `"through_wall"`, `"out_of_domain"` or `"solver"`.
    pub fn kind(&self) -> &'static str {
        match self {
            Cause::NonFinite { .. } => "non_finite",
            Cause::TooFast { .. } => "too_fast",
            Cause::CourantExceeded { .. } => "courant",
            Cause::ThroughWall { .. } => "through_wall",
            Cause::OutOfDomain { .. } => "out_of_domain",
            Cause::Solver(_) => "solver",
        }
    }

    /// The variant's fields, by name. A solver failure gives its own kind as `solver` (see
    /// [`SolverError::kind`]) followed by its fields.
    pub fn fields(&self) -> Vec<(&'static str, Field)> {
        use Field::{Index, Name, Number};
        match self {
            Cause::NonFinite { quantity } => vec![("quantity", Name(quantity))],
            Cause::TooFast { speed, limit } => vec![("speed", Number(*speed)), ("limit", Number(*limit))],
            Cause::CourantExceeded { courant, limit } => vec![("courant", Number(*courant)), ("limit", Number(*limit))],
            Cause::ThroughWall { solid } => vec![("solid", Index(*solid))],
            Cause::OutOfDomain { axis, coordinate } => vec![("axis", Index(*axis)), ("coordinate", Number(*coordinate))],
            Cause::Solver(error) => std::iter::once(("solver", Name(error.kind()))).chain(error.fields()).collect(),
        }
    }
}

impl std::fmt::Display for Cause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Cause::NonFinite { quantity } => write!(f, "{quantity} is not finite"),
            Cause::TooFast { speed, limit } => {
                write!(f, "speed {speed:.4} m/s is above the limit {limit:.4} m/s set from the scene's physical scale")
            }
            Cause::CourantExceeded { courant, limit } => {
                write!(f, "moved {courant:.3} spacings in one step (Courant number above {limit}); reduce dt")
            }
            Cause::ThroughWall { solid } => write!(f, "fluid particle went into solid #{solid} (through a wall)"),
            Cause::OutOfDomain { axis, coordinate } => {
                write!(f, "left the domain along axis {axis} (coordinate {coordinate:.4} m)")
            }
            Cause::Solver(error) => write!(f, "pressure solver failed: {error}"),
        }
    }
}

/// Everything that can go wrong in the engine.
#[derive(Debug, Clone, Error)]
pub enum MpsError {
    /// A parameter or input array is outside what the engine accepts.
    #[error("{name} = {value} is not allowed: {allowed}")]
    InvalidParameter { name: String, value: String, allowed: String },
    /// A health check failed; the simulation keeps the state before the failing step.
    #[error("run went unstable at step {step} (t = {time:.6} s), particle {particle}: {cause}")]
    Unstable { step: u64, time: f64, particle: usize, cause: Cause },
}

impl MpsError {
    /// Shorthand for [`MpsError::InvalidParameter`].
    pub fn invalid(name: impl Into<String>, value: impl std::fmt::Display, allowed: impl Into<String>) -> Self {
        MpsError::InvalidParameter { name: name.into(), value: value.to_string(), allowed: allowed.into() }
    }

    /// A shape of a scene thinner than one particle spacing along an axis (an
    /// [`MpsError::InvalidParameter`] naming the shape): each particle stands for the cell of side
    /// l0 around it and a shape holds the particles whose cells lie inside it, so such a shape
    /// would hold none. `shape`: what it is (`"water box"`, `"open tank"`, ...), `index`: its place
    /// in the scene's list of shapes.
    pub fn thinner_than_spacing(shape: &str, index: usize, axis: usize, size: f64, spacing: f64) -> Self {
        // to 12 significant digits: 0.105 − 0.1 shows as 0.005
        let size: f64 = format!("{size:.11e}").parse().unwrap_or(size);
        MpsError::invalid(
            format!("{shape} {index}"),
            format!("{size} m thick along axis {axis}"),
            format!(
                "at least one particle spacing ({spacing} m) along every axis: a shape holds the particles whose {spacing} m cells lie inside it"
            ),
        )
    }
}

pub type Result<T> = std::result::Result<T, MpsError>;

#[cfg(test)]
mod tests {
    use super::*;

    /// One of each cause: its name, its fields and its message (the text Python's `str(e.cause)`
    /// shows; tests and users match parts of it).
    #[test]
    fn each_cause_has_its_name_fields_and_message() {
        let cases = [
            (
                Cause::NonFinite { quantity: "pressure" },
                "non_finite",
                vec![("quantity", Field::Name("pressure"))],
                "pressure is not finite",
            ),
            (
                Cause::TooFast { speed: 12.5, limit: 4.0 },
                "too_fast",
                vec![("speed", Field::Number(12.5)), ("limit", Field::Number(4.0))],
                "speed 12.5000 m/s is above the limit 4.0000 m/s set from the scene's physical scale",
            ),
            (
                Cause::CourantExceeded { courant: 1.25, limit: 1.0 },
                "courant",
                vec![("courant", Field::Number(1.25)), ("limit", Field::Number(1.0))],
                "moved 1.250 spacings in one step (Courant number above 1); reduce dt",
            ),
            (
                Cause::ThroughWall { solid: 3 },
                "through_wall",
                vec![("solid", Field::Index(3))],
                "fluid particle went into solid #3 (through a wall)",
            ),
            (
                Cause::OutOfDomain { axis: 1, coordinate: -0.5 },
                "out_of_domain",
                vec![("axis", Field::Index(1)), ("coordinate", Field::Number(-0.5))],
                "left the domain along axis 1 (coordinate -0.5000 m)",
            ),
            (
                Cause::Solver(SolverError::NotPositiveDefinite { row: Some(7), unknowns: 10 }),
                "solver",
                vec![("solver", Field::Name("not_positive_definite")), ("row", Field::Index(7)), ("unknowns", Field::Index(10))],
                "pressure solver failed: the pressure matrix is not positive definite (10 unknowns)",
            ),
        ];
        for (cause, kind, fields, message) in cases {
            assert_eq!(cause.kind(), kind);
            assert_eq!(cause.fields(), fields, "{kind}");
            assert_eq!(cause.to_string(), message);
        }
    }

    /// The messages of the solver's failures are today's text (the not-converged one as before the
    /// enum), and each names its row where it has one.
    #[test]
    fn solver_errors_keep_their_messages_and_name_their_row() {
        let e = SolverError::NotConverged { iterations: 3, tolerance: 1e-12, relative_residual: 0.0123, unknowns: 40, row: 5 };
        assert_eq!(
            e.to_string(),
            "CG did not reach the relative tolerance 1.0e-12 in 3 iterations (relative residual 1.23e-2, 40 unknowns)"
        );
        assert_eq!((e.kind(), e.row()), ("not_converged", Some(5)));
        assert_eq!(SolverError::PreconditionerNotPositiveDefinite { row: None }.to_string(), "the preconditioner is not positive definite");
        assert_eq!(SolverError::PreconditionerNotPositiveDefinite { row: None }.fields(), vec![("row", Field::Unknown)]);
        assert_eq!(SolverError::TwoLevelNeedsFusedKernel.to_string(), "the two-level preconditioner needs the fused CG kernel");
        let coarse = SolverError::CoarseNotPositiveDefinite { aggregates: 4, aggregate: 2, row: Some(9) };
        assert_eq!(coarse.row(), Some(9));
        assert!(coarse.to_string().starts_with("the deflation's coarse matrix is not positive definite (4 aggregates)"));
    }
}
