//! Benchmarks of the engine's pieces: `cargo bench -p mpsflow-core` (or `-- neighbors`, `-- assembly`,
//! `-- cg`, `-- step` for one group).
//!
//! * `neighbors`: one neighbour search of the 2-D dam break (l0 = 2.5 mm, 8.6k particles) and of the
//!   3-D one (l0 = 1 cm, 5 cm deep, 23k particles), at the radius the step uses, (3.1 + 0.2) l0;
//! * `assembly`: the pressure equation of the 2-D dam break (6.7k unknowns);
//! * `cg`: its solution to a relative residual of 1e-8 from zero, per preconditioner (and MIC(0)
//!   with faer's CG iteration instead of the fused one; and with the workspace kept), and the
//!   pieces of an iteration: the product with the matrix, the MIC(0) factorisation and one
//!   application of it;
//! * `short_radius`: the operators of the number-density radius (2.1 l0) on the 2-D dam break, reading
//!   the full list of (3.1 + 0.2) l0 or its inner list of (2.1 + 0.2) l0 (the step's): the search
//!   without and with the inner list, the number density (eq. 9) and the gradient (eq. 5, with the
//!   neighbour minimum) from each list;
//! * `step`: ten steps of the 2-D dam break, from rest.

use criterion::{Criterion, criterion_group, criterion_main};
use mpsflow_core::domain::Domain;
use mpsflow_core::kernel::KernelConstants;
use mpsflow_core::neighbors::NeighborList;
use mpsflow_core::operators::{GradientReference, Stencil};
use mpsflow_core::parameters::Parallel;
use mpsflow_core::pressure::ic0::IncompleteCholesky;
use mpsflow_core::pressure::solver::{CgKernel, Preconditioner, SolverOptions, Workspace, solve, solve_with};
use mpsflow_core::pressure::{PressureEquation, assemble};
use mpsflow_core::scene::Scene;
use mpsflow_core::scene::examples::{dam_break_2d, dam_break_3d};
use mpsflow_core::{Parameters, Particles, Simulation};
use std::hint::black_box;
use std::time::Duration;

const L0_2D: f64 = 0.0025;
const L0_3D: f64 = 0.01;
/// Radius of the step's neighbour list, in spacings: the Laplacian radius plus the skin.
const LIST_RADIUS: f64 = 3.3;

/// Everything the assembly needs, at the first step of a 2-D dam break.
struct Fixture {
    particles: Particles<2>,
    domain: Domain<2>,
    list: NeighborList,
    kernel: KernelConstants,
    surface: Vec<bool>,
    source: Vec<f64>,
}

impl Fixture {
    fn new() -> Self {
        let scene = dam_break_2d(L0_2D, 4);
        let l0 = L0_2D;
        let mut list = NeighborList::default();
        list.build(&scene.particles.position, &scene.domain, LIST_RADIUS * l0, false);
        let density = KernelConstants::from_lattice(2, l0, 2.1 * l0);
        let kernel = KernelConstants::from_lattice(2, l0, 3.1 * l0);
        let p = &scene.particles;
        let stencil = Stencil { positions: &p.position, kinds: &p.kind, domain: &scene.domain, neighbors: &list, parallel: false };
        let mut n = vec![0.0; p.len()];
        stencil.number_density(&density, &mut n);
        let surface = n.iter().zip(&p.kind).map(|(&ni, k)| k.has_pressure() && ni < 0.97 * density.n0).collect();
        // the source of a compressed column: it grows with depth
        let dt = 1e-3;
        let source = p.position.iter().map(|x| 1000.0 / (dt * dt) * 1e-3 * (0.3 - x[1])).collect();
        Fixture { particles: scene.particles, domain: scene.domain, list, kernel, surface, source }
    }

    fn equation(&self) -> PressureEquation {
        let p = &self.particles;
        let stencil = Stencil { positions: &p.position, kinds: &p.kind, domain: &self.domain, neighbors: &self.list, parallel: false };
        assemble(&stencil, &self.kernel, &self.surface, None, &self.source, 1000.0 * 0.45e-9 / 1e-6)
    }
}

fn search<const D: usize>(c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>, name: &str, scene: &Scene<D>, l0: f64) {
    let mut list = NeighborList::default();
    c.bench_function(name, |b| {
        b.iter(|| {
            list.build(&scene.particles.position, &scene.domain, LIST_RADIUS * l0, false);
            black_box(list.indices.len())
        })
    });
}

fn neighbors(c: &mut Criterion) {
    let mut group = c.benchmark_group("neighbors");
    group.sample_size(20).measurement_time(Duration::from_secs(3));
    search(&mut group, "dam_break_2d", &dam_break_2d(L0_2D, 4), L0_2D);
    search(&mut group, "dam_break_3d", &dam_break_3d(L0_3D, 4, 0.05), L0_3D);
    group.finish();
}

fn assembly(c: &mut Criterion) {
    let fixture = Fixture::new();
    let mut group = c.benchmark_group("assembly");
    group.sample_size(30).measurement_time(Duration::from_secs(3));
    group.bench_function("dam_break_2d", |b| b.iter(|| black_box(fixture.equation().unknowns())));
    group.finish();
}

fn cg(c: &mut Criterion) {
    let eq = Fixture::new().equation();
    let (a, rhs) = (&eq.matrix, &eq.rhs);
    let n = rhs.len();
    let mut group = c.benchmark_group("cg");
    group.sample_size(20).measurement_time(Duration::from_secs(3));
    let mic0 = Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 };
    for (name, preconditioner, kernel) in [
        ("solve_jacobi", Preconditioner::Jacobi, CgKernel::Fused),
        ("solve_ic0", Preconditioner::IncompleteCholesky, CgKernel::Fused),
        ("solve_mic0", mic0, CgKernel::Fused),
        ("solve_mic0_faer_cg", mic0, CgKernel::Faer),
    ] {
        let options = SolverOptions { preconditioner, kernel, rel_tolerance: 1e-8, max_iterations: 5000, ..Default::default() };
        let mut x = vec![0.0; n];
        group.bench_function(name, |b| {
            b.iter(|| {
                x.fill(0.0);
                black_box(solve(a, rhs, &mut x, &options, false).expect("converges").iterations)
            })
        });
    }
    // the same solve with the workspace kept from the last (as the simulation does)
    let options = SolverOptions { rel_tolerance: 1e-8, max_iterations: 5000, ..Default::default() };
    let (mut x, mut workspace) = (vec![0.0; n], Workspace::default());
    group.bench_function("solve_mic0_workspace", |b| {
        b.iter(|| {
            x.fill(0.0);
            black_box(solve_with(&mut workspace, a, rhs, &mut x, &options, false).expect("converges").iterations)
        })
    });
    let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
    let mut y = vec![0.0; n];
    group.bench_function("matrix_product", |b| b.iter(|| a.multiply(black_box(&x), &mut y, false)));
    group.bench_function("mic0_factor", |b| b.iter(|| black_box(IncompleteCholesky::<f32>::new(a, 0.97).nnz())));
    let factor = IncompleteCholesky::<f32>::new(a, 0.97);
    group.bench_function("mic0_apply", |b| {
        b.iter(|| {
            y.copy_from_slice(&x);
            factor.solve_in_place(black_box(&mut y))
        })
    });
    let mut z = vec![0.0; n];
    group.bench_function("mic0_solve_dot", |b| b.iter(|| black_box(factor.solve_dot(black_box(&x), &mut z))));
    group.finish();
}

/// Radius of the step's inner list, in spacings: the number-density radius plus the skin.
const INNER_RADIUS: f64 = 2.3;

fn short_radius(c: &mut Criterion) {
    let scene = dam_break_2d(L0_2D, 4);
    let (p, l0) = (&scene.particles, L0_2D);
    let mut group = c.benchmark_group("short_radius");
    group.sample_size(30).measurement_time(Duration::from_secs(3));
    let mut list = NeighborList::default();
    group.bench_function("search_full_list_only", |b| {
        b.iter(|| {
            list.build(&p.position, &scene.domain, LIST_RADIUS * l0, false);
            black_box(list.indices.len())
        })
    });
    group.bench_function("search_with_inner_list", |b| {
        b.iter(|| {
            list.build_with_inner(&p.position, &scene.domain, LIST_RADIUS * l0, Some(INNER_RADIUS * l0), &|_| true, false);
            black_box(list.indices.len())
        })
    });
    // as the step searches: no rows for the dummies
    group.bench_function("search_with_inner_list_without_dummy_rows", |b| {
        b.iter(|| {
            let listed = |i: usize| p.kind[i].needs_neighbors();
            list.build_with_inner(&p.position, &scene.domain, LIST_RADIUS * l0, Some(INNER_RADIUS * l0), &listed, false);
            black_box(list.indices.len())
        })
    });
    let kernel = KernelConstants::from_lattice(2, l0, 2.1 * l0);
    // a pressure field of the column: hydrostatic, with some noise for the minimum to find
    let pressure: Vec<f64> = p.position.iter().enumerate().map(|(i, x)| 1000.0 * 9.81 * (0.3 - x[1]).max(0.0) + (i % 7) as f64).collect();
    let (mut n, mut gradient) = (vec![0.0; p.len()], vec![nalgebra::Vector2::zeros(); p.len()]);
    let (mut full, mut inner) = (NeighborList::default(), NeighborList::default());
    full.build(&p.position, &scene.domain, LIST_RADIUS * l0, false);
    inner.build_with_inner(&p.position, &scene.domain, LIST_RADIUS * l0, Some(INNER_RADIUS * l0), &|_| true, false);
    for (name, list) in [("full_list", &full), ("inner_list", &inner)] {
        let stencil = Stencil { positions: &p.position, kinds: &p.kind, domain: &scene.domain, neighbors: list, parallel: false };
        group.bench_function(format!("number_density_{name}"), |b| b.iter(|| stencil.number_density(&kernel, black_box(&mut n))));
        group.bench_function(format!("gradient_min_{name}"), |b| {
            b.iter(|| stencil.gradient(&kernel, &pressure, GradientReference::NeighborMinimum, None, black_box(&mut gradient)))
        });
    }
    group.finish();
}

fn step(c: &mut Criterion) {
    let l = (0.146f64 / L0_2D).round() * L0_2D;
    let dt = 0.2 * L0_2D / (2.0 * 9.81 * 2.0 * l).sqrt();
    let mut group = c.benchmark_group("step");
    group.sample_size(10).measurement_time(Duration::from_secs(5));
    group.bench_function("dam_break_2d_10_steps", |b| {
        b.iter_batched(
            || {
                Simulation::new(
                    dam_break_2d(L0_2D, 4),
                    Parameters { parallel: Parallel { threads: 1, ..Parallel::default() }, ..Parameters::standard(dt) },
                )
                .expect("valid")
            },
            |mut sim| {
                sim.advance(10).expect("stable");
                black_box(sim.cg_iterations())
            },
            criterion::BatchSize::LargeInput,
        )
    });
    group.finish();
}

criterion_group!(benches, neighbors, assembly, cg, short_radius, step);
criterion_main!(benches);
