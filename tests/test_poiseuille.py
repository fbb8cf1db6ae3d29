"""Start-up plane Poiseuille flow against the series solution (Morris et al. 1997)."""

import mpsflow as mf
import numpy as np
import pytest
from conftest import read_csv


@pytest.fixture(scope="module")
def profiles():
    """Velocity profiles at the times tabulated in the reference file, and at t = 1 s (steady:
    the slowest mode has decayed to e^(-π² ν t / L²) = 5e-5 of its start)."""
    data = read_csv("morris1997_poiseuille_startup_analytic.csv")
    # the viscous term at r_e = 2.1 l0 (the paper's radius; the pressure equation's at the default
    # 3.1 l0): with zero-velocity walls the dummy layers within 3.1 l0 drag the flow (4.2 % error
    # at steady state, docs/validation.md)
    sim = mf.cases.poiseuille(viscosity_radius=2.1)
    out = {}
    for t in (0.0225, 0.045, 0.1125, 0.225, 1.0):
        sim.run(until=t)
        z, u = sim.velocity_profile(x=8 * sim.spacing, width=16.5 * sim.spacing)
        out[t] = (z, u)
    return sim, data, out


def test_steady_profile_within_3_percent_of_peak(profiles):
    sim, data, out = profiles
    z, u = out[1.0]
    u_max = sim.info["u_max"]
    assert len(z) == 19  # every fluid row of the channel is in the profile
    exact = np.interp(z, data["y_m"], data["u_tinf"])
    # the bound: 3 % of the peak velocity at the steady state
    assert np.abs(u - exact).max() <= 0.03 * u_max


@pytest.mark.parametrize("t, column", [(0.0225, "u_t0.0225"), (0.045, "u_t0.045"), (0.1125, "u_t0.1125"), (0.225, "u_t0.225")])
def test_start_up_follows_the_series_solution(profiles, t, column):
    sim, data, out = profiles
    z, u = out[t]
    # the CSV is tabulated on the same 5e-5 m grid as the particle rows: compare at the rows
    exact = mf.cases.poiseuille_velocity(z, t)
    assert np.allclose(np.interp(z, data["y_m"], data[column]), exact, atol=1e-3 * sim.info["u_max"])
    # transient: same 3 % of the peak velocity as at steady state
    assert np.abs(u - exact).max() <= 0.03 * sim.info["u_max"]


def test_closed_duct_runs_no_free_surface_detection(profiles):
    sim, _, _ = profiles
    assert "free_surface" not in sim.effects and "gravity" not in sim.effects
    assert {"viscosity", "body_force", "periodic"} <= set(sim.effects)
    assert not sim.on_surface.any()
