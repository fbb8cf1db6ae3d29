"""The paper's seepage box (Izumi & Mizuta 2018): an inflow buffer holds h2 at the right face of a
gravel block, the water leaves through the left face in a free outfall; run to a steady state.

References: 1-D Forchheimer velocity at the run's own gradient (the issue's check), the
Dupuit–Forchheimer theory of unconfined seepage (free-surface slope as the local gradient), and
mass conservation."""

import mpsflow as mf
import numpy as np
import pytest
from mpsflow.probes import Depth, Discharge, seepage_probes, steady
from mpsflow.studies.paper import fit_forchheimer, fit_forchheimer_a, run_seepage

H2 = 0.20  # the middle of the paper's range of depths (0.04–0.30 m in `mpsflow paper`)


@pytest.fixture(scope="module")
def seepage():
    """Gravel 1, h2 = 0.20 m, l0 = 0.01 m (the paper's medium and resolution), run to a steady
    state and then 8 s more to average over."""
    sim = mf.cases.paper_seepage(mf.media.GRAVEL_1, h2=H2)
    n_start = int(sim.fluid.sum())
    probes = seepage_probes(sim)
    face = Depth(sim.info["L"] - sim.spacing, band=2 * sim.spacing, name="depth_at_inflow")
    rule = steady(probes["discharge_middle"], probes["u_middle"], probes["u_outflow"], rtol=0.03, window=4.0, max_time=30.0, min_time=6.0)
    counts = []

    def count(s):
        counts.append((s.time, s.open_boundary_counts[0] - s.absorbed_at_inflow, s.open_boundary_counts[1]))

    watched = list(probes.values()) + [face]
    sim.run(until=rule, probes=watched, callback=count)
    steady_at = sim.time
    sim.run(until=steady_at + 8.0, every=0.1, probes=watched, callback=count)
    return sim, n_start, probes, face, rule, steady_at, counts


def test_particles_are_accounted_for(seepage):
    sim, n_start, *_ = seepage
    entered, removed = sim.open_boundary_counts
    assert entered > 100 and removed > 100
    # every fluid particle is one that was there, came from the buffer, or left
    assert sim.fluid.sum() == n_start + entered - sim.absorbed_at_inflow - removed
    assert "inflow" in sim.effects and "outflow" in sim.effects and "porous_resistance" in sim.effects


def test_inflow_holds_h2_within_one_spacing(seepage):
    sim, _, _, face, *_ = seepage
    depth = face.values
    print(f"depth at the inflow face: {depth.min():.4f} … {depth.max():.4f} m (h2 = {H2})")
    # the buffer's rows reach h2 and the water in front continues them, so the depth at the face
    # (top of the highest particle's cell within 2 l0 in front) stays on the held level to one
    # lattice spacing — the bound
    assert np.all(np.abs(depth - H2) <= sim.spacing)


def test_steady_state_is_reached_and_reported(seepage):
    sim, _, _, _, rule, steady_at, _ = seepage
    assert rule.converged and rule.time == pytest.approx(steady_at)
    # the water starts below the Dupuit parabola, near the steady state: steady within 30 s
    assert 6.0 <= rule.time < 30.0
    assert all(c <= 0.03 for c in rule.changes.values())


def _window(probe, since):
    return probe.mean(since)


def test_discharge_is_conserved_through_the_block(seepage):
    sim, _, probes, _, _, steady_at, counts = seepage
    since = steady_at
    q = {k: probes[k].mean(since) for k in ("discharge_inflow", "discharge_middle", "discharge_outflow")}
    mean = np.mean(list(q.values()))
    t0, in0, out0 = min(counts, key=lambda c: abs(c[0] - since))
    t1, in1, out1 = counts[-1]
    volume = sim.spacing**2  # a particle stands for l0² per unit width (filtration velocities)
    inflow = (in1 - in0) * volume / (t1 - t0)
    outflow = (out1 - out0) * volume / (t1 - t0)
    print(f"discharge [m²/s]: sections {q}, inflow {inflow:.3e}, outflow {outflow:.3e}")
    # mass conservation at steady state: the same discharge through the inflow end, the middle
    # and the outflow end of the block, within the 3 % (the sections are 2 l0 thick and
    # averaged over 8 s: the particle noise in the means is below 1 %)
    for name, value in q.items():
        assert abs(value - mean) <= 0.03 * mean, (name, q)
    # ... and it equals what the inflow adds and the outflow removes (net of what it holds,
    # which is steady): counted particles over the same 8 s, ~150 of them (quantisation < 1 %),
    # against the three sections' mean. The middle section alone reads ~1 % above that mean, and
    # the outflow, which drips off the seepage face in bursts, scatters by ~0.8 % from run to run
    # (2026-12-24, Δt perturbed by k·1e-6: outflow count / middle section −1.0 … −3.9 %, mean
    # −2.3 %, over 14 runs with the neighbour list kept across steps, 4 of them beyond 3 %; −1.3 …
    # −3.4 %, mean −2.1 %, over 13 with a search every step, 1 beyond 3 %)
    assert abs(inflow - mean) <= 0.03 * mean, (inflow, q)
    assert abs(outflow - mean) <= 0.03 * mean, (outflow, q)


def test_middle_velocity_against_the_1d_forchheimer_velocity(seepage):
    sim, _, probes, _, _, steady_at, _ = seepage
    medium = sim.info["medium"]
    i = probes["hydraulic_gradient"].mean(steady_at)
    u = probes["u_middle"].mean(steady_at)
    u_1d = medium.filtration_velocity(i)
    print(f"i = {i:.3f}: u_middle {u:.4f} m/s, 1-D Forchheimer {u_1d:.4f} m/s ({u / u_1d - 1:+.1%})")
    # The 1-D law at the mean gradient i = (h2 − h1)/L is an estimate, not the exact middle
    # velocity of this 2-D flow: by Dupuit–Forchheimer the local gradient at the middle is
    # i (h2 + h1)/(2 h_mid), 5–12 % below i (h1/h2 = 0.3–0.45), while the seepage face lifts the
    # surface above the Dupuit parabola towards the outflow end and steepens it there. At this
    # depth the two nearly cancel (measured +1 %), so the 10 % holds with room; over the
    # paper's range the ratio runs from 0.85 (h2 = 0.04 m) to 1.11 (0.30 m), docs/validation.md.
    assert abs(u / u_1d - 1) <= 0.10


def test_discharge_against_dupuit_forchheimer(seepage):
    sim, _, probes, _, _, steady_at, _ = seepage
    medium, L = sim.info["medium"], sim.info["L"]
    q = probes["discharge_middle"].mean(steady_at)
    # Dupuit–Forchheimer with a free outfall (tailwater depth 0): L = ∫_0^h2 h² dh / (a q h + b q²);
    # for Darcy flow (b = 0) this is Charnyi's exact q = k h2²/(2L) despite the seepage face
    a, b = medium.a, medium.b
    from scipy.integrate import quad
    from scipy.optimize import brentq

    q_df = brentq(lambda qq: quad(lambda h: h * h / (a * qq * h + b * qq * qq), 0, H2)[0] - L, 1e-7, 1.0)
    print(f"discharge {q:.3e} m²/s, Dupuit–Forchheimer {q_df:.3e} ({q / q_df - 1:+.1%}), Charnyi (Darcy) {H2**2 / (2 * L * a):.3e}")
    # Charnyi's formula is exact for Darcy flow; the Forchheimer term (b u / a ≈ 2 % here) makes
    # the Dupuit–Forchheimer value an approximation within a few per cent (measured −0.4 %; −3.4 %
    # with the inflow buffer's earlier 20-step follower, whose lag cost head at the face): 10 %
    assert abs(q / q_df - 1) <= 0.10


DARCY = mf.Medium(porosity=0.46, a=1 / 0.027, b=0.0, name="Darcy gravel")


def _darcy_discharge_error(spacing: float) -> float:
    """The Darcy box (h2 = 0.25 m) at ``spacing``: the middle section's discharge (hat window)
    over 12–20 s against Charnyi's exact q = k h2²/(2L), L as the box rounds it."""
    from mpsflow.probes import Discharge

    sim = mf.cases.paper_seepage(DARCY, h2=0.25, spacing=spacing, dt=1e-3 * spacing / 0.01)
    q = Discharge(sim.info["L"] / 2, band=2 * spacing, direction=-1, window="hat")
    sim.run(until=20.0, every=0.1, probes=[q])
    exact = DARCY.hydraulic_conductivity * sim.info["h2"] ** 2 / (2 * sim.info["L"])
    return float(q.values[q.times >= 12.0].mean() / exact - 1)


@pytest.mark.slow
def test_darcy_discharge_converges_to_charnyi_with_spacing():
    # issue 15: within 3 % at l0 = 0.01 m and converging with l0. Measured −3.7 % (0.02 m),
    # −1.5 % (0.01 m), −0.8 % (0.005 m): the buffer's lag and the surface's half spacing of head
    # both shrink with l0 (Δt ∝ l0 here)
    errors = [_darcy_discharge_error(spacing) for spacing in (0.02, 0.01, 0.005)]
    print("discharge against Charnyi at l0 = 0.02, 0.01, 0.005 m:", ", ".join(f"{e:+.1%}" for e in errors))
    assert abs(errors[0]) > abs(errors[1]) > abs(errors[2])
    assert abs(errors[1]) <= 0.03


def test_darcy_discharge_matches_charnyi_exactly_to_resolution():
    # Darcy flow (b = 0) through the box with a free outfall: Charnyi's q = k h2²/(2L) is exact
    # for this geometry, seepage face included — an exact 2-D free-surface reference
    medium = DARCY
    h2 = 0.25
    sim = mf.cases.paper_seepage(medium, h2=h2)
    probes = seepage_probes(sim)
    rule = steady(probes["discharge_middle"], probes["u_middle"], probes["u_outflow"], rtol=0.03, window=4.0, max_time=30.0, min_time=6.0)
    sim.run(until=rule, probes=list(probes.values()))
    t = sim.time
    sim.run(until=t + 4.0, probes=list(probes.values()), every=0.1)
    q = probes["discharge_middle"].mean(t)
    q_exact = medium.hydraulic_conductivity * h2**2 / (2 * sim.info["L"])
    print(f"Darcy discharge {q:.4e} m²/s, Charnyi {q_exact:.4e} ({q / q_exact - 1:+.1%})")
    assert rule.converged
    # Measured −2.2 % at h2 = 25 l0. The inflow buffer's rows trail the water by U Δt / FOLLOW_GAIN
    # beyond a spacing, and that gap costs head at the face: −4.8 % with the earlier 20-step
    # follower, −2.2 % with the 10-step one (rust/core/src/boundaries/open.rs); the rest is of the
    # order of the head MPS loses at the free surface (surface particles carry p = 0 half a
    # spacing below it). Bound: issue 15's 3 %
    assert abs(q / q_exact - 1) <= 0.03


def test_steady_rule_stops_on_a_plateau_not_on_a_ramp():
    class Fake(mf.probes.Probe):
        name = "fake"

    t = np.arange(0, 10, 0.1)
    rng = np.random.default_rng(1)
    plateau, ramp = Fake(), Fake()
    plateau._times, plateau._values = list(t), list(1.0 + 0.05 * rng.standard_normal(len(t)))  # 5 % noise, no drift
    ramp._times, ramp._values = list(t), list(1.0 + 0.02 * t)  # 8 % drift over a 4-s window
    assert steady(plateau, rtol=0.03, window=4.0).check(10.0)
    assert not steady(ramp, rtol=0.03, window=4.0).check(10.0)
    rule = steady(ramp, rtol=0.03, window=4.0)
    assert not rule.check(10.0) and not rule.converged
    assert rule.changes["fake"] == pytest.approx(0.02 * 4.0 / np.mean(1.0 + 0.02 * t[t >= 6.0 - 1e-9]), rel=1e-6)
    with pytest.raises(mf.InvalidParameterError, match="window"):
        steady(plateau, window=0.2, every=0.1)
    with pytest.raises(mf.InvalidParameterError, match="quantities"):
        steady()


def test_discharge_probe_is_exact_in_uniform_flow():
    medium = mf.media.GRAVEL_1
    sim = mf.cases.porous_channel(medium, hydraulic_gradient=0.3)
    sim.run(until=0.5)
    u = sim.velocities[sim.fluid, 0]
    height = np.ptp(sim.positions[sim.fluid, 1]) + sim.spacing
    q = Discharge(x=float(np.mean(sim.positions[sim.fluid, 0])), band=4 * sim.spacing)(sim)
    # uniform flow on the lattice: Σ u l0² / band = u × the channel height, to rounding
    assert q == pytest.approx(u.mean() * height, rel=1e-9)
    assert np.ptp(u) < 1e-9 * abs(u.mean())


def test_forchheimer_fit_recovers_exact_coefficients():
    u = np.array([0.004, 0.007, 0.01, 0.013, 0.016])
    i = 37.0 * u + 60.0 * u**2
    a, b = fit_forchheimer(i, u)
    assert a == pytest.approx(37.0, rel=1e-9) and b == pytest.approx(60.0, rel=1e-6)
    assert fit_forchheimer_a(i, u, b=60.0) == pytest.approx(37.0, rel=1e-12)
    with pytest.raises(mf.InvalidParameterError):
        fit_forchheimer([0.1], [0.01])


def test_paper_command_writes_its_table_figure_and_csv(tmp_path):
    from mpsflow.cli import main
    from mpsflow.studies.paper import read_csv

    out = tmp_path / "paper"
    main(
        [
            "paper",
            "--medium",
            "gravel1",
            "--h2",
            "0.12",
            "0.2",
            "--spacing",
            "0.02",
            "--max-time",
            "6",
            "--window",
            "2",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    runs = read_csv(out / "runs.csv")
    assert [r.h2 for r in runs] == [0.12, 0.2] and all(r.medium == "gravel1" for r in runs)
    assert all(r.hydraulic_gradient > 0 and r.u_outflow > r.u_middle > 0 for r in runs)
    assert (out / "velocity_gradient.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (out / "table4.md").read_text()
    assert "gravel1" in table and "4.86" in table  # the paper's experimental a beside ours
    # a second call resumes: nothing left to run, the CSV is kept
    main(["paper", "--medium", "gravel1", "--h2", "0.12", "0.2", "--spacing", "0.02", "--out", str(out), "--quiet"])
    assert len(read_csv(out / "runs.csv")) == 2


def test_a_seepage_run_reports_its_steps_and_solver_work():
    # the accuracy study's seepage rows take steps and CG iterations per step from the run
    run = run_seepage("gravel1", 0.12, spacing=0.02, window=0.5, max_time=1.0)
    assert run.steps == round(run.simulated_time / 2e-3)  # default Δt = 1e-3 s × l0/0.01 m
    assert 1.0 <= run.cg_per_step < 200.0  # MIC(0)-CG to 1e-8 takes 10-40 here; 0 would mean no solve


def test_seepage_inputs_are_checked():
    with pytest.raises(mf.InvalidParameterError, match="h2"):
        mf.cases.paper_seepage(h2=0.5)
    with pytest.raises(mf.InvalidParameterError, match="inflow"):
        mf.cases.paper_seepage(inflow="pump")
    with pytest.raises(mf.InvalidParameterError, match="initial"):
        mf.cases.paper_seepage(initial="empty")
    scene = mf.Scene(spacing=0.01)
    with pytest.raises(mf.InvalidParameterError, match="level"):
        scene.add_inflow(x=0.2, level=0.01)
    with pytest.raises(mf.InvalidParameterError, match="side"):
        scene.add_inflow(x=0.2, level=0.1, side="up")
    with pytest.raises(mf.InvalidParameterError, match="length"):
        scene.add_inflow(x=0.2, level=0.1, length=0.005)
    with pytest.raises(mf.InvalidParameterError, match="across"):
        mf.Scene(spacing=0.01, dim=3).add_inflow(x=0.2, level=0.1)


# --- long runs (python -m pytest -m slow; results in docs/validation.md) ------------------


@pytest.mark.slow
def test_fitted_a_recovers_the_input_a():
    runs = [run_seepage("gravel1", h2) for h2 in (0.10, 0.15, 0.20, 0.25, 0.30)]
    medium = mf.media.GRAVEL_1
    i, u = [r.hydraulic_gradient for r in runs], [r.u_middle for r in runs]
    a = fit_forchheimer_a(i, u, b=medium.b)
    a_free, b_free = fit_forchheimer(i, u)
    print(
        f"fitted a = {a:.1f} s/m with b = {medium.b:.0f} (input a {medium.a:.1f}, {a / medium.a - 1:+.1%}); free fit a = {a_free:.1f}, "
        f"b = {b_free:.0f}; " + ", ".join(f"i {r.hydraulic_gradient:.3f} u {r.u_middle:.4f}" for r in runs)
    )
    assert all(r.converged for r in runs)
    # the 15 %: a fitted with b held at its input (the paper's Table 4 compares a, b being
    # its per-medium fitting parameter). The middle velocity runs 11 % below to 11 % above the
    # 1-D law over these depths (2-D flow towards a seepage face; see docs/validation.md), so a
    # single a through them lies within that spread of the input.
    assert abs(a / medium.a - 1) <= 0.15


@pytest.mark.slow
def test_buffer_and_reservoir_inflows_give_the_same_steady_flow():
    buffer = run_seepage("gravel1", 0.25)
    reservoir = run_seepage("gravel1", 0.25, inflow="reservoir")
    print(f"u_middle buffer {buffer.u_middle:.5f}, reservoir {reservoir.u_middle:.5f}; q {buffer.discharge:.3e}, {reservoir.discharge:.3e}")
    # both hold h2 at the face: the flow in the block is the same, to the steady-state noise of
    # the section means (~1 %) and the reservoir's ±0.5 l0 level (±4 % of q ∝ h²): 5 %
    assert abs(buffer.u_middle / reservoir.u_middle - 1) <= 0.05
    assert abs(buffer.discharge / reservoir.discharge - 1) <= 0.05


@pytest.mark.slow
def test_3d_slab_matches_2d():
    # l0 = 0.02 m (3-D at 0.01 m is ~60k particles); both dimensions remove the water just past
    # the block face (outflow at −l0, apron 4 l0 under it for the wall's support): in 3-D at this
    # resolution the thin falling sheet of a free outfall went through the apron's floor (health
    # error at t = 0.7–0.9 s), and the block's flow does not depend on where the outfall ends
    runs = {dim: run_seepage("gravel1", 0.24, spacing=0.02, dim=dim, max_time=40.0, apron=0.08, outflow=-0.02) for dim in (2, 3)}
    u2, u3 = runs[2].u_middle, runs[3].u_middle
    print(
        f"l0 0.02: u_middle 2-D {u2:.4f}, 3-D slab {u3:.4f} ({u3 / u2 - 1:+.1%}); q {runs[2].discharge:.3e}, {runs[3].discharge:.3e}; "
        f"steady {runs[2].steady_time}, {runs[3].steady_time} s; 3-D wall {runs[3].wall_time:.0f} s, {runs[3].particles} particles"
    )
    assert runs[3].converged
    # the slab's side walls carry no friction for filtration flow at ν/n, so the flow is 2-D;
    # the 10 % is what the coarse 3-D lattice (8 particles across) is held to
    assert abs(u3 / u2 - 1) <= 0.10
