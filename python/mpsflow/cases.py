"""Ready-made reference cases. Each function returns a :class:`~mpsflow.Simulation` (its scene in
``sim.scene``, its geometry in ``sim.info``) with the reference's parameters as defaults."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Optional

from .constants import G
from .errors import invalid
from .media import Medium
from .scene import WALL, Box, Scene
from .simulation import Simulation

if TYPE_CHECKING:
    import numpy as np


def _check(
    positive: dict[str, Any], real: Optional[dict[str, Any]] = None, counts: Optional[dict[str, Any]] = None, optional: tuple[str, ...] = ()
) -> None:
    """The numeric arguments of a case: ``positive`` finite numbers > 0 (or None if named in
    ``optional``: the default), ``real`` finite numbers, ``counts`` integers ≥ 1 — else an
    InvalidParameterError naming one."""
    from .errors import invalid
    from .scene import _is_real

    for name, v in positive.items():
        if not ((v is None and name in optional) or (_is_real(v) and math.isfinite(v) and v > 0)):
            raise invalid(name, v, "a finite number > 0")
    for name, v in (real or {}).items():
        if not (_is_real(v) and math.isfinite(v)):
            raise invalid(name, v, "a finite number")
    for name, v in (counts or {}).items():
        if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
            raise invalid(name, v, "an integer ≥ 1")


def _courant_dt(spacing: float, speed: float, courant: float = 0.2) -> float:
    """Time step for a Courant number ``courant`` at the velocity scale ``speed``."""
    return courant * spacing / speed


def hydrostatic_tank(
    spacing: float = 0.01, depth: float = 0.2, width: float = 0.4, dt: float = 1e-3, packing: str = "square", **options: Any
) -> Simulation:
    """Water ``depth`` deep at rest in an open tank ``width`` wide (2-D). Exact: p = ρ g (H − z).
    ``packing``: the scene's lattice (:class:`~mpsflow.Scene`)."""
    _check(dict(spacing=spacing, depth=depth, width=width, dt=dt))
    scene = Scene(spacing=spacing, dim=2, packing=packing)
    scene.add_tank(Box((0, 0), (width, 2 * depth)))
    scene.add_water(Box((0, 0), (width, depth)))
    sim = Simulation(scene, dt=dt, **options)
    sim.info = {"depth": round(depth / spacing) * spacing, "width": width}
    return sim


def dam_break(
    spacing: float = 0.01, dt: float | None = None, dim: int = 2, depth: float | None = None, packing: str = "square", **options: Any
) -> Simulation:
    """Dam break in the Koshizuka & Oka (1996) geometry: a column L × 2L (L = 0.146 m, rounded to
    whole spacings) at the left wall of a tank 4L wide. In 3-D the column is ``depth`` deep between
    side walls (default 4 spacings). The front is ``sim.surge_front()``; nondimensionalise with
    ``sim.info['L']``: Z = x/L, T = t √(2g/L). ``packing``: the scene's lattice."""
    _check(dict(spacing=spacing, dt=dt, depth=depth), optional=("dt", "depth"))
    n = max(2, round(0.146 / spacing))
    L = n * spacing
    scene = Scene(spacing=spacing, dim=dim, packing=packing)
    # the tank is 3L high: the run-up on the far wall passes 2L after t √(2g/L) ≈ 4
    if dim == 2:
        scene.add_tank(Box((0, 0), (4 * L, 3 * L)))
        scene.add_water(Box((0, 0), (L, 2 * L)))
    else:
        d = 4 * spacing if depth is None else depth
        scene.add_tank(Box((0, 0, 0), (4 * L, d, 3 * L)))
        scene.add_water(Box((0, 0, 0), (L, d, 2 * L)))
    if dt is None:
        dt = _courant_dt(spacing, math.sqrt(2 * G * 2 * L))
    sim = Simulation(scene, dt=dt, **options)
    sim.info = {"L": L, "tank_width": 4 * L}
    return sim


def wall_impact(spacing: float = 0.02, height: float = 0.3, dt: float | None = None, packing: str = "square", **options: Any) -> Simulation:
    """Dam break in Buchner's (2002) geometry (wall-pressure data in mpsflow/studies/data): a water
    column ``height`` H high and 2H long at the left of a tank 5.366 H long (2.5 H high), 2-D. The
    surge hits the far wall, runs up, overturns and falls back. ``sim.info["probe"]`` holds the
    indices of the far wall's pressure-layer particles at 0.2 H (± l0), Buchner's pressure gauge;
    nondimensionalise with T = t √(g/H), P = p/(ρ g H). ``packing``: the scene's lattice."""
    _check(dict(spacing=spacing, height=height, dt=dt), optional=("dt",))
    H = height
    tank = round(5.366 * H / spacing) * spacing
    scene = Scene(spacing=spacing, dim=2, packing=packing)
    scene.add_tank(Box((0, 0), (tank, 2.5 * H)))
    scene.add_water(Box((0, 0), (2 * H, H)))
    if dt is None:
        dt = _courant_dt(spacing, math.sqrt(2 * G * H))
    sim = Simulation(scene, dt=dt, **options)
    x, kind = sim.positions, sim.kind
    # the pressure layer of the far wall (on the square lattice at tank + l0/2; on the hexagonal
    # one its sites alternate 0.27 and 0.80 l0 behind the face)
    gauge = (kind == WALL) & (x[:, 0] > tank) & (x[:, 0] < tank + spacing) & (abs(x[:, 1] - 0.2 * H) <= 1.01 * spacing)
    sim.info = {"H": H, "tank": tank, "probe": [int(i) for i in gauge.nonzero()[0]]}
    return sim


def _plate_channel(spacing: float, width: float, period: int) -> Scene:
    """Water between two plates at y = 0 and y = ``width``, periodic in x over ``period`` spacings.
    As in the paper's wall model the innermost wall layer sits on the boundary with zero velocity;
    the fluid fills the width/l0 − 1 rows in between."""
    scene = Scene(spacing=spacing, dim=2, free_surface=False)
    lx = period * spacing
    h = spacing / 2
    thick = scene.wall_layers * spacing
    scene.set_periodic(0, 0.0, lx)
    scene.add_wall(Box((0, -thick + h), (lx, h)))
    scene.add_wall(Box((0, width - h), (lx, width + thick - h)))
    scene.add_water(Box((0, h), (lx, width - h)))
    return scene


def poiseuille(
    spacing: float = 5e-5,
    width: float = 1e-3,
    body_force: float = 1e-4,
    viscosity: float = 1e-6,
    dt: float = 5e-4,
    period: int = 16,
    **options: Any,
) -> Simulation:
    """Start-up plane Poiseuille flow between no-slip plates at y = 0 and y = ``width``, periodic in
    x (``period`` spacings), driven by a body force, from rest (Morris et al. 1997 parameters).

    As in the paper's wall model, the innermost wall layer sits on the boundary (y = 0 and
    y = width) with zero velocity; the fluid fills the rows in between (width/l0 − 1 of them)."""
    _check(dict(spacing=spacing, width=width, viscosity=viscosity, dt=dt), dict(body_force=body_force), dict(period=period))
    scene = _plate_channel(spacing, width, period)
    options.setdefault("gravity", [0.0, 0.0])
    sim = Simulation(scene, dt=dt, viscosity=viscosity, body_force=[body_force, 0.0], **options)
    sim.info = {"width": width, "body_force": body_force, "viscosity": viscosity, "u_max": body_force * width**2 / (8 * viscosity)}
    return sim


def poiseuille_velocity(
    y: "np.ndarray", t: float, width: float = 1e-3, body_force: float = 1e-4, viscosity: float = 1e-6, terms: int = 200
) -> "np.ndarray":
    """Series solution of start-up plane Poiseuille flow (Morris et al. 1997, eqs. 21–22)."""
    import numpy as np

    y = np.asarray(y, dtype=float)
    L, F, nu = width, body_force, viscosity
    u = F / (2 * nu) * y * (L - y)
    for n in range(terms):
        k = 2 * n + 1
        u = u - 4 * F * L**2 / (nu * np.pi**3 * k**3) * np.sin(k * np.pi * y / L) * np.exp(-(k**2) * np.pi**2 * nu * t / L**2)
    return u


def porous_channel(
    medium: Medium,
    hydraulic_gradient: float,
    spacing: float = 0.01,
    cells: int = 12,
    dt: float = 1e-3,
    **options: Any,
) -> Simulation:
    """Uniform flow through a porous medium: a box of water ``cells`` spacings wide, periodic along
    both axes (2-D), filled with ``medium`` and driven by a body force g i along x (a hydraulic
    gradient i). Gravity is off (its effect is the body force). Exact steady filtration velocity
    ``medium.filtration_velocity(i)``; start-up du/dt = (n g/C_r)(i − a u − b u|u|)."""
    _check(
        dict(spacing=spacing, dt=dt, resistance_gravity=options.get("resistance_gravity", G)),
        dict(hydraulic_gradient=hydraulic_gradient),
        dict(cells=cells),
    )
    L = cells * spacing
    scene = Scene(spacing=spacing, dim=2, free_surface=False)
    scene.set_periodic(0, 0.0, L)
    scene.set_periodic(1, 0.0, L)
    scene.add_water(Box((0, 0), (L, L)))
    scene.add_porous_zone(Box((-spacing, -spacing), (L + spacing, L + spacing)), medium)
    g = options.get("resistance_gravity", G)
    options.setdefault("gravity", [0.0, 0.0])
    sim = Simulation(scene, dt=dt, body_force=[g * hydraulic_gradient, 0.0], **options)
    sim.info = {"medium": medium, "hydraulic_gradient": hydraulic_gradient, "g": g}
    return sim


def brinkman_channel(
    medium: Medium,
    hydraulic_gradient: float,
    spacing: float = 5e-5,
    width: float = 1e-3,
    viscosity: float = 1e-6,
    dt: float = 5e-4,
    period: int = 16,
    **options: Any,
) -> Simulation:
    """Brinkman–Forchheimer channel: the Poiseuille channel of :func:`poiseuille` filled with
    ``medium`` and driven by g i. Steady state: (ν/n) u'' = g (a u + b u|u| − i), u = 0 on the
    plates (the innermost wall layers, at y = 0 and y = width)."""
    _check(
        dict(spacing=spacing, width=width, viscosity=viscosity, dt=dt, resistance_gravity=options.get("resistance_gravity", G)),
        dict(hydraulic_gradient=hydraulic_gradient),
        dict(period=period),
    )
    scene = _plate_channel(spacing, width, period)
    h, lx = spacing / 2, period * spacing
    scene.add_porous_zone(Box((-spacing, h), (lx + spacing, width - h)), medium)
    g = options.get("resistance_gravity", G)
    options.setdefault("gravity", [0.0, 0.0])
    sim = Simulation(scene, dt=dt, viscosity=viscosity, body_force=[g * hydraulic_gradient, 0.0], **options)
    sim.info = {"medium": medium, "hydraulic_gradient": hydraulic_gradient, "width": width, "viscosity": viscosity, "g": g}
    return sim


def porous_dam_break(
    medium: Medium | None = None, spacing: float = 0.01, dt: float | None = None, packing: str = "square", **options: Any
) -> Simulation:
    """A dam break (Koshizuka & Oka geometry, 2-D) whose surge runs into a porous block: the
    column L × 2L at the left wall, a block of ``medium`` (default gravel 1 of the paper) from x = 2L
    to 3L and up to z = L on the floor of the 4L-wide, 4L-high tank. ``packing``: the scene's lattice."""
    _check(dict(spacing=spacing, dt=dt), optional=("dt",))
    from .media import GRAVEL_1

    medium = GRAVEL_1 if medium is None else medium
    n = max(2, round(0.146 / spacing))
    L = n * spacing
    scene = Scene(spacing=spacing, dim=2, packing=packing)
    scene.add_tank(Box((0, 0), (4 * L, 4 * L)))  # tall: the run-up on the far wall passes 3L
    scene.add_water(Box((0, 0), (L, 2 * L)))
    scene.add_porous_zone(Box((2 * L, -spacing), (3 * L, L)), medium)
    if dt is None:
        dt = _courant_dt(spacing, math.sqrt(2 * G * 2 * L))
    sim = Simulation(scene, dt=dt, **options)
    sim.info = {"L": L, "medium": medium, "block": (2 * L, 3 * L, L)}
    return sim


def lin1998_dam_break(spacing: float = 0.005, dt: float | None = None, **options: Any) -> Simulation:
    """Dam break through a porous dam of crushed rock, after Lin (1998, PhD thesis, Cornell Univ.;
    the facility of Liu et al. 1999, J. Waterw. Port Coast. Ocean Eng. 125(6):322–330), as olaFlow
    sets it up (``tutorials/CR35_dambreak``; the free surface measured at t = 0.35 … 1.95 s is in
    ``mpsflow/studies/data/lin1998_porous_dambreak_h0.35m_free_surface_olaflow.csv``). 2-D:

    * an open tank 0.89 m long and 0.58 m high;
    * the reservoir: water from x = 0 to 0.29 m up to h = 0.35 m, released at t = 0;
    * a porous dam of crushed rock from x = 0.30 to 0.59 m over the tank's whole height:
      n = 0.49, d50 = 15.9 mm, a = 0.023 s/m, b = 55.6 s²/m², γ = 0.34 (olaFlow's coefficients
      with KC → ∞, in mpsflow's form i = a u + b u|u|);
    * a thin layer of water over the floor from the reservoir's end to the far wall, in the dam
      and downstream of it: 0.022 m as the data's t = 0 outline gives it (0.0229 m at x = 0.294 m,
      0.0215 m at the far wall; olaFlow's own set-up fills 0.025 m), in whole rows (at least one).

    The reservoir's length and height and the layer's depth are rounded to whole spacings (the
    first two are exact at l0 = 10, 5 and 2.5 mm). ``dt`` defaults to the module's Courant rule
    (C = 0.2 at √(2 g h)). ``options`` go to the :class:`~mpsflow.Simulation` unchanged (a porous
    model, a formulation, …). ``sim.info``: ``h`` and ``reservoir`` (the water column's height and
    length used), ``layer`` (the thin layer's depth used), ``tank`` (length, height), ``dam`` (x
    from, x to), ``dam_height``, ``medium``."""
    _check(dict(spacing=spacing, dt=dt), optional=("dt",))
    tank_length, tank_height = 0.89, 0.58
    dam = (0.30, 0.59)
    # The dam's height: the data's header gives only its x extent (0.30 < x < 0.59 m), which is
    # olaFlow's porous zone, and in olaFlow's CR35 case that zone covers the tank's whole height.
    # So the dam here spans the full height. Nothing hangs on it: the water never rises above the
    # reservoir's 0.35 m (the highest measured point in the dam is 0.29 m, at t = 0.35 s), so any
    # dam taller than the water would give the same flow, and the full height needs no guess at
    # where a crest would be.
    rock = Medium(porosity=0.49, a=0.023, b=55.6, gamma=0.34, name="crushed rock (Lin 1998)", d50=0.0159)
    reservoir = max(1, round(0.29 / spacing)) * spacing
    h = max(1, round(0.35 / spacing)) * spacing
    layer = max(1, round(0.022 / spacing)) * spacing
    scene = Scene(spacing=spacing, dim=2)
    scene.add_tank(Box((0, 0), (tank_length, tank_height)))
    scene.add_water(Box((0, 0), (reservoir, h)))
    scene.add_water(Box((reservoir, 0), (tank_length, layer)))
    scene.add_porous_zone(Box((dam[0], -spacing), (dam[1], tank_height)), rock)
    if dt is None:
        dt = _courant_dt(spacing, math.sqrt(2 * G * h))
    sim = Simulation(scene, dt=dt, **options)
    sim.info = {
        "h": h,
        "reservoir": reservoir,
        "layer": layer,
        "tank": (tank_length, tank_height),
        "dam": dam,
        "dam_height": tank_height,
        "medium": rock,
    }
    return sim


def paper_seepage(
    medium: Medium | None = None,
    h2: float = 0.25,
    spacing: float = 0.01,
    dt: float = 1e-3,
    inflow: str = "buffer",
    apron: float = 0.1,
    dim: int = 2,
    width: float = 0.15,
    initial: str = "dupuit",
    outflow: float | None = None,
    packing: str = "square",
    **options: Any,
) -> Simulation:
    """The seepage box of Izumi & Mizuta (2018): a porous block L = 0.27 m long and 0.30 m high on
    a floor, filled with ``medium`` (default gravel 1). At its right face the water depth is held
    at ``h2``; the water leaves through the left face in a free outfall onto an apron ``apron``
    long and is removed past its end (or past ``x = outflow`` [m], e.g. −l0 to remove it as soon as
    it leaves the block, with no falling jet). ``initial``: the water in the block at t = 0 — "dupuit"
    (default): below the Dupuit parabola h(x) = √(h1² + (h2² − h1²) x/L) with h1 = 0.3 h2, close to
    the steady state, so that it is reached sooner; "full": up to h2 everywhere. L and h2 are
    rounded to whole spacings, as is the slab's width (exact at the paper's l0 = 0.01 m; ``sim.info`` has the values used).

    ``inflow``: "buffer" (default, the paper's form): moving inflow particles with given
    hydrostatic pressure and extrapolated velocity behind the right face (see
    :meth:`Scene.add_inflow`); "reservoir": a reservoir of free water 0.1 m long against the face,
    topped up to h2 (the experiment's form). ``dim`` 3 builds the experiment's slab ``width``
    (0.15 m) wide between side walls. Paper (Table 2): l0 = 0.01 m, Δt = 1e-3 s, r_e = 2.1 l0,
    γ = 0.34, β = 0.97. ``packing``: the scene's lattice (:class:`~mpsflow.Scene`; "hexagonal"
    with the buffer inflow only). Read results with :func:`seepage_results` or the probes of
    :mod:`mpsflow.probes` (``seepage_probes``)."""
    _check(dict(spacing=spacing, dt=dt, h2=h2, apron=apron, width=width))
    if outflow is not None:
        _check({}, real=dict(outflow=outflow))
    from .media import GRAVEL_1

    medium = GRAVEL_1 if medium is None else medium
    if inflow not in ("buffer", "reservoir"):
        raise invalid("inflow", inflow, "'buffer' (moving inflow particles, the paper) or 'reservoir'")
    if dim not in (2, 3):
        raise invalid("dim", dim, "2 or 3")
    if not (isinstance(h2, (int, float)) and 3 * spacing <= h2 <= 0.30):
        raise invalid("h2", h2, f"a depth from 3 spacings ({3 * spacing} m) to the block's height 0.30 m")
    # the block and the depth in whole spacings (exact at the paper's l0 = 0.01 m)
    L, height = round(0.27 / spacing) * spacing, 0.30
    h2 = round(h2 / spacing) * spacing
    width = max(2, round(width / spacing)) * spacing
    scene = Scene(spacing=spacing, dim=dim, packing=packing)
    thick = scene.wall_layers * spacing
    upstream = 0.1 if inflow == "reservoir" else scene.wall_layers * spacing
    right = L + upstream

    def box(lo: tuple[float, float], hi: tuple[float, float], y: tuple[float, float] = (0.0, width)) -> Box:
        return Box(lo, hi) if dim == 2 else Box((lo[0], y[0], lo[1]), (hi[0], y[1], hi[1]))

    scene.add_wall(box((-apron, -thick), (right + thick, 0), (-thick, width + thick)))  # floor and apron
    if dim == 3:
        scene.add_wall(box((-apron, 0), (right + thick, height + 0.1), (-thick, 0)))  # side walls
        scene.add_wall(box((-apron, 0), (right + thick, height + 0.1), (width, width + thick)))
    scene.add_porous_zone(box((0, 0), (L, height)), medium)
    if initial == "full":
        scene.add_water(box((0, 0), (L, h2)))
    elif initial == "dupuit":
        h1 = 0.3 * h2
        columns = int(round(L / spacing))
        for k in range(columns):
            x = (k + 0.5) * spacing
            h = max(spacing, round(math.sqrt(h1**2 + (h2**2 - h1**2) * x / L) / spacing) * spacing)
            scene.add_water(box((k * spacing, 0), ((k + 1) * spacing, h)))
    else:
        raise invalid("initial", initial, "'dupuit' (near the steady state) or 'full' (up to h2)")
    if inflow == "reservoir":
        scene.add_wall(box((right, 0), (right + thick, height + 0.1)))  # back wall of the reservoir
        scene.add_reservoir(box((L, 0), (right, height + 0.1)), level=h2)
    else:
        scene.add_inflow(x=L, level=h2, side="right", length=upstream, across=None if dim == 2 else (0.0, width))
    scene.add_outflow(x=-apron if outflow is None else outflow, side="left")
    if dim == 2:
        scene.set_domain(Box((-apron - 0.1, -thick - 0.3), (right + thick + 0.05, height + 0.4)))
    else:
        scene.set_domain(Box((-apron - 0.1, -thick - 0.01, -thick - 0.3), (right + thick + 0.05, width + thick + 0.01, height + 0.4)))
    sim = Simulation(scene, dt=dt, **options)
    sim.info = {"medium": medium, "L": L, "height": height, "h2": h2, "inflow": inflow, "dim": dim, "width": width, "initial": initial}
    return sim


def seepage_results(sim: Simulation) -> dict[str, float]:
    """The paper's outputs of the seepage box, measured now: depth h1 at the outflow end, hydraulic
    gradient i = (h2 − h1)/L, the mean filtration velocity (towards the outflow) at the middle
    section x = L/2 and at the outflow end (the first two spacings of the block), the discharge
    through the middle section, the Darcy velocity k_s i and the 1-D Forchheimer velocity of the
    medium at that gradient (see :func:`mpsflow.probes.seepage_probes`)."""
    info = getattr(sim, "info", None)
    if not (isinstance(sim, Simulation) and isinstance(info, dict) and {"L", "h2", "medium"} <= info.keys()):
        raise invalid("sim", type(sim).__name__, "a simulation made by mpsflow.cases.paper_seepage")
    from .probes import seepage_probes

    probes = seepage_probes(sim)
    i = probes["hydraulic_gradient"](sim)
    medium = sim.info["medium"]
    return {
        "h1": probes["h1"](sim),
        "hydraulic_gradient": i,
        "u_middle": probes["u_middle"](sim),
        "u_outflow_end": probes["u_outflow"](sim),
        "discharge": probes["discharge_middle"](sim),
        "u_darcy": medium.hydraulic_conductivity * i,
        "u_forchheimer": float(medium.filtration_velocity(i)) if i > 0 else 0.0,
    }
