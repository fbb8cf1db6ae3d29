"""Bad input raises a clear error naming the parameter; an unstable run stops and keeps its state."""

import meshio
import mpsflow as mf
import numpy as np
import pytest


def small_scene(**kw):
    scene = mf.Scene(spacing=0.02, dim=2, **kw)
    scene.add_tank(mf.Box((0, 0), (0.2, 0.2)))
    scene.add_water(mf.Box((0, 0), (0.1, 0.1)))
    return scene


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"spacing": 0.0}, "spacing"),
        ({"spacing": -1.0}, "spacing"),
        ({"spacing": float("nan")}, "spacing"),
        ({"spacing": 0.01, "dim": 4}, "dim"),
        ({"spacing": 0.01, "wall_layers": 0}, "wall_layers"),
    ],
)
def test_bad_scene_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name) as err:
        mf.Scene(**kwargs)
    assert isinstance(err.value, mf.MpsError)


@pytest.mark.parametrize(
    "options, name",
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": -1e-3}, "dt"),
        ({"dt": float("inf")}, "dt"),
        ({"dt": 1e-3, "surface_threshold": 1.0}, "surface_threshold"),
        ({"dt": 1e-3, "surface_threshold": 0.0}, "surface_threshold"),
        ({"dt": 1e-3, "laplacian_radius": 0.5}, "laplacian_radius"),
        ({"dt": 1e-3, "number_density_radius": 0.9}, "number_density_radius"),
        ({"dt": 1e-3, "relaxation": 0.0}, "relaxation"),
        ({"dt": 1e-3, "viscosity": -1.0}, "viscosity"),
        ({"dt": 1e-3, "density": float("nan")}, "density"),
        ({"dt": 1e-3, "gravity": [0.0, float("nan")]}, "gravity"),
        ({"dt": 1e-3, "gravity": [0.0, 0.0, -9.81]}, "gravity"),
        ({"dt": 1e-3, "preconditioner": "ilu"}, "preconditioner"),
        ({"dt": 1e-3, "mic_omega": 1.5}, "mic_omega"),
        ({"dt": 1e-3, "formulation": "fancy"}, "formulation"),
        ({"dt": 1e-3, "cg_tolerance": 0.0}, "cg_tolerance"),
        ({"dt": 1e-3, "restitution": 2.0}, "restitution"),
        ({"dt": 1e-3, "no_such_option": 1}, "option"),
    ],
)
def test_bad_simulation_parameters(options, name):
    with pytest.raises(ValueError, match=name) as err:
        mf.Simulation(small_scene(), **options)
    assert isinstance(err.value, mf.InvalidParameterError)
    assert "not allowed" in str(err.value)


def test_radius_needs_enough_wall_layers():
    scene = mf.Scene(spacing=0.02, dim=2, wall_layers=2)
    scene.add_tank(mf.Box((0, 0), (0.2, 0.2)))
    scene.add_water(mf.Box((0, 0), (0.1, 0.1)))
    with pytest.raises(ValueError, match="wall_layers"):
        mf.Simulation(scene, dt=1e-3)


def test_boxes_are_validated():
    with pytest.raises(ValueError, match="Box"):
        mf.Box((0, 0), (0, 1))
    with pytest.raises(ValueError, match="Box"):
        mf.Box((0, 0), (1, float("nan")))
    with pytest.raises(ValueError, match="box"):
        mf.Scene(spacing=0.01, dim=3).add_water(mf.Box((0, 0), (1, 1)))


def test_overlapping_shapes_are_rejected():
    scene = mf.Scene(spacing=0.02, dim=2)
    scene.add_water(mf.Box((0, 0), (0.1, 0.1)))
    scene.add_wall(mf.Box((0.05, 0.05), (0.2, 0.2)))
    with pytest.raises(ValueError, match="apart") as err:
        mf.Simulation(scene, dt=1e-3)
    assert isinstance(err.value, mf.MpsError)


def test_particles_outside_the_domain_are_rejected():
    scene = small_scene()
    scene.set_domain(mf.Box((0, 0), (0.1, 0.1)))
    with pytest.raises(ValueError, match="positions"):
        mf.Simulation(scene, dt=1e-3)


def test_a_scene_without_water_is_rejected():
    scene = mf.Scene(spacing=0.02, dim=2)
    scene.add_wall(mf.Box((0, 0), (0.1, 0.1)))
    with pytest.raises(ValueError, match="fluid"):
        mf.Simulation(scene, dt=1e-3)


def test_core_rejects_bad_scene_descriptions():
    # the engine takes the scene as one description (Scene.description()); what it refuses, it
    # names: the field, the value and what is allowed
    core = mf._core
    good = small_scene().description()
    core.build_scene(good)  # the reference: accepted

    def refused(match, **change):
        d = {**good, **change}
        with pytest.raises(mf.InvalidParameterError, match=match):
            core.Simulation(d, 1e-3)
        with pytest.raises(mf.InvalidParameterError, match=match):
            core.build_scene(d)

    refused("box lo", shapes=[{"kind": "water", "lo": [0, 0, 0], "hi": [0.1, 0.1]}])
    refused("scene", shapes=[{"kind": "lava", "lo": [0, 0], "hi": [0.1, 0.1]}])  # unknown kind
    refused("scene", spacnig=0.01)  # unknown field
    refused("scene", spacing="0.01")  # wrong type
    refused("spacing", spacing=-0.01)
    refused("dim", dim=4)
    refused("positions\\[", shapes=[{"kind": "water", "lo": [0, 0], "hi": [0.1, 0.1]}] * 2)  # two shapes on one another
    refused("inflow axis", inflow={"kind": "buffer", "axis": 1, "face": 0.1, "side": 1.0, "length": 0.04, "level": 0.1, "speed": None})


def test_unstable_run_stops_with_step_time_particle_and_keeps_last_good_state():
    # a time step far too large for the dam break: particles cross more than a spacing per step
    sim = mf.cases.dam_break(spacing=0.02, dt=0.02)
    before = None
    with pytest.raises(mf.UnstableError) as err:
        for _ in range(200):
            before = (sim.steps, sim.time, sim.positions.copy(), sim.velocities.copy())
            sim.step(1)
    e = err.value
    assert isinstance(e, mf.MpsError) and isinstance(e, RuntimeError)
    assert e.step == before[0] + 1 and e.time == pytest.approx(before[1] + sim.dt)
    assert 0 <= e.particle < len(sim.positions) and sim.kind[e.particle] == mf.FLUID
    assert str(e.step) in str(e) and "particle" in str(e) and e.cause
    # the simulation kept the state before the failing step
    assert sim.steps == before[0] and sim.time == before[1]
    np.testing.assert_array_equal(sim.positions, before[2])
    np.testing.assert_array_equal(sim.velocities, before[3])


def test_scene_declares_only_the_effects_it_needs():
    sim = mf.Simulation(small_scene(), dt=1e-3, viscosity=0.0, collision=False, shifting=0.0)
    assert sim.effects == ["gravity", "pressure", "free_surface"]
    sim = mf.Simulation(small_scene(), dt=1e-3)
    assert set(sim.effects) == {"gravity", "viscosity", "collision", "pressure", "free_surface", "shifting"}


def test_paper_formulation_is_selectable():
    p = mf.Simulation(small_scene(), dt=1e-3, formulation="paper").parameters
    assert p["laplacian_radius"] == 2.1 and p["number_density_radius"] == 2.1
    assert p["relaxation"] == 1.0 and p["compressibility"] == 0.0
    assert p["gradient"] == "own" and not p["clip_negative_pressure"] and not p["collision"]
    assert p["shifting"] == 0.0
    assert p["preconditioner"] == "ic0"
    assert p["porous_pressure"] == "local" and p["resistance"] == "explicit"  # eq. (12), eq. (10)
    assert mf.Simulation(small_scene(), dt=1e-3).parameters["porous_pressure"] == "harmonic"


def test_open_boundaries_are_validated():
    scene = mf.Scene(spacing=0.01, dim=2)
    with pytest.raises(ValueError, match="level"):
        scene.add_reservoir(mf.Box((0, 0), (0.1, 0.2)), level=0.5)
    with pytest.raises(ValueError, match="side"):
        scene.add_outflow(x=0.0, side="down")
    with pytest.raises(ValueError, match="x"):
        scene.add_outflow(x=float("nan"))
    scene.add_reservoir(mf.Box((0, 0), (0.1, 0.2)), level=0.1)
    with pytest.raises(ValueError, match="reservoir"):
        scene.add_reservoir(mf.Box((0.2, 0), (0.3, 0.2)), level=0.1)


def test_save_vtk_writes_every_particle(tmp_path):
    sim = mf.Simulation(small_scene(), dt=1e-3)
    sim.step(2)
    path = sim.save_vtk(str(tmp_path / "state.vtk"))
    mesh = meshio.read(path)  # legacy VTK, written by meshio
    n = len(sim.positions)
    assert open(path, "rb").read().startswith(b"# vtk DataFile") and mesh.points.shape == (n, 3)
    # the first point is the first particle, with z = 0 added in 2-D
    np.testing.assert_allclose(mesh.points[0], list(sim.positions[0]) + [0.0], rtol=1e-8)
    assert mesh.point_data["pressure"].shape == (n,) and mesh.point_data["velocity"].shape == (n, 3)
