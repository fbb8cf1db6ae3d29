//! Checkpoint and resume: a run restored from `Simulation::state` continues bit for bit; bad states
//! and runaway steps give errors, not panics.

use mpsflow_core::effects::porous::{Medium, ZoneShape};
use mpsflow_core::scene::SceneBuilder;
use mpsflow_core::scene::examples::dam_break_2d;
use mpsflow_core::simulation::State;
use mpsflow_core::{Aabb, Cause, MpsError, Parameters, Scene, Simulation};
use nalgebra::Vector2;

fn aabb(lo: [f64; 2], hi: [f64; 2]) -> Aabb<2> {
    Aabb::new(Vector2::from(lo), Vector2::from(hi))
}

/// A small seepage box: a porous block with a reservoir on its right and an outflow on its left,
/// free water in front of the block so that the outflow removes water from the start, and water
/// in the block lower than the reservoir so that the reservoir is topped up after a few dozen steps.
fn seepage(l0: f64) -> Scene<2> {
    let mut b = SceneBuilder::<2>::new(l0, 4);
    let thick = 4.0 * l0;
    b.add_solid(aabb([-0.1, -thick], [0.24 + thick, 0.0]));
    b.add_solid(aabb([0.24, 0.0], [0.24 + thick, 0.3]));
    b.add_porous_zone(ZoneShape::Box(aabb([0.0, 0.0], [0.16, 0.2])), Medium { porosity: 0.46, a: 5.0, b: 5.0, gamma: 0.34 });
    b.add_water(aabb([-0.06, 0.0], [0.16, 0.06]));
    b.add_reservoir(aabb([0.16, 0.0], [0.24, 0.3]), 0.16);
    b.add_outflow(0, -0.04, -1.0);
    b.domain(aabb([-0.2, -thick - 0.3], [0.24 + thick + 0.05, 0.6]));
    b.build().expect("seepage scene")
}

/// Runs `n + m` steps straight, and `n` steps, a restore into a fresh simulation, `m` steps; returns
/// both end states and the state saved after `n` steps.
fn straight_and_resumed(scene: &Scene<2>, params: &Parameters<2>, n: u64, m: u64) -> (State<2>, State<2>, State<2>) {
    let mut straight = Simulation::new(scene.clone(), params.clone()).unwrap();
    straight.advance(n + m).unwrap();
    let mut first = Simulation::new(scene.clone(), params.clone()).unwrap();
    first.advance(n).unwrap();
    let saved = first.state();
    drop(first);
    let mut resumed = Simulation::new(scene.clone(), params.clone()).unwrap();
    resumed.restore(saved.clone()).unwrap();
    assert_eq!(resumed.state(), saved, "restore then state gives back the same state");
    resumed.advance(m).unwrap();
    (straight.state(), resumed.state(), saved)
}

#[test]
fn a_resumed_dam_break_matches_the_straight_run_bit_for_bit() {
    let scene = dam_break_2d(0.02, 4);
    let params = Parameters::<2>::standard(1.5e-3); // shifting, collision, viscosity: all on
    let (a, b, _) = straight_and_resumed(&scene, &params, 30, 30);
    assert!(a.steps == 60 && a.time > 0.0);
    assert!(a.position.iter().zip(&scene.particles.position).any(|(x, x0)| (x - x0).norm() > 0.01), "the water moved");
    assert_eq!(a, b);
}

#[test]
fn a_resumed_seepage_run_with_open_boundaries_matches_bit_for_bit() {
    let scene = seepage(0.02);
    let params = Parameters::<2>::standard(1e-3);
    let (a, b, saved) = straight_and_resumed(&scene, &params, 60, 60);
    assert!(a.removed > saved.removed, "the outflow removed water after the restore (particle indices changed)");
    assert!(a.generated > saved.generated, "the reservoir was topped up after the restore");
    assert!(!a.porosity.is_empty() && a.porosity.iter().any(|&n| n < 1.0));
    assert_eq!(a, b);
}

#[test]
fn restoring_into_the_wrong_simulation_or_a_broken_state_is_an_error() {
    let scene = dam_break_2d(0.02, 4);
    let params = Parameters::<2>::standard(1.5e-3);
    let mut sim = Simulation::new(scene, params).unwrap();
    sim.advance(3).unwrap();
    let good = sim.state();
    let cases: Vec<(State<2>, &str)> = vec![
        (State { velocity: good.velocity[1..].to_vec(), ..good.clone() }, "state velocity"),
        (State { time: f64::NAN, ..good.clone() }, "state time"),
        (State { medium: vec![7; good.medium.len()], ..good.clone() }, "state medium[0]"),
        (State { neighbor_positions: good.neighbor_positions[..3].to_vec(), ..good.clone() }, "state neighbor_positions"),
        (State { position: good.position.iter().map(|x| x * f64::INFINITY).collect(), ..good.clone() }, "state position["),
    ];
    for (bad, name) in cases {
        match sim.restore(bad) {
            Err(MpsError::InvalidParameter { name: n, .. }) => assert!(n.starts_with(name), "{n} for {name}"),
            other => panic!("expected an invalid-parameter error for {name}, got {other:?}"),
        }
        assert_eq!(sim.state(), good, "a rejected restore leaves the simulation unchanged");
    }
}

#[test]
fn a_runaway_step_is_an_unstable_error_not_a_panic() {
    // Δt = 1e300 s flings the water to infinity in the explicit step, before the neighbour search
    let scene = dam_break_2d(0.02, 4);
    let before = scene.particles.position.clone();
    let mut sim = Simulation::new(scene, Parameters::<2>::standard(1e300)).unwrap();
    match sim.step() {
        Err(MpsError::Unstable { step: 1, cause: Cause::NonFinite { quantity: "position" }, .. }) => {}
        other => panic!("expected an unstable error, got {other:?}"),
    }
    assert_eq!(sim.particles.position, before, "the state before the step is kept");
    assert_eq!(sim.steps(), 0);
}

#[test]
fn a_huge_periodic_domain_does_not_exhaust_memory() {
    // 1e12 m period at l0 = 0.02: a cell list of cells of the search radius would need 1e13 cells
    let l0 = 0.02;
    let mut b = SceneBuilder::<2>::new(l0, 4);
    b.periodic(0, 0.0, 1e12);
    b.add_solid(aabb([0.0, -4.0 * l0], [0.2, 0.0]));
    b.add_water(aabb([0.0, 0.0], [0.2, 0.1]));
    let scene = b.build().unwrap();
    let mut sim = Simulation::new(scene, Parameters::<2>::standard(1e-3)).unwrap();
    sim.advance(2).unwrap();
}

#[test]
fn a_failed_step_leaves_no_trace() {
    // Δt far too large: the first steps pass, a later one fails its health check
    let scene = dam_break_2d(0.02, 4);
    let params = Parameters::<2>::standard(0.02);
    let mut sim = Simulation::new(scene.clone(), params.clone()).unwrap();
    let mut good = sim.state();
    let failed_at = loop {
        match sim.step() {
            Ok(()) => good = sim.state(),
            Err(MpsError::Unstable { step, .. }) => break step,
            Err(e) => panic!("{e}"),
        }
        assert!(sim.steps() < 200, "expected the run to go unstable");
    };
    assert_eq!(failed_at, good.steps + 1);
    assert_eq!(sim.state(), good, "positions, outputs, counters and neighbour list as before the failing step");
    // and the failed simulation goes on exactly as one restored from the last good state
    let mut restored = Simulation::new(scene, params).unwrap();
    restored.restore(good).unwrap();
    let (a, b) = (sim.step(), restored.step());
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    assert_eq!(sim.state(), restored.state());
}
