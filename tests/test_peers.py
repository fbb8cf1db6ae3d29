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


def test_mpsflow_runs_at_mps_basics_step_and_at_the_step_its_own_dam_break_takes():
    """The "own Δt" run takes the step mpsflow's dam-break case takes for a column of MPS-Basic's
    height (Courant number 0.2 at √(2 g H)), so the comparison is at the package's rule, not at a
    step picked for the benchmark."""
    import math

    import mpsflow as mf

    runs = peers.variants(peers.SPACING, peers.DT)
    assert runs["MPS-Basic"] is None
    assert [spec["dt"] for name, spec in runs.items() if spec is not None and "MPS-Basic's Δt" in name] == [peers.DT, peers.DT]
    # mpsflow's dam break has L = max(2, round(0.146 / l0)) spacings: at l0 = 0.125 m, L = 0.25 m,
    # a column 2L = 0.5 m high as MPS-Basic's, and its own dt is the benchmark's rule
    case = mf.cases.dam_break(spacing=0.125)
    assert 2 * case.info["L"] == pytest.approx(peers.COLUMN_HEIGHT)
    assert peers.own_dt(0.125) == pytest.approx(case.dt, rel=1e-12)
    assert runs["mpsflow default, its own Δt"]["dt"] == pytest.approx(0.2 * peers.SPACING / math.sqrt(2 * 9.81 * 0.5), rel=1e-12)
    assert runs["mpsflow default, Δt at Courant 0.3"]["dt"] == pytest.approx(1.5 * runs["mpsflow default, its own Δt"]["dt"], rel=1e-12)
    assert runs["mpsflow default, Δt at Courant 0.4"]["dt"] == pytest.approx(2.0 * runs["mpsflow default, its own Δt"]["dt"], rel=1e-12)


def test_the_table_names_each_runs_step_and_its_ratio_to_mps_basic():
    fronts = {0.1: 0.36, 0.2: 0.6, 0.3: 0.9}
    results = {
        "MPS-Basic": [{"wall": 60.0, "dt": 2.5e-4, "fronts": fronts}, {"wall": 66.0, "dt": 2.5e-4, "fronts": fronts}],
        "mpsflow x": [{"wall": 6.0, "dt": 4e-4, "fronts": {0.1: 0.351, 0.2: 0.6, 0.3: 0.909}}] * 2,
    }
    table = peers.markdown(results, 0.00625, 2.5e-4, 0.6, 2)
    row = next(line for line in table.splitlines() if line.startswith("| mpsflow x"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # Δt, wall per simulated second (6 / 0.6), ratio median (range) of 6/60 and 6/66, speed-up 1/0.09545
    assert cells[1:5] == ["0.0004", "10.0", "0.095 (0.091–0.100)", "10.48×"]
    assert cells[5:] == ["0.351 (-2.5 %)", "0.600 (+0.0 %)", "0.909 (+1.0 %)"]
