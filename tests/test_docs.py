"""Docs: docs/api.md is generated from the docstrings and up to date; docs/examples.md shows
every shipped case in both forms."""

import importlib
import importlib.util
import pathlib

import mpsflow as mf

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs"


def _make_api():
    spec = importlib.util.spec_from_file_location("make_api", DOCS / "make_api.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_api_reference_is_up_to_date():
    text = _make_api().render()
    assert (DOCS / "api.md").read_text(encoding="utf-8") == text, "docs/api.md is out of date: run python docs/make_api.py"


def test_api_reference_documents_the_public_functions_with_their_docstrings():
    text = (DOCS / "api.md").read_text(encoding="utf-8")
    for name in (
        "load(",
        "dump(",
        "shipped(",
        "sweep(",
        "plot_free_surface(",
        "write_snapshot(",
        "class `Recorder(",
        "class `Case(",
        "class `Simulation(",
    ):
        assert name in text, name
    assert " at 0x" not in text  # no memory addresses: the file is reproducible
    # every public function of the new modules has a docstring that says what it returns
    for module in (mf.scenefile, mf.output, mf.plots, mf.probes, importlib.import_module("mpsflow.sweep")):
        for name in module.__all__:
            obj = getattr(module, name)
            if callable(obj) and not isinstance(obj, type):
                assert obj.__doc__ and len(obj.__doc__) > 40, f"{module.__name__}.{name}"


def test_examples_show_every_shipped_case_from_python_and_the_command_line():
    text = (DOCS / "examples.md").read_text(encoding="utf-8")
    for name in mf.scenefile.shipped():
        assert f"mpsflow run {name}" in text, name
        assert f'scenefile.load("{name}")' in text, name
