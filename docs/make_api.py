"""Writes docs/api.md, the API reference of mpsflow, from the docstrings (inspect-based, no
sphinx): ``python docs/make_api.py`` (run it after changing a public docstring or signature;
``tests/test_docs.py`` fails while docs/api.md is out of date). ``--check`` only compares."""

from __future__ import annotations

import ast
import importlib
import inspect
import re
import sys
from pathlib import Path
from typing import Any

MODULES = [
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
]
"""The modules documented, in order."""

OUT = Path(__file__).resolve().parent / "api.md"


def _doc(obj: Any) -> str:
    doc = obj.__doc__
    return inspect.cleandoc(doc) if doc else ""


def _block(text: str) -> list[str]:
    return ["```text", text, "```", ""] if text else []


def _default(value: Any) -> str:
    text = repr(value)
    return re.sub(r" at 0x[0-9a-f]+", "", text)


def _written_annotations(obj: Any) -> dict[str, str]:
    """The annotations of a function (or of a class's ``__init__``, or a dataclass's fields) as
    written in the source, so the reference does not depend on how a Python version prints
    evaluated types. ``"return"`` holds the return annotation."""
    import textwrap

    target = obj.__init__ if inspect.isclass(obj) else obj
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(target)))
        fn = next(n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)))
    except (OSError, TypeError, StopIteration, SyntaxError):
        fn = None
    out: dict[str, str] = {}
    if fn is not None and (not inspect.isclass(obj) or fn.name == "__init__"):
        args = fn.args
        for a in args.posonlyargs + args.args + args.kwonlyargs + [x for x in (args.vararg, args.kwarg) if x]:
            if a.annotation is not None:
                out[a.arg] = ast.unparse(a.annotation)
        if fn.returns is not None:
            out["return"] = ast.unparse(fn.returns)
    elif inspect.isclass(obj):  # a dataclass: the field annotations of the class body
        try:
            body = ast.parse(textwrap.dedent(inspect.getsource(obj))).body[0].body  # type: ignore[attr-defined]
        except (OSError, TypeError, SyntaxError, IndexError, AttributeError):
            body = []
        for node in body:
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                out[node.target.id] = ast.unparse(node.annotation)
    return {k: v[1:-1] if len(v) > 1 and v[0] == v[-1] and v[0] in "'\"" else v for k, v in out.items()}


def _signature(obj: Any, drop_self: bool = False) -> str:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return "(...)"
    written = _written_annotations(obj)
    parts = []
    seen_kwonly = False
    params = list(sig.parameters.values())
    if drop_self and params and params[0].name in ("self", "cls"):
        params = params[1:]
    for k, p in enumerate(params):
        if p.kind is p.KEYWORD_ONLY and not seen_kwonly:
            if not any(q.kind is q.VAR_POSITIONAL for q in params[:k]):
                parts.append("*")
            seen_kwonly = True
        text = p.name
        if p.kind is p.VAR_POSITIONAL:
            text = "*" + text
        elif p.kind is p.VAR_KEYWORD:
            text = "**" + text
        if p.annotation is not p.empty:
            text += ": " + written.get(p.name, p.annotation if isinstance(p.annotation, str) else inspect.formatannotation(p.annotation))
        if p.default is not p.empty:
            text += " = " + _default(p.default)
        parts.append(text)
    out = "(" + ", ".join(parts) + ")"
    if "return" in written and not inspect.isclass(obj):
        out += " -> " + written["return"]
    return out


def _attribute_docs(module: Any) -> dict[str, str]:
    """Docstrings of module-level names: a string literal right after the assignment."""
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError):
        return {}
    docs: dict[str, str] = {}
    body = tree.body
    for node, after in zip(body, body[1:]):
        targets = []
        if isinstance(node, ast.Assign):
            targets = [t.id for t in node.targets if isinstance(t, ast.Name)]
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            targets = [node.target.id]
        if targets and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str):
            for t in targets:
                docs[t] = inspect.cleandoc(after.value.value)
    return docs


def _public(module: Any) -> list[str]:
    names = getattr(module, "__all__", None)
    if names is None:
        names = [
            n
            for n, v in vars(module).items()
            if not n.startswith("_") and (inspect.isfunction(v) or inspect.isclass(v)) and getattr(v, "__module__", None) == module.__name__
        ]
    return list(names)


def _class(cls: Any, lines: list[str]) -> None:
    lines += [f"### class `{cls.__name__}{_signature(cls)}`", ""]
    lines += _block(_doc(cls))
    for name, member in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(member, property):
            lines += [f"#### property `{cls.__name__}.{name}`", ""] + _block(_doc(member.fget) if member.fget else "")
        elif isinstance(member, (staticmethod, classmethod)):
            fn = member.__func__
            lines += [
                f"#### {type(member).__name__} `{cls.__name__}.{name}{_signature(fn, drop_self=isinstance(member, classmethod))}`",
                "",
            ]
            lines += _block(_doc(fn))
        elif inspect.isfunction(member):
            lines += [f"#### method `{cls.__name__}.{name}{_signature(member, drop_self=True)}`", ""] + _block(_doc(member))


def _cell(value: Any) -> str:
    text = "—" if value is None else (repr(value) if isinstance(value, str) else str(value))
    return text.replace("|", "\\|")


def _option_table() -> list[str]:
    """The options of ``Simulation(**options)``, from the engine's schema (one row each, in the
    order the engine applies them; 3-D defaults where they differ from 2-D)."""
    from mpsflow.simulation import option_schema

    three = {o["name"]: o for o in option_schema(3)}
    lines = [
        "### Options of `Simulation(scene, dt, **options)`",
        "",
        "From the engine's schema (`mpsflow.simulation.option_schema()`); defaults per `formulation` (2-D; 3-D where it differs).",
        "",
        "| option | group | type | allowed | standard | mps_basic | paper | what |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for o in option_schema(2):
        if o["type"] == "choice":
            allowed = ", ".join(f"'{n}'" + (f" ({w})" if w else "") for n, w in o["meanings"].items())
        else:
            allowed = o["allowed"]
        defaults = []
        for f, v in o["defaults"].items():
            v3 = three[o["name"]]["defaults"][f]
            defaults.append(_cell(v) + ("" if v3 == v or o["type"] == "vector" else f" (3-D: {_cell(v3)})"))
        doc = o["doc"] + (f" Only with {o['requires']}." if o["requires"] else "")
        cells = [f"`{o['name']}`", o["group"], o["type"], allowed.replace("|", "\\|"), *defaults, doc.replace("|", "\\|")]
        lines.append("| " + " | ".join(cells) + " |")
    return lines + [""]


def render() -> str:
    """The text of docs/api.md."""
    lines = [
        "# mpsflow API reference",
        "",
        "Generated from the docstrings by `python docs/make_api.py`; do not edit by hand.",
        "",
        "Modules: " + ", ".join(f"[`{m}`](#{m.replace('.', '')})" for m in MODULES),
        "",
    ]
    for name in MODULES:
        module = importlib.import_module(name)
        lines += [f"## {name}", ""]
        lines += _block(_doc(module))
        if name == "mpsflow.simulation":
            lines += _option_table()
        attributes = _attribute_docs(module)
        for member_name in _public(module):
            obj = getattr(module, member_name, None)
            if name == "mpsflow":
                # the package: list what it exports, documented in the modules below
                kind = (
                    "module"
                    if inspect.ismodule(obj)
                    else ("class" if inspect.isclass(obj) else ("function" if callable(obj) else "constant"))
                )
                where = obj.__name__ if inspect.ismodule(obj) else getattr(obj, "__module__", name)
                lines.append(f"- `mpsflow.{member_name}` ({kind}, from `{where}`)")
                continue
            if inspect.isclass(obj):
                _class(obj, lines)
            elif inspect.isfunction(obj):
                lines += [f"### function `{member_name}{_signature(obj)}`", ""] + _block(_doc(obj))
            elif inspect.ismodule(obj):
                continue
            else:
                value = _default(obj)
                shown = f" = {value}" if len(value) <= 100 else f" ({type(obj).__name__})"
                lines += [f"### `{member_name}`{shown}", ""] + _block(attributes.get(member_name, ""))
        if name == "mpsflow":
            lines.append("")
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv: list[str]) -> int:
    text = render()
    if "--check" in argv:
        same = OUT.exists() and OUT.read_text(encoding="utf-8") == text
        print("docs/api.md is up to date" if same else "docs/api.md is out of date: run python docs/make_api.py")
        return 0 if same else 1
    OUT.write_text(text, encoding="utf-8")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
