"""Storage in a porous medium (issue 15): a water column flows into a dry medium beside it and
comes to rest. A medium of porosity n holds n of its bulk volume as water, so the level the water's
volume gives is V/(w_free + n w_medium). The shipped model (the paper's: particles carry the Darcy
velocity on the free-water lattice) stores l0^d of water per particle in the medium as in free
water, so it comes to rest at the level the water would have without grains, V/(w_free + w_medium):
it loses 1 − n of the water that enters the medium. The first test pins that loss. The second is
what the volume-conserving model of issue 15 must meet; it fails today (strict xfail, so it turns
into a failure to notice when the model lands)."""

import mpsflow as mf
import numpy as np
import pytest
from mpsflow.scene import Box, Scene

L0 = 0.01
FREE, MEDIUM, HEIGHT, POROSITY = 0.1, 0.3, 0.3, 0.4


@pytest.fixture(scope="module")
def settled():
    """The issue's case: a 0.1 × 0.3 m column beside a medium (n = 0.4, a = 3 s/m, b = 5 s²/m²)
    filling the other 0.3 m of a 0.4 m tank, after 4 s (the Darcy velocity at the initial gradient
    i ≈ 1 is ~0.2 m/s, so the 0.3 m medium fills in ~1 s; the level changes by less than
    0.003 m from 3 to 4 s). Returns the water level of each half: the mean over 1 cm bands of the
    highest particle + l0/2."""
    scene = Scene(spacing=L0, dim=2)
    scene.add_tank(Box((0, 0), (FREE + MEDIUM, 0.4)))
    scene.add_water(Box((0, 0), (FREE, HEIGHT)))
    scene.add_porous_zone(Box((FREE, -0.05), (FREE + MEDIUM + 0.05, 0.45)), mf.Medium(porosity=POROSITY, a=3.0, b=5.0))
    sim = mf.Simulation(scene, dt=1e-3)
    sim.run(until=4.0, progress=False)
    x = sim.positions[sim.fluid]

    def level(lo, hi):
        tops = [
            x[(x[:, 0] >= a) & (x[:, 0] < a + L0), 1].max()
            for a in np.arange(lo, hi - 1e-9, L0)
            if ((x[:, 0] >= a) & (x[:, 0] < a + L0)).any()
        ]
        return float(np.mean(tops)) + 0.5 * L0

    return level(0.01, FREE - 0.01), level(FREE + 0.01, FREE + MEDIUM - 0.01)


def test_the_papers_model_stores_the_water_as_if_there_were_no_grains(settled):
    no_grains = FREE * HEIGHT / (FREE + MEDIUM)  # 0.075 m
    for h in settled:
        # 1 l0: the level is read from the top row of particles, which sits within a spacing of
        # the surface a volume gives (the bound for the storage test)
        assert h == pytest.approx(no_grains, abs=L0)


@pytest.mark.xfail(
    strict=True, reason="issue 15: the volume-conserving porous model is not built yet (docs/porous/volume_model_attempt.md)"
)
def test_a_medium_stores_n_of_its_bulk_volume(settled):
    by_volume = FREE * HEIGHT / (FREE + POROSITY * MEDIUM)  # 0.136 m
    for h in settled:
        assert h == pytest.approx(by_volume, abs=L0)  # the 1 l0
