"""Output: .vtu snapshots and the .pvd collection read back, CSV series, atomic writes, plots and
the data they draw, and `mpsflow run`."""

import os
import xml.etree.ElementTree as ET

import mpsflow as mf
import numpy as np
import pytest
from mpsflow import output, plots, probes, scenefile

meshio = pytest.importorskip("meshio")


def tiny_tank(**kw):
    """A 2-D tank 0.24 m wide with water 0.12 m deep at l0 = 0.04 m (tiny: fast)."""
    return mf.cases.hydrostatic_tank(spacing=0.04, depth=0.12, width=0.24, dt=2e-3, **kw)


def test_snapshots_read_back_with_meshio_and_the_pvd_lists_each_with_its_time(tmp_path):
    sim = tiny_tank()
    rec = output.Recorder(tmp_path, probes=[probes.SurgeFront(name="front")], vtk_every=0.02)
    rec(sim)
    sim.run(until=0.06, every=0.01, callback=rec)
    rec.finish(sim)
    assert len(rec.snapshots) == 4  # t = 0, 0.02, 0.04, 0.06
    # the last snapshot holds the final state, field by field
    mesh = meshio.read(rec.snapshots[-1][1])
    n = len(sim.kind)
    assert mesh.points.shape == (n, 3)
    np.testing.assert_allclose(mesh.points[:, :2], sim.positions)
    assert np.all(mesh.points[:, 2] == 0)
    assert [c.type for c in mesh.cells] == ["vertex"] and np.array_equal(mesh.cells[0].data.ravel(), np.arange(n))
    np.testing.assert_allclose(mesh.point_data["velocity"][:, :2], sim.velocities)
    np.testing.assert_allclose(mesh.point_data["pressure"], sim.pressure)
    np.testing.assert_allclose(mesh.point_data["speed"], np.linalg.norm(sim.velocities, axis=1))
    np.testing.assert_array_equal(mesh.point_data["kind"], sim.kind)
    np.testing.assert_allclose(mesh.point_data["porosity"], sim.porosity)
    np.testing.assert_allclose(mesh.point_data["number_density"], sim.number_density)
    # the collection: every snapshot, in order, with its time, and the files it names exist
    root = ET.parse(rec.pvd_path).getroot()
    assert root.get("type") == "Collection"
    sets = root.find("Collection").findall("DataSet")
    assert [float(d.get("timestep")) for d in sets] == [t for t, _ in rec.snapshots]
    assert [d.get("file") for d in sets] == [p.name for _, p in rec.snapshots]
    assert np.allclose([t for t, _ in rec.snapshots], [0, 0.02, 0.04, 0.06], atol=1e-9)
    first = meshio.read(tmp_path / sets[0].get("file"))
    assert np.array_equal(first.point_data["velocity"], np.zeros((n, 3)))  # the initial state
    # no temporary files left behind
    assert not [p for p in os.listdir(tmp_path) if ".tmp" in p]


def test_fluid_only_snapshots_hold_the_fluid(tmp_path):
    sim = tiny_tank()
    path = output.write_snapshot(sim, tmp_path / "f.vtu", fluid_only=True)
    mesh = meshio.read(path)
    assert len(mesh.points) == int(sim.fluid.sum()) < len(sim.kind)
    assert np.all(mesh.point_data["kind"] == mf.FLUID)


def test_csv_series_hold_every_record_scalar_and_profile(tmp_path):
    sim = tiny_tank()
    ps = [probes.Depth(0.12, name="depth"), probes.Speed(), probes.FreeSurface(name="surface"), probes.SurfaceProfile([0.02, 0.1, 0.5])]
    rec = output.Recorder(tmp_path, probes=ps)
    rec(sim)
    sim.run(until=0.04, every=0.01, callback=rec)
    rec.finish(sim)
    depth = output.read_csv(tmp_path / "depth.csv")
    assert list(depth) == ["t", "h"]
    np.testing.assert_allclose(depth["t"], [0, 0.01, 0.02, 0.03, 0.04], atol=1e-12)
    assert depth["h"][0] == pytest.approx(0.12)  # top row at 0.10 + l0/2
    assert list(output.read_csv(tmp_path / "speed.csv")) == ["t", "max", "rms"]
    surface = output.read_csv(tmp_path / "surface.csv")
    assert list(surface) == ["t", "x", "h"]
    assert len(surface["t"]) == 5 * 6  # six columns of water at every record
    np.testing.assert_allclose(surface["x"][:6], 0.02 + 0.04 * np.arange(6))
    # fixed sections: one row per section per record, NaN where a section holds no fluid
    fixed = output.read_csv(tmp_path / "surface_profile.csv")
    np.testing.assert_allclose(fixed["x"], np.tile([0.02, 0.1, 0.5], 5))
    assert np.isnan(fixed["h"][2::3]).all() and fixed["h"][0] == pytest.approx(0.12)
    np.testing.assert_array_equal(depth["h"], rec.series["depth"]["h"])  # CSV and memory agree
    assert rec.last()["depth.h"] == depth["h"][-1]


def test_atomic_writes_leave_the_old_file_whole_when_interrupted(tmp_path):
    path = tmp_path / "data.txt"
    output.atomic_write(path, "old contents\n")
    with pytest.raises(RuntimeError):
        with output.atomic_path(path) as tmp:
            tmp.write_text("half of the new")
            raise RuntimeError("interrupted")
    assert path.read_text() == "old contents\n"
    assert os.listdir(tmp_path) == ["data.txt"]
    output.atomic_write(path, b"new")
    assert path.read_bytes() == b"new" and os.listdir(tmp_path) == ["data.txt"]


def test_free_surface_of_a_tank_at_rest_is_its_depth():
    sim = mf.cases.hydrostatic_tank(spacing=0.02, depth=0.2, width=0.4)
    x, h = probes.free_surface(sim)
    np.testing.assert_allclose(x, 0.01 + 0.02 * np.arange(20))  # one column per particle column
    np.testing.assert_allclose(h, 0.2)
    x2, h2 = probes.free_surface(sim, bin=0.1)
    np.testing.assert_allclose(x2, [0.05, 0.15, 0.25, 0.35])  # columns from the water's left edge
    np.testing.assert_allclose(h2, 0.2)
    sim.run(until=0.1)
    x, h = probes.free_surface(sim)
    assert len(x) == 20 and np.all(np.abs(h - 0.2) < 0.5 * 0.02)  # still at rest, within l0/2
    assert probes.Depth(0.2)(sim) == pytest.approx(h[9:11].max(), abs=1e-12)


def _is_png(path):
    data = path.read_bytes()
    return len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n"


def test_plots_draw_the_data_and_save_pngs(tmp_path):
    pytest.importorskip("matplotlib")
    sim = mf.cases.hydrostatic_tank(spacing=0.02, depth=0.2, width=0.4)
    sim.run(until=0.05)
    fig = plots.plot_free_surface(sim, path=tmp_path / "surface.png")
    x, h = probes.free_surface(sim)
    np.testing.assert_array_equal(fig.axes[0].lines[0].get_xydata(), np.column_stack([x, h]))
    assert _is_png(tmp_path / "surface.png")

    fig = plots.plot_particles(sim, color="pressure", path=tmp_path / "p.png")
    fluid_collection = fig.axes[0].collections[-1]
    np.testing.assert_allclose(fluid_collection.get_array(), sim.pressure[sim.fluid])
    np.testing.assert_allclose(fluid_collection.get_offsets(), sim.positions[sim.fluid])
    assert _is_png(tmp_path / "p.png")
    fig = plots.plot_particles(sim, color="speed", fluid_only=True)
    assert len(fig.axes[0].collections) == 1
    np.testing.assert_allclose(fig.axes[0].collections[0].get_array(), np.linalg.norm(sim.velocities[sim.fluid], axis=1))
    with pytest.raises(mf.InvalidParameterError):
        plots.plot_particles(sim, color="vorticity")

    z, u = sim.velocity_profile(x=0.2)
    fig = plots.plot_velocity_profile(sim, x=0.2, exact=(z, np.zeros_like(z)), path=tmp_path / "u.png")
    np.testing.assert_array_equal(fig.axes[0].lines[0].get_xydata(), np.column_stack([u, z]))
    assert _is_png(tmp_path / "u.png")
    assert not [p for p in os.listdir(tmp_path) if ".tmp" in p]


def test_case_run_and_the_run_command_write_the_outputs(tmp_path):
    from mpsflow.cli import main

    case = scenefile.load("hydrostatic_tank")
    case.scene.spacing = 0.04  # tiny version of the shipped case
    text = scenefile.dumps(case).replace("until = 3.0", "until = 0.1").replace("vtk_every = 0.5", "vtk_every = 0.05")
    path = tmp_path / "tank.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    names = sorted(os.listdir(out))
    assert names == [
        "bottom_pressure.csv",
        "depth.csv",
        "particles.pvd",
        "particles_000000.vtu",
        "particles_000001.vtu",
        "particles_000002.vtu",
        "speed.csv",
    ]
    depth = output.read_csv(out / "depth.csv")
    assert depth["t"][0] == 0 and depth["t"][-1] == pytest.approx(0.1) and len(depth["t"]) == 3
    # the same case in Python: the recorded series are those of the run, written the same way
    result = scenefile.loads(text, name="tank").run(out=tmp_path / "again")
    sim = result.simulation
    assert sim.time == pytest.approx(0.1)
    again = output.read_csv(tmp_path / "again" / "bottom_pressure.csv")
    np.testing.assert_array_equal(again["p"], output.read_csv(out / "bottom_pressure.csv")["p"])
    # the bottom pressure probe sees about ρ g (H − z) of the particles it averages
    near = sim.fluid & (np.linalg.norm(sim.positions - [0.205, 0.005], axis=1) <= 1.5 * 0.04)
    expected = np.mean(1000 * 9.81 * (0.2 - sim.positions[near, 1]))
    assert again["p"][-1] == pytest.approx(np.mean(sim.pressure[near]))
    assert 0.75 * expected < again["p"][-1] < 1.25 * expected
    # errors: a bad file is reported and the command fails
    path.write_text(text.replace("dim = 2", "dim = 5"))
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 1
    assert main(["run", str(tmp_path / "none.toml"), "--quiet"]) == 1


def test_a_run_that_goes_unstable_keeps_its_outputs_and_the_last_good_state(tmp_path):
    case = scenefile.load("dam_break")
    case.scene.spacing, case.every = 0.04, 0.01
    case.options["speed_limit"] = 0.3  # the collapsing column passes 0.3 m/s within ~0.02 s
    with pytest.raises(mf.UnstableError) as e:
        case.run(out=tmp_path, until=0.5)
    front = output.read_csv(tmp_path / "front.csv")
    assert front["t"][0] == 0 and 0 < front["t"][-1] < e.value.time  # the last good state, recorded
    sets = ET.parse(tmp_path / "particles.pvd").getroot().find("Collection").findall("DataSet")
    assert float(sets[-1].get("timestep")) == front["t"][-1]
    assert meshio.read(tmp_path / sets[-1].get("file")).points.shape[0] > 0
    assert (tmp_path / "particles.png").stat().st_size > 1000


def test_snapshots_of_a_porous_scene_before_and_after_its_first_step(tmp_path):
    sim = mf.cases.paper_seepage(inflow="reservoir", initial="full")  # the block starts full of water
    before = meshio.read(output.write_snapshot(sim, tmp_path / "a.vtu"))
    assert len(before.points) == len(sim.kind)
    if len(sim.porosity) != len(sim.kind):  # not computed before the first step: NaN, not garbage
        assert np.isnan(before.point_data["porosity"]).all()
    sim.step(2)
    after = meshio.read(output.write_snapshot(sim, tmp_path / "b.vtu"))
    np.testing.assert_allclose(after.point_data["porosity"], sim.porosity)
    n = sim.porosity[sim.fluid]
    assert n.min() < 1 and n.max() == 1  # gravel in the block, free water in the reservoir


@pytest.mark.parametrize("name", sorted(scenefile.shipped()))
def test_every_shipped_case_runs_a_few_steps_and_writes_its_outputs(name, tmp_path):
    case = scenefile.load(name)
    result = case.run(out=tmp_path, until=3 * case.dt)
    assert result.simulation.steps == 3
    for probe in case.probes:
        series = output.read_csv(tmp_path / f"{probe.name}.csv")
        assert series["t"][0] == 0 and series["t"][-1] == pytest.approx(3 * case.dt)
        assert all(np.isfinite(v).any() for v in series.values()), probe.name
    if case.output.vtk_every:
        sets = ET.parse(tmp_path / "particles.pvd").getroot().find("Collection").findall("DataSet")
        assert len(sets) == 2 and float(sets[-1].get("timestep")) == pytest.approx(3 * case.dt)  # the start and the end
    assert (tmp_path / "particles.png").exists() == case.output.plot
