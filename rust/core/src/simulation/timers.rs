//! Wall-clock timers of the step: per phase, and per optional effect.

use std::time::Duration;

/// Wall-clock time spent in each phase of the step, summed over all steps.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseTimes {
    /// Neighbour searches (the one at r*, and the extra ones before the predict phase).
    pub neighbors: Duration,
    /// The predict and collide phases.
    pub explicit: Duration,
    /// Number density, free surface, the pressure model's preparation, source and assembly.
    pub assembly: Duration,
    /// The pressure solve (and storing its pressures).
    pub solve: Duration,
    /// The correct and shift phases.
    pub correction: Duration,
}

/// Wall-clock time spent in each optional effect, summed over all steps (inside the phases of
/// [`PhaseTimes`]): zero for the effects a scene does not call for, which run no code.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EffectTimes {
    pub viscosity: Duration,
    pub porous: Duration,
    pub collision: Duration,
    pub shifting: Duration,
    /// Inflow and outflow bookkeeping (buffer update, top-up, removal).
    pub open_boundaries: Duration,
}

/// Both timers of a simulation.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Timers {
    pub phases: PhaseTimes,
    pub effects: EffectTimes,
}
