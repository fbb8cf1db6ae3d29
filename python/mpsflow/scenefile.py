"""Scene files: a whole case — scene, numerics, run, probes, outputs — in one TOML file.

``load(path) -> Case`` reads one, ``dump(case, path)`` writes one, ``Case.simulation()`` builds
the :class:`~mpsflow.Simulation` and ``Case.run()`` runs it and writes its outputs (``mpsflow run
case.toml`` does the same from the command line). :func:`shipped` lists the cases that come with
the package (``python/mpsflow/scenes/*.toml``): they build the same particles as the functions of
:mod:`mpsflow.cases` at the arguments named in their ``[case.mirrors]`` table.

The format (every table but ``[scene]`` and ``numerics.dt`` optional)::

    format = 1

    [case]
    title = "Dam break"
    description = "..."
    mirrors = { function = "dam_break", arguments = { spacing = 0.01 } }  # provenance, see Case

    [scene]                     # mpsflow.Scene(spacing, dim, wall_layers, free_surface, packing)
    spacing = 0.01              # l0 [m]
    dim = 2
    wall_layers = 4
    free_surface = true
    domain = { lo = [-0.1, -0.1], hi = [0.7, 0.6] }         # Scene.set_domain
    outflow = { x = -0.1, side = "left" }                    # Scene.add_outflow
    inflow = { kind = "buffer", x = 0.27, level = 0.25, floor = 0.0, side = "right", length = 0.04 }
    # ^ Scene.add_inflow (optional keys speed, across), or Scene.add_reservoir:
    # inflow = { kind = "reservoir", lo = [...], hi = [...], level = 0.25 }

    [[scene.shapes]]            # in order: kind = "water" | "solid" | "tank" | "open_tank" | "inflow"
    kind = "open_tank"
    lo = [0.0, 0.0]
    hi = [0.6, 0.45]

    [[scene.zones]]             # porous zones, in order: box = {lo, hi} or polygon = [[x, z], ...]
    box = { lo = [0.3, -0.01], hi = [0.45, 0.15] }
    medium = "gravel_1"         # a Table-1 name (MEDIA), or a table:
    # medium = { porosity = 0.4, a = 66.7, b = 110, gamma = 0.34, name = "beads" }  (n = alias of porosity)
    # medium = { law = "ergun", d50 = 5e-4, porosity = 0.4 }                       (Medium.from_grain)

    [[scene.periodic]]          # Scene.set_periodic
    axis = 0
    lo = 0.0
    hi = 0.12

    [numerics]                  # Simulation(scene, dt, **options): dt [s] and any option
    dt = 1e-3
    formulation = "standard"
    # options may also sit in a table per group (OPTION_GROUPS), read as if flat:
    # [numerics.solver]
    # cg_tolerance = 1e-7

    [run]
    until = 1.0                 # end time [s]
    every = 0.01                # record probes every ... s of simulated time

    [[probes]]                  # kinds: mpsflow.probes.KINDS, parameters: its Probe.parameters
    name = "front"
    kind = "surge_front"

    [[probes]]
    name = "u_middle"
    kind = "mean_velocity"      # mpsflow.probes.MeanVelocity(x, axis, band, direction)
    x = 0.135
    direction = -1

    [output]
    folder = "dam_break-output" # relative to the working directory; `mpsflow run --out` overrides
    vtk_every = 0.05            # .vtu snapshots + particles.pvd every ... s (0: none)
    fluid_only = false          # snapshots of the fluid only
    csv = true                  # probe time series as <name>.csv
    plot = true                 # particles.png (coloured by speed) at the end

Anything unknown or out of range raises :class:`~mpsflow.InvalidParameterError` naming the key
path (``scene.shapes[1].hi``), the value and what is allowed.

Extending: a Scene field without its own entry here is written and read back as plain data
(numbers, strings, booleans, lists, tables); a new kind of inflow (``scene.inflow["kind"]``) is
written generically and is read back once it has an entry in :data:`INFLOW_KINDS` (its keys and
their types); a new probe kind is a class in :data:`mpsflow.probes.KINDS`.

A buffer inflow (:meth:`Scene.add_inflow`) is the ``[scene.inflow]`` table (``kind = "buffer"``)
and its particles an ``"inflow"`` shape, in the shapes' order, as ``Scene`` holds them; an
``"inflow"`` shape needs a buffer inflow.

TOML is read with the standard library's ``tomllib`` (Python ≥ 3.11) or its backport ``tomli``
(the same parser, a dependency on older Pythons); it is written by the small emitter here
(:func:`dumps_data`), enough for the plain data a case holds.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Optional, Sequence, Union

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python < 3.11 only
    import tomli as tomllib

from . import media as _media
from .errors import InvalidParameterError, invalid
from .media import Medium
from .probes import KINDS as PROBE_KINDS
from .probes import REQUIRED, Probe, make
from .scene import Box, Polygon, Scene
from .simulation import option_schema as _option_schema

if TYPE_CHECKING:
    from .simulation import Simulation

__all__ = [
    "Case",
    "OutputSettings",
    "RunResult",
    "load",
    "loads",
    "dump",
    "dumps",
    "from_dict",
    "dumps_data",
    "shipped",
    "MEDIA",
    "OPTIONS",
    "OPTION_GROUPS",
    "INFLOW_KINDS",
    "FORMAT",
]

FORMAT = 1
"""Version of the scene-file format written by :func:`dump` (key ``format``)."""

MEDIA: dict[str, Medium] = {
    "gravel_1": _media.GRAVEL_1,
    "gravel_2": _media.GRAVEL_2,
    "glass_beads": _media.GLASS_BEADS,
    "free_water": _media.FREE_WATER,
}
"""Media a scene file may name (``medium = "gravel_1"``): the paper's Table 1 and free water."""

OPTIONS: dict[str, Any] = {
    o["name"]: {"float": float, "int": int, "bool": bool, "vector": "vector"}.get(o["type"], tuple(o["allowed"] or ()))
    for o in _option_schema()
}
"""``Simulation(**options)`` keywords a ``[numerics]`` table may set, with their type: float,
int, bool, ``"vector"`` (one component per axis) or a tuple of the allowed strings. Read from the
engine's schema (:func:`mpsflow.simulation.option_schema`)."""

OPTION_GROUPS: dict[str, tuple[str, ...]] = {
    group: tuple(o["name"] for o in _option_schema() if o["group"] == group)
    for group in dict.fromkeys(o["group"] for o in _option_schema())
}
"""The options of each group: ``[numerics]`` may also hold them in a table per group
(``[numerics.solver]`` with ``cg_tolerance = 1e-7``), read as if written flat."""

INFLOW_KINDS: dict[str, dict[str, Any]] = {
    "reservoir": {"lo": "vector", "hi": "vector", "level": "float"},
    "buffer": {
        "x": "float",
        "level": "float",
        "floor": "float",
        "side": ("right", "left"),
        "length": "float",
        "speed": ("float", None),
        "across": ("floats", None),
    },
}
"""Inflow kinds a scene file may hold in ``[scene.inflow]``: kind → key → type (``"float"``,
``"int"``, ``"bool"``, ``"str"``, ``"vector"``, ``"floats"`` (a list of numbers) or a tuple of
the allowed strings); ``(type, None)`` marks an optional key, None when absent (TOML has no null,
so a None is not written). ``scene.inflow`` is stored as given: ``"reservoir"`` is
:meth:`Scene.add_reservoir`, ``"buffer"`` :meth:`Scene.add_inflow`; a table without a ``kind``
key is a reservoir."""

_SHAPES = ("water", "solid", "tank", "open_tank", "inflow")
_SCENE_KEYS = ("spacing", "dim", "wall_layers", "free_surface", "packing", "shapes", "zones", "periodic", "domain", "inflow", "outflow")


class _Missing:
    def __repr__(self) -> str:
        return "<missing>"


MISSING = _Missing()


# ----------------------------------------------------------------------------- validation
def _table(value: Any, path: str, allowed: Sequence[str], required: Sequence[str] = ()) -> dict:
    """``value`` as a table with keys among ``allowed`` and all of ``required``."""
    if not isinstance(value, dict):
        raise invalid(path, value, "a table")
    for key in value:
        if key not in allowed:
            where = f"[{path}]" if path else "the top level"
            raise invalid(f"{path}.{key}" if path else key, value[key], f"a key of {where}: {', '.join(allowed)}")
    for key in required:
        if key not in value:
            raise invalid(f"{path}.{key}" if path else key, MISSING, "required")
    return value


def _number(value: Any, path: str, what: str = "a finite number") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise invalid(path, value, what)
    return float(value)


def _positive(value: Any, path: str, what: str) -> float:
    x = _number(value, path, what)
    if x <= 0:
        raise invalid(path, value, what)
    return x


def _int(value: Any, path: str, what: str = "an integer") -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise invalid(path, value, what)
    return value


def _bool(value: Any, path: str) -> bool:
    if not isinstance(value, bool):
        raise invalid(path, value, "true or false")
    return value


def _str(value: Any, path: str, choices: Optional[Sequence[str]] = None) -> str:
    if not isinstance(value, str) or (choices is not None and value not in choices):
        raise invalid(path, value, "a string" if choices is None else "one of " + ", ".join(repr(c) for c in choices))
    return value


def _vector(value: Any, path: str, dim: int) -> list[float]:
    if not isinstance(value, list) or len(value) != dim:
        raise invalid(path, value, f"an array of {dim} numbers (the scene is {dim}-D)")
    return [_number(v, f"{path}[{k}]") for k, v in enumerate(value)]


def _floats(value: Any, path: str) -> list[float]:
    if not isinstance(value, list) or not value:
        raise invalid(path, value, "a non-empty array of numbers")
    return [_number(v, f"{path}[{k}]") for k, v in enumerate(value)]


def _typed(value: Any, path: str, kind: Any, dim: int) -> Any:
    if kind == "vector":
        return _vector(value, path, dim)
    if kind == "floats":
        return _floats(value, path)
    if kind in (float, "float"):
        return _number(value, path)
    if kind in (int, "int"):
        return _int(value, path)
    if kind in (bool, "bool"):
        return _bool(value, path)
    if kind in (str, "str"):
        return _str(value, path)
    if isinstance(kind, tuple):
        return _str(value, path, kind)
    raise TypeError(f"unknown type {kind!r} for {path}")  # a bug in the tables above


def _plain(value: Any, path: str) -> Any:
    """Plain data (numbers, strings, booleans, arrays and tables of them), checked recursively."""
    if isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return _number(value, path)
    if isinstance(value, list):
        return [_plain(v, f"{path}[{k}]") for k, v in enumerate(value)]
    if isinstance(value, dict):
        return {k: _plain(v, f"{path}.{k}") for k, v in value.items()}
    raise invalid(path, value, "plain data: numbers, strings, booleans, arrays and tables")


def _box(value: Any, path: str, dim: int) -> Box:
    t = _table(value, path, ("lo", "hi"), ("lo", "hi"))
    lo, hi = _vector(t["lo"], f"{path}.lo", dim), _vector(t["hi"], f"{path}.hi", dim)
    if not all(h > l for l, h in zip(lo, hi)):
        raise invalid(f"{path}.hi", t["hi"], f"hi > lo along every axis (lo = {lo})")
    return Box(lo, hi)


def _medium(value: Any, path: str) -> Medium:
    if isinstance(value, str):
        if value not in MEDIA:
            raise invalid(path, value, "a medium name: " + ", ".join(repr(m) for m in MEDIA) + ", or a table")
        return MEDIA[value]
    if isinstance(value, dict) and "law" in value:
        t = _table(value, path, ("law", "d50", "porosity", "gamma", "name", "alpha", "beta"), ("law", "d50", "porosity"))
        kwargs = {k: t[k] for k in ("gamma", "name", "alpha", "beta") if k in t}
        return _wrap(path, lambda: Medium.from_grain(t["d50"], t["porosity"], law=t["law"], **kwargs))
    t = _table(value, path, ("porosity", "n", "a", "b", "gamma", "name", "d50"), ("a", "b"))
    if ("porosity" in t) == ("n" in t):
        raise invalid(f"{path}.porosity", t.get("porosity", MISSING), "the porosity, given once (as porosity or n)")
    n = t["porosity"] if "porosity" in t else t["n"]
    kwargs = {k: t[k] for k in ("gamma", "name", "d50") if k in t}
    return _wrap(path, lambda: Medium(n, t["a"], t["b"], **kwargs))


def _wrap(path: str, build: Any) -> Any:
    """Calls ``build()``; an InvalidParameterError it raises is re-raised naming ``path``."""
    try:
        return build()
    except InvalidParameterError as e:
        name = f"{path}.{e.name}" if e.name else path
        raise InvalidParameterError(f"{path}: {e}", name, e.value, e.allowed) from None


def _scene(value: Any, path: str = "scene") -> Scene:
    extra = [f.name for f in dataclasses.fields(Scene) if f.name not in _SCENE_KEYS]
    t = _table(value, path, _SCENE_KEYS + tuple(extra), ("spacing",))
    spacing = _positive(t["spacing"], f"{path}.spacing", "a particle spacing > 0 m")
    dim = _int(t.get("dim", 2), f"{path}.dim", "2 or 3")
    if dim not in (2, 3):
        raise invalid(f"{path}.dim", dim, "2 or 3")
    wall_layers = _int(t.get("wall_layers", 4), f"{path}.wall_layers", "an integer from 1 to 8")
    free_surface = _bool(t.get("free_surface", True), f"{path}.free_surface")
    packing = t.get("packing", "square")
    if packing not in ("square", "hexagonal", "fcc"):
        raise invalid(f"{path}.packing", packing, '"square", "hexagonal" (2-D) or "fcc" (3-D)')
    scene = _wrap(path, lambda: Scene(spacing=spacing, dim=dim, wall_layers=wall_layers, free_surface=free_surface, packing=packing))
    for k, p in enumerate(_array(t.get("periodic", []), f"{path}.periodic")):
        q = f"{path}.periodic[{k}]"
        pt = _table(p, q, ("axis", "lo", "hi"), ("axis", "lo", "hi"))
        axis = _int(pt["axis"], f"{q}.axis", f"an axis index from 0 to {dim - 1}")
        lo, hi = _number(pt["lo"], f"{q}.lo"), _number(pt["hi"], f"{q}.hi")
        _wrap(q, lambda: scene.set_periodic(axis, lo, hi))
    if "domain" in t:
        box = _box(t["domain"], f"{path}.domain", dim)
        scene.set_domain(box)
    for k, s in enumerate(_array(t.get("shapes", []), f"{path}.shapes")):
        q = f"{path}.shapes[{k}]"
        st = _table(s, q, ("kind", "lo", "hi"), ("kind", "lo", "hi"))
        kind = _str(st["kind"], f"{q}.kind", _SHAPES)
        box = _box({"lo": st["lo"], "hi": st["hi"]}, q, dim)
        if kind == "water":
            scene.add_water(box)
        elif kind == "solid":
            scene.add_wall(box)
        elif kind == "inflow":  # the particles of a buffer inflow (checked with [scene.inflow] below)
            scene.shapes.append(("inflow", box))
        else:
            scene.add_tank(box, open_top=kind == "open_tank")
    for k, z in enumerate(_array(t.get("zones", []), f"{path}.zones")):
        q = f"{path}.zones[{k}]"
        zt = _table(z, q, ("box", "polygon", "medium"), ("medium",))
        if ("box" in zt) == ("polygon" in zt):
            raise invalid(f"{q}.box", zt.get("box", MISSING), "a zone with either box = {lo, hi} or polygon = [[x, z], ...]")
        if "box" in zt:
            shape: Union[Box, Polygon] = _box(zt["box"], f"{q}.box", dim)
        else:
            vertices = zt["polygon"]
            if not isinstance(vertices, list):
                raise invalid(f"{q}.polygon", vertices, "an array of [x, z] vertices")
            shape = _wrap(f"{q}.polygon", lambda: Polygon([_vector(v, f"{q}.polygon[{j}]", 2) for j, v in enumerate(vertices)]))
        medium = _medium(zt["medium"], f"{q}.medium")
        _wrap(q, lambda: scene.add_porous_zone(shape, medium))
    if "inflow" in t:
        scene.inflow = _inflow(t["inflow"], f"{path}.inflow", dim)
    buffers = [k for k, (what, _) in enumerate(scene.shapes) if what == "inflow"]
    buffer = scene.inflow is not None and scene.inflow.get("kind") == "buffer"
    if buffers and not buffer:
        raise invalid(f"{path}.shapes[{buffers[0]}].kind", "inflow", 'a shape of a buffer inflow: [scene.inflow] with kind = "buffer"')
    if buffer and len(buffers) != 1:
        raise invalid(
            f"{path}.shapes", f"{len(buffers)} inflow shapes", 'one shape of kind "inflow" (the buffer\'s particles, Scene.add_inflow)'
        )
    if buffer:  # the checks of Scene.add_inflow, and its shape is the buffer's region
        assert scene.inflow is not None
        made = Scene(spacing=spacing, dim=dim, wall_layers=wall_layers)
        _wrap(f"{path}.inflow", lambda: made.add_inflow(**{k: v for k, v in scene.inflow.items() if k != "kind"}))
        region, given = made.shapes[0][1], scene.shapes[buffers[0]][1]
        if not all(abs(a - b) <= 1e-9 for a, b in zip(region.lo + region.hi, given.lo + given.hi)):
            raise invalid(
                f"{path}.shapes[{buffers[0]}]",
                {"lo": list(given.lo), "hi": list(given.hi)},
                f"the buffer's region lo = {list(region.lo)}, hi = {list(region.hi)} (from [{path}.inflow])",
            )
    if "outflow" in t:
        ot = _table(t["outflow"], f"{path}.outflow", ("x", "side"), ("x",))
        x = _number(ot["x"], f"{path}.outflow.x")
        side = _str(ot.get("side", "left"), f"{path}.outflow.side", ("left", "right"))
        scene.add_outflow(x, side=side)
    for name in extra:
        if name in t:
            setattr(scene, name, _plain(t[name], f"{path}.{name}"))
    return scene


def _array(value: Any, path: str) -> list:
    if not isinstance(value, list):
        raise invalid(path, value, "an array of tables")
    return value


def _inflow(value: Any, path: str, dim: int) -> dict:
    if not isinstance(value, dict):
        raise invalid(path, value, "a table")
    kind = value.get("kind", "reservoir")
    _str(kind, f"{path}.kind", tuple(INFLOW_KINDS))
    spec = INFLOW_KINDS[kind]
    keys = tuple(spec) + ("kind",)
    optional = {k for k, t in spec.items() if isinstance(t, tuple) and len(t) == 2 and t[1] is None}
    _table(value, path, keys, tuple(k for k in spec if k not in optional))
    out: dict[str, Any] = {"kind": kind}  # Scene's inflow dicts always name their kind
    for key, v in value.items():  # the order of the file, as the dict was written
        if key != "kind":
            out[key] = _typed(v, f"{path}.{key}", spec[key][0] if key in optional else spec[key], dim)
    for key in spec:  # then the optional keys left out, as None (the order of Scene's dict)
        out.setdefault(key, None)
    return out


def _options(value: Any, path: str, dim: int) -> tuple[float, dict[str, Any]]:
    where = {}  # option -> its key path in the file
    if isinstance(value, dict):  # [numerics.<group>] tables: their options, as if written flat
        flat: dict[str, Any] = {}
        for key, v in value.items():
            if key in OPTION_GROUPS and key not in OPTIONS and isinstance(v, dict):
                for name, w in _table(v, f"{path}.{key}", OPTION_GROUPS[key]).items():
                    if name in value or name in flat:
                        raise invalid(f"{path}.{key}.{name}", w, "each option once (it is also given elsewhere in [numerics])")
                    flat[name], where[name] = w, f"{path}.{key}.{name}"
            else:
                flat[key] = v
        value = flat
    t = _table(value, path, ("dt",) + tuple(OPTIONS), ("dt",))
    dt = _positive(t["dt"], f"{path}.dt", "a finite time step > 0 s")
    options = {key: _typed(v, where.get(key, f"{path}.{key}"), OPTIONS[key], dim) for key, v in t.items() if key != "dt"}
    return dt, options


def _probes(value: Any, path: str, dim: int) -> list[Probe]:
    probes = []
    for k, p in enumerate(_array(value, path)):
        q = f"{path}[{k}]"
        if not isinstance(p, dict):
            raise invalid(q, p, "a table")
        kind = _str(p.get("kind", MISSING), f"{q}.kind", tuple(PROBE_KINDS))
        spec = PROBE_KINDS[kind].parameters
        _table(p, q, ("name", "kind") + tuple(spec), ("kind",) + tuple(k2 for k2, (_, d) in spec.items() if d is REQUIRED))
        params = {key: _typed(v, f"{q}.{key}", spec[key][0], dim) for key, v in p.items() if key not in ("name", "kind")}
        name = _probe_name(p.get("name", f"{kind}_{k}"), f"{q}.name")
        probes.append(_wrap(q, lambda: make(kind, name=name, **params)))
    names = [p.name for p in probes]
    for k, name in enumerate(names):
        if name in names[:k]:
            raise invalid(f"{path}[{k}].name", name, "a name no other probe has")
    return probes


def _probe_name(value: Any, path: str) -> str:
    name = _str(value, path)
    if not (name and all(c.isalnum() or c in "_-" for c in name)):
        raise invalid(path, name, "a non-empty name of letters, digits, '_' and '-' (it names a CSV file)")
    return name


# ----------------------------------------------------------------------------- the case
@dataclass
class OutputSettings:
    """What a run writes (the ``[output]`` table).

    Attributes
    ----------
    folder : str or None
        Output folder, relative to the working directory (None: ``<case name>-output``).
    vtk_every : float
        Interval between particle snapshots [s]; 0: none.
    fluid_only : bool
        Snapshots of the fluid particles only.
    csv : bool
        Probe time series as ``<probe name>.csv``.
    plot : bool
        ``particles.png`` (particles coloured by speed) at the end of the run.
    """

    folder: Optional[str] = None
    vtk_every: float = 0.0
    fluid_only: bool = False
    csv: bool = True
    plot: bool = False


@dataclass
class Case:
    """A whole case: the scene, the numerics, how long to run, what to measure and write.

    Attributes
    ----------
    scene : Scene
    dt : float
        Time step [s].
    options : dict
        Keywords for :class:`~mpsflow.Simulation` (see :data:`OPTIONS`).
    until : float or None
        End time of the run [s].
    every : float or None
        Interval at which probes are recorded [s] (None: ``until / 100``).
    probes : list of Probe
    output : OutputSettings
    name : str
        Short name (the file stem when loaded from a file).
    title, description : str
    mirrors : dict or None
        ``{"function": <name in mpsflow.cases>, "arguments": {...}}``: the case function this case
        reproduces (provenance; the tests check that both build the same particles for the
        shipped files). Set it to None when you change a case so that it no longer does.
    """

    scene: Scene
    dt: float
    options: dict[str, Any] = field(default_factory=dict)
    until: Optional[float] = None
    every: Optional[float] = None
    probes: list[Probe] = field(default_factory=list)
    output: OutputSettings = field(default_factory=OutputSettings)
    name: str = "case"
    title: str = ""
    description: str = ""
    mirrors: Optional[dict] = None

    def simulation(self) -> "Simulation":
        """A new :class:`~mpsflow.Simulation` of this case at t = 0. An invalid option named by
        the engine is reported as ``numerics.<option>``."""
        from .simulation import Simulation

        try:
            return Simulation(self.scene, dt=self.dt, **dict(self.options))
        except InvalidParameterError as e:
            if e.name in self.options or e.name == "dt":
                raise InvalidParameterError(f"numerics.{e}", f"numerics.{e.name}", e.value, e.allowed) from None
            raise

    def to_dict(self) -> dict[str, Any]:
        """The case as plain data, as written to TOML (and hashed by :func:`mpsflow.sweep`)."""
        data: dict[str, Any] = {"format": FORMAT}
        head: dict[str, Any] = {}
        if self.title:
            head["title"] = self.title
        if self.description:
            head["description"] = self.description
        if self.mirrors:
            head["mirrors"] = self.mirrors
        if head:
            data["case"] = head
        data["scene"] = _scene_data(self.scene)
        data["numerics"] = {"dt": float(self.dt), **{k: _plain_value(v) for k, v in self.options.items()}}
        run: dict[str, Any] = {}
        if self.until is not None:
            run["until"] = float(self.until)
        if self.every is not None:
            run["every"] = float(self.every)
        if run:
            data["run"] = run
        if self.probes:
            data["probes"] = [{"name": p.name, "kind": p.kind, **{k: _plain_value(v) for k, v in p.params.items()}} for p in self.probes]
        out = {k: v for k, v in dataclasses.asdict(self.output).items() if v is not None}
        if out != {k: v for k, v in dataclasses.asdict(OutputSettings()).items() if v is not None}:
            data["output"] = out
        return data

    def run(self, out: Optional[Union[str, Path]] = None, progress: bool = False, until: Optional[float] = None) -> "RunResult":
        """Runs the case from t = 0 to ``until`` (default: ``self.until``) and writes its outputs
        (probe CSVs, snapshots + .pvd, plot) to ``out`` (default: the case's output folder).

        Parameters
        ----------
        out : path, optional
            Output folder; default ``output.folder`` or ``<name>-output``.
        progress : bool
            Show a progress bar (tqdm).
        until : float, optional
            End time [s], overriding ``[run] until``.

        Returns
        -------
        RunResult
            The simulation, the recorder (probe series in ``recorder.series``), the folder.

        Raises
        ------
        InvalidParameterError
            If no end time is given here or in the case.
        UnstableError
            If the run goes unstable; what was recorded until then stays written, and the last
            good state is recorded (probes and a snapshot) before the error is raised.
        """
        from .output import Recorder

        end = self.until if until is None else until
        if end is None:
            raise invalid("run.until", None, "an end time in seconds (in [run] or as an argument)")
        end = _positive(end, "run.until", "an end time > 0 s")
        folder = Path(out if out is not None else (self.output.folder or f"{self.name}-output"))
        every = self.every if self.every is not None else end / 100
        sim = self.simulation()
        recorder = Recorder(
            folder, self.probes, vtk_every=self.output.vtk_every or None, csv=self.output.csv, fluid_only=self.output.fluid_only
        )
        recorder(sim)
        try:
            try:
                sim.run(until=end, progress=progress, every=every, callback=recorder)
            finally:
                recorder.finish(sim)  # the final state, or the last good one before a failure
        finally:
            if self.output.plot:
                from . import plots

                plots.plot_particles(sim, color="speed", path=folder / "particles.png")
        return RunResult(sim, recorder, folder)

    def __repr__(self) -> str:
        return f"Case({self.name!r}, {len(self.scene.shapes)} shapes, dt={self.dt!r}, until={self.until!r}, {len(self.probes)} probes)"


@dataclass
class RunResult:
    """What :meth:`Case.run` returns: the simulation at its final state, the recorder that wrote
    the outputs (probe series in ``recorder.series``, snapshots in ``recorder.snapshots``) and the
    output folder."""

    simulation: Any
    recorder: Any
    folder: Path


def _plain_value(v: Any) -> Any:
    """numpy scalars/arrays and tuples → plain Python values for TOML and JSON."""
    if hasattr(v, "tolist"):
        v = v.tolist()
    if isinstance(v, tuple):
        v = list(v)
    if isinstance(v, list):
        return [_plain_value(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _plain_value(x) for k, x in v.items()}
    return v


def _medium_data(m: Medium) -> Any:
    for name, known in MEDIA.items():
        if m == known:
            return name
    d: dict[str, Any] = {"porosity": m.porosity, "a": m.a, "b": m.b, "gamma": m.gamma}
    if m.name:
        d["name"] = m.name
    if m.d50 is not None:
        d["d50"] = m.d50
    return d


def _scene_data(scene: Scene) -> dict[str, Any]:
    d: dict[str, Any] = {
        "spacing": scene.spacing,
        "dim": scene.dim,
        "wall_layers": scene.wall_layers,
        "free_surface": bool(scene.free_surface),
    }
    if scene.packing != "square":
        d["packing"] = scene.packing
    if scene.domain is not None:
        d["domain"] = {"lo": list(scene.domain.lo), "hi": list(scene.domain.hi)}
    if scene.inflow is not None:  # None values (optional keys left out) are not written
        d["inflow"] = {k: _plain_value(v) for k, v in scene.inflow.items() if v is not None}
    if scene.outflow is not None:
        o = scene.outflow
        if set(o) != {"axis", "position", "side"} or o["axis"] != 0 or o["side"] not in (-1.0, 1.0):
            raise invalid("scene.outflow", o, "an outflow made by Scene.add_outflow (mpsflow.scenefile knows no other form yet)")
        d["outflow"] = {"x": float(o["position"]), "side": "left" if o["side"] < 0 else "right"}
    if scene.shapes:
        d["shapes"] = [{"kind": what, "lo": list(b.lo), "hi": list(b.hi)} for what, b in scene.shapes]
    zones = []
    for shape, medium in scene.zones:
        z: dict[str, Any] = {}
        if isinstance(shape, Box):
            z["box"] = {"lo": list(shape.lo), "hi": list(shape.hi)}
        else:
            z["polygon"] = [list(p) for p in shape.vertices]
        z["medium"] = _medium_data(medium)
        zones.append(z)
    if zones:
        d["zones"] = zones
    periodic = [{"axis": k, "lo": p[0], "hi": p[1]} for k, p in enumerate(scene.periodic) if p is not None]
    if periodic:
        d["periodic"] = periodic
    for f in dataclasses.fields(Scene):  # fields added to Scene later: written as plain data
        if f.name in _SCENE_KEYS:
            continue
        value = getattr(scene, f.name)
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default  # type: ignore[misc]
        if value != default and value is not None:
            d[f.name] = _plain_value(value)
    return d


def from_dict(data: Mapping[str, Any], name: str = "case") -> Case:
    """A :class:`Case` from plain data (a parsed scene file). Raises InvalidParameterError
    naming the key path of anything unknown or out of range."""
    t = _table(dict(data), "", ("format", "case", "scene", "numerics", "run", "probes", "output"), ("scene", "numerics"))
    if "format" in t and t["format"] != FORMAT:
        raise invalid("format", t["format"], f"{FORMAT} (the format this version of mpsflow reads)")
    head = _table(t.get("case", {}), "case", ("title", "description", "mirrors"))
    title = _str(head.get("title", ""), "case.title")
    description = _str(head.get("description", ""), "case.description")
    mirrors = None
    if "mirrors" in head:
        mt = _table(head["mirrors"], "case.mirrors", ("function", "arguments"), ("function",))
        mirrors = {
            "function": _str(mt["function"], "case.mirrors.function"),
            "arguments": _plain(mt.get("arguments", {}), "case.mirrors.arguments"),
        }
    scene = _scene(t["scene"])
    dt, options = _options(t["numerics"], "numerics", scene.dim)
    rt = _table(t.get("run", {}), "run", ("until", "every"))
    until = _positive(rt["until"], "run.until", "an end time > 0 s") if "until" in rt else None
    every = _positive(rt["every"], "run.every", "a recording interval > 0 s") if "every" in rt else None
    probes = _probes(t.get("probes", []), "probes", scene.dim)
    ot = _table(t.get("output", {}), "output", tuple(f.name for f in dataclasses.fields(OutputSettings)))
    output = OutputSettings(
        folder=_str(ot["folder"], "output.folder") if "folder" in ot else None,
        vtk_every=_number(ot.get("vtk_every", 0.0), "output.vtk_every", "an interval ≥ 0 s (0: no snapshots)"),
        fluid_only=_bool(ot.get("fluid_only", False), "output.fluid_only"),
        csv=_bool(ot.get("csv", True), "output.csv"),
        plot=_bool(ot.get("plot", False), "output.plot"),
    )
    if output.vtk_every < 0:
        raise invalid("output.vtk_every", output.vtk_every, "an interval ≥ 0 s (0: no snapshots)")
    return Case(scene, dt, options, until, every, probes, output, name, title, description, mirrors)


def loads(text: str, name: str = "case") -> Case:
    """A :class:`Case` from the text of a scene file."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InvalidParameterError(f"not a valid TOML file: {e}", "toml", "", "TOML (https://toml.io)") from None
    return from_dict(data, name=name)


def load(path: Union[str, Path]) -> Case:
    """Reads a scene file. ``path`` is a file, or the name of a shipped case (:func:`shipped`)
    such as ``"dam_break"`` when no such file exists.

    Returns
    -------
    Case
        Named after the file's stem.

    Raises
    ------
    FileNotFoundError
        If there is no such file and no shipped case of that name.
    InvalidParameterError
        For invalid TOML, unknown keys or bad values (the message names the key path).
    """
    p = Path(path)
    if not p.is_file():
        ships = shipped()
        if str(path) in ships:
            p = ships[str(path)]
        else:
            raise FileNotFoundError(f"no scene file {str(path)!r} (and no shipped case of that name: {', '.join(ships)})")
    return loads(p.read_text(encoding="utf-8"), name=p.stem)


def dumps(case: Union[Case, Scene], dt: Optional[float] = None, **kwargs: Any) -> str:
    """The scene-file text of a :class:`Case`, or of a Scene with ``dt`` and any Case fields
    (``options``, ``until``, ``every``, ``probes``, ``output``, ``title``, ...)."""
    if isinstance(case, Scene):
        if dt is None:
            raise invalid("dt", dt, "a time step in seconds (needed with a Scene)")
        case = Case(case, dt, **kwargs)
    elif dt is not None or kwargs:
        raise invalid("dt/kwargs", (dt, kwargs), "nothing besides a Case (they are for a Scene)")
    if not isinstance(case, Case):
        raise invalid("case", type(case).__name__, "an mpsflow.scenefile.Case or an mpsflow.Scene")
    label = (case.title or case.name).splitlines()[0] if (case.title or case.name).strip() else "case"
    header = f"# mpsflow scene file ({label})\n"
    return header + dumps_data(case.to_dict())


def dump(case: Union[Case, Scene], path: Union[str, Path], dt: Optional[float] = None, **kwargs: Any) -> Path:
    """Writes a scene file (atomically) for a :class:`Case`, or for a Scene with ``dt`` and any
    Case fields as keywords (e.g. ``dump(scene, "tank.toml", dt=1e-3, options={"formulation":
    "mps_basic"}, until=2.0)``). Returns the path."""
    from .files import atomic_write

    return atomic_write(path, dumps(case, dt, **kwargs))


def shipped() -> dict[str, Path]:
    """The cases shipped with the package: name → path of its TOML file, sorted by name."""
    folder = Path(__file__).resolve().parent / "scenes"
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


# ----------------------------------------------------------------------------- TOML writing
def _key(k: str) -> str:
    return k if k and all(c.isalnum() and c.isascii() or c in "_-" for c in k) else json.dumps(k, ensure_ascii=False)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }" if v else "{}"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} to TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def dumps_data(data: Mapping[str, Any]) -> str:
    """TOML text for plain data: top-level tables become ``[table]`` sections, arrays of tables
    inside them ``[[table.key]]``, other tables inline; None values are left out."""
    lines: list[str] = []

    def body(table: Mapping[str, Any], prefix: str) -> None:
        for k, v in table.items():
            if v is not None and not _is_table_array(v):
                lines.append(f"{_key(k)} = {_value(v)}")
        for k, v in table.items():
            if _is_table_array(v):
                for item in v:
                    lines.append("")
                    lines.append(f"[[{prefix}{_key(k)}]]")
                    for k2, v2 in item.items():
                        if v2 is not None:
                            lines.append(f"{_key(k2)} = {_value(v2)}")

    top = {k: v for k, v in data.items() if not isinstance(v, dict) and not _is_table_array(v)}
    for k, v in top.items():
        if v is not None:
            lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append("")
            lines.append(f"[{_key(k)}]")
            body(v, f"{_key(k)}.")
        elif _is_table_array(v):
            for item in v:
                lines.append("")
                lines.append(f"[[{_key(k)}]]")
                body(item, f"{_key(k)}.")
    return "\n".join(lines).lstrip("\n") + "\n"
