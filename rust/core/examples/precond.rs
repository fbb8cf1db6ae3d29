//! CG iterations and solve times of each preconditioner on the PPE matrix of a dam break (its first
//! step, solved from zero to a relative residual of 1e-8): `cargo run --release --example precond`.
//! Times are the best of five solves.
use mpsflow_core::pressure::examples::first_step;
use mpsflow_core::pressure::ic0::IncompleteCholesky;
use mpsflow_core::pressure::solver::{Preconditioner, SolverOptions, solve};
use mpsflow_core::scene::examples::dam_break_2d;
use std::time::{Duration, Instant};

fn best_of<T>(runs: usize, mut f: impl FnMut() -> T) -> (T, Duration) {
    let mut best = Duration::MAX;
    let mut out = None;
    for _ in 0..runs {
        let t = Instant::now();
        out = Some(f());
        best = best.min(t.elapsed());
    }
    (out.expect("at least one run"), best)
}

fn main() {
    for l0 in [0.005, 0.0025, 0.00125] {
        let scene = dam_break_2d(l0, 4);
        let (eq, t_assembly) = best_of(5, || first_step(&scene, 0.45e-9));
        let (_, t_factor) = best_of(5, || IncompleteCholesky::<f32>::new(&eq.matrix, 0.97));
        let x0: Vec<f64> = (0..eq.rhs.len()).map(|i| (i as f64).sin()).collect();
        let mut y = vec![0.0; eq.rhs.len()];
        let (_, t_product) = best_of(20, || eq.matrix.multiply(&x0, &mut y, false));
        println!(
            "l0 {l0}: {} unknowns, {} nonzeros; assembly {t_assembly:.2?}, product {t_product:.2?}, MIC(0) factor {t_factor:.2?}",
            eq.rhs.len(),
            eq.matrix.nnz()
        );
        for pc in [
            Preconditioner::Jacobi,
            Preconditioner::IncompleteCholesky,
            Preconditioner::ModifiedIncompleteCholesky { omega: 0.9 },
            Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 },
            Preconditioner::ModifiedIncompleteCholesky { omega: 0.99 },
            Preconditioner::ModifiedIncompleteCholesky { omega: 1.0 },
            Preconditioner::TwoLevel,
        ] {
            let options = SolverOptions {
                preconditioner: pc,
                rel_tolerance: 1e-8,
                max_iterations: 5000,
                two_level_above: None,
                ..Default::default()
            };
            let (r, t) = best_of(5, || {
                let mut x = vec![0.0; eq.rhs.len()];
                solve(&eq.matrix, &eq.rhs, &mut x, &options, false)
            });
            match r {
                Ok(s) => println!(
                    "l0 {l0}: {} unknowns {pc:?}: Ok({}) iterations in {t:.2?} ({:.1} µs/iteration)",
                    eq.rhs.len(),
                    s.iterations,
                    t.as_secs_f64() * 1e6 / s.iterations.max(1) as f64
                ),
                Err(e) => println!("l0 {l0}: {pc:?}: {e}"),
            }
        }
    }
}
