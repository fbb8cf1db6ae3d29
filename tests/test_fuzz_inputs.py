"""Property-based tests of bad input: random invalid and edge values at every public entry point.

Each call must either succeed or raise an :class:`mpsflow.MpsError` (for bad values that is an
``InvalidParameterError``, also a ``ValueError``; a run that goes unstable raises ``UnstableError``)
— never a ``pyo3_runtime.PanicException``, a bare ``ValueError``/``TypeError``/``IndexError``/…,
a crash or a hang (each example has a deadline). ``TypeError`` is accepted only where Python itself
raises it for a wrong call signature (a missing or unknown argument of a Python function): these
tests always call with valid signatures, so a ``TypeError`` here is a bug — a wrong *value type*
(a string for a number, None for a box) must be an ``InvalidParameterError`` naming the parameter.

Scenes are kept tiny (spacing ≥ 0.02 m, few particles). The ``@example``s are the crashes these
tests found, kept as regressions (see each one's comment).
"""

from __future__ import annotations

import math
import os

import mpsflow as mf
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

# The default profile is derandomized (the same examples every run: no flaky CI); for a real fuzzing
# session run with HYPOTHESIS_PROFILE=fuzz (random, many more examples).
settings.register_profile(
    "default", max_examples=60, deadline=3000, derandomize=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much]
)
settings.register_profile(
    "fuzz",
    max_examples=int(os.environ.get("MPSFLOW_FUZZ_EXAMPLES", "1000")),
    deadline=5000,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
SETTINGS = settings(settings.get_profile(os.environ.get("HYPOTHESIS_PROFILE", "default")))
NAN, INF = float("nan"), float("inf")


def outcome(f, *args, **kwargs):
    """Calls ``f``: its result, or None if it raised an MpsError. Anything else fails the test
    (a PanicException is a BaseException, so it is caught here too)."""
    try:
        return f(*args, **kwargs)
    except mf.MpsError as e:
        assert str(e), "an error with a message"
        return None
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as e:  # noqa: BLE001 - the point of the test
        raise AssertionError(f"{getattr(f, '__qualname__', f)} raised {type(e).__module__}.{type(e).__name__}: {e}") from e


# --- strategies ---------------------------------------------------------------------------------
edge_floats = st.sampled_from([0.0, -0.0, -1.0, 1.0, NAN, INF, -INF, 1e300, -1e300, 1e-300, 5e-324, 1e308, 2.0**63])
numbers = st.one_of(edge_floats, st.floats(allow_nan=True, allow_infinity=True), st.integers(-(10**30), 10**30), st.booleans())
junk = st.one_of(
    st.none(),
    st.text(max_size=4),
    st.just([]),
    st.just(()),
    st.just({}),
    st.lists(st.floats(allow_nan=True), max_size=4),
    st.tuples(st.text(max_size=2)),
    st.just(object()),
    st.just(np.array([1.0, 2.0])),
    st.just(np.float64(0.03)),
    st.just(np.int64(2)),
)
anything = st.one_of(numbers, junk)


@st.composite
def mostly(draw, valid):
    """Mostly a value of ``valid``, one time in five anything at all: with several arguments, most
    examples then have one or two bad ones, and some none (and get past the validation)."""
    return draw(anything) if draw(st.integers(0, 4)) == 0 else draw(valid)


def coords(dim, lo=-0.3, hi=0.3):
    return st.lists(st.floats(lo, hi), min_size=dim, max_size=dim).map(tuple)


@st.composite
def valid_boxes(draw, dim, extent=0.3):
    lo = draw(coords(dim, -extent, extent))
    size = draw(st.lists(st.floats(0.02, extent), min_size=dim, max_size=dim))
    return mf.Box(lo, tuple(l + s for l, s in zip(lo, size)))


def box_like(dim):
    """Boxes of the scene's dimension, of the other one, far outside (huge, rejected by the
    particle-count limit), and values that are not boxes at all."""
    huge = st.sampled_from([1e4, 1e8, 1e300]).map(lambda s: mf.Box((-s,) * dim, (s,) * dim))
    return st.one_of(valid_boxes(dim), valid_boxes(dim), valid_boxes(5 - dim), huge, anything)


media = st.one_of(
    st.builds(mf.Medium, st.floats(0.05, 1.0), st.floats(0, 500), st.floats(0, 500)),
    st.sampled_from([mf.media.GRAVEL_1, mf.media.GLASS_BEADS, mf.media.FREE_WATER]),
    anything,
)


def tiny_scene(spacing=0.05, dim=2):
    scene = mf.Scene(spacing=spacing, dim=dim)
    if dim == 2:
        scene.add_tank(mf.Box((0, 0), (0.2, 0.2)))
        scene.add_water(mf.Box((0, 0), (0.1, 0.1)))
    else:
        scene.add_tank(mf.Box((0, 0, 0), (0.2, 0.1, 0.2)))
        scene.add_water(mf.Box((0, 0, 0), (0.1, 0.1, 0.1)))
    return scene


# --- shapes ---------------------------------------------------------------------------------------
@SETTINGS
@given(
    mostly(coords(2) | coords(3) | st.lists(numbers, max_size=4)),
    mostly(coords(2, 0.3, 1) | coords(3, 0.3, 1) | st.lists(numbers, max_size=4)),
)
@example(("a", "b"), (1, 1))  # was a bare ValueError from float("a")
@example([[0], [0]], (1, 1))  # was a bare TypeError
@example(None, (1, 1))  # was a bare TypeError
@example((-1e308, 0), (1e308, 1))  # finite corners, infinite size
def test_box(lo, hi):
    box = outcome(mf.Box, lo, hi)
    if box is not None:
        assert all(math.isfinite(v) for v in box.lo + box.hi) and all(h > l for l, h in zip(box.lo, box.hi))


@SETTINGS
@given(
    st.one_of(
        anything,
        st.lists(st.one_of(st.lists(numbers, max_size=3), anything), max_size=5),
        st.lists(coords(2), max_size=6),
        st.lists(st.lists(numbers, min_size=2, max_size=2), min_size=3, max_size=5),
    )
)
@example([(0, 0), (1,), (1, 1)])  # was an IndexError
@example([1, 2, 3])  # was a bare TypeError
@example(None)
def test_polygon(vertices):
    p = outcome(mf.Polygon, vertices)
    if p is not None:
        assert len(p.vertices) >= 3 and all(len(v) == 2 for v in p.vertices)


# --- scenes ---------------------------------------------------------------------------------------
@SETTINGS
@given(
    spacing=mostly(st.floats(0.02, 0.1)),
    dim=mostly(st.sampled_from([2, 3])),
    wall_layers=mostly(st.integers(1, 8)),
    free_surface=mostly(st.booleans()),
    fields=st.dictionaries(
        st.sampled_from(["shapes", "periodic", "domain", "zones", "inflow", "outflow"]),
        st.one_of(
            anything,
            st.lists(st.tuples(st.sampled_from(["water", "solid", "tank", "open_tank", "lava"]), box_like(2)), max_size=2),
            st.lists(st.one_of(st.none(), st.tuples(numbers, numbers), st.tuples(st.floats(-1, 0), st.floats(0.2, 1))), max_size=3),
            st.lists(st.tuples(box_like(2), media), max_size=2),
            st.dictionaries(st.sampled_from(["lo", "hi", "level", "axis", "position", "side"]), anything, max_size=6),
            st.builds(dict, axis=st.integers(-1, 3), position=numbers, side=st.sampled_from([-1.0, 1.0, 0.0])),
            st.builds(dict, lo=coords(2), hi=coords(2), level=numbers),
        ),
        max_size=3,
    ),
)
@example(spacing=0.05, dim=2.0, wall_layers=4, free_surface=True, fields={})  # was a TypeError ([None] * 2.0)
@example(spacing=0.05, dim=2, wall_layers=4, free_surface=True, fields={"shapes": "ab"})  # was accepted, failed in build
@example(spacing=0.05, dim=2, wall_layers=4, free_surface=True, fields={"outflow": {}})  # was a KeyError in Simulation
def test_scene_constructor(spacing, dim, wall_layers, free_surface, fields):
    scene = outcome(mf.Scene, spacing=spacing, dim=dim, wall_layers=wall_layers, free_surface=free_surface, **fields)
    if scene is not None:
        assert scene.spacing > 0 and scene.dim in (2, 3) and len(scene.periodic) == scene.dim
        if scene.shapes:
            outcome(lambda: mf.Simulation(scene, dt=1e-3).step(1))


@st.composite
def operations(draw, dim):
    """A random sequence of builder calls, valid and invalid."""
    ops = []
    for _ in range(draw(st.integers(1, 5))):
        kind = draw(st.sampled_from(["water", "wall", "tank", "zone", "reservoir", "outflow", "periodic", "domain"]))
        if kind == "water":
            ops.append(("add_water", (draw(box_like(dim)),), {}))
        elif kind == "wall":
            ops.append(("add_wall", (draw(box_like(dim)),), {}))
        elif kind == "tank":
            ops.append(("add_tank", (draw(box_like(dim)),), {"open_top": draw(st.one_of(st.booleans(), anything))}))
        elif kind == "zone":
            shape = draw(st.one_of(box_like(dim), st.builds(mf.Polygon, st.lists(coords(2), min_size=3, max_size=5))))
            ops.append(("add_porous_zone", (shape, draw(media)), {}))
        elif kind == "reservoir":
            ops.append(("add_reservoir", (draw(box_like(dim)), draw(st.one_of(numbers, st.floats(-0.5, 0.7)))), {}))
        elif kind == "outflow":
            ops.append(
                (
                    "add_outflow",
                    (draw(st.one_of(numbers, st.floats(-0.5, 0.5), junk)),),
                    {"side": draw(st.one_of(st.sampled_from(["left", "right"]), anything))},
                )
            )
        elif kind == "periodic":
            ops.append(
                (
                    "set_periodic",
                    (
                        draw(st.one_of(st.integers(-1, 3), anything)),
                        draw(st.one_of(st.floats(-0.5, 0.5), numbers, junk)),
                        draw(st.one_of(st.floats(-0.5, 0.8), numbers, junk)),
                    ),
                    {},
                )
            )
        else:
            ops.append(("set_domain", (draw(box_like(dim)),), {}))
    return ops


@SETTINGS
@given(st.data(), st.sampled_from([0.02, 0.03, 0.05]), st.sampled_from([2, 2, 3]))
@example(data=None, spacing=0.02, dim=2)  # fixed regressions below
def test_scene_builder_and_simulation(data, spacing, dim):
    if data is None:
        # a period of 1e12 m: the cell list asked for 1e13 cells (memory exhausted)
        s = mf.Scene(spacing=spacing, dim=2)
        s.set_periodic(0, 0.0, 1e12)
        s.add_water(mf.Box((0, 0), (0.2, 0.1)))
        outcome(lambda: mf.Simulation(s, dt=1e-3).step(2))
        # l0 = 1e-300 over a 1 m box: 1e600 lattice points, an overflow of the particle count
        outcome(lambda: mf.Scene(spacing=1e-300).add_water(mf.Box((0, 0), (1, 1))).build())
        return
    scene = mf.Scene(spacing=spacing, dim=dim)
    if data.draw(st.booleans()):  # start from a valid tank of water, then add to it
        scene.add_tank(mf.Box((0.0,) * dim, (0.2,) * dim))
        scene.add_water(mf.Box((0.0,) * dim, (0.1,) * dim))
    for name, args, kwargs in data.draw(operations(dim)):
        outcome(getattr(scene, name), *args, **kwargs)
    built = outcome(scene.build)
    if built is None:
        return
    assert built["positions"].shape[1] == dim and len(built["kinds"]) == len(built["positions"])
    sim = outcome(mf.Simulation, scene, dt=2e-3)
    if sim is not None:
        n0 = len(sim.positions)
        if n0 <= 6000:
            outcome(sim.step, 2)
        assert np.isfinite(sim.positions).all(), "the state stays finite (unstable steps are undone)"


# --- media ----------------------------------------------------------------------------------------
@SETTINGS
@given(
    porosity=mostly(st.floats(0, 1.2)),
    a=mostly(st.floats(-1, 1e3)),
    b=mostly(st.floats(-1, 1e3)),
    gamma=mostly(st.floats(-1, 2)),
    name=mostly(st.text(max_size=3)),
    d50=mostly(st.none() | st.floats(1e-5, 0.1)),
)
@example(porosity=5e-324, a=0.03, b=0.0, gamma=1.0, name="", d50=None)  # was accepted with C_r = inf
def test_medium(porosity, a, b, gamma, name, d50):
    m = outcome(mf.Medium, porosity, a, b, gamma=gamma, name=name, d50=d50)
    if m is not None:
        assert 0 < m.porosity <= 1 and m.a >= 0 and m.b >= 0 and math.isfinite(m.inertia_coefficient)


@SETTINGS
@given(
    d50=mostly(st.floats(1e-6, 0.5)),
    porosity=mostly(st.floats(0, 1)),
    law=mostly(st.sampled_from(list(mf.media.LAWS))),
    gamma=mostly(st.just(0.34)),
    nu=mostly(st.just(1e-6)),
    g=mostly(st.just(9.81)),
    alpha=mostly(st.none()),
    beta=mostly(st.none()),
    name=mostly(st.none()),
)
@example(d50=0.5, porosity=7e-227, law="ergun", gamma=0.34, nu=1e-6, g=9.81, alpha=None, beta=None, name=None)  # was a ZeroDivisionError
@example(d50=1e-300, porosity=0.4, law="sidiropoulou", gamma=0.34, nu=1e-6, g=9.81, alpha=None, beta=None, name=None)  # d50**-1.5 overflows
def test_medium_from_grain(d50, porosity, law, gamma, nu, g, alpha, beta, name):
    m = outcome(mf.Medium.from_grain, d50, porosity, law=law, gamma=gamma, nu=nu, g=g, alpha=alpha, beta=beta, name=name)
    if m is not None:
        assert isinstance(m, mf.Medium) and math.isfinite(m.a) and math.isfinite(m.b)


# --- simulation options ---------------------------------------------------------------------------
SCHEMA = mf.simulation.option_schema()
OPTIONS = [o["name"] for o in SCHEMA]  # the engine's options, from its schema
VALID = {
    **{o["name"]: st.sampled_from(o["allowed"]) for o in SCHEMA if o["type"] == "choice"},  # every name the schema allows
    "gradient_correction": st.booleans(),
    "gravity": st.lists(st.floats(-20, 20), min_size=2, max_size=2),
    "body_force": st.lists(st.floats(-5, 5), min_size=2, max_size=2),
    "threads": st.integers(0, 3),
    "cg_max_iterations": st.integers(1, 3000),
    "parallel_threshold": st.integers(0, 10**6),
}


def test_the_fuzzed_options_are_all_the_options():
    # the schema is what the engine accepts: an unknown name is refused with the schema's list
    with pytest.raises(mf.InvalidParameterError) as err:
        mf.Simulation(tiny_scene(), dt=1e-3, no_such_option=1)
    assert err.value.allowed == "one of " + ", ".join(OPTIONS)
    assert {o["name"] for o in SCHEMA if o["type"] == "choice"} <= set(VALID)


@SETTINGS
@given(
    dt=st.one_of(st.floats(1e-5, 5e-3), edge_floats, anything),
    options=st.dictionaries(
        st.one_of(st.sampled_from(OPTIONS), st.sampled_from(["no_such_option", "Density", ""])),
        st.one_of(anything, st.floats(-2, 10), st.floats(0, 1), st.sampled_from(["x", "", "min", "mic0"])),
        max_size=3,
    ),
    valid=st.data(),
)
@example(dt=1e300, options={}, valid=None)  # was a PanicException in the neighbour search (positions → ∞)
@example(dt=1e-3, options={"threads": 10**6}, valid=None)  # was a hang: a million threads started
@example(dt=1e-3, options={"number_density_radius": NAN}, valid=None)  # was a bare ValueError
@example(dt=1e-3, options={"laplacian_radius": INF}, valid=None)  # was an OverflowError
@example(dt=1e-3, options={"laplacian_radius": None}, valid=None)  # was a bare TypeError
@example(dt=1e-3, options={"formulation": 1}, valid=None)  # was a bare TypeError from the binding
@example(dt=1e-3, options={"gravity": "ab"}, valid=None)  # was a bare ValueError
@example(dt=1e-3, options={"cg_tolerance": 1e-300, "cg_max_iterations": 10**12}, valid=None)  # would run 1e12 CG iterations
@example(dt=True, options={}, valid=None)
def test_simulation_options(dt, options, valid):
    options = dict(options)
    if valid is not None and valid.draw(st.booleans()):
        key = valid.draw(st.sampled_from(sorted(VALID)))
        options[key] = valid.draw(VALID[key])
    sim = outcome(mf.Simulation, tiny_scene(), dt, **options)
    if sim is not None:
        assert sim.dt > 0 and sim.parameters["dt"] == sim.dt
        outcome(sim.step, 1)
        assert np.isfinite(sim.positions).all() and sim.steps in (0, 1)


# --- stepping and probes ----------------------------------------------------------------------------
_SIM = {}


def shared_sim():
    if "sim" not in _SIM:
        _SIM["sim"] = mf.Simulation(tiny_scene(0.02), dt=1e-3)
    return _SIM["sim"]


@SETTINGS
@given(n=st.one_of(st.integers(0, 2), st.integers(-(10**30), -1), st.just(2**64), st.just(10**30), anything))
@example(n=2**70)  # was an OverflowError
def test_step_arguments(n):
    # many steps are not an error, only slow
    assume(not (isinstance(n, (int, np.integer)) and not isinstance(n, bool) and 2 < n < 2**63))
    sim = shared_sim()
    before = sim.steps
    outcome(sim.step, n)
    valid = isinstance(n, (int, np.integer)) and not isinstance(n, bool) and 0 <= n <= 2
    assert sim.steps - before == (n if valid else 0)


@SETTINGS
@given(
    until=st.one_of(st.floats(0, 0.004), anything),
    every=mostly(st.none() | st.floats(1e-300, 0.01)),
    callback=mostly(st.none() | st.just(lambda sim: None)),
    progress=st.booleans(),
)
@example(until=0.002, every="a", callback=None, progress=False)  # was a bare TypeError
@example(until=-1e308, every=None, callback=None, progress=False)  # was an OverflowError (int(-inf))
@example(until=0.0, every=1e308, callback=None, progress=False)  # was an OverflowError (int(inf))
@example(until=0.002, every=None, callback="not callable", progress=False)  # was a TypeError after the first chunk
def test_run_arguments(until, every, callback, progress):
    sim = shared_sim()
    if isinstance(until, float) and 0 <= until <= 0.004:
        until = sim.time + until  # a short run from where the shared simulation is
    elif isinstance(until, (int, float)) and not isinstance(until, bool) and math.isfinite(until) and until > sim.time + 0.004:
        until = -until  # a long run is not an error, only slow: keep it short
    outcome(sim.run, until, progress=progress, every=every, callback=callback)
    assert np.isfinite(sim.positions).all()


@SETTINGS
@given(
    x=mostly(st.floats(-0.1, 0.3)),
    axis=mostly(st.integers(-1, 3)),
    width=mostly(st.none() | st.floats(0, 0.2)),
    bin=mostly(st.none() | st.floats(1e-9, 0.1)),
)
@example(x=0.05, axis=0, width=None, bin=1e-300)  # was a PanicException (index out of bounds)
@example(x=0.05, axis=5, width=None, bin=None)  # was a PanicException (matrix index out of bounds)
@example(x=0.05, axis=-1, width=None, bin=None)  # was an OverflowError
@example(x="a", axis=0, width=None, bin=None)  # was a bare ValueError
def test_probe_arguments(x, axis, width, bin):
    sim = shared_sim()
    profile = outcome(sim.velocity_profile, x, axis=axis, width=width, bin=bin)
    if profile is not None:
        z, u = profile
        assert len(z) == len(u)
    outcome(sim.mean_velocity, x, axis=axis, width=width)
    front = outcome(sim.surge_front, axis=axis)
    if front is not None:
        assert 0 <= axis < sim.dim


# --- cases ------------------------------------------------------------------------------------------
def maybe(valid):
    return st.one_of(valid, valid, anything)


CASES = {
    "hydrostatic_tank": dict(
        spacing=st.floats(0.02, 0.05), depth=st.floats(0.05, 0.2), width=st.floats(0.1, 0.3), dt=st.floats(1e-4, 2e-3)
    ),
    "dam_break": dict(
        spacing=st.floats(0.03, 0.06),
        dt=st.none() | st.floats(1e-4, 2e-3),
        dim=st.sampled_from([2, 3]),
        depth=st.none() | st.floats(0.06, 0.12),
    ),
    "poiseuille": dict(
        spacing=st.sampled_from([5e-5, 1e-4]),
        width=st.floats(5e-4, 1.5e-3),
        body_force=st.floats(-1e-3, 1e-3),
        viscosity=st.floats(1e-7, 1e-5),
        dt=st.floats(1e-4, 1e-3),
        period=st.integers(1, 16),
    ),
    "porous_channel": dict(
        medium=media, hydraulic_gradient=st.floats(-1, 1), spacing=st.floats(0.02, 0.05), cells=st.integers(1, 12), dt=st.floats(1e-4, 2e-3)
    ),
    "brinkman_channel": dict(
        medium=media,
        hydraulic_gradient=st.floats(-1, 1),
        spacing=st.sampled_from([5e-5, 1e-4]),
        width=st.floats(5e-4, 1.5e-3),
        viscosity=st.floats(1e-7, 1e-5),
        dt=st.floats(1e-4, 1e-3),
        period=st.integers(1, 16),
    ),
    "porous_dam_break": dict(medium=st.none() | media, spacing=st.floats(0.03, 0.06), dt=st.none() | st.floats(1e-4, 2e-3)),
    "paper_seepage": dict(
        medium=st.none() | media,
        h2=st.floats(0.0, 0.45),
        spacing=st.floats(0.02, 0.05),
        dt=st.floats(1e-4, 2e-3),
        inflow=st.sampled_from(["buffer", "reservoir", "pump"]),
        initial=st.sampled_from(["dupuit", "full", "empty"]),
        apron=st.floats(0.0, 0.2),
        outflow=st.none() | st.floats(-0.2, 0.1),
    ),
}


@settings(SETTINGS, max_examples=2 * SETTINGS.max_examples)
@given(name=st.sampled_from(sorted(CASES)), data=st.data())
@example(name="dam_break", data=None)  # spacing 0 was a ZeroDivisionError, NaN a bare ValueError
def test_cases(name, data):
    if data is None:
        for bad in (0, NAN, "a", None):
            outcome(mf.cases.dam_break, spacing=bad)
            outcome(mf.cases.porous_dam_break, spacing=bad)
        outcome(mf.cases.poiseuille, viscosity=0.0)  # was a ZeroDivisionError in sim.info
        outcome(mf.cases.seepage_results, shared_sim())  # was an AttributeError (no info)
        return
    kwargs = {}
    for key, valid in CASES[name].items():
        if data.draw(st.integers(0, 2)) == 0:
            kwargs[key] = data.draw(maybe(valid))
    if name in ("porous_channel", "brinkman_channel"):
        kwargs.setdefault("medium", mf.media.GRAVEL_1)
        kwargs.setdefault("hydraulic_gradient", 0.1)
    sim = outcome(getattr(mf.cases, name), **kwargs)
    if sim is not None:
        assert isinstance(sim.info, dict) and len(sim.positions) > 0
        if len(sim.positions) <= 6000:
            outcome(sim.step, 1)
        if name == "paper_seepage":
            assert isinstance(outcome(mf.cases.seepage_results, sim), (dict, type(None)))


@pytest.mark.parametrize("bad", [None, "scene", 3, mf.Box((0, 0), (1, 1))])
def test_simulation_needs_a_scene(bad):
    with pytest.raises(mf.InvalidParameterError, match="scene"):
        mf.Simulation(bad, dt=1e-3)
