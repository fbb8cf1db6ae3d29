"""A box holds the lattice sites whose cells (the l0-wide cell around each particle) lie inside it,
so boxes side by side do not overlap; a shape thinner than a spacing is refused, naming it."""

import mpsflow as mf
import numpy as np
import pytest
from mpsflow.scene import WALL

L0 = 0.01


def columns(built, kind=mf.FLUID):
    x = np.asarray(built["positions"])[np.asarray(built["kinds"]) == kind, 0]
    return np.unique(np.round(x, 12))


def test_a_box_holds_the_sites_whose_cells_lie_inside_it():
    scene = mf.Scene(spacing=L0)
    scene.add_water(mf.Box((0, 0), (0.281, 0.05)))
    built = scene.build()
    x = columns(built)
    assert len(x) == 28  # not 29: the 29th cell would reach 0.29 m
    assert np.asarray(built["positions"]).shape == (28 * 5, 2)
    assert x.max() + L0 / 2 <= 0.281
    # a box of exactly k spacings holds k whatever the rounding of its bounds (0.3 / 0.1 = 2.9999999999999996)
    exact = mf.Scene(spacing=0.1)
    exact.add_water(mf.Box((0, 0), (0.3, 0.7)))
    assert np.asarray(exact.build()["positions"]).shape == (3 * 7, 2)


def test_two_boxes_side_by_side_do_not_overlap():
    scene = mf.Scene(spacing=L0)
    scene.add_water(mf.Box((0, 0), (0.281, 0.05)))
    scene.add_water(mf.Box((0.281, 0), (0.892, 0.05)))
    x = columns(scene.build())  # the old fill put a column at 0.285 and the next at 0.286: refused as overlapping
    assert len(x) == 28 + 61
    assert x[27] == pytest.approx(0.275, abs=1e-12) and x[28] == pytest.approx(0.286, abs=1e-12)
    assert x[-1] + L0 / 2 <= 0.892


def test_a_box_thinner_than_a_spacing_is_refused_naming_it():
    scene = mf.Scene(spacing=L0)
    scene.add_tank(mf.Box((0, 0), (0.3, 0.3)))
    scene.add_water(mf.Box((0, 0), (0.3, 0.1)))
    scene.add_water(mf.Box((0.1, 0.2), (0.105, 0.25)))
    for make in (scene.build, lambda: mf.Simulation(scene, dt=1e-3)):
        with pytest.raises(mf.InvalidParameterError) as err:
            make()
        e = err.value
        assert isinstance(e, ValueError) and isinstance(e, mf.MpsError)
        assert e.name == "water box 2"  # its index in scene.shapes
        assert e.value == "0.005 m thick along axis 0"
        assert e.allowed.startswith("at least one particle spacing (0.01 m) along every axis")
        assert str(e).startswith("water box 2 = 0.005 m thick along axis 0 is not allowed: ")


def test_the_wall_impact_tank_is_open_at_the_top():
    """Its tank is 2.5 H = 37.5 spacings high at l0 = 0.02 m: the old fill closed it with a row of
    wall particles at 0.75 m; now the side walls reach the 38th cell and nothing lies above the
    water between them."""
    sim = mf.cases.wall_impact(spacing=0.02)
    x, kind, tank = sim.positions, sim.kind, sim.info["tank"]
    above = (x[:, 1] > 0.7) & (x[:, 0] > 0) & (x[:, 0] < tank)
    assert not above.any()
    walls = kind == WALL
    assert x[walls, 1].max() == pytest.approx(0.75, abs=1e-12)
    assert walls.sum() == 2 * 38 + 80 + 2
