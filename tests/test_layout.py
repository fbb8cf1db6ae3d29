"""The package holds the library; the studies (mpsflow.studies) stand beside it, with the reference
data they and the tests read inside the package; no path leads outside the repository."""

import ast
import os
import pathlib
import subprocess
import sys

import mpsflow as mf
import pytest
from mpsflow import studies

PACKAGE = pathlib.Path(mf.__file__).resolve().parent
REPO = pathlib.Path(__file__).resolve().parents[1]
LIBRARY = [
    "__init__",
    "scene",
    "simulation",
    "media",
    "cases",
    "errors",
    "scenefile",
    "probes",
    "output",
    "plots",
    "sweep",
    "checkpoint",
    "files",
    "constants",
]
DATA_FILES = [
    "buchner2002_dambreak_wall_pressure_jaxsph.csv",
    "koshizuka_oka_1996_front_pysph.csv",
    "lin1998_porous_dambreak_h0.35m_free_surface_olaflow.csv",
    "martin_moyce_1952_front_n2_a1.125in_pysph.csv",
    "martin_moyce_1952_front_n2_lethe.csv",
    "morris1997_poiseuille_startup_analytic.csv",
]


def _imports(path: pathlib.Path) -> list[str]:
    """The modules a file imports (relative imports resolved against mpsflow/)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = ("mpsflow." if node.level else "") + (node.module or "")
            out += [base.rstrip(".")] + [f"{base.rstrip('.')}.{a.name}" for a in node.names]
    return out


def test_the_library_modules_do_not_import_the_studies():
    for name in LIBRARY:
        assert (PACKAGE / f"{name}.py").exists(), name
        found = [m for m in _imports(PACKAGE / f"{name}.py") if "studies" in m.split(".")]
        assert not found, (name, found)
    # nor does importing the package load them
    code = "import sys, mpsflow, mpsflow.cli; print(sorted(m for m in sys.modules if m.startswith('mpsflow.studies')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=os.environ)
    assert out.stdout.strip() == "[]"


def test_the_studies_are_a_subpackage_and_bench_keeps_its_command_line_name():
    from mpsflow.studies import accuracy, bench, paper, stability

    assert {m.__name__ for m in (accuracy, bench, paper, stability)} == {
        f"mpsflow.studies.{n}" for n in ("accuracy", "bench", "paper", "stability")
    }
    import mpsflow.bench

    assert mpsflow.bench.main is bench.main
    for old in ("study", "stability", "paper"):
        assert not (PACKAGE / f"{old}.py").exists(), old
    out = subprocess.run([sys.executable, "-m", "mpsflow.bench", "--help"], capture_output=True, text=True, env=os.environ)
    assert out.returncode == 0 and "engine" in out.stdout and "python -m mpsflow.bench" in out.stdout


def test_the_reference_data_ship_in_the_package_with_their_sources():
    assert studies.DATA == PACKAGE / "studies" / "data"
    assert sorted(p.name for p in studies.DATA.glob("*.csv")) == sorted(DATA_FILES)
    readme = (studies.DATA / "README.md").read_text(encoding="utf-8")
    for name in DATA_FILES:
        head = (studies.DATA / name).read_text(encoding="utf-8").splitlines()[0]
        assert head.startswith("# ") and len(head) > 40, name  # the first comment names the source
        assert f"`{name}`" in readme, name
    ko = studies.read_data("koshizuka_oka_1996_front_pysph.csv")
    assert list(ko) == ["T", "Z"] and ko["T"][:3].tolist() == [0.0, 0.381, 0.769] and ko["Z"][-1] == 3.624


def test_mpsflow_data_is_read_first_and_the_package_copy_otherwise(tmp_path, monkeypatch):
    name = "koshizuka_oka_1996_front_pysph.csv"
    monkeypatch.delenv("MPSFLOW_DATA", raising=False)
    assert studies.data_file(name) == studies.DATA / name
    (tmp_path / name).write_text("# a local copy\nT,Z\n0,1\n1,2\n")
    monkeypatch.setenv("MPSFLOW_DATA", str(tmp_path))
    assert studies.data_file(name) == tmp_path / name
    assert studies.read_data(name)["Z"].tolist() == [1.0, 2.0]
    # a file the folder lacks comes from the package
    assert studies.data_file("morris1997_poiseuille_startup_analytic.csv") == studies.DATA / "morris1997_poiseuille_startup_analytic.csv"
    with pytest.raises(FileNotFoundError, match="no_such.csv"):
        studies.data_file("no_such.csv")


def test_no_path_outside_the_repository_in_the_package_or_the_tests():
    for folder in (PACKAGE, REPO / "python" / "mpsflow", REPO / "tests"):
        for path in sorted(folder.rglob("*.py")):
            text = path.read_text(encoding="utf-8")
            for bad in ("../shared", "shared/data", '"shared"', "parents[2]"):
                assert bad not in text or path.name == "test_layout.py", (path, bad)
