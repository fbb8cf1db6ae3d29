"""The side-by-side benchmark against MPS-Basic (``python -m mpsflow.bench peers``): its input
generator, the settings it writes and its surge-front measure. Running MPS-Basic itself needs its
binary (see the peer recipe), so the benchmark is not run here."""

import numpy as np
import pytest
from mpsflow.studies import peers


@pytest.mark.parametrize(
    "l0, counts",
    [
        # MPS-Basic's shipped input/dambreak/input.prof (its generator's l0): 627 particles
        (0.025, (627, 231, 202, 194)),
        # its generator with l0 changed, compiled and run (the peer recipe's check)
        (0.00625, (4773, 3321, 730, 722)),
    ],
)
def test_the_generator_makes_mps_basics_dam_break(l0, counts):
    particles = peers.mps_basic_dam_break(l0)
    types = [t for t, _, _ in particles]
    assert (len(particles), types.count(peers.FLUID), types.count(peers.WALL), types.count(peers.DUMMY)) == counts
    fluid = np.array([(x, y) for t, x, y in particles if t == peers.FLUID])
    # the column's nodes: 0 … 0.25 by 0 … 0.5 (11 × 21 at l0 = 0.025)
    assert fluid[:, 0].min() == 0.0 and fluid[:, 0].max() == pytest.approx(0.25) and fluid[:, 1].max() == pytest.approx(0.5)


def test_the_case_changes_only_the_four_settings(tmp_path):
    source = tmp_path / "src"
    (source / "input" / "dambreak").mkdir(parents=True)
    shipped = "dim: 2\nparticleDistance: 0.025\ndt: 0.001\nendTime: 2.0\noutputPeriod: 0.04\noutputVtkInBinary: false\nrelaxationCoefficientForPressure: 0.2\n"
    (source / "input" / "dambreak" / "settings.yml").write_text(shipped)
    settings = peers.mps_basic_case(source, tmp_path / "case", 0.00625, 2.5e-4, 0.6)
    assert settings.read_text().splitlines() == [
        "dim: 2",
        "particleDistance: 0.00625",
        "dt: 0.00025",
        "endTime: 0.6",
        "outputPeriod: 0.02",
        "outputVtkInBinary: true",
        "relaxationCoefficientForPressure: 0.2",
    ]
    prof = (tmp_path / "case" / "input.prof").read_text().splitlines()
    assert prof[:2] == ["0", "4773"] and len(prof) == 4775
    # a settings file without one of the lines is refused, naming it
    (source / "input" / "dambreak" / "settings.yml").write_text(shipped.replace("endTime: 2.0\n", ""))
    with pytest.raises(ValueError, match="endTime"):
        peers.mps_basic_case(source, tmp_path / "case2", 0.00625, 2.5e-4, 0.6)


def test_the_surge_front_ignores_a_lone_splash():
    l0 = 0.01
    column = np.array([(i * l0, j * l0) for i in range(10) for j in range(5)])
    splash = np.array([[0.5, 0.02]])  # far ahead, alone
    assert peers.surge_front(np.vstack([column, splash]), l0) == pytest.approx(0.09)
