//! The one error type of the engine.

use thiserror::Error;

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
    /// A particle left the domain along a non-periodic axis.
    OutOfDomain { axis: usize, coordinate: f64 },
    /// The pressure solver failed.
    Solver { reason: String },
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
            Cause::Solver { reason } => write!(f, "pressure solver failed: {reason}"),
        }
    }
}

/// Everything that can go wrong in the engine.
#[derive(Debug, Error)]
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
}

pub type Result<T> = std::result::Result<T, MpsError>;
