"""Scenes: water blocks, walls and tanks on a particle lattice, described in metres."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np

from . import _core
from .errors import invalid
from .media import Medium

FLUID, WALL, DUMMY, INFLOW = 0, 1, 2, 3
"""Particle kinds, as in :attr:`Simulation.kind`."""


def _is_real(v: object) -> bool:
    """A real number (not a bool, not a string), finite or not."""
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _finite(name: str, v: Any, allowed: str = "a finite number") -> float:
    """``v`` as a float, or an :class:`InvalidParameterError` naming ``name``."""
    if not (_is_real(v) and math.isfinite(v)):
        raise invalid(name, v, allowed)
    return float(v)


def _coordinates(name: str, v: object, allowed: str) -> tuple[float, ...]:
    """A sequence of finite numbers as a tuple of floats."""
    if isinstance(v, (str, bytes)) or not hasattr(v, "__iter__"):
        raise invalid(name, v, allowed)
    items = tuple(v)
    if not all(_is_real(c) and math.isfinite(c) for c in items):
        raise invalid(name, v, allowed)
    return tuple(float(c) for c in items)


@dataclass(frozen=True)
class Box:
    """An axis-aligned box ``[lo, hi]`` in metres (2 or 3 coordinates; the last axis is vertical)."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]

    def __init__(self, lo: Sequence[float], hi: Sequence[float]) -> None:
        lo_t = _coordinates("Box", lo, "lo and hi: sequences of 2 or 3 finite numbers")
        hi_t = _coordinates("Box", hi, "lo and hi: sequences of 2 or 3 finite numbers")
        if len(lo_t) != len(hi_t) or len(lo_t) not in (2, 3):
            raise invalid("Box", (lo_t, hi_t), "lo and hi with 2 or 3 coordinates each")
        if not all(math.isfinite(v) for v in lo_t + hi_t):
            raise invalid("Box", (lo_t, hi_t), "finite coordinates")
        if not all(h > l for l, h in zip(lo_t, hi_t)):
            raise invalid("Box", (lo_t, hi_t), "hi > lo along every axis")
        object.__setattr__(self, "lo", lo_t)
        object.__setattr__(self, "hi", hi_t)

    @property
    def size(self) -> tuple[float, ...]:
        return tuple(h - l for l, h in zip(self.lo, self.hi))


@dataclass(frozen=True)
class Polygon:
    """A 2-D polygon given by its vertices (x, z) in metres, in order (for porous zones)."""

    vertices: tuple[tuple[float, float], ...]

    def __init__(self, vertices: Sequence[Sequence[float]]) -> None:
        allowed = "at least 3 vertices of 2 finite coordinates"
        if isinstance(vertices, (str, bytes)) or not hasattr(vertices, "__iter__"):
            raise invalid("Polygon", vertices, allowed)
        v = tuple(_coordinates("Polygon", p, allowed) for p in vertices)
        if len(v) < 3 or any(len(p) != 2 for p in v):
            raise invalid("Polygon", vertices, allowed)
        if not all(math.isfinite(c) for p in v for c in p):
            raise invalid("Polygon", vertices, "finite coordinates")
        object.__setattr__(self, "vertices", v)


@dataclass
class Scene:
    """What to simulate: particles on a lattice of spacing ``spacing`` (l0) in ``dim`` dimensions.

    Each particle stands for the cell of side l0 around it, and a box holds the particles whose
    cells lie inside it: a water box ``[lo, hi]`` holds particles at ``lo + (k + 1/2) l0`` for
    ``k < floor((hi - lo) / l0)`` along each axis, so boxes side by side never overlap. A tank's
    walls are the cells outside its interior, which they cover. A shape thinner than l0 along an
    axis holds no cell and is refused (an :class:`~mpsflow.InvalidParameterError` naming it by
    kind and index in :attr:`shapes`, e.g. ``water box 2``). Walls are ``wall_layers`` particles
    thick (one pressure layer plus dummy layers); the default 4 covers an effective radius of up
    to 4 l0 (the standard Laplacian radius is 3.1 l0).

    ``packing="hexagonal"`` (2-D) puts water and walls alike on one hexagonal lattice with one
    particle per l0² (rows 0.93 l0 apart, particles 1.07 l0 apart along a row, fitted to a periodic
    x-range), anchored at the origin; n0 and λ are then that lattice's. With
    ``pressure_model="constraint", constraint_weight="smooth"`` it is the packing under which a tank
    at rest stays at rest (the square lattice is not the densest arrangement at n0 and collapses).
    ``packing="fcc"`` (3-D) is its counterpart: the face-centred cubic lattice (cubic close
    packing, one particle per l0³, nearest neighbours 1.12 l0 apart), its close-packed layers
    horizontal (hexagonal layers 0.92 l0 apart, stacked ABC), no periodic axes. Under the same
    pressure model a 3-D tank on it does not collapse as on the cubic lattice, but it is not yet
    quiet: 7e-3 √(gH) after 3 s with ``dynamic_stabilisation=0.95`` (docs/stability/tank_instability.md).
    The hexagonal packing takes an inflow buffer (:meth:`add_inflow`: each row of the buffer
    keeps its place on the lattice), not a reservoir; the face-centred cubic one takes neither.

    Examples
    --------
    >>> scene = Scene(spacing=0.01, dim=2)
    >>> scene.add_tank(Box((0, 0), (0.4, 0.4)))          # open-top tank, walls outside the box
    >>> scene.add_water(Box((0, 0), (0.4, 0.2)))
    """

    spacing: float
    dim: int = 2
    wall_layers: int = 4
    free_surface: bool = True
    packing: str = "square"
    shapes: list[tuple[str, Box]] = field(default_factory=list)
    periodic: list[Optional[tuple[float, float]]] = field(default_factory=list)
    domain: Optional[Box] = None
    zones: list[tuple["Box | Polygon", Medium]] = field(default_factory=list)
    inflow: Optional[dict] = None
    outflow: Optional[dict] = None

    def __post_init__(self) -> None:
        if not (_is_real(self.spacing) and math.isfinite(self.spacing) and self.spacing > 0):
            raise invalid("spacing", self.spacing, "a finite particle spacing > 0 m")
        if not (isinstance(self.dim, (int, np.integer)) and not isinstance(self.dim, bool) and self.dim in (2, 3)):
            raise invalid("dim", self.dim, "2 or 3")
        if not (isinstance(self.wall_layers, (int, np.integer)) and not isinstance(self.wall_layers, bool) and 1 <= self.wall_layers <= 8):
            raise invalid("wall_layers", self.wall_layers, "an integer from 1 to 8")
        if not isinstance(self.free_surface, (bool, np.bool_)):
            raise invalid("free_surface", self.free_surface, "True or False")
        if not (isinstance(self.packing, str) and self.packing in ("square", "hexagonal", "fcc")):
            raise invalid("packing", self.packing, "'square' (the paper's lattice), 'hexagonal' (2-D) or 'fcc' (3-D)")
        if self.packing == "hexagonal" and self.dim != 2:
            raise invalid("packing", self.packing, "'square' or 'fcc' in 3-D (the hexagonal packing is 2-D)")
        if self.packing == "fcc" and self.dim != 3:
            raise invalid("packing", self.packing, "'square' or 'hexagonal' in 2-D (the face-centred cubic packing is 3-D)")
        self.spacing, self.dim, self.wall_layers = float(self.spacing), int(self.dim), int(self.wall_layers)
        self.free_surface = bool(self.free_surface)
        self._check_fields()

    def _check_fields(self) -> None:
        """The fields that the builder methods fill, when given to the constructor directly (as a
        checkpoint does): each as those methods would have made it."""
        for name in ("shapes", "periodic", "zones"):
            if not isinstance(getattr(self, name), (list, tuple)):
                raise invalid(name, getattr(self, name), "a list")
        shapes = []
        for item in self.shapes:
            if not (
                isinstance(item, (tuple, list))
                and len(item) == 2
                and isinstance(item[0], str)
                and item[0] in ("water", "solid", "tank", "open_tank", "inflow")
            ):
                raise invalid("shapes", item, "(what, Box) pairs with what 'water', 'solid', 'tank' or 'open_tank'")
            shapes.append((item[0], self._check(item[1])))
        self.shapes = shapes
        if not self.periodic:
            self.periodic = [None] * self.dim
        periodic = list(self.periodic)
        if len(periodic) != self.dim:
            raise invalid("periodic", self.periodic, f"{self.dim} entries, each None or (lo, hi)")
        self.periodic = [None] * self.dim
        for axis, p in enumerate(periodic):
            if p is not None:
                if not (isinstance(p, (tuple, list)) and len(p) == 2):
                    raise invalid("periodic", self.periodic, f"{self.dim} entries, each None or (lo, hi)")
                self.set_periodic(axis, *p)
        if self.domain is not None:
            self._check(self.domain)
        zones = list(self.zones)
        self.zones = []
        for zone in zones:
            if not (isinstance(zone, (tuple, list)) and len(zone) == 2):
                raise invalid("zones", zone, "(shape, Medium) pairs")
            self.add_porous_zone(*zone)
        if self.inflow is not None:
            buffer_keys = {"kind", "x", "level", "floor", "side", "length", "speed", "across"}
            if isinstance(self.inflow, dict) and self.inflow.get("kind") == "buffer":
                if not buffer_keys <= self.inflow.keys():
                    raise invalid("inflow", self.inflow, "None, a reservoir made by add_reservoir or a buffer made by add_inflow")
                f = self.inflow
                for name in ("x", "level", "floor", "length"):
                    if not (_is_real(f[name]) and math.isfinite(f[name])):
                        raise invalid(f"inflow.{name}", f[name], "a finite length in metres")
                if f["side"] not in ("right", "left") or not (f["speed"] is None or (_is_real(f["speed"]) and math.isfinite(f["speed"]))):
                    raise invalid("inflow", f, "side 'right' or 'left' and a finite speed or None")
            else:
                if not (isinstance(self.inflow, dict) and {"lo", "hi", "level"} <= self.inflow.keys()):
                    raise invalid("inflow", self.inflow, "None, a reservoir made by add_reservoir or a buffer made by add_inflow")
                region = self._check(Box(self.inflow["lo"], self.inflow["hi"]))
                self._check_level(region, self.inflow["level"])
        if self.outflow is not None:
            o = self.outflow
            if not (
                isinstance(o, dict)
                and o.keys() == {"axis", "position", "side"}
                and o["axis"] in range(self.dim)
                and o["side"] in (-1.0, 1.0)
                and _is_real(o["position"])
                and math.isfinite(o["position"])
            ):
                raise invalid("outflow", o, "None or an outflow made by add_outflow")

    def _check(self, box: Box) -> Box:
        if not isinstance(box, Box):
            raise invalid("box", box, f"an mpsflow.Box with {self.dim} coordinates")
        if len(box.lo) != self.dim:
            raise invalid("box", box, f"a Box with {self.dim} coordinates (the scene is {self.dim}-D)")
        return box

    def add_water(self, box: Box) -> "Scene":
        """Fills ``box`` with water particles at rest."""
        self.shapes.append(("water", self._check(box)))
        return self

    def add_wall(self, box: Box) -> "Scene":
        """Fills ``box`` with wall particles (a solid obstacle): its outer layer takes part in the
        pressure equation, the inner layers are dummies."""
        self.shapes.append(("solid", self._check(box)))
        return self

    def add_tank(self, interior: Box, open_top: bool = True) -> "Scene":
        """Walls ``wall_layers`` thick around the box ``interior`` (none along periodic axes)."""
        if not isinstance(open_top, (bool, np.bool_)):
            raise invalid("open_top", open_top, "True or False")
        self.shapes.append(("open_tank" if open_top else "tank", self._check(interior)))
        return self

    def add_porous_zone(self, shape: "Box | Polygon", medium: Medium) -> "Scene":
        """Fills ``shape`` (a Box, or in 2-D a Polygon) with a porous ``medium``: every particle in
        it takes the medium's porosity and Forchheimer coefficients (later zones win where zones
        overlap). Outside all zones the water is free (n = 1, a = b = 0)."""
        if not isinstance(medium, Medium):
            raise invalid("medium", medium, "an mpsflow.Medium (see mpsflow.media)")
        if isinstance(shape, Box):
            self._check(shape)
        elif isinstance(shape, Polygon):
            if self.dim != 2:
                raise invalid("shape", shape, "a Box (polygons are 2-D only)")
        else:
            raise invalid("shape", shape, "an mpsflow.Box or mpsflow.Polygon")
        self.zones.append((shape, medium))
        return self

    def add_reservoir(self, region: Box, level: float) -> "Scene":
        """The inflow: a reservoir of free water filling ``region`` up to ``level`` [m], held at that
        level — whenever the surface has dropped a spacing somewhere, water is added on top (the
        paper's experiment pours water in to keep h2 constant). Give it walls (``add_wall``) and
        an opening into the domain."""
        self._check(region)
        self._check_level(region, level)
        if self.inflow is not None:
            raise invalid("reservoir", "a second reservoir", "one per scene")
        water = Box(region.lo, region.hi[:-1] + (float(level),))
        self.add_water(water)
        self.inflow = {"kind": "reservoir", "lo": list(region.lo), "hi": list(region.hi), "level": float(level)}
        return self

    def add_inflow(
        self,
        x: float,
        level: float,
        floor: float = 0.0,
        side: str = "right",
        length: Optional[float] = None,
        speed: Optional[float] = None,
        across: Optional[tuple[float, float]] = None,
    ) -> "Scene":
        """The inflow of the paper: a buffer of moving inflow particles behind the face ``x``
        (on ``side``: "right" means behind x, the water flows towards −x), from ``floor`` up to
        ``level`` [m], the water level it holds at the face.

        Their pressure is given, hydrostatic from the level (``ρ g (level − z)``, what MPS water at
        rest carries below a surface at that level); their velocity is given, normal to the face: ``speed``
        [m/s] into the domain, or by default the mean normal velocity of the water just in front
        of each row (a zero-gradient outlet for the velocity, so the discharge is the flow's own).
        Particles that cross the face become water and are replaced at the back of the buffer, so
        the depth at the face stays at ``level``. ``length``: the buffer's thickness (default 4
        spacings, which covers the Laplacian radius 3.1 l0). In 3-D, ``across`` is the span
        ``(y0, y1)`` of the face along y (required). Give the buffer a floor (``add_wall``)."""
        l0 = self.spacing
        length = 4 * l0 if length is None else length
        for name, v in (("x", x), ("level", level), ("floor", floor), ("length", length)):
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise invalid(name, v, "a finite length in metres")
        if side not in ("right", "left"):
            raise invalid("side", side, "'right' (buffer at larger x, water flows to −x) or 'left'")
        if not level >= floor + 2 * l0:
            raise invalid("level", level, f"at least 2 spacings above the floor ({floor} m)")
        if not length >= 2 * l0:
            raise invalid("length", length, f"a buffer at least 2 spacings ({2 * l0} m) thick")
        if speed is not None and not (isinstance(speed, (int, float)) and math.isfinite(speed)):
            raise invalid("speed", speed, "a finite inflow speed in m/s, or None (extrapolated)")
        if self.inflow is not None:
            raise invalid("inflow", "a second inflow", "one inflow per scene")
        lo_x, hi_x = (x, x + length) if side == "right" else (x - length, x)
        if self.dim == 3:
            if across is None or len(across) != 2 or not (across[1] > across[0]):
                raise invalid("across", across, "(y0, y1) with y1 > y0: the face's span along y (3-D)")
            region = Box((lo_x, across[0], floor), (hi_x, across[1], level))
        else:
            region = Box((lo_x, floor), (hi_x, level))
        self.shapes.append(("inflow", region))
        self.inflow = {
            "kind": "buffer",
            "x": float(x),
            "level": float(level),
            "floor": float(floor),
            "side": side,
            "length": float(length),
            "speed": None if speed is None else float(speed),
            "across": None if across is None else [float(v) for v in across],
        }
        return self

    def _check_level(self, region: Box, level: Any) -> None:
        if not (_is_real(level) and region.lo[-1] + 2 * self.spacing <= level <= region.hi[-1]):
            raise invalid("level", level, f"a level inside the reservoir, at least 2 spacings above its floor ({region.lo[-1]} m)")

    def add_outflow(self, x: float, side: str = "left") -> "Scene":
        """Removes the water that passes the plane ``x`` towards ``side`` ("left": x smaller)."""
        if not (isinstance(side, str) and side in ("right", "left")):
            raise invalid("side", side, "'right' or 'left'")
        if not (_is_real(x) and math.isfinite(x)):
            raise invalid("x", x, "a finite coordinate in metres")
        self.outflow = {"axis": 0, "position": float(x), "side": -1.0 if side == "left" else 1.0}
        return self

    def set_periodic(self, axis: int, lo: float, hi: float) -> "Scene":
        """Makes ``axis`` periodic with period ``[lo, hi)``; shapes should span it."""
        if not (isinstance(axis, (int, np.integer)) and not isinstance(axis, bool) and 0 <= axis < self.dim):
            raise invalid("axis", axis, f"an axis index from 0 to {self.dim - 1}")
        if not (_is_real(lo) and _is_real(hi) and math.isfinite(hi - lo) and hi - lo >= 3 * self.spacing):
            raise invalid("periodic", (lo, hi), "finite bounds lo < hi at least 3 spacings apart")
        self.periodic[axis] = (float(lo), float(hi))
        return self

    def set_domain(self, box: Box) -> "Scene":
        """Sets the domain a particle must not leave (default: the particles' bounding box, one
        spacing wider, and as high again above it)."""
        self.domain = self._check(box)
        return self

    def description(self) -> dict[str, Any]:
        """The scene as plain data, the form the engine takes (mpsflow-core's ``SceneDescription``):
        ``spacing``, ``dim``, ``wall_layers``, ``free_surface``, ``packing``, ``shapes`` (``kind``,
        ``lo``, ``hi``), ``periodic`` (per axis None or [lo, hi]), ``domain`` (None or ``lo``,
        ``hi``), ``zones`` (``shape`` — a box or polygon — and ``medium``: porosity, a, b, gamma),
        ``inflow`` (None, a ``reservoir`` or a ``buffer``) and ``outflow``. Only the engine turns it
        into particles."""
        if not self.shapes:
            raise invalid("scene", "no shapes", "at least one water block (add_water)")

        def box(b: Box) -> dict[str, list[float]]:
            return {"lo": [float(v) for v in b.lo], "hi": [float(v) for v in b.hi]}

        zones = []
        for shape, medium in self.zones:
            region = (
                {"kind": "box", **box(shape)}
                if isinstance(shape, Box)
                else {"kind": "polygon", "vertices": [list(v) for v in shape.vertices]}
            )
            zones.append({"shape": region, "medium": {k: float(getattr(medium, k)) for k in ("porosity", "a", "b", "gamma")}})
        inflow: Optional[dict[str, Any]] = None
        f = self.inflow
        if f is not None and f["kind"] == "reservoir":
            inflow = {"kind": "reservoir", "lo": list(f["lo"]), "hi": list(f["hi"]), "level": f["level"]}
        elif f is not None:
            sign = 1.0 if f["side"] == "right" else -1.0
            inflow = {
                "kind": "buffer",
                "axis": 0,
                "face": f["x"],
                "side": sign,
                "length": f["length"],
                "level": f["level"],
                "speed": f["speed"],
            }
        outflow = None if self.outflow is None else {k: self.outflow[k] for k in ("axis", "position", "side")}
        return {
            "spacing": self.spacing,
            "dim": self.dim,
            "wall_layers": self.wall_layers,
            "free_surface": self.free_surface,
            "packing": self.packing,
            "shapes": [{"kind": what, **box(b)} for what, b in self.shapes],
            "periodic": [None if p is None else [float(p[0]), float(p[1])] for p in self.periodic],
            "domain": None if self.domain is None else box(self.domain),
            "zones": zones,
            "inflow": inflow,
            "outflow": outflow,
        }

    def build(self) -> dict[str, Any]:
        """The particles, as the engine makes them from :meth:`description`: ``positions`` (N, dim),
        ``kinds`` (N,), ``domain_lo``, ``domain_hi``, ``solids`` (M, 2 dim), ``lattice`` (the
        hexagonal packing's spacings (a, b), the face-centred cubic packing's nearest-neighbour distance (a,), or None)."""
        return _core.build_scene(self.description())
