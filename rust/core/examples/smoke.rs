//! Quick look at a hydrostatic tank and a dam break: `cargo run --release --example smoke`.
use mpsflow_core::scene::examples::{dam_break_2d, hydrostatic_tank_2d};
use mpsflow_core::{Kind, Parameters, Simulation};

fn main() {
    let dt = 1e-3;
    let mut sim = Simulation::new(hydrostatic_tank_2d(0.01, 4, 0.4, 0.2), Parameters::standard(dt)).unwrap();
    for s in 0..3000 {
        if let Err(e) = sim.step() {
            println!("tank: {e}");
            break;
        }
        if s % 500 == 499 {
            let p = &sim.particles;
            let speeds: Vec<f64> = (0..p.len()).filter(|&i| p.kind[i] == Kind::Fluid).map(|i| p.velocity[i].norm()).collect();
            let rms = (speeds.iter().map(|v| v * v).sum::<f64>() / speeds.len() as f64).sqrt();
            let bottom: Vec<f64> =
                (0..p.len()).filter(|&i| p.kind[i] == Kind::Fluid && p.position[i][1] < 0.01).map(|i| p.pressure[i]).collect();
            let pb = bottom.iter().sum::<f64>() / bottom.len() as f64;
            println!(
                "tank t={:.2} rms {rms:.4} max {:.4} p_bottom {pb:.1} (exact {:.1}) cg {:?}",
                sim.time(),
                speeds.iter().cloned().fold(0.0, f64::max),
                1000.0 * 9.81 * 0.195,
                sim.last_solve()
            );
        }
    }
    let mut sim = Simulation::new(dam_break_2d(0.005, 4), Parameters::standard(5e-4)).unwrap();
    let t = std::time::Instant::now();
    for _ in 0..800 {
        if let Err(e) = sim.step() {
            println!("dam: {e}");
            break;
        }
    }
    let front = mpsflow_core::probes::surge_front(&sim.particles, 0).unwrap().unwrap();
    println!(
        "dam t={:.3} front {front:.3} {:?} in {:?} times {:?} rebuilds {}",
        sim.time(),
        sim.last_solve(),
        t.elapsed(),
        sim.phase_times(),
        sim.extra_neighbor_searches()
    );
}
