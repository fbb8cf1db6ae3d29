//! A failing pressure solve stops the step as an instability at the particle of the unknown that the
//! solver names, with the solver's typed failure as its cause.

use mpsflow_core::error::{Cause, SolverError};
use mpsflow_core::scene::examples::dam_break_2d;
use mpsflow_core::{Kind, MpsError, Parameters, Simulation};

#[test]
fn a_solver_failure_is_an_instability_at_the_particle_of_its_row() {
    let mut params = Parameters::<2>::standard(1e-3);
    params.solver.max_iterations = 1;
    params.solver.rel_tolerance = 1e-14;
    let mut sim = Simulation::new(dam_break_2d(0.01, 4), params).unwrap();
    let before = sim.particles.position.clone();
    let err = sim.step().unwrap_err();
    let MpsError::Unstable { step, particle, cause, .. } = &err else { panic!("{err}") };
    let Cause::Solver(SolverError::NotConverged { iterations, row, unknowns, .. }) = cause else { panic!("{cause}") };
    assert_eq!((*step, *iterations), (1, 1));
    assert!(row < unknowns && *unknowns < sim.particles.len(), "{cause:?}");
    // the unknowns are fluid and wall particles
    assert!(matches!(sim.particles.kind[*particle], Kind::Fluid | Kind::Wall), "{:?}", sim.particles.kind[*particle]);
    assert_eq!(cause.kind(), "solver");
    assert!(err.to_string().contains("pressure solver failed: CG did not reach the relative tolerance 1.0e-14 in 1 iterations"), "{err}");
    assert_eq!(sim.particles.position, before, "the state before the step is kept");
}
