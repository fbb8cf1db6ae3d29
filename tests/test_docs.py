"""Docs: every code example in README.md and docs/**/*.md runs as written; the API reference
covers the public modules and names; docs/examples.md shows every shipped case in both forms; the
documentation site builds with warnings as errors (with the docs extra installed: .ci/docs).

The examples: each ```python block runs on its own in an empty folder (a fresh interpreter), each
```bash block with bash -e there (``mpsflow`` is this interpreter's ``python -m mpsflow``). A block
that is not to be run here (the install itself, CI's own command, a job needing a service) has a
mark with the reason on the line right before its fence: ``<!-- not run: compiles the engine -->``;
one that runs longer than CI's examples should is marked ``<!-- slow: about a minute -->`` and runs
under ``pytest -m slow``. A ```python block followed by a line
"prints" and a ```text block must print that text exactly. Blocks of other languages (``text``,
``toml``) are shown, not run; a fence without a language is refused, so that no example goes
untested by accident."""

from __future__ import annotations

import importlib
import inspect
import os
import pathlib
import re
import subprocess
import sys
from dataclasses import dataclass
from typing import Optional

import mpsflow as mf
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
CONFIG = DOCS / "config" / "mkdocs.yml"
RUN = {"python", "bash"}
"""The languages whose blocks run."""
SHOWN = {"text", "toml"}
"""The languages whose blocks are only shown."""
MARK = re.compile(r"^<!-- not run: (.*\S.*) -->$")
SLOW = re.compile(r"^<!-- slow: (.*\S.*) -->$")
"""A block that runs, but longer than CI's examples should: under ``pytest -m slow``."""
SLOW_TIMEOUT = 600
TIMEOUT = 60
"""Seconds one example may take (they are meant to take a few)."""


@dataclass
class Block:
    page: pathlib.Path
    line: int  # 1-based line of the opening fence
    language: str
    code: str
    not_run: Optional[str]  # the reason, from the mark before the fence
    prints: Optional[str]  # the text the block must print, if the page shows it
    slow: Optional[str] = None  # the reason it runs under -m slow, from the mark before the fence

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(REPO)}:{self.line}"


def pages() -> list[pathlib.Path]:
    """README.md and every Markdown page under docs/."""
    return [REPO / "README.md"] + sorted(DOCS.rglob("*.md"))


def blocks(page: pathlib.Path) -> list[Block]:
    """The fenced code blocks of a page, in order."""
    lines = page.read_text(encoding="utf-8").splitlines()
    out: list[Block] = []
    k = 0
    while k < len(lines):
        if not lines[k].startswith("```"):
            k += 1
            continue
        start, language = k, lines[k][3:].strip()
        end = next((j for j in range(k + 1, len(lines)) if lines[j].startswith("```")), None)
        assert end is not None, f"{page}:{k + 1}: a fence that is never closed"
        before = next((lines[j].strip() for j in range(start - 1, -1, -1) if lines[j].strip()), "")
        mark, slow = MARK.match(before), SLOW.match(before)
        code = "\n".join(lines[start + 1 : end]) + "\n"
        out.append(Block(page, start + 1, language, code, mark.group(1) if mark else None, None, slow.group(1) if slow else None))
        k = end + 1
    # "prints" and a text block right after a python block: its expected output
    for a, b in zip(out, out[1:]):
        if a.language == "python" and b.language == "text":
            between = [s.strip() for s in lines[a.line + a.code.count("\n") : b.line - 1] if s.strip()]
            if between == ["prints"]:
                a.prints = b.code
    return out


ALL = [b for p in pages() for b in blocks(p)]
RUNNABLE = [b for b in ALL if b.language in RUN and b.not_run is None and b.slow is None]
LONG = [b for b in ALL if b.language in RUN and b.slow is not None]


def test_every_block_has_a_language_and_only_the_marked_ones_are_left_out():
    assert len(RUNNABLE) >= 25, len(RUNNABLE)  # the README, the usage page, the examples
    for b in ALL:
        assert b.language in RUN | SHOWN, f"{b.id}: a fence with language {b.language!r} (allowed: {sorted(RUN | SHOWN)})"
        if b.not_run is not None:
            assert b.language in RUN, f"{b.id}: a 'not run' mark before a {b.language} block, which never runs"
    # every mark stands right before a block (none left over from a block that moved)
    for page in pages():
        marked = {b.line for b in blocks(page) if b.not_run is not None}
        lines = page.read_text(encoding="utf-8").splitlines()
        count = sum(1 for s in lines if MARK.match(s.strip()))
        assert count == len(marked), f"{page.relative_to(REPO)}: {count} 'not run' marks, {len(marked)} before a block"
        assert "<!-- not run" not in "\n".join(s for s in lines if not MARK.match(s.strip())), f"{page}: a malformed mark"


def test_the_readme_keeps_the_quick_start_commands_and_ci_runs_the_test_command():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    for command in ("pip install . && mpsflow paper --medium gravel1", "pip install '.[test]' && python -m pytest && cargo test"):
        assert f"```bash\n{command}\n```" in readme, command
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert "pip install '.[test]' && python -m pytest && cargo test" in ci
    assert any(line.startswith("bash .ci/docs") for line in ci)
    assert len(readme.splitlines()) <= 250  # a front page; the rest is in docs/


@pytest.fixture(scope="module")
def shim(tmp_path_factory):
    """A folder with an ``mpsflow`` command that is this interpreter's ``python -m mpsflow``, so
    that the examples' commands run the code under test (installed or not)."""
    folder = tmp_path_factory.mktemp("bin")
    script = folder / "mpsflow"
    script.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m mpsflow "$@"\n')
    script.chmod(0o755)
    return folder


@pytest.mark.parametrize("block", RUNNABLE, ids=[b.id for b in RUNNABLE])
def test_the_example_runs_as_written(block, tmp_path, shim):
    run_block(block, tmp_path, shim, TIMEOUT)


@pytest.mark.slow
@pytest.mark.parametrize("block", LONG, ids=[b.id for b in LONG])
def test_the_long_example_runs_as_written(block, tmp_path, shim):
    run_block(block, tmp_path, shim, SLOW_TIMEOUT)


def run_block(block: Block, tmp_path: pathlib.Path, shim: pathlib.Path, timeout: int) -> None:
    """Runs a block in an empty folder with this interpreter's mpsflow; checks what it prints."""
    env = dict(os.environ, MPLBACKEND="Agg", PATH=f"{shim}{os.pathsep}{os.environ.get('PATH', '')}")
    package = str(pathlib.Path(mf.__file__).resolve().parents[1])  # the mpsflow under test
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package, os.environ.get("PYTHONPATH")) if p)
    if block.language == "python":
        (tmp_path / "example.py").write_text(block.code, encoding="utf-8")
        command = [sys.executable, "example.py"]
    else:
        command = ["bash", "-e", "-o", "pipefail", "-c", block.code]
    out = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, f"{block.id} failed:\n{block.code}\n--- stdout\n{out.stdout}\n--- stderr\n{out.stderr}"
    if block.prints is not None:
        assert out.stdout == block.prints, f"{block.id} printed\n{out.stdout}\nwhere the page says\n{block.prints}"


# ----------------------------------------------------------------------------- the API reference

API_MODULES = [
    "mpsflow",
    "mpsflow.scene",
    "mpsflow.simulation",
    "mpsflow.media",
    "mpsflow.cases",
    "mpsflow.errors",
    "mpsflow.scenefile",
    "mpsflow.probes",
    "mpsflow.output",
    "mpsflow.plots",
    "mpsflow.sweep",
    "mpsflow.checkpoint",
    "mpsflow.files",
    "mpsflow.constants",
    "mpsflow.studies",
    "mpsflow.studies.paper",
    "mpsflow.studies.stability",
    "mpsflow.studies.accuracy",
    "mpsflow.studies.lin1998",
]
"""The modules the API reference documents: the library and the studies; not the command line
(``mpsflow.cli``, ``mpsflow.commands``: ``mpsflow --help``), the progress bar's helper or the
benchmarks (``mpsflow.bench``: ``python -m mpsflow.bench --help``)."""
NOT_DOCUMENTED = {"mpsflow.cli", "mpsflow.commands", "mpsflow.progress", "mpsflow.bench", "mpsflow.studies.bench", "mpsflow.studies.peers"}


def _modules_in_the_package() -> set[str]:
    package = pathlib.Path(mf.__file__).resolve().parent
    names = set()
    for path in package.rglob("*.py"):
        parts = path.relative_to(package.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if not any(p.startswith("_") for p in parts) and "data" not in parts:
            names.add(".".join(parts))
    return names


def test_the_api_page_documents_every_public_module():
    directives = re.findall(r"^::: (\S+)$", (DOCS / "api.md").read_text(encoding="utf-8"), re.M)
    assert directives == API_MODULES
    found = {n for n in _modules_in_the_package() if not any(n == m or n.startswith(m + ".") for m in NOT_DOCUMENTED)}
    assert found == set(API_MODULES), found ^ set(API_MODULES)


def test_the_public_functions_have_docstrings_that_say_what_they_return():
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


# ----------------------------------------------------------------------------- the site


def _site(tmp_path: pathlib.Path) -> pathlib.Path:
    """The built site: $MPSFLOW_SITE (.ci/docs builds it first), or built here into tmp_path
    (strict) when mkdocs is installed (``pip install '.[docs]'``)."""
    given = os.environ.get("MPSFLOW_SITE")
    if given:
        return pathlib.Path(given)
    pytest.importorskip("mkdocstrings", reason="the docs extra is not installed (pip install '.[docs]'; CI: .ci/docs)")
    site = tmp_path / "site"
    out = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-f", str(CONFIG), "-d", str(site)],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    return site


def _public_names(module) -> list[str]:
    """What a module documents: its ``__all__``, or else the functions and classes it defines."""
    names = getattr(module, "__all__", None)
    if names is None:
        names = [
            n
            for n, v in vars(module).items()
            if not n.startswith("_") and (inspect.isfunction(v) or inspect.isclass(v)) and v.__module__ == module.__name__
        ]
    return list(names)


def test_the_site_has_every_page_and_an_entry_for_every_public_name(tmp_path):
    site = _site(tmp_path)
    for page in pages()[1:]:
        if page.parent == DOCS / "config":
            continue
        rel = page.relative_to(DOCS).with_suffix("")
        html = site / (rel.parent if rel.name == "index" else rel) / "index.html"
        assert html.exists(), html
    api = (site / "api" / "index.html").read_text(encoding="utf-8")
    for name in API_MODULES:
        assert f'id="{name}"' in api, name
    count = 0
    for name in API_MODULES[1:]:
        for member in _public_names(importlib.import_module(name)):
            assert f'id="{name}.{member}"' in api, f"{name}.{member}"
            count += 1
    assert count > 100, count
    assert ":class:<code>" not in api and ":func:<code>" not in api  # the roles reduced to the code they name
    # the options page: one row per option of the engine's schema
    options = (site / "options" / "index.html").read_text(encoding="utf-8")
    for o in mf.option_schema():
        assert f"<td><code>{o['name']}</code></td>" in options, o["name"]
