"""Only the effects a scene calls for run: the time step is built from what the scene declares."""

import copy

import mpsflow as mf
import pytest


def test_a_plain_scene_runs_no_porous_or_open_boundary_code():
    sim = mf.cases.dam_break(spacing=0.02)
    sim.step(20)
    assert "porous_resistance" not in sim.effects and "inflow" not in sim.effects and "outflow" not in sim.effects
    times = sim.effect_times
    # exactly zero: their code is never entered, not merely cheap
    assert times["porous_resistance"] == 0.0 and times["open_boundaries"] == 0.0
    assert times["viscosity"] > 0 and times["shifting"] > 0 and times["collision"] > 0


def test_each_declared_effect_runs_and_is_timed():
    base = mf.cases.dam_break(spacing=0.02)
    scene = copy.deepcopy(base.scene)
    scene.add_porous_zone(mf.Box((0, 0), (0.1, 0.1)), mf.media.GRAVEL_1)
    scene.add_outflow(x=-1.0)
    sim = mf.Simulation(scene, dt=base.dt, shifting=0.0, collision=False)
    sim.step(20)
    assert {"porous_resistance", "outflow"} <= set(sim.effects)
    assert "shifting" not in sim.effects and "collision" not in sim.effects
    t = sim.effect_times
    assert t["porous_resistance"] > 0 and t["open_boundaries"] > 0
    assert t["shifting"] == 0.0 and t["collision"] == 0.0


def test_turning_off_the_free_surface_of_water_with_air_above_is_an_error():
    scene = mf.Scene(spacing=0.02, free_surface=False)
    scene.add_tank(mf.Box((0, 0), (0.2, 0.3)))
    scene.add_water(mf.Box((0, 0), (0.2, 0.1)))
    with pytest.raises(mf.InvalidParameterError, match="free_surface") as err:
        mf.Simulation(scene, dt=1e-3)
    assert "free surface" in str(err.value) and "closed" in str(err.value)
    # a full closed duct (plane Poiseuille) runs without free-surface detection
    assert "free_surface" not in mf.cases.poiseuille().effects


@pytest.mark.parametrize(
    "option, value",
    [("resistance", "explicit"), ("porosity_smoothing", False), ("porous_pressure", "harmonic"), ("resistance_gravity", 9.81)],
)
def test_porous_options_in_a_scene_without_porous_zones_are_an_error(option, value):
    base = mf.cases.dam_break(spacing=0.02)
    with pytest.raises(mf.InvalidParameterError, match=option):
        mf.Simulation(base.scene, dt=base.dt, **{option: value})
