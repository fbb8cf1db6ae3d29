"""mpsflow.files: atomic writes, one CSV reader and writer, VTK through one writer that meshio
reads back; and one constant for g."""

import ast
import os
import pathlib

import meshio
import mpsflow as mf
import numpy as np
import pytest
from mpsflow import constants, files

PACKAGE = pathlib.Path(mf.__file__).resolve().parent


# --- VTK ----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def stepped():
    sim = mf.cases.dam_break(spacing=0.04, dt=2e-3)
    sim.step(3)
    return sim


@pytest.mark.parametrize("suffix", [".vtk", ".vtu"])
def test_save_vtk_is_read_back_by_meshio_with_every_point_and_value(tmp_path, stepped, suffix):
    sim = stepped
    path = sim.save_vtk(str(tmp_path / f"state{suffix}"))
    mesh = meshio.read(path)  # meshio picks the reader by suffix: legacy VTK or VTK XML
    assert open(path, "rb").read().startswith(b"# vtk DataFile Version 4.2\n" if suffix == ".vtk" else b"<?xml")
    n = len(sim.positions)
    # full precision: the points and values come back exactly (2-D: z = 0 added)
    np.testing.assert_array_equal(mesh.points, np.column_stack([sim.positions, np.zeros(n)]))
    np.testing.assert_array_equal(mesh.point_data["velocity"], np.column_stack([sim.velocities, np.zeros(n)]))
    np.testing.assert_array_equal(mesh.point_data["pressure"].ravel(), sim.pressure)
    np.testing.assert_array_equal(mesh.point_data["kind"].ravel(), sim.kind.astype(float))
    np.testing.assert_array_equal(mesh.point_data["porosity"].ravel(), sim.porosity)
    np.testing.assert_array_equal(mesh.point_data["number_density"].ravel(), sim.number_density)
    assert mesh.cells[0].type == "vertex" and len(mesh.cells[0].data) == n
    np.testing.assert_array_equal(mesh.cells[0].data.ravel(), np.arange(n))


def test_save_vtk_of_the_fluid_alone_and_before_the_first_step(tmp_path):
    sim = mf.cases.dam_break(spacing=0.04, dt=2e-3)
    mesh = meshio.read(sim.save_vtk(str(tmp_path / "fluid.vtk"), fluid_only=True))
    fluid = sim.fluid
    assert len(mesh.points) == fluid.sum() < len(sim.positions)
    np.testing.assert_array_equal(mesh.points[:, :2], sim.positions[fluid])
    np.testing.assert_array_equal(mesh.point_data["number_density"].ravel(), np.zeros(fluid.sum()))  # not computed yet


def test_write_vtk_in_3d_and_in_either_format_whatever_the_name(tmp_path):
    rng = np.random.default_rng(1)
    points, velocity, p, kind = rng.random((7, 3)), rng.random((7, 3)), rng.random(7), np.arange(7, dtype=np.int32)
    cases = [("a.vtk", None, "vtk"), ("b.vtu", None, "vtu"), ("c.dat", "vtu", "vtu"), ("d.vtu", "vtk", "vtk"), ("e.dat", None, "vtu")]
    for name, fmt, written in cases:
        files.write_vtk(tmp_path / name, points, {"velocity": velocity, "p": p, "kind": kind}, format=fmt)
        mesh = files.read_vtk(tmp_path / name, format=fmt)
        np.testing.assert_array_equal(mesh.points, points)
        np.testing.assert_array_equal(mesh.point_data["velocity"], velocity)
        np.testing.assert_array_equal(mesh.point_data["p"], p)
        np.testing.assert_array_equal(mesh.point_data["kind"], kind)
        for values in [mesh.points, *mesh.point_data.values()]:
            assert values.dtype.isnative  # legacy VTK is big-endian on disk
        assert mesh.point_data["kind"].dtype == np.int32 and mesh.point_data["p"].shape == (7,)
        # meshio wrote it: legacy binary VTK 4.2 (every ParaView reads it) or VTK XML
        head = (tmp_path / name).read_bytes()[:60]
        assert head.startswith(b"# vtk DataFile Version 4.2\nwritten by meshio" if written == "vtk" else b"<?xml"), name
        assert meshio.read(tmp_path / name, file_format=written).points.shape == (7, 3)
    assert sorted(os.listdir(tmp_path)) == ["a.vtk", "b.vtu", "c.dat", "d.vtu", "e.dat"]  # no temporary files left
    with pytest.raises(ValueError, match="format"):
        files.write_vtk(tmp_path / "f.vtk", points, {}, format="vtp")
    with pytest.warns(DeprecationWarning, match="title"):
        files.write_vtk(tmp_path / "g.vtu", points, {}, title="no longer written")


def test_the_package_has_one_vtk_writer():
    # every VTK file is written by meshio through files.write_vtk: no module writes VTK by hand
    for path in PACKAGE.rglob("*.py"):
        text = path.read_text()
        for mark in ("# vtk DataFile", "POINT_DATA", "UnstructuredGrid", "POLYDATA"):
            assert mark not in text, (path.name, mark)


def test_output_snapshots_go_through_the_same_writer(tmp_path, stepped):
    path = mf.output.write_snapshot(stepped, tmp_path / "snap.vtu")
    mesh = files.read_vtk(path)
    points, data = mf.output.snapshot_fields(stepped)
    np.testing.assert_array_equal(mesh.points, points)
    for name, values in data.items():
        np.testing.assert_array_equal(mesh.point_data[name], values)


# --- CSV ----------------------------------------------------------------------------------------
def test_write_csv_and_read_rows_round_trip_cells_with_commas_and_quotes(tmp_path):
    path = tmp_path / "t.csv"
    rows = [["a, b", 1.5, 'say "x"'], {"name": "c", "value": 2, "ignored": 9}]
    files.write_csv(path, ["name", "value", "note"], rows)
    assert path.read_bytes() == b'name,value,note\r\n"a, b",1.5,"say ""x"""\r\nc,2,\r\n'
    assert files.read_rows(path) == [{"name": "a, b", "value": "1.5", "note": 'say "x"'}, {"name": "c", "value": "2", "note": ""}]
    assert os.listdir(tmp_path) == ["t.csv"]


def test_append_csv_and_read_csv_keep_every_bit_and_skip_comments(tmp_path):
    path = tmp_path / "s.csv"
    x = [0.1, 1 / 3, 2.0**-40, -7.25e300]
    files.append_csv(path, ["t", "x", "flag"], [[k, v, k % 2 == 0] for k, v in enumerate(x[:2])])
    files.append_csv(path, ["t", "x", "flag"], [[k + 2, v, False] for k, v in enumerate(x[2:])])
    assert path.read_text().splitlines()[:2] == ["t,x,flag", "0,0.1,1"]
    columns = files.read_csv(path)
    assert list(columns) == ["t", "x", "flag"]
    assert columns["x"].tolist() == x and columns["flag"].tolist() == [1.0, 0.0, 0.0, 0.0]
    # a reference file: comment lines naming the source, then the table
    ref = tmp_path / "ref.csv"
    ref.write_text("# Someone (1999), digitised\n# Columns: T, Z\nT,Z\n0.0,1.000\n\n0.381,1.111\n")
    assert {k: v.tolist() for k, v in files.read_csv(ref).items()} == {"T": [0.0, 0.381], "Z": [1.0, 1.111]}
    header_only = tmp_path / "empty.csv"
    files.append_csv(header_only, ["t", "x"], [])
    assert [v.shape for v in files.read_csv(header_only).values()] == [(0,), (0,)]


def test_output_offers_the_same_file_functions():
    for name in ("atomic_path", "atomic_write", "append_csv", "read_csv"):
        assert getattr(mf.output, name) is getattr(files, name), name


# --- g ------------------------------------------------------------------------------------------
def test_g_is_defined_once_and_used_by_the_cases_and_the_media():
    assert constants.G == 9.81
    assert mf.cases.G is constants.G
    import inspect

    assert inspect.signature(mf.Medium.from_grain).parameters["g"].default is constants.G
    # no other module of the package defines g or writes 9.81 as a number
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "constants.py":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and node.value == 9.81:
                found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
            if (
                isinstance(node, ast.Assign)
                and isinstance(node.value, ast.Constant)
                and any(isinstance(t, ast.Name) and t.id in ("G", "g") for t in node.targets)
            ):
                found.append(f"{path.relative_to(PACKAGE)}:{node.lineno} assigns {ast.unparse(node)}")
    assert not found, found
