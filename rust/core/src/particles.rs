//! Particle storage: a struct of arrays.

use nalgebra::SVector;

/// What a particle is. The numeric values are part of the Python API (`mpsflow.FLUID`, …).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Kind {
    /// Moving water particle.
    Fluid = 0,
    /// Fixed wall particle of the innermost layer: it takes part in the pressure equation.
    Wall = 1,
    /// Fixed wall particle of an outer layer: it only fills the number density.
    Dummy = 2,
    /// Particle whose velocity is prescribed (inflow boundaries).
    Inflow = 3,
}

impl Kind {
    /// Converts the numeric code used at the Python boundary.
    pub fn from_code(code: u8) -> Option<Kind> {
        match code {
            0 => Some(Kind::Fluid),
            1 => Some(Kind::Wall),
            2 => Some(Kind::Dummy),
            3 => Some(Kind::Inflow),
            _ => None,
        }
    }
    /// Particles that carry an unknown of the pressure equation (unless on the free surface).
    pub fn has_pressure(self) -> bool {
        !matches!(self, Kind::Dummy)
    }
    /// Particles that move with the flow.
    pub fn moves(self) -> bool {
        matches!(self, Kind::Fluid)
    }
    /// Particles whose own neighbours a step reads: all but dummies. A dummy only fills the
    /// number density of the walls and the water near it; nothing is computed at it, so the
    /// neighbour list holds no row for it (in 3-D about half of the particles are dummies) and its
    /// number density is 0.
    pub fn needs_neighbors(self) -> bool {
        !matches!(self, Kind::Dummy)
    }
}

/// All particles of a simulation, one array per quantity (index `i` is the same particle in each).
#[derive(Debug, Clone, Default)]
pub struct Particles<const D: usize> {
    pub position: Vec<SVector<f64, D>>,
    pub velocity: Vec<SVector<f64, D>>,
    pub pressure: Vec<f64>,
    pub kind: Vec<Kind>,
    /// Index into the simulation's list of media (0 = free water).
    pub medium: Vec<u16>,
}

impl<const D: usize> Particles<D> {
    pub fn len(&self) -> usize {
        self.position.len()
    }
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }
    /// Adds one particle at rest with zero pressure in free water.
    pub fn push(&mut self, position: SVector<f64, D>, kind: Kind) {
        self.position.push(position);
        self.velocity.push(SVector::zeros());
        self.pressure.push(0.0);
        self.kind.push(kind);
        self.medium.push(0);
    }
    /// Keeps the particles whose flag is set, in order.
    pub fn retain(&mut self, keep: &[bool]) {
        retain_flagged(&mut self.position, keep);
        retain_flagged(&mut self.velocity, keep);
        retain_flagged(&mut self.pressure, keep);
        retain_flagged(&mut self.kind, keep);
        retain_flagged(&mut self.medium, keep);
    }
    pub fn count(&self, kind: Kind) -> usize {
        self.kind.iter().filter(|&&k| k == kind).count()
    }
}

/// Keeps the entries of a per-particle array whose flag is set, in order (as
/// [`Particles::retain`] does with the particles' own arrays).
pub fn retain_flagged<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut k = keep.iter();
    v.retain(|_| *k.next().unwrap());
}
