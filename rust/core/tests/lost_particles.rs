//! Water that leaves the domain: removed and counted by default (`lost_particles = "remove"`), a
//! stopped run with `"error"`; the count is part of the checkpoint state.

use mpsflow_core::health::LostParticles;
use mpsflow_core::scene::SceneBuilder;
use mpsflow_core::{Aabb, Cause, Kind, MpsError, OptionValue, Parameters, Scene, Simulation};
use nalgebra::Vector2;

const L0: f64 = 0.01;

fn aabb(lo: [f64; 2], hi: [f64; 2]) -> Aabb<2> {
    Aabb::new(Vector2::from(lo), Vector2::from(hi))
}

/// An open tank 0.2 m wide with 5 cm of water at rest, and a drop of 2 × 2 particles above it
/// thrown straight up at 2 m/s: it passes the domain's top (0.25 m) after ~0.05 s.
fn splash() -> Scene<2> {
    let mut b = SceneBuilder::<2>::new(L0, 4);
    b.add_tank(aabb([0.0, 0.0], [0.2, 0.2]), true);
    b.add_water(aabb([0.0, 0.0], [0.2, 0.05]));
    b.add_water(aabb([0.09, 0.15], [0.11, 0.17]));
    b.domain(aabb([-0.05, -0.05], [0.25, 0.25]));
    let mut scene = b.build().expect("splash scene");
    for i in 0..scene.particles.len() {
        if scene.particles.kind[i] == Kind::Fluid && scene.particles.position[i][1] > 0.1 {
            scene.particles.velocity[i] = Vector2::new(0.0, 2.0);
        }
    }
    scene
}

fn fluid(sim: &Simulation<2>) -> usize {
    sim.particles.kind.iter().filter(|&&k| k == Kind::Fluid).count()
}

#[test]
fn a_drop_thrown_out_of_an_open_tank_is_removed_and_counted_and_the_run_goes_on() {
    let scene = splash();
    let n = scene.particles.len();
    let mut sim = Simulation::new(scene, Parameters::<2>::standard(1e-3)).unwrap();
    let water = fluid(&sim);
    sim.advance(150).expect("the drop leaves without stopping the run");
    assert_eq!(sim.lost(), 4);
    assert!((sim.lost_volume() - 4.0 * L0 * L0).abs() < 1e-18);
    assert_eq!((sim.particles.len(), fluid(&sim)), (n - 4, water - 4));
    // every per-particle array that outlives the step has the new count
    let p = &sim.particles;
    assert!(
        [p.velocity.len(), p.pressure.len(), p.medium.len(), sim.number_density().len(), sim.on_surface().len()]
            .iter()
            .all(|&len| len == n - 4)
    );
    assert!(p.position.iter().all(|x| x[1] <= 0.25));
    sim.advance(10).expect("and steps on with the neighbour list rebuilt");
    assert_eq!(sim.steps(), 160);
}

#[test]
fn with_the_strict_check_the_drop_stops_the_run_as_before() {
    let options = [("lost_particles", OptionValue::Text("error".into()))];
    let params = Parameters::<2>::from_options(1e-3, &options).unwrap();
    assert_eq!(params.health.lost_particles, LostParticles::Error);
    let mut sim = Simulation::new(splash(), params).unwrap();
    let n = sim.particles.len();
    match sim.advance(150) {
        Err(MpsError::Unstable { step, time, particle, cause: Cause::OutOfDomain { axis: 1, coordinate } }) => {
            assert!(coordinate > 0.25 && coordinate < 0.25 + 0.01, "{coordinate}");
            assert!((time - step as f64 * 1e-3).abs() < 1e-12 && step > 30 && step < 100, "step {step}");
            assert!(sim.particles.position[particle][1] > 0.2, "the particle it names is the drop's");
            assert_eq!((sim.steps(), sim.particles.len(), sim.lost()), (step - 1, n, 0));
        }
        other => panic!("expected out of the domain, got {other:?}"),
    }
}

#[test]
fn the_lost_count_survives_a_checkpoint() {
    let scene = splash();
    let params = Parameters::<2>::standard(1e-3);
    let mut sim = Simulation::new(scene.clone(), params.clone()).unwrap();
    sim.advance(150).unwrap();
    let saved = sim.state();
    assert_eq!(saved.lost, 4);
    let mut resumed = Simulation::new(scene, params).unwrap();
    resumed.restore(saved.clone()).unwrap();
    assert_eq!((resumed.lost(), resumed.particles.len()), (4, saved.position.len()));
    assert_eq!(resumed.state(), saved);
    sim.advance(20).unwrap();
    resumed.advance(20).unwrap();
    assert_eq!(resumed.state(), sim.state(), "and it runs on bit for bit");
}
