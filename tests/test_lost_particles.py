"""Water that leaves the domain (a splash over the top of an open tank) is removed and counted,
``sim.lost``, with a LostParticleWarning the first time; ``lost_particles="error"`` stops the run
as before; the count is kept in checkpoints."""

import warnings

import mpsflow as mf
import numpy as np
import pytest

L0 = 0.01


def splash(**options):
    """An open tank 0.2 m wide with 5 cm of water at rest, and a drop of 2 × 2 particles above it
    thrown straight up at 2 m/s: its top row passes the domain's top (0.25 m) after ~0.05 s, its
    bottom row a few steps later. Returns the simulation and its particle count."""
    scene = mf.Scene(spacing=L0)
    scene.add_tank(mf.Box((0, 0), (0.2, 0.2)))
    scene.add_water(mf.Box((0, 0), (0.2, 0.05)))
    scene.add_water(mf.Box((0.09, 0.15), (0.11, 0.17)))
    scene.set_domain(mf.Box((-0.05, -0.05), (0.25, 0.25)))
    sim = mf.Simulation(scene, dt=1e-3, **options)
    state = sim._engine.state()
    drop = (state["kinds"] == mf.FLUID) & (state["positions"][:, 1] > 0.1)
    assert drop.sum() == 4
    state["velocities"][drop] = (0.0, 2.0)
    sim._engine.restore(state)
    return sim, len(sim.positions)


def test_a_drop_thrown_out_of_an_open_tank_is_removed_and_counted_with_one_warning():
    sim, n = splash()
    history = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(150):
            sim.step()
            history.append(sim.lost)
    lost = [w for w in caught if issubclass(w.category, mf.LostParticleWarning)]
    assert len(lost) == 1, [str(w.message) for w in caught]
    assert str(lost[0].message).startswith("2 water particle(s) left the domain by t = ")
    assert lost[0].filename == __file__  # it points at the caller's line
    # the top row first, the bottom row a few steps later; the run went on
    assert sorted(set(history)) == [0, 2, 4] and sim.steps == 150
    assert sim.lost == 4 and sim.lost_volume == pytest.approx(4 * L0**2, rel=1e-12)
    assert len(sim.positions) == len(sim.pressure) == len(sim.kind) == len(sim.number_density) == len(sim.on_surface) == n - 4
    assert sim.positions[:, 1].max() <= 0.25


def test_run_warns_too_and_the_warning_is_an_mpsflow_warning():
    sim, _ = splash()
    with pytest.warns(mf.LostParticleWarning, match=r"lost_particles='error' stops the run instead"):
        sim.run(until=0.15)
    assert sim.lost == 4
    assert issubclass(mf.LostParticleWarning, UserWarning) and mf.errors.LostParticleWarning is mf.LostParticleWarning


def test_with_the_strict_check_the_drop_stops_the_run_as_before():
    sim, n = splash(lost_particles="error")
    assert sim.parameters["lost_particles"] == "error"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(mf.UnstableError) as err:
            sim.run(until=0.15)
    e = err.value
    assert e.kind == "out_of_domain" and e.cause.axis == 1 and 0.25 < e.cause.coordinate < 0.26
    assert "left the domain along axis 1" in str(e)
    assert sim.steps == e.step - 1 and len(sim.positions) == n and sim.lost == 0
    assert sim.positions[e.particle, 1] > 0.2  # the drop's particle
    with pytest.raises(mf.InvalidParameterError, match="lost_particles") as bad:
        splash(lost_particles="ignore")
    assert bad.value.allowed.startswith("'remove' (default: removed after the step")


def test_the_lost_count_survives_a_checkpoint(tmp_path):
    sim, _ = splash()
    with pytest.warns(mf.LostParticleWarning):
        sim.step(150)
    path = sim.save_checkpoint(str(tmp_path / "splash.npz"))
    resumed = mf.Simulation.load_checkpoint(path)
    assert resumed.lost == 4 and resumed.lost_volume == sim.lost_volume
    sim.step(20)
    resumed.step(20)
    assert resumed.lost == 4
    np.testing.assert_array_equal(resumed.positions, sim.positions)
