//! mpsflow-core: the Moving Particle Semi-implicit (MPS) engine of mpsflow.
//!
//! Free-surface flow and (later) non-Darcy flow through porous media after Izumi & Mizuta (2018).
//! Pure Rust, no Python: the `mpsflow-py` crate binds it. Generic over the dimension `D` (2 or 3).
//!
//! Reading order: [`particles`] → [`kernel`] → [`neighbors`] → [`operators`] → [`pressure`] →
//! [`effects`] / [`boundaries`] → [`simulation`] (the time step) → [`probes`].

pub mod boundaries;
pub mod domain;
pub mod effects;
pub mod error;
pub mod health;
pub mod kernel;
pub mod neighbors;
pub mod operators;
pub mod options;
pub mod parameters;
pub mod particles;
pub mod pressure;
pub mod probes;
pub mod scene;
pub mod simulation;

pub use domain::{Aabb, Domain};
pub use error::{Cause, MpsError, Result};
pub use options::OptionValue;
pub use parameters::Parameters;
pub use particles::{Kind, Particles};
pub use scene::Scene;
pub use simulation::Simulation;
