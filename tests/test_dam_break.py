"""Dam break in the Koshizuka & Oka (1996) geometry: surge front against experiments, no time shift."""

import mpsflow as mf
import numpy as np
import pytest
from conftest import read_csv

G = 9.81
REFERENCES = {
    "koshizuka_oka": "koshizuka_oka_1996_front_pysph.csv",
    "martin_moyce": "martin_moyce_1952_front_n2_a1.125in_pysph.csv",
    "martin_moyce_lethe": "martin_moyce_1952_front_n2_lethe.csv",
}


def front_history(spacing: float, t_end: float = 3.2, **options):
    """Z = x_front/L against T = t √(2g/L), sampled every 5 steps."""
    sim = mf.cases.dam_break(spacing=spacing, **options)
    L = sim.info["L"]
    scale = np.sqrt(2 * G / L)
    T, Z = [0.0], [sim.surge_front() / L]
    while sim.time * scale < t_end:
        sim.step(5)
        T.append(sim.time * scale)
        Z.append(sim.surge_front() / L)
    return sim, np.array(T), np.array(Z)


def compare(T, Z, name, t_max=2.3):
    """RMS difference and mean lead (simulation − experiment) in Z at the data's T ≤ t_max."""
    data = read_csv(REFERENCES[name])
    keep = data["T"] <= t_max
    diff = np.interp(data["T"][keep], T, Z) - data["Z"][keep]
    return float(np.sqrt(np.mean(diff**2))), float(np.mean(diff))


@pytest.fixture(scope="module")
def run_001():
    return front_history(0.01)


@pytest.mark.parametrize("name", list(REFERENCES))
def test_front_within_0_35_of_experiment(run_001, name):
    sim, T, Z = run_001
    rms, lead = compare(T, Z, name)
    print(f"l0 = 0.01 m vs {name}: RMS {rms:.3f}, mean lead {lead:+.3f}")
    # the bound: RMS ≤ 0.35 in Z for T ≤ 2.3; MPS leads the experiment (gate, floor friction)
    assert rms <= 0.35


def test_front_reaches_the_far_wall_and_mass_is_kept(run_001):
    sim, T, Z = run_001
    # by T = 3.2 the front has crossed most of the 4L tank, and it never runs backwards by more
    # than a spacing (the probe is the largest fluid x)
    assert Z[-1] > 3.0
    assert np.all(np.diff(Z) > -sim.spacing / sim.info["L"])
    assert sim.fluid.sum() == round(0.146 / 0.01) * 2 * round(0.146 / 0.01)


@pytest.mark.slow
def test_the_quiet_scheme_keeps_the_front_as_close_to_koshizuka_and_oka(run_001):
    # issue 16 item 3: the scheme that holds water at rest (constraint pressure, smooth weight,
    # hexagonal packing) must not lose the dam break. Measured at l0 = 0.01 m: RMS 0.106 against
    # Koshizuka & Oka (the default: 0.136) and 0.188 against Martin & Moyce (0.222)
    _, T, Z = front_history(0.01, pressure_model="constraint", constraint_weight="smooth", packing="hexagonal")
    quiet = compare(T, Z, "koshizuka_oka")[0]
    default = compare(run_001[1], run_001[2], "koshizuka_oka")[0]
    print(f"front RMS against Koshizuka & Oka: quiet scheme {quiet:.3f}, default {default:.3f}")
    assert quiet <= default


@pytest.mark.slow
@pytest.mark.parametrize("spacing", [0.005, 0.0025])
def test_front_converges_with_spacing(spacing):
    sim, T, Z = front_history(spacing)
    for name in REFERENCES:
        rms, lead = compare(T, Z, name)
        print(f"l0 = {spacing} m vs {name}: RMS {rms:.3f}, mean lead {lead:+.3f}")
        assert rms <= 0.35


def test_three_dimensional_dam_break_is_healthy():
    """A small 3-D dam break runs 0.3 s with no health error and keeps its particles."""
    sim = mf.cases.dam_break(spacing=0.02, dim=3, depth=0.1)
    n = int(sim.fluid.sum())
    sim.run(until=0.3)
    assert sim.time == pytest.approx(0.3, abs=sim.dt)
    assert sim.fluid.sum() == n
    x = sim.positions[sim.fluid]
    L = sim.info["L"]
    # inside the tank: the innermost wall layer is half a spacing outside the tank's box
    inner = 0.5 * sim.spacing
    assert np.isfinite(x).all()
    assert (x[:, 0] > -inner).all() and (x[:, 0] < 4 * L + inner).all()
    assert (x[:, 1] > -inner).all() and (x[:, 1] < 0.1 + inner).all() and (x[:, 2] > -inner).all()
    # and it did flow: the front has moved by more than a column width
    assert sim.surge_front() > 2 * L
