"""Water at rest in a tank: pressure against ρ g (H − z); spurious speeds recorded."""

import json

import mpsflow as mf
import numpy as np
import pytest

RHO, G = 1000.0, 9.81


@pytest.fixture(scope="module")
def tank():
    sim = mf.cases.hydrostatic_tank(spacing=0.01, depth=0.2)
    n_fluid = int(sim.fluid.sum())
    l0, H = sim.spacing, sim.info["depth"]
    layers = int(round(H / l0))
    sim.run(until=2.0)
    total, samples = np.zeros(layers), 0
    while sim.time < 3.0 - 1e-9:  # average over the last second, every 5 steps
        sim.step(5)
        fluid = sim.fluid
        z, p = sim.positions[fluid, 1], sim.pressure[fluid]
        layer = np.clip(np.floor(z / l0).astype(int), 0, layers - 1)
        total += np.bincount(layer, weights=p, minlength=layers) / np.maximum(np.bincount(layer, minlength=layers), 1)
        samples += 1
    return sim, n_fluid, total / samples


def test_layer_pressure_within_5_percent_of_hydrostatic(tank):
    sim, _, mean = tank
    l0, H = sim.spacing, sim.info["depth"]
    z = (np.arange(len(mean)) + 0.5) * l0
    exact = RHO * G * (H - z)
    below_top_two = slice(0, len(mean) - 2)
    error = (mean - exact)[below_top_two] / exact[below_top_two]
    print(
        f"hydrostatic layer pressure error: max {np.abs(error).max():.4f}, bulk (lower half) {np.abs(error[: len(error) // 2]).max():.4f}"
    )
    # the bound: 5 % for every layer below the top two
    assert np.abs(error).max() <= 0.05, np.round(error, 3)


def test_no_particle_leaves_and_speeds_are_recorded(tank, tmp_path):
    sim, n_fluid, _ = tank
    fluid = sim.fluid
    assert fluid.sum() == n_fluid
    x = sim.positions[fluid]
    assert (x[:, 0] > 0).all() and (x[:, 0] < 0.4).all() and (x[:, 1] > 0).all()
    speed = np.linalg.norm(sim.velocities[fluid], axis=1)
    rms, vmax = float(np.sqrt((speed**2).mean())), float(speed.max())
    (tmp_path / "hydrostatic_speeds.json").write_text(json.dumps({"rms": rms, "max": vmax, "t": sim.time}))
    print(f"hydrostatic tank at t = {sim.time:.1f} s: RMS speed {rms:.4f} m/s, max {vmax:.4f} m/s")
    # no target yet (a later issue sets one); a tank at rest must not be boiling either: the
    # free-fall speed over the depth is √(2 g H) = 2 m/s
    assert vmax < 0.5 * np.sqrt(2 * G * 0.2)


def rms_speed_at(t_end: float, **options) -> float:
    sim = mf.cases.hydrostatic_tank(spacing=0.01, depth=0.2, **options)
    sim.run(until=t_end)
    speed = np.linalg.norm(sim.velocities[sim.fluid], axis=1)
    return float(np.sqrt((speed**2).mean()))


def test_particle_shifting_quiets_the_tank():
    """The default's one change to MPS-Basic, particle shifting, must earn its place: a clear cut in
    the spurious speeds at 1.5 s (measured 0.068 vs 0.10 m/s RMS; 15 % is well outside run-to-run
    chaos of the churning state)."""
    with_shifting = rms_speed_at(1.5)
    without = rms_speed_at(1.5, formulation="mps_basic")
    assert with_shifting < 0.85 * without, (with_shifting, without)
