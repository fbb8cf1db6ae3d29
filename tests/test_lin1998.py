"""The Lin (1998) crushed-rock dam break (issue 15): the case is built as the data's header and
initial outline say, the study's RMS is right on synthetic profiles, its command line runs; and
(slow) the issue's bound at l0 = 5 mm for the default porous model."""

import math
import re

import mpsflow as mf
import numpy as np
import pytest
from mpsflow.studies import data_file
from mpsflow.studies import lin1998 as study


def header() -> str:
    return "\n".join(line for line in data_file(study.DATA_FILE).read_text(encoding="utf-8").splitlines() if line.startswith("#"))


def number(pattern: str) -> float:
    m = re.search(pattern, header())
    assert m, pattern
    return float(m.group(1))


@pytest.mark.parametrize("spacing", [0.01, 0.005])
def test_the_case_is_built_as_the_data_say(spacing):
    sim = mf.cases.lin1998_dam_break(spacing=spacing)
    l0 = sim.spacing
    tank_length, tank_height = number(r"tank ([\d.]+) m long"), number(r"x ([\d.]+) m high")
    reservoir, h = number(r"water 0 < x < ([\d.]+) m"), number(r"up to ([\d.]+) m;")
    dam = (number(r"porous zone ([\d.]+) < x"), number(r"porous zone [\d.]+ < x < ([\d.]+) m"))
    # the tank
    (tank,) = [box for kind, box in sim.scene.shapes if kind == "open_tank"]
    assert tank.lo == (0, 0) and tank.hi == pytest.approx((tank_length, tank_height))
    # the reservoir's water: 0.29 m x 0.35 m within one cell row
    x = sim.positions[sim.fluid]
    column = x[:, 0] < reservoir
    assert abs(column.sum() * l0**2 - reservoir * h) <= reservoir * l0
    assert x[column, 1].max() + l0 / 2 == pytest.approx(h, abs=l0)
    # the thin layer from the reservoir to the far wall, as deep as the t = 0 outline says there
    outline_x, outline_y = study.measured()[0.0]
    downstream = outline_y[(outline_x > reservoir) & (outline_y < h / 2)]  # past the step down from the reservoir's top
    assert len(downstream) == 2 and 0.02 < downstream.mean() < 0.025
    layer = x[~column]
    assert layer[:, 0].min() == pytest.approx(reservoir + l0 / 2) and layer[:, 0].max() == pytest.approx(tank_length - l0 / 2)
    assert abs(layer[:, 1].max() + l0 / 2 - downstream.mean()) <= l0
    assert sim.info["layer"] == pytest.approx(layer[:, 1].max() + l0 / 2)
    # the dam: one zone over 0.30-0.59 m, the full height, of the header's medium
    ((zone, medium),) = sim.scene.zones
    assert (zone.lo[0], zone.hi[0]) == pytest.approx(dam) and zone.lo[1] <= 0 and zone.hi[1] >= tank_height
    assert medium.porosity == number(r"porosity ([\d.]+)")
    assert medium.a == number(r"a = ([\d.]+) s/m")
    assert medium.b == number(r"b = ([\d.]+) s\^2/m\^2")
    assert medium.gamma == number(r"c = ([\d.]+) in its own formula")
    assert medium.d50 == number(r"D50 = ([\d.]+) m")
    assert tuple(sim.info["dam"]) == pytest.approx(dam) and sim.info["medium"] is medium
    # the particles in the dam take its porosity (after one step, once the engine has set it)
    sim.step(1)
    deep = sim.fluid & (sim.positions[:, 0] > dam[0] + 4 * l0) & (sim.positions[:, 0] < dam[1] - 4 * l0)
    assert deep.any() and np.allclose(sim.porosity[deep], medium.porosity)
    # the Courant rule
    assert sim.dt == pytest.approx(0.2 * l0 / math.sqrt(2 * mf.constants.G * h))


def test_options_pass_through_and_the_measured_times_are_the_data():
    sim = mf.cases.lin1998_dam_break(spacing=0.02, dt=1e-3, porosity_smoothing=False)
    assert sim.dt == 1e-3 and sim.parameters["porosity_smoothing"] is False
    data = study.measured()
    assert sorted(data) == [0.0, *study.TIMES]
    assert all(len(data[t][0]) >= 30 for t in study.TIMES)


def test_the_rms_is_zero_for_the_measured_profile_and_an_offset_for_an_offset():
    for t, (xm, ym) in study.measured().items():
        if t == 0:
            continue
        assert study.surface_rms(xm, ym, xm, ym) == 0.0
        assert study.surface_rms(xm, ym + 0.007, xm, ym) == pytest.approx(0.007, rel=1e-12)
        assert study.surface_rms(xm, ym - 0.003, xm, ym, within=study.DAM) == pytest.approx(0.003, rel=1e-12)
        # an offset in the dam only: the dam's RMS is it, outside is zero, the whole is its share
        inside = (xm >= study.DAM[0]) & (xm <= study.DAM[1])
        c = study.compare(xm, np.where(inside, ym + 0.01, ym), xm, ym)
        assert c["rms_inside"] == pytest.approx(0.01) and c["rms_outside"] == 0.0
        assert c["bias_inside"] == pytest.approx(0.01) and c["bias_outside"] == 0.0
        assert c["rms"] == pytest.approx(0.01 * math.sqrt(inside.mean()))
        assert c["points"] == len(xm) and c["points_inside"] == inside.sum()
    # a finer profile between the points: linear interpolation, held flat beyond its ends
    x = np.linspace(0.1, 0.8, 71)
    assert study.surface_rms(x, 0.2 + 0.1 * x, np.array([0.25, 0.5]), np.array([0.225, 0.25])) == pytest.approx(0.0, abs=1e-15)
    assert study.surface_rms(x, 0.2 + 0.0 * x, np.array([0.0, 0.9]), np.array([0.2, 0.19])) == pytest.approx(math.sqrt(0.01**2 / 2))
    assert math.isnan(study.surface_rms(np.zeros(0), np.zeros(0), np.array([0.1]), np.array([0.1])))


def test_options_parse():
    assert study.parse_option("porosity_smoothing=false") == ("porosity_smoothing", False)
    assert study.parse_option("cg_tolerance=1e-6") == ("cg_tolerance", 1e-6)
    assert study.parse_option("threads=2") == ("threads", 2)
    assert study.parse_option("gravity=[0, -9.81]") == ("gravity", [0, -9.81])
    assert study.parse_option("resistance=explicit") == ("resistance", "explicit")


def test_the_command_line_writes_the_table_the_numbers_and_the_figure(tmp_path, capsys):
    study.main(["--spacing", "0.02", "--option", "cg_tolerance=1e-6", "--out", str(tmp_path), "--quiet"])
    table = (tmp_path / "table.md").read_text(encoding="utf-8")
    assert "l0 = 20 mm" in table and "cg_tolerance=1e-06" in table and "| **all** |" in table
    rows = mf.files.read_rows(tmp_path / "lin1998.csv")
    assert [r["t"] for r in rows] == [*(str(t) for t in study.TIMES), "all"]
    assert all(float(r["rms"]) > 0 and math.isfinite(float(r["rms"])) for r in rows)
    assert (tmp_path / "surfaces.png").stat().st_size > 10_000 and (tmp_path / "surfaces.csv").exists()
    assert "wall time" in capsys.readouterr().out


@pytest.mark.slow
@pytest.mark.xfail(
    strict=False,
    raises=AssertionError,  # an unstable run or a broken study is a failure, not this xfail
    reason="the paper's porous model (the default) loses 1 - n of the water entering the dam: "
    "RMS over all times 38.5 mm at l0 = 5 mm (57.9 mm in the dam), against the issue's 10 mm (docs/porous/lin1998.md)",
)
def test_the_default_model_meets_the_issue_bound_at_5_mm():
    r = study.run(0.005)
    pooled = r["rows"][-1]
    assert not r["error"] and pooled["t"] == "all"
    assert pooled["rms"] <= study.BOUND, pooled
