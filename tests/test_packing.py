"""The close packings (``Scene(packing="hexagonal")`` in 2-D, ``"fcc"`` in 3-D): one lattice for
water and walls, its constants, and what it refuses. The hexagonal packing's effect on a tank at
rest is in ``tests/test_stability.py``, the face-centred cubic one's at the end here."""

import mpsflow as mf
import numpy as np
import pytest


def tank(packing):
    scene = mf.Scene(spacing=0.02, dim=2, packing=packing)
    scene.add_tank(mf.Box((0, 0), (0.4, 0.4)))
    scene.add_water(mf.Box((0, 0), (0.4, 0.2)))
    return scene


def test_water_and_walls_are_on_one_hexagonal_lattice_with_one_particle_per_cell():
    built = tank("hexagonal").build()
    a, b = built["lattice"]
    l0 = 0.02
    # one particle per l0² (as the square lattice), rows b = a √3/2 apart
    assert a * b == pytest.approx(l0 * l0, rel=1e-12)
    assert b == pytest.approx(a * np.sqrt(3) / 2, rel=1e-12)
    x = built["positions"]
    rows = np.unique(np.round(x[:, 1], 9))
    assert np.allclose(np.diff(rows), b)
    # along a row the particles are a apart, every other row shifted by a/2
    for y in rows[:4]:
        xs = np.sort(x[np.isclose(x[:, 1], y), 0])
        assert np.allclose(np.diff(xs), a)
    shift = (np.sort(x[np.isclose(x[:, 1], rows[1]), 0])[0] - np.sort(x[np.isclose(x[:, 1], rows[0]), 0])[0]) % a
    assert shift == pytest.approx(a / 2)
    # the water fills its box: about as many particles as on the square lattice (200 there)
    fluid = built["kinds"] == mf.FLUID
    assert abs(fluid.sum() - 200) <= 20
    assert built["lattice"] is not None and tank("square").build()["lattice"] is None


def test_the_simulation_takes_the_hexagonal_lattices_n0():
    hexagonal, square = mf.Simulation(tank("hexagonal"), dt=1e-3), mf.Simulation(tank("square"), dt=1e-3)
    # n0 of r_e = 2.1 l0: 6 w(a) + 6 w(√3 a) on the hexagonal lattice, 4 w(l0) + 4 w(√2 l0) + 4 w(2 l0)
    # on the square one
    a = np.sqrt(2 / np.sqrt(3))

    def w(r):
        return 2.1 / r - 1

    assert hexagonal.kernel["n0"] == pytest.approx(6 * w(a) + 6 * w(np.sqrt(3) * a), rel=1e-12)
    assert square.kernel["n0"] == pytest.approx(4 * w(1) + 4 * w(np.sqrt(2)) + 4 * w(2), rel=1e-12)
    # an interior water particle starts at n0
    sim = hexagonal
    sim.step(1)
    x = sim.positions
    middle = sim.fluid & (abs(x[:, 0] - 0.2) < 0.05) & (abs(x[:, 1] - 0.1) < 0.04)
    assert np.allclose(sim.number_density[middle], sim.kernel["n0"], rtol=1e-3)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: mf.Scene(spacing=0.02, dim=3, packing="hexagonal"), "packing"),
        (lambda: mf.Scene(spacing=0.02, dim=2, packing="fcc"), "packing"),
        (lambda: mf.Scene(spacing=0.02, dim=2, packing="triangular"), "packing"),
        (lambda: mf.Scene(spacing=0.02, dim=2, packing=1), "packing"),
    ],
)
def test_bad_packings_are_refused(make, match):
    with pytest.raises(mf.InvalidParameterError, match=match):
        make()


def test_the_hexagonal_packing_takes_no_reservoir():
    scene = mf.Scene(spacing=0.02, dim=2, packing="hexagonal")
    scene.add_tank(mf.Box((0, 0), (1.0, 0.4)))
    scene.add_reservoir(mf.Box((0, 0), (0.2, 0.4)), level=0.3)
    with pytest.raises(mf.InvalidParameterError, match="inflow"):
        mf.Simulation(scene, dt=1e-3)


def test_constraint_weight_needs_the_constraint_pressure():
    with pytest.raises(mf.InvalidParameterError, match="constraint_weight"):
        mf.Simulation(tank("square"), dt=1e-3, constraint_weight="smooth")
    sim = mf.Simulation(tank("square"), dt=1e-3, pressure_model="constraint", constraint_weight="smooth")
    assert sim.parameters["constraint_weight"] == "smooth"


def test_a_scene_file_keeps_the_packing(tmp_path):
    from mpsflow import scenefile

    path = scenefile.dump(tank("hexagonal"), tmp_path / "tank.toml", dt=1e-3)
    assert scenefile.load(path).scene.packing == "hexagonal"
    assert "packing" not in scenefile.dumps(tank("square"), dt=1e-3)
    path = scenefile.dump(tank_3d("fcc"), tmp_path / "tank3d.toml", dt=1e-3)
    assert scenefile.load(path).scene.packing == "fcc"


def tank_3d(packing, depth=0.2):
    """The 3-D tank of issue 16: a 0.2 × 0.1 m floor, water ``depth`` deep, at l0 = 0.02 m."""
    scene = mf.Scene(spacing=0.02, dim=3, packing=packing)
    scene.add_tank(mf.Box((0, 0, 0), (0.2, 0.1, 0.4)))
    scene.add_water(mf.Box((0, 0, 0), (0.2, 0.1, depth)))
    return scene


def test_water_and_walls_are_on_one_face_centred_cubic_lattice():
    built = tank_3d("fcc").build()
    (a,) = built["lattice"]
    l0 = 0.02
    # one particle per l0³: the cube of side √2 a holds four sites
    assert a**3 / np.sqrt(2) == pytest.approx(l0**3, rel=1e-12)
    x = built["positions"]
    # close-packed layers a √(2/3) apart, horizontal, each a hexagonal lattice of spacing a
    layers = np.unique(np.round(x[:, 2], 9))
    assert np.allclose(np.diff(layers), a * np.sqrt(2 / 3))
    d2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=2)
    np.fill_diagonal(d2, np.inf)
    assert np.sqrt(d2.min()) == pytest.approx(a, rel=1e-9)
    fluid = built["kinds"] == mf.FLUID
    assert abs(fluid.sum() - 500) <= 25  # about the square lattice's 10 × 5 × 10
    assert tank_3d("square").build()["lattice"] is None


def test_the_face_centred_cubic_packing_takes_no_inflow_or_periodic_axis():
    scene = mf.Scene(spacing=0.02, dim=3, packing="fcc")
    scene.add_tank(mf.Box((0, 0, 0), (1.0, 0.1, 0.4)))
    scene.add_reservoir(mf.Box((0, 0, 0), (0.2, 0.1, 0.4)), level=0.3)
    with pytest.raises(mf.InvalidParameterError, match="inflow"):
        mf.Simulation(scene, dt=1e-3)
    scene = tank_3d("fcc")
    scene.set_periodic(1, 0.0, 0.1)
    with pytest.raises(mf.InvalidParameterError, match="periodic"):
        mf.Simulation(scene, dt=1e-3)


def test_a_3d_tank_on_the_face_centred_cubic_packing_does_not_collapse():
    # Under the constraint pressure with its smooth weight (and the dynamic stabilisation, which
    # the 3-D tank needs with either packing), water on the square lattice falls into a denser
    # arrangement within the first second (the lattice is a saddle at n0:
    # docs/stability/tank_instability.md) and its RMS speed peaks at 0.066 √(gH); on the densest
    # packing nothing collapses and it peaks at 8.2e-3 (measured, 1.5 s each). The bounds sit a
    # factor 2 inside each.
    options = {"pressure_model": "constraint", "constraint_weight": "smooth", "dynamic_stabilisation": 0.95}
    peak = {}
    for packing in ("fcc", "square"):
        sim = mf.Simulation(tank_3d(packing), dt=1e-3, **options)
        speeds = []
        while sim.time < 1.5 - 1e-9:
            sim.step(50)
            v = sim.velocities[sim.fluid]
            speeds.append(np.sqrt(np.mean(np.sum(v**2, axis=1)) / (9.81 * 0.2)))
        peak[packing] = max(speeds)
    assert peak["square"] >= 0.033, peak
    assert peak["fcc"] <= 0.016, peak


def test_the_seepage_box_runs_on_the_hexagonal_lattice_with_its_inflow_buffer():
    # The buffer's rows stay on the hexagonal lattice (cargo test a_hexagonal_buffer); here the
    # paper's seepage box (glass beads, h2 = 0.30 m, the default scheme) on both lattices: the
    # particles are all accounted for, and the middle section's discharge over 8–12 s agrees
    # within 3 % (measured: 1.2 % apart at 20 s; the 0.1-s samples of one lattice spread 1 %).
    from mpsflow.probes import Discharge

    q = {}
    for packing in ("square", "hexagonal"):
        sim = mf.cases.paper_seepage(mf.media.GLASS_BEADS, h2=0.30, packing=packing)
        n0 = int(sim.fluid.sum())
        probe = Discharge(sim.info["L"] / 2, band=2 * sim.spacing, direction=-1, window="hat")
        sim.run(until=12.0, every=0.1, probes=[probe])
        entered, removed = sim.open_boundary_counts
        assert entered > 100, packing
        assert sim.fluid.sum() == n0 + entered - sim.absorbed_at_inflow - removed, packing
        q[packing] = probe.values[probe.times >= 8.0].mean()
    assert q["hexagonal"] == pytest.approx(q["square"], rel=0.03), q
