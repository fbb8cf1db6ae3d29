"""The package's metadata (pyproject.toml) against the binding's build (rust/python/Cargo.toml) and
CI: one minimum Python version everywhere (abi3 wheel, requires-python, classifiers), project
URLs, and CI building, installing and running the wheel (.ci/wheel, which checks the wheel's tag
and glibc symbols itself)."""

import pathlib
import re
import sys

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:
    tomllib = pytest.importorskip("tomli")

ROOT = pathlib.Path(__file__).resolve().parent.parent


def toml(path):
    return tomllib.loads((ROOT / path).read_text())


@pytest.fixture(scope="module")
def project():
    return toml("pyproject.toml")["project"]


def test_one_minimum_python_for_the_abi3_wheel_requires_python_and_classifiers(project):
    pyo3 = toml("rust/python/Cargo.toml")["dependencies"]["pyo3"]
    (abi3,) = [f for f in pyo3["features"] if f.startswith("abi3-py")]
    minimum = (3, int(abi3.removeprefix("abi3-py3")))
    assert project["requires-python"] == f">={minimum[0]}.{minimum[1]}"
    versions = [
        tuple(map(int, c.rsplit(" ", 1)[1].split(".")))
        for c in project["classifiers"]
        if re.fullmatch(r"Programming Language :: Python :: 3\.\d+", c)
    ]
    assert versions == sorted(versions) and versions[0] == minimum
    assert versions == [(3, m) for m in range(minimum[1], versions[-1][1] + 1)]  # no gap


def test_classifiers_name_the_license_and_the_project_urls_are_real_addresses(project):
    assert (ROOT / project["license"]["file"]).read_text().startswith("MIT License")
    assert "License :: OSI Approved :: MIT License" in project["classifiers"]
    urls = project["urls"]
    assert set(urls) == {"Homepage", "Documentation", "Repository", "Issues"}
    for name, url in urls.items():
        assert re.fullmatch(r"https://github\.com/[\w.-]+/[\w.-]+(/[\w./-]+)?", url), (name, url)
    assert urls["Issues"] == urls["Repository"] + "/issues"


def test_ci_builds_installs_and_runs_the_wheel_after_the_readme_test_command():
    (abi3,) = [f for f in toml("rust/python/Cargo.toml")["dependencies"]["pyo3"]["features"] if f.startswith("abi3-py")]
    lines = (ROOT / ".ci" / "run").read_text().splitlines()
    test_command = lines.index("pip install '.[test]' && python -m pytest && cargo test")
    # the line after it stops CI when it failed (set -e does not see a failing && list)
    assert lines[test_command + 1].startswith("[ $? -eq 0 ] || {") and "exit 1" in lines[test_command + 1]
    assert lines[test_command + 2].startswith("bash .ci/wheel")
    wheel = (ROOT / ".ci" / "wheel").read_text()
    # the tag .ci/wheel checks is the one the abi3 feature gives
    assert "--zig --compatibility manylinux_2_28" in wheel and f"cp{abi3.removeprefix('abi3-py')}-abi3-manylinux_2_28_x86_64" in wheel
    assert "command -v cargo" in wheel and 'pip install -q "$WHEEL"' in wheel
