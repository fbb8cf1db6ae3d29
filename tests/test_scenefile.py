"""Scene files: shipped cases equal to the case functions, round trips, errors naming key paths."""

import copy

import mpsflow as mf
import numpy as np
import pytest
from mpsflow import scenefile as sf

SHIPPED = [
    "brinkman_channel",
    "dam_break",
    "hydrostatic_tank",
    "lin1998_dam_break",
    "paper_seepage",
    "poiseuille",
    "porous_channel",
    "porous_dam_break",
    "wall_impact",
]


def test_shipped_lists_a_file_for_every_case_function():
    from mpsflow.sweep import case_functions

    ships = sf.shipped()
    assert list(ships) == SHIPPED == sorted(case_functions())
    assert all(p.is_file() and p.suffix == ".toml" for p in ships.values())


def _mirror(case):
    args = dict(case.mirrors["arguments"])
    if "medium" in args:
        args["medium"] = sf.MEDIA[args["medium"]]
    return getattr(mf.cases, case.mirrors["function"])(**args)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_file_builds_the_particles_and_numerics_of_its_case_function(name):
    case = sf.load(name)
    sim = _mirror(case)
    ours = case.simulation()
    a, b = sim.scene.build(), case.scene.build()
    assert np.array_equal(a["kinds"], b["kinds"])
    assert a["positions"].shape == b["positions"].shape
    np.testing.assert_allclose(b["positions"], a["positions"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b["domain_lo"], a["domain_lo"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b["domain_hi"], a["domain_hi"], rtol=0, atol=1e-12)
    # zones, media, inflow, outflow, periodic axes: the same up to the rounding of decimal input
    zones_a, zones_b = sim.scene.description()["zones"], case.scene.description()["zones"]
    assert [z["medium"] for z in zones_a] == [z["medium"] for z in zones_b]
    assert [z["shape"]["kind"] for z in zones_a] == [z["shape"]["kind"] for z in zones_b]
    for za, zb in zip(zones_a, zones_b):
        ca = [v for key in ("lo", "hi", "vertices") for v in np.ravel(za["shape"].get(key, []))]
        cb = [v for key in ("lo", "hi", "vertices") for v in np.ravel(zb["shape"].get(key, []))]
        np.testing.assert_allclose(cb, ca, rtol=0, atol=1e-12)
    assert (sim.scene.inflow is None) == (case.scene.inflow is None)
    if sim.scene.inflow is not None:
        assert sim.scene.inflow.keys() == case.scene.inflow.keys()
        for key, value in sim.scene.inflow.items():
            if isinstance(value, str) or value is None:  # kind, side; optional keys left out
                assert case.scene.inflow[key] == value, key
            else:
                np.testing.assert_allclose(case.scene.inflow[key], value, rtol=0, atol=1e-12)
    assert sim.scene.outflow == case.scene.outflow
    assert sim.scene.periodic == case.scene.periodic
    assert sim.scene.free_surface == case.scene.free_surface
    assert ours.dt == sim.dt
    assert ours.parameters == sim.parameters
    assert ours.effects == sim.effects
    assert case.until is not None and case.until > 0 and case.title


def _full_scene():
    """A scene with every element: tank, solid, water, reservoir, outflow, domain, zones (box and
    polygon, media by name, by fields and from a grain law)."""
    scene = mf.Scene(spacing=0.02, dim=2, wall_layers=4)
    scene.add_tank(mf.Box((0, 0), (0.6, 0.4)), open_top=False)
    scene.add_wall(mf.Box((0.3, 0), (0.34, 0.1)))
    scene.add_water(mf.Box((0, 0), (0.2, 0.2)))
    scene.add_porous_zone(mf.Box((0.1, -0.02), (0.2, 0.1)), mf.media.GLASS_BEADS)
    scene.add_porous_zone(mf.Polygon([(0.4, 0), (0.6, 0), (0.6, 0.15)]), mf.Medium(0.35, 12.5, 40.0, gamma=0.2, name="rubble"))
    scene.add_porous_zone(mf.Box((0.0, 0.0), (0.05, 0.05)), mf.Medium.from_grain(d50=2e-3, porosity=0.38, law="van_gent"))
    scene.add_reservoir(mf.Box((0.44, 0.2), (0.6, 0.4)), level=0.3)
    scene.add_outflow(x=0.02, side="left")
    scene.set_domain(mf.Box((-0.2, -0.2), (0.8, 0.8)))
    return scene


OPTIONS = {
    "formulation": "mps_basic",
    "gravity": [0.0, -9.8],
    "viscosity": 1.5e-6,
    "collision": False,
    "cg_max_iterations": 400,
    "preconditioner": "ic0",
    "cg_tolerance": 1e-7,
}


def test_round_trip_builder_to_toml_to_scene_builds_identical_particles(tmp_path):
    scene = _full_scene()
    probes = [
        mf.probes.SurgeFront(name="front"),
        mf.probes.Pressure([0.1, 0.05], radius=0.03, name="p"),
        mf.probes.VelocityProfile(0.1, name="prof"),
        mf.probes.Discharge(0.2, band=0.04, direction=-1, name="q"),
        mf.probes.MeanVelocity(0.2, window="hat", name="u"),
        mf.probes.HydraulicGradient(0.3, mf.probes.Depth(0.05), 0.25, name="i"),
        mf.probes.SurfaceProfile([0.05, 0.15, 0.25], name="surface"),
    ]
    output = sf.OutputSettings(folder="here", vtk_every=0.1, fluid_only=True, csv=False, plot=True)
    path = sf.dump(
        scene, tmp_path / "full.toml", dt=7e-4, options=OPTIONS, until=0.5, every=0.01, probes=probes, output=output, title="all of it"
    )
    case = sf.load(path)
    a, b = scene.build(), case.scene.build()
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key]), key
    assert case.scene.shapes == scene.shapes
    assert case.scene.zones == scene.zones  # the media compare equal field by field, names included
    assert case.scene.description() == scene.description()  # what the engine is given
    assert case.scene.inflow == scene.inflow and case.scene.outflow == scene.outflow
    assert case.scene.domain == scene.domain and case.scene.periodic == scene.periodic
    assert case.dt == 7e-4 and case.options == OPTIONS
    assert (case.until, case.every, case.title, case.name) == (0.5, 0.01, "all of it", "full")
    assert [(p.name, p.kind, p.params) for p in case.probes] == [(p.name, p.kind, p.params) for p in probes]
    assert [type(p) for p in case.probes] == [type(p) for p in probes] and case.output == output
    # and the text is a fixed point: writing the loaded case gives the same file
    assert sf.dumps(case) == path.read_text()
    # identical options: the engine resolves them to the same parameters
    direct = mf.Simulation(scene, dt=7e-4, **copy.deepcopy(OPTIONS))
    assert case.simulation().parameters == direct.parameters


def test_round_trip_of_periodic_and_3d_scenes():
    flat = mf.cases.porous_channel(mf.media.GRAVEL_2, hydraulic_gradient=0.5, spacing=0.02, cells=6).scene
    deep = mf.cases.dam_break(spacing=0.04, dim=3).scene
    for scene in (flat, deep):
        case = sf.loads(sf.dumps(scene, dt=1e-3))
        a, b = scene.build(), case.scene.build()
        for key in a:
            assert np.array_equal(a[key], b[key]), key
        assert case.scene.periodic == scene.periodic and case.scene.zones == scene.zones


def test_an_inflow_of_a_new_kind_is_written_generically_and_read_once_registered(monkeypatch):
    scene = mf.Scene(spacing=0.02)
    scene.add_tank(mf.Box((0, 0), (0.4, 0.4)))
    scene.add_water(mf.Box((0, 0), (0.4, 0.1)))
    scene.inflow = {"kind": "particles", "lo": [0.0, 0.1], "hi": [0.04, 0.2], "velocity": [0.5, 0.0], "layers": 3}
    text = sf.dumps(scene, dt=1e-3)
    with pytest.raises(mf.InvalidParameterError) as e:
        sf.loads(text)
    assert e.value.name == "scene.inflow.kind" and "reservoir" in e.value.allowed
    monkeypatch.setitem(sf.INFLOW_KINDS, "particles", {"lo": "vector", "hi": "vector", "velocity": "vector", "layers": "int"})
    assert sf.loads(text).scene.inflow == scene.inflow
    with pytest.raises(mf.InvalidParameterError) as e:
        sf.loads(text.replace("layers = 3", "layers = 3, speed = 2"))
    assert e.value.name == "scene.inflow.speed"


def _buffer_scene(speed=None):
    scene = mf.Scene(spacing=0.02)
    scene.add_wall(mf.Box((-0.1, -0.08), (0.5, 0.0)))
    scene.add_water(mf.Box((0.0, 0.0), (0.3, 0.12)))
    scene.add_inflow(x=0.3, level=0.12, side="right", speed=speed)
    scene.add_outflow(x=-0.1, side="left")
    scene.set_domain(mf.Box((-0.2, -0.3), (0.5, 0.5)))
    return scene


def test_round_trip_of_a_buffer_inflow_and_its_inflow_shape():
    for speed in (None, 0.05):
        scene = _buffer_scene(speed)
        text = sf.dumps(scene, dt=1e-3)
        assert 'kind = "inflow"' in text and 'kind = "buffer"' in text
        assert ("speed" in text) == (speed is not None)  # None is left out (TOML has no null)
        case = sf.loads(text)
        assert case.scene.inflow == scene.inflow  # the optional keys back as None
        assert case.scene.shapes == scene.shapes
        assert case.scene.description()["inflow"] == scene.description()["inflow"]  # speed None: extrapolated
        a, b = scene.build(), case.scene.build()
        for key in a:
            assert np.array_equal(a[key], b[key]), key
        assert sf.dumps(case) == text
    text = sf.dumps(_buffer_scene(), dt=1e-3)
    start = text.index("inflow = {")
    no_inflow = text[:start] + text[text.index("\n", start) + 1 :]
    with pytest.raises(mf.InvalidParameterError) as e:
        sf.loads(no_inflow)  # an inflow shape without its buffer
    assert e.value.name == "scene.shapes[2].kind" and "buffer" in e.value.allowed
    with pytest.raises(mf.InvalidParameterError) as e:
        sf.loads(text.replace('side = "right"', 'side = "up"'))
    assert e.value.name == "scene.inflow.side" and "'left'" in e.value.allowed
    with pytest.raises(mf.InvalidParameterError) as e:
        sf.loads(text.replace("level = 0.12, ", ""))
    assert e.value.name == "scene.inflow.level" and e.value.allowed == "required"
    with pytest.raises(mf.InvalidParameterError) as e:
        sf.loads(text.replace("length = 0.08", "length = 0.1"))  # the shape no longer the buffer's region
    assert e.value.name == "scene.shapes[2]" and "hi = [0.4, 0.12]" in e.value.allowed
    with pytest.raises(mf.InvalidParameterError) as e:
        sf.loads(text.replace("length = 0.08", "length = 0.02"))  # checked as Scene.add_inflow checks it
    assert e.value.name == "scene.inflow.length" and "2 spacings" in e.value.allowed


def test_the_seepage_file_records_the_probes_of_seepage_probes():
    case = sf.load("paper_seepage")
    sim = mf.cases.paper_seepage()
    ours = {p.name: p for p in case.probes}
    for name, probe in mf.probes.seepage_probes(sim).items():
        mine = ours[name]
        assert type(mine) is type(probe) and mine.params.keys() == probe.params.keys(), name
        for key, value in probe.params.items():
            np.testing.assert_allclose(mine.params[key], value, rtol=0, atol=1e-12, err_msg=f"{name}.{key}")
        assert mine(sim) == pytest.approx(probe(sim), abs=1e-12, nan_ok=True)


BAD = [
    ("hi = [0.15, 0.3]", "hi = [-0.15, 0.3]", "scene.shapes[1].hi", "hi > lo"),
    ("hi = [0.15, 0.3]", "hi = [0.15, 0.3, 0.1]", "scene.shapes[1].hi", "2 numbers"),
    ('kind = "water"', 'kind = "lava"', "scene.shapes[1].kind", "'open_tank'"),
    ('kind = "water"', 'kind = "water"\ncolour = "blue"', "scene.shapes[1].colour", "kind, lo, hi"),
    ("dim = 2", "dim = 4", "scene.dim", "2 or 3"),
    ("spacing = 0.01", "spacing = -0.01", "scene.spacing", "> 0"),
    ("spacing = 0.01", "spacng = 0.01", "scene.spacng", "spacing"),
    ("dt = 0.0008243656113824966", "dt = 0", "numerics.dt", "> 0"),
    ("dt = 0.0008243656113824966", 'dt = 1e-3\nformulaton = "paper"', "numerics.formulaton", "formulation"),
    ("dt = 0.0008243656113824966", 'dt = 1e-3\nformulation = "papr"', "numerics.formulation", "'paper'"),
    ("dt = 0.0008243656113824966", "dt = 1e-3\ngravity = [0, -9.81, 0]", "numerics.gravity", "2 numbers"),
    ("dt = 0.0008243656113824966", 'dt = 1e-3\ncollision = "yes"', "numerics.collision", "true or false"),
    ("until = 0.5", 'until = "soon"', "run.until", "> 0"),
    ('kind = "surge_front"', 'kind = "surge"', "probes[0].kind", "'surge_front'"),
    ('kind = "free_surface"', 'kind = "velocity_profile"', "probes[1].x", "required"),
    ('kind = "surge_front"', 'kind = "surge_front"\nx = 0.3', "probes[0].x", "axis"),
    ("vtk_every = 0.05", "vtk_every = -1", "output.vtk_every", "≥ 0"),
    ("plot = true", "plot = true\nformat = 'png'", "output.format", "folder"),
    ("format = 1", "format = 2", "format", "1"),
    ("[case]", "[cases]", "cases", "scene"),
]


@pytest.mark.parametrize("old, new, name, allowed", BAD)
def test_bad_keys_and_values_raise_naming_the_key_path_value_and_what_is_allowed(old, new, name, allowed):
    text = sf.shipped()["dam_break"].read_text()
    assert old in text
    with pytest.raises(mf.InvalidParameterError) as e:
        sf.loads(text.replace(old, new, 1))
    assert e.value.name == name
    assert allowed in e.value.allowed
    assert str(e.value).startswith(name)


def test_media_by_name_fields_or_grain_law_and_their_errors():
    text = sf.shipped()["porous_dam_break"].read_text()
    case = sf.loads(text.replace('medium = "gravel_1"', "medium = { n = 0.4, a = 66.7, b = 110.0, name = 'beads' }"))
    assert case.scene.zones[0][1] == mf.Medium(0.4, 66.7, 110.0, name="beads")
    case = sf.loads(text.replace('medium = "gravel_1"', "medium = { law = 'ergun', d50 = 5e-4, porosity = 0.4 }"))
    assert case.scene.zones[0][1] == mf.Medium.from_grain(5e-4, 0.4, law="ergun")
    for medium, name, allowed in [
        ('"gravel_3"', "scene.zones[0].medium", "'gravel_1'"),
        ("{ porosity = 1.5, a = 1.0, b = 1.0 }", "scene.zones[0].medium.porosity", "(0, 1]"),
        ("{ law = 'darcy', d50 = 5e-4, porosity = 0.4 }", "scene.zones[0].medium.law", "'ergun'"),
        ("{ porosity = 0.4, n = 0.4, a = 1.0, b = 1.0 }", "scene.zones[0].medium.porosity", "given once"),
        ("{ porosity = 0.4, a = 1.0, c = 1.0 }", "scene.zones[0].medium.c", "gamma"),
    ]:
        with pytest.raises(mf.InvalidParameterError) as e:
            sf.loads(text.replace('medium = "gravel_1"', f"medium = {medium}"))
        assert e.value.name == name and allowed in e.value.allowed, (medium, e.value)


def test_option_types_agree_with_the_engine_and_engine_errors_name_the_numerics_key():
    scene = mf.Scene(spacing=0.04)
    scene.add_tank(mf.Box((0, 0), (0.2, 0.2)))
    scene.add_water(mf.Box((0, 0), (0.2, 0.08)))
    schema = mf.simulation.option_schema()
    assert list(sf.OPTIONS) == [o["name"] for o in schema]
    assert all(sf.OPTIONS[o["name"]] == tuple(o["allowed"]) for o in schema if o["type"] == "choice")
    # a value the engine rejects (not checked by the file's types): reported as numerics.<key>
    case = sf.loads(sf.dumps(scene, dt=1e-3, options={"relaxation": 2.0}))
    with pytest.raises(mf.InvalidParameterError) as e:
        case.simulation()
    assert e.value.name == "numerics.relaxation"


def test_load_finds_files_and_shipped_names_only(tmp_path):
    assert sf.load("dam_break").name == "dam_break"
    with pytest.raises(FileNotFoundError):
        sf.load(tmp_path / "missing.toml")
    with pytest.raises(mf.InvalidParameterError) as e:
        sf.loads("[scene\nspacing = 1")
    assert "TOML" in str(e.value)


def test_toml_writer_round_trips_plain_data_through_tomllib():
    tomllib = pytest.importorskip("tomllib")
    data = {
        "format": 1,
        "title": 'quotes " and \\ and\nnewlines, unicode ρ g',
        "t": {"inf": float("inf"), "small": 1e-300, "neg": -0.1, "big": 2**62, "flag": False, "odd key": [1, 2.5, "x"]},
        "rows": [{"a": 1, "nested": {"lo": [0.1, 0.2], "deeper": {"k": True}}}, {"a": 2}],
    }
    back = tomllib.loads(sf.dumps_data(data))
    assert back == data
    assert np.isnan(tomllib.loads(sf.dumps_data({"x": float("nan")}))["x"])


def test_a_new_scene_field_is_written_and_read_back_as_plain_data(monkeypatch):
    import dataclasses

    @dataclasses.dataclass
    class GrownScene(mf.Scene):
        sources: list = dataclasses.field(default_factory=list)

    monkeypatch.setattr(sf, "Scene", GrownScene)
    scene = GrownScene(spacing=0.02)
    scene.add_tank(mf.Box((0, 0), (0.2, 0.2)))
    scene.add_water(mf.Box((0, 0), (0.2, 0.1)))
    scene.sources = [{"kind": "jet", "at": [0.1, 0.15], "speed": 0.4}]
    case = sf.loads(sf.dumps(scene, dt=1e-3))
    assert isinstance(case.scene, GrownScene) and case.scene.sources == scene.sources
    with pytest.raises(mf.InvalidParameterError) as e:
        sf.loads(sf.dumps(scene, dt=1e-3).replace("[scene]", "[scene]\nsourcez = 1"))
    assert e.value.name == "scene.sourcez" and "sources" in e.value.allowed
