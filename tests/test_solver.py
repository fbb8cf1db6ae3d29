"""The pressure solver's variants give one flow: the two-level solver (IC(0) deflated by a coarse
space of aggregates) against MIC(0) and the paper's ICCG, on a dam break.

The solver's iteration counts against the size and its agreement with faer's sparse Cholesky are
tested in the Rust crate (`cargo test -p mpsflow-core solver`, `deflation`); its speed is measured
by `python -m mpsflow.bench solver`, not here.
"""

import mpsflow as mf
import numpy as np
import pytest

SPACING = 0.005


@pytest.fixture(scope="module")
def runs():
    """200 steps of the 2-D dam break (1.7k unknowns) with each preconditioner, CG to 1e-10."""
    out = {}
    for preconditioner in ("mic0", "two_level", "ic0"):
        sim = mf.cases.dam_break(spacing=SPACING, cg_tolerance=1e-10, preconditioner=preconditioner)
        sim.step(200)
        out[preconditioner] = sim
    return out


@pytest.mark.parametrize("preconditioner", ["two_level", "ic0"])
def test_the_solvers_give_the_same_flow(runs, preconditioner):
    # Each solve stops at a relative residual of 1e-10, so the pressures of two solvers differ by at
    # most κ·1e-10 relative (κ of the PPE ~1e3 at this size); measured after 200 steps: 1e-9 of the
    # largest pressure and 2e-10 l0 in the positions. The bounds are 1000× that, and far below
    # anything physical; a wrong coarse correction or projection shows at 1e-3 or more.
    ref, other = runs["mic0"], runs[preconditioner]
    dp = np.abs(other.pressure - ref.pressure).max() / np.abs(ref.pressure).max()
    dx = np.abs(other.positions - ref.positions).max() / SPACING
    assert dp < 1e-6, dp
    assert dx < 1e-7, dx


def test_two_level_needs_fewer_iterations_than_mic0(runs):
    # 1.7k unknowns, tolerance 1e-10: MIC(0) ~23.5 iterations per step, the two-level solver ~18.6
    iterations = {k: sim.phase_times["cg_iterations"] for k, sim in runs.items()}
    assert iterations["two_level"] < 0.9 * iterations["mic0"], iterations


def test_the_preconditioner_is_reported():
    assert mf.cases.dam_break(spacing=0.02).parameters["preconditioner"] == "auto"
    for name in ("mic0", "two_level", "ic0", "jacobi"):
        assert mf.cases.dam_break(spacing=0.02, preconditioner=name).parameters["preconditioner"] == name


def test_an_unknown_preconditioner_names_the_choices():
    with pytest.raises(mf.InvalidParameterError, match="two_level") as info:
        mf.cases.dam_break(spacing=0.02, preconditioner="amg")
    assert "preconditioner" in str(info.value) and "amg" in str(info.value)


@pytest.mark.parametrize(
    "make",
    [
        # a porous zone (the divergence-form equation's harmonic-mean coefficients)
        lambda pc: mf.cases.porous_dam_break(spacing=0.01, cg_tolerance=1e-10, preconditioner=pc),
        # the constraint pressure's matrix (J H Jᵀ blended with eq. 12: two-hop couplings)
        lambda pc: mf.cases.dam_break(spacing=0.01, cg_tolerance=1e-10, preconditioner=pc, pressure_model="constraint"),
        # inflow particles of given pressure, an outflow, a porous zone: the paper's seepage box
        lambda pc: mf.cases.paper_seepage(mf.media.GRAVEL_1, spacing=0.02, dt=2e-3, cg_tolerance=1e-10, preconditioner=pc),
    ],
    ids=["porous_dam_break", "constraint_pressure", "paper_seepage"],
)
def test_two_level_gives_the_same_flow_in_other_systems(make):
    # the same bounds as above, for the other pressure matrices the engine assembles
    ref, other = make("ic0"), make("two_level")
    ref.step(100)
    other.step(100)
    dp = np.abs(other.pressure - ref.pressure).max() / np.abs(ref.pressure).max()
    dx = np.abs(other.positions - ref.positions).max() / 0.01
    assert dp < 1e-6, dp
    assert dx < 1e-7, dx


def test_two_threads_run_in_parallel_and_give_the_same_flow():
    # 9k particles, above the default parallel_threshold (4000): with threads=2 every step runs
    # its loops on the pool, and the results are bit for bit those of one thread (the loops are
    # per particle, the dot products summed per chunk in order)
    one = mf.cases.dam_break(spacing=0.0025, threads=1)
    two = mf.cases.dam_break(spacing=0.0025, threads=2)
    small = mf.cases.dam_break(spacing=0.01, threads=2)  # 1k particles: below the threshold
    for sim in (one, two, small):
        sim.step(20)
    assert one.phase_times["parallel_steps"] == 0
    assert two.phase_times["parallel_steps"] == 20
    assert small.phase_times["parallel_steps"] == 0
    assert np.array_equal(one.positions, two.positions)
    assert np.array_equal(one.pressure, two.pressure)


def test_the_two_level_solver_refuses_faers_cg_at_construction():
    with pytest.raises(mf.InvalidParameterError, match="cg_kernel") as info:
        mf.cases.dam_break(spacing=0.02, preconditioner="two_level", cg_kernel="faer")
    assert "faer" in str(info.value) and "fused" in str(info.value)
