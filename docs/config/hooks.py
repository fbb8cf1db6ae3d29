"""mkdocs hooks of the documentation site (docs/config/mkdocs.yml).

- ``docs/options.md``: the line ``<!-- option table -->`` becomes the table of every option of
  ``Simulation(scene, dt, **options)``, read from the engine's schema (``mf.option_schema()``) at
  build time, so the page never lags the engine.
- The API reference: the docstrings are written for reading in a terminal (``help()``) with
  Sphinx-style roles (``:class:`~mpsflow.Scene```) and ``::`` before literal blocks; mkdocstrings
  shows those as written, so the roles are reduced to the code they name and ``::`` to ``:``.
"""

from __future__ import annotations

import re
from typing import Any

MARK = "<!-- option table -->"
ROLE = re.compile(r":(?:py:)?(?:class|func|meth|attr|mod|data|exc|obj|const):<code>(~?)([^<]+)</code>")


def _cell(value: Any) -> str:
    text = "—" if value is None else (repr(value) if isinstance(value, str) else str(value))
    return text.replace("|", "\\|")


def option_table() -> str:
    """The options of ``Simulation(**options)`` from the engine's schema, one row each in the
    order the engine applies them; 3-D defaults where they differ from 2-D."""
    from mpsflow.simulation import option_schema

    three = {o["name"]: o for o in option_schema(3)}
    lines = [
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
        cells = [f"`{o['name']}`", o["group"], o["type"], str(allowed).replace("|", "\\|"), *defaults, doc.replace("|", "\\|")]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def on_page_markdown(markdown: str, page: Any, **kwargs: Any) -> str:
    if MARK in markdown:
        markdown = markdown.replace(MARK, option_table())
    return markdown


def _role(match: "re.Match[str]") -> str:
    short, name = match.group(1), match.group(2)
    return f"<code>{name.rsplit('.', 1)[-1] if short else name}</code>"


def on_page_content(html: str, page: Any, **kwargs: Any) -> str:
    if page.file.src_uri == "api.md":
        html = ROLE.sub(_role, html).replace("::</p>", ":</p>")
    return html
