"""The type stubs of the binding (python/mpsflow/_core.pyi) match the compiled module: every public
name the extension has is declared in the stub, and nothing declared there is missing from it.
The stubs are written by hand; this test is what keeps them in step with rust/python/src/lib.rs."""

from __future__ import annotations

import ast
import inspect
import pathlib

import mpsflow
from mpsflow import _core

STUB = pathlib.Path(mpsflow.__file__).with_name("_core.pyi")


def _stub_names() -> dict[str, set[str]]:
    """Top-level names of the stub → the public member names of each class (empty for functions)."""
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    names: dict[str, set[str]] = {}
    for node in tree.body:
        if _private(node):
            continue  # private helpers of the stub (e.g. the exceptions' bases): not published
        if isinstance(node, ast.ClassDef):
            names[node.name] = {n.name for n in node.body if isinstance(n, (ast.FunctionDef, ast.AnnAssign)) and not _private(n)}
            names[node.name] |= {n.target.id for n in node.body if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)}
        elif isinstance(node, ast.FunctionDef):
            names[node.name] = set()
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names[node.target.id] = set()
    return names


def _private(node: ast.AST) -> bool:
    return getattr(node, "name", "").startswith("_")


def _module_names() -> dict[str, set[str]]:
    names: dict[str, set[str]] = {}
    for name, obj in vars(_core).items():
        if name.startswith("_"):
            continue
        if inspect.isclass(obj):
            names[name] = {k for k in vars(obj) if not k.startswith("_")}
        else:
            names[name] = set()
    return names


def test_every_public_name_of_the_extension_is_in_the_stub():
    stub, module = _stub_names(), _module_names()
    missing = sorted(set(module) - set(stub))
    assert not missing, f"in mpsflow._core but not in _core.pyi: {missing}"
    for name, members in module.items():
        absent = sorted(members - stub[name])
        assert not absent, f"_core.{name} has members the stub does not declare: {absent}"


def test_the_stub_declares_nothing_the_extension_lacks():
    stub, module = _stub_names(), _module_names()
    extra = sorted(set(stub) - set(module))
    assert not extra, f"in _core.pyi but not in mpsflow._core: {extra}"
    for name, members in stub.items():
        if not inspect.isclass(getattr(_core, name)):
            continue
        ghost = sorted(members - module[name])
        assert not ghost, f"_core.pyi declares members of {name} the extension lacks: {ghost}"


def _stub_signatures() -> dict[str, list[str]]:
    """'Class.method' or 'function' → the stub's parameter names (without self)."""
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    out: dict[str, list[str]] = {}

    def params(f: ast.FunctionDef) -> list[str]:
        a = f.args
        names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs if x.arg != "self"]
        return names + ([f"**{a.kwarg.arg}"] if a.kwarg else [])

    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            out[node.name] = params(node)
        elif isinstance(node, ast.ClassDef):
            for f in node.body:
                decorated = isinstance(f, ast.FunctionDef) and any(getattr(d, "id", "") == "property" for d in f.decorator_list)
                if isinstance(f, ast.FunctionDef) and not decorated and not f.name.startswith("_"):
                    out[f"{node.name}.{f.name}"] = params(f)
    return out


def test_the_stub_signatures_name_the_parameters_of_the_extension():
    checked = 0
    for name, stub_params in _stub_signatures().items():
        obj = _core
        for part in name.split("."):
            obj = getattr(obj, part)
        try:
            sig = inspect.signature(obj)
        except (TypeError, ValueError):
            continue  # no text signature
        real = [("**" if p.kind is p.VAR_KEYWORD else "") + p.name for p in sig.parameters.values() if p.name != "self"]
        assert real == stub_params, f"{name}: extension {real}, stub {stub_params}"
        checked += 1
    assert checked >= 5  # pyo3 gives text signatures: the comparison must have run
