"""Probes: one class per kind; the same objects serve Simulation.run (their own time series), the
scene files (kind and params) and the Recorder (measure → CSV columns)."""

import mpsflow as mf
import numpy as np
import pytest
from mpsflow import output, probes


def tiny_tank():
    """A 2-D tank 0.24 m wide with water 0.12 m deep at l0 = 0.04 m (tiny: fast)."""
    return mf.cases.hydrostatic_tank(spacing=0.04, depth=0.12, width=0.24, dt=2e-3)


def one_of_each():
    return [
        probes.Discharge(0.1, band=0.08, direction=-1, name="q"),
        probes.MeanVelocity(0.1, name="u"),
        probes.Depth(0.1, floor=0.02, name="h"),
        probes.SurfaceProfile([0.02, 0.1, 0.22], band=0.04, name="surface"),
        probes.HydraulicGradient(probes.Depth(0.02), probes.Depth(0.22), 0.2, name="i"),
        probes.VelocityProfile(0.1, bin=0.04, name="profile"),
        probes.FreeSurface(name="fs"),
        probes.SurgeFront(name="front"),
        probes.Speed(),
        probes.Pressure([0.1, 0.02], radius=0.05),
        probes.Particles(),
    ]


def test_every_kind_is_one_class_and_rebuilds_from_its_kind_and_params():
    made = one_of_each()
    assert sorted(p.kind for p in made) == sorted(probes.KINDS)
    sim = tiny_tank()
    for p in made:
        assert probes.KINDS[p.kind] is type(p)
        again = probes.make(p.kind, name=p.name, **p.params)
        assert type(again) is type(p) and again.name == p.name and again.params == p.params, p.kind
        columns = p.measure(sim)
        assert tuple(columns) == p.columns, p.kind
        if p.profile:
            lengths = {len(np.asarray(v)) for v in columns.values()}
            assert len(lengths) == 1 and lengths.pop() > 0, p.kind
        value = p(sim)
        first = next(iter(columns.values()))
        if not p.profile:  # measure is __call__ as named columns
            np.testing.assert_array_equal(np.atleast_1d(value), [columns[c] for c in p.columns])
        else:
            assert len(np.atleast_1d(first)) > 0
    h = probes.Depth(0.1, floor=0.02)
    assert h(sim) == pytest.approx(0.12 - 0.02)
    assert probes.HydraulicGradient(0.3, h, 0.5).params == {"length": 0.5, "downstream": 0.1, "upstream": 0.3, "floor": 0.02}


def test_the_module_docstring_lists_every_kind_with_its_parameters_and_columns():
    lines = {line.split()[0]: line for line in probes.__doc__.splitlines() if line.startswith("    ") and line.split()[0] in probes.KINDS}
    assert sorted(lines) == sorted(probes.KINDS)
    for kind, cls in probes.KINDS.items():
        assert f" {cls.__name__}(" in lines[kind]
        text, rest = probes.__doc__[probes.__doc__.index(lines[kind]) :].split(")", 1)
        assert rest.split("\n")[0].split() == [c + "," for c in cls.columns[:-1]] + [cls.columns[-1]] + (
            ["(profile)"] if cls.profile else []
        ), kind
        for name, (_, default) in cls.parameters.items():
            assert (name + "*" if default is probes.REQUIRED else name) in text, (kind, name)


def test_make_checks_the_parameters_against_the_kind():
    with pytest.raises(mf.InvalidParameterError) as e:
        probes.make("surge", name="f")
    assert "'surge_front'" in e.value.allowed
    with pytest.raises(mf.InvalidParameterError) as e:
        probes.make("depth", name="h", x=0.1, width=0.02)
    assert "band" in e.value.allowed
    with pytest.raises(mf.InvalidParameterError) as e:
        probes.make("discharge", name="q")
    assert "requires x" in e.value.allowed
    with pytest.raises(mf.InvalidParameterError):
        probes.make("hydraulic_gradient", length=0.2, downstream=0.1)  # neither upstream nor upstream_x
    with pytest.raises(mf.InvalidParameterError):
        probes.make("mean_velocity", x=0.1, direction=2)


def test_the_same_probes_record_in_run_and_write_csv_in_a_recorder(tmp_path):
    sim = tiny_tank()
    made = one_of_each()
    rec = output.Recorder(tmp_path, probes=made + [probes.Discharge(0.05)])  # default name discharge@0.05
    rec(sim)
    sim.run(until=0.04, every=0.01, callback=rec, probes=made)
    rec.finish(sim)
    by_name = {p.name: p for p in made}
    np.testing.assert_allclose(by_name["h"].times, [0.01, 0.02, 0.03, 0.04])
    # the run's series and the recorder's CSV agree, record by record (the recorder also has t = 0)
    for name in ("q", "u", "h", "i", "front"):
        p = by_name[name]
        csv = output.read_csv(tmp_path / f"{name}.csv")
        np.testing.assert_array_equal(csv[p.columns[0]][1:], p.values)
        assert p.mean() == pytest.approx(np.mean(p.values))
    speed = by_name["speed"]
    assert speed.values.shape == (4, 2)  # one row per record: max, rms
    np.testing.assert_array_equal(output.read_csv(tmp_path / "speed.csv")["rms"][1:], speed.values[:, 1])
    assert by_name["surface"].values.shape == (4, 3)
    assert list(output.read_csv(tmp_path / "particles.csv")) == ["t", "fluid", "added", "removed", "absorbed"]
    assert all(type(v) is int for v in by_name["particles"].measure(sim).values())  # plain ints (JSON, sweep rows)
    assert (tmp_path / "discharge@0.05.csv").exists()
    profile = by_name["profile"]
    assert len(profile.values) == 4 and len(profile.values[0]) == 2  # (z, u) per record
    with pytest.raises(mf.InvalidParameterError):
        profile.mean()
    # a stopping rule watches any probe: the tank at rest is steady at once
    rule = mf.steady(probes.Depth(0.1), rtol=0.05, window=0.05, every=0.01, max_time=1.0)
    sim.run(until=rule)
    assert rule.converged and rule.time < 1.0
    with pytest.raises(mf.InvalidParameterError):
        output.Recorder(tmp_path, probes=[probes.Depth(0.1, name="a/b")])


def _uniform_flow(l0: float, offset: float, u: float, depth: int = 6):
    """A stand-in for a simulation: fluid on a square lattice of spacing l0 (columns at
    offset + k l0, ``depth`` rows), all moving at u along x."""
    from types import SimpleNamespace

    xs, zs = np.meshgrid(offset + l0 * np.arange(40), l0 * (np.arange(depth) + 0.5))
    positions = np.column_stack([xs.ravel(), zs.ravel()])
    velocities = np.tile([u, 0.0], (len(positions), 1))
    return SimpleNamespace(positions=positions, velocities=velocities, fluid=np.ones(len(positions), bool), spacing=l0, dim=2)


def test_the_hat_window_measures_uniform_flow_exactly_and_counts_a_particle_in_gradually():
    l0, u, depth = 0.01, 0.02, 6
    for offset in (0.0, 0.0013, 0.0031, 0.0047):
        sim = _uniform_flow(l0, offset, u, depth)
        # a hat of half-width m l0 sums to m on any lattice of spacing l0 (it is the convolution of
        # two m-l0 boxes): q is u h to rounding wherever the section lies
        for band in (l0, 2 * l0, 3 * l0):
            q = probes.Discharge(0.2, band=band, window="hat")(sim)
            assert q == pytest.approx(u * depth * l0, rel=1e-12), (offset, band)
        assert probes.MeanVelocity(0.2, band=2 * l0, window="hat")(sim) == pytest.approx(u, rel=1e-12)
    # one particle moving across the section's edge by 0.1 l0: the box's q jumps by a whole
    # particle's u l0² / band, the hat's by a tenth of it
    sim = _uniform_flow(l0, 0.0, u, depth)
    edge = np.argmin(np.abs(sim.positions[:, 0] - (0.2 + 0.95 * l0)))
    before = [probes.Discharge(0.2, band=2 * l0, window=w)(sim) for w in ("box", "hat")]
    sim.positions[edge, 0] += 0.1 * l0  # from 0.95 to 1.05 l0 off the plane: out of the box
    after = [probes.Discharge(0.2, band=2 * l0, window=w)(sim) for w in ("box", "hat")]
    particle = u * l0**2 / (2 * l0)
    assert before[0] - after[0] == pytest.approx(particle, rel=1e-9)
    assert before[1] - after[1] == pytest.approx(0.05 * particle, rel=1e-9)
    with pytest.raises(mf.InvalidParameterError) as e:
        probes.Discharge(0.2, window="gauss")
    assert e.value.name == "window" and "'hat'" in e.value.allowed
    # the window is a parameter like the others: written by params, rebuilt by make (scene files)
    hat = probes.MeanVelocity(0.2, window="hat", name="u")
    assert hat.params["window"] == "hat" and probes.make("mean_velocity", name="u", **hat.params).window == "hat"
    assert "window" not in probes.Discharge(0.2).params
