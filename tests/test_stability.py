"""Hard cases stay numerically stable (issue 6): invariants checked during the run, bounds stated
with their reasons. Long versions: ``python -m pytest -m slow tests/test_stability.py``."""

import mpsflow as mf
import numpy as np
import pytest

G = 9.81


def test_adaptive_step_survives_where_a_fixed_step_fails():
    # dam break, l0 = 0.02 m: the surge reaches ~2.2 m/s, so Δt = 0.02 s moves the front more
    # than a spacing per step (Courant > 1) and the health check stops the fixed-step run
    fixed = mf.cases.dam_break(spacing=0.02, dt=0.02)
    with pytest.raises(mf.UnstableError) as err:
        fixed.run(until=0.4)
    assert err.value.time < 0.4
    # the same largest step with an adaptive Courant limit of 0.2 runs through
    adaptive = mf.cases.dam_break(spacing=0.02, dt=0.02, courant=0.2)
    front, steps = [], []
    adaptive.run(until=0.4, every=0.05, callback=lambda s: (front.append((s.time, s.surge_front())), steps.append(s.dt)))
    assert adaptive.time == pytest.approx(0.4, abs=1e-9), "the adaptive step lands on the end time"
    assert adaptive.fluid.sum() == fixed.fluid.sum()
    # ... and agrees with a run at a small fixed step (Courant ≈ 0.2 at the surge's speed): the
    # fronts within 2 spacings (the front is the leading particle, so it moves in jumps)
    reference = mf.cases.dam_break(spacing=0.02, dt=2e-3)
    ref_front = []
    reference.run(until=0.4, every=0.05, callback=lambda s: ref_front.append((s.time, s.surge_front())))
    for (t, x), (t_ref, x_ref) in zip(front, ref_front):
        assert t == pytest.approx(t_ref, abs=1e-9)
        assert abs(x - x_ref) <= 2 * 0.02, (t, x, x_ref)
    # the step follows the flow: the body-force limit C √(l0/g) = 9 ms at the start, the Courant
    # limit (~2 ms) once the surge runs; never above Δt
    assert max(steps) <= 0.02 and max(steps) > 2 * min(steps), steps


def test_adaptive_step_is_limited_by_the_explicit_drag():
    # fine sand (a = 344 s/m): the explicit resistance (eq. 10) is unstable for Δt above
    # 2 C_r/(n g a) ≈ 1.5 ms; with courant > 0 the step keeps below half of that bound
    sand = mf.Medium.from_grain(d50=0.5e-3, porosity=0.4, law="ergun")
    with pytest.raises(mf.UnstableError):
        mf.cases.porous_channel(sand, 0.5, dt=4e-3, resistance="explicit").run(until=0.2)
    sim = mf.cases.porous_channel(sand, 0.5, dt=4e-3, resistance="explicit", courant=0.5)
    sim.run(until=0.2)
    bound = 2 * sand.inertia_coefficient / (sand.porosity * G * sand.a)
    assert sim.dt <= 0.5 * bound * (1 + 1e-9)
    u = sim.velocities[sim.fluid, 0].mean()
    assert u == pytest.approx(sand.filtration_velocity(0.5), rel=1e-3)


def _buchner():
    from conftest import DATA  # noqa: F401  (the data folder, see conftest.py)

    d = np.loadtxt(DATA / "buchner2002_dambreak_wall_pressure_jaxsph.csv", delimiter=",", comments=("#", "T"))
    return d[np.argsort(d[:, 0])]


@pytest.fixture(scope="module")
def wall_impact():
    """Dam break in Buchner's (2002) geometry — a column H × 2H in a tank 5.366 H long, H = 0.3 m
    (the data are in T = t √(g/H), P = p/(ρ g H), so any H compares), l0 = H/15 — run to T = 7:
    the surge hits the far wall, runs up, overturns and falls back."""
    from mpsflow.studies.stability import mechanical_energy

    sim = mf.cases.wall_impact(spacing=0.02, height=0.3)
    H, probe = sim.info["H"], sim.info["probe"]
    n_fluid, e0 = int(sim.fluid.sum()), mechanical_energy(sim)
    T, P, E = [], [], []
    while sim.time * np.sqrt(G / H) < 7.0:
        sim.step(2)
        T.append(sim.time * np.sqrt(G / H))
        P.append(sim.pressure[probe].mean() / (1000.0 * G * H))
        E.append(mechanical_energy(sim))
    return sim, n_fluid, e0, np.array(T), np.array(P), np.array(E), len(probe)


def test_wall_impact_keeps_its_water_and_never_gains_energy(wall_impact):
    sim, n_fluid, e0, T, P, E, probe = wall_impact
    assert probe == 2
    # the health check ran every step (no NaN, no wall penetration, nobody out of the tank)
    assert sim.fluid.sum() == n_fluid
    print(f"mechanical energy: max {E.max() / e0:.5f} E0, end {E[-1] / e0:.3f} E0")
    # collisions, viscosity and the projection dissipate; a scheme that gains energy would show
    # it here. E0 is ~1e3 m²/s² summed, rounding is 1e-12 of that
    assert E.max() <= e0 * (1 + 1e-9)
    assert E[-1] < 0.9 * e0, "the impact and the overturning wave dissipate"


def _wall_pressure_ensemble(options: dict, realisations: int = 8):
    """The wall impact at l0 = H/15 run ``realisations`` times, each with Δt changed by k·1e-6 of
    itself (k = 0, 1, …): the run-up at this resolution is chaotic, a rounding-level change moves a
    single run's plateau by ±10 % (8 runs: −9 … −31 % with eqs. 5 + 12), so the checks read the
    mean pressure history. Returns T and the mean P."""
    histories = []
    for k in range(realisations):
        base = mf.cases.wall_impact(spacing=0.02, height=0.3).dt
        sim = mf.cases.wall_impact(spacing=0.02, height=0.3, dt=base * (1 + k * 1e-6), **options)
        H, probe = sim.info["H"], sim.info["probe"]
        T, P = [], []
        while sim.time * np.sqrt(G / H) < 7.0:
            sim.step(2)
            T.append(sim.time * np.sqrt(G / H))
            P.append(sim.pressure[probe].mean() / (1000.0 * G * H))
        histories.append((np.array(T), np.array(P)))
    n = min(len(T) for T, _ in histories)
    return histories[0][0][:n], np.mean([P[:n] for _, P in histories], axis=0)


@pytest.mark.parametrize(
    "model",
    [
        pytest.param(
            "laplacian",
            marks=pytest.mark.xfail(
                strict=True,
                reason=(
                    "known: with eqs. (5) + (12) the wall's run-up pressure is ~22 % under the experiment "
                    "(8 realisations: −21 %, 16: −24 %); the constraint pressure reads it within 3 %"
                ),
            ),
        ),
        "constraint",
    ],
)
def test_wall_pressure_history_against_buchner(model):
    T, P = _wall_pressure_ensemble({"pressure_model": model})
    data = _buchner()
    dT = T[1] - T[0]
    smooth = np.convolve(P, np.ones(max(1, round(0.1 / dT))) / max(1, round(0.1 / dT)), mode="same")  # 0.1 T window
    arrival, arrival_exp = T[smooth > 0.2].min(), data[data[:, 1] > 0.2, 0].min()
    plateau = P[(T >= 3.0) & (T <= 5.0)].mean()
    plateau_exp = data[(data[:, 0] >= 3.0) & (data[:, 0] <= 5.0), 1].mean()

    def second_rise(t, p, run_up):
        """Centroid in T of the pressure above the run-up plateau over T = 5–6.5 (the overturning
        wave's return): its timing, less chaotic than the argmax of one noisy peak."""
        m = (t >= 5.0) & (t <= 6.5)
        excess = np.clip(p[m] - run_up, 0.0, None)
        return (t[m] * excess).sum() / excess.sum()

    t_exp = np.linspace(2.0, 7.0, 2001)
    rise, rise_exp = second_rise(T, P, plateau), second_rise(t_exp, np.interp(t_exp, data[:, 0], data[:, 1]), plateau_exp)
    print(
        f"{model}: wall pressure (mean of 8 runs): arrival T {arrival:.2f} (exp {arrival_exp:.2f}), second rise T "
        f"{rise:.2f} (exp {rise_exp:.2f}), plateau P {plateau:.3f} (exp {plateau_exp:.3f}, {plateau / plateau_exp - 1:+.3f})"
    )
    # shape and timing (the check): the surge reaches the probe within 0.3 of the
    # experiment's T (0.05 s; the probe is two wall particles, H = 15 l0, and the first water to
    # arrive is a layer one or two particles thick; every single run measured +0.20 … +0.24), the
    # overturning wave's return comes within 0.3 (its centroid: single runs −0.25 … +0.01, the
    # mean history −0.12 laplacian, −0.08 constraint; the argmax of the peak scattered −0.8 … +0.6
    # from run to run), and the pressure while the water runs up the wall (T = 3–5) is the
    # experiment's within 10 % — the mean of 8 runs scatters by ~3 % (their spread over √8), so
    # 10 % separates a model that reads the run-up right (constraint: −1 … +3 %) from one that
    # reads it 20 % low (laplacian: −21 %)
    assert abs(arrival - arrival_exp) <= 0.3
    assert abs(rise - rise_exp) <= 0.3
    assert abs(plateau / plateau_exp - 1) <= 0.10


SAND = mf.Medium.from_grain(d50=0.5e-3, porosity=0.4, law="ergun")  # stiff: fine sand


@pytest.mark.parametrize(
    "medium, porous_pressure",
    [
        (mf.Medium.from_grain(d50=0.016, porosity=0.49, law="van_gent"), "harmonic"),  # crushed rock, the case
        (SAND, "harmonic"),
        pytest.param(
            SAND,
            "local",
            marks=pytest.mark.xfail(
                strict=True,
                reason="known: with eq. (12)'s local source the 99th-percentile pressure reaches "
                "2.16 ρgH against the sand block, above the bound and above the 1.74 ρgH of a rigid block "
                "of the same shape (l0 = 0.02 m); the default divergence form gives 1.80",
            ),
        ),
        (mf.Medium.from_grain(d50=0.05, porosity=0.6, law="van_gent"), "harmonic"),  # very open
    ],
    ids=["crushed_rock", "sand", "sand_local", "open"],
)
def test_porous_dam_break_across_a_porosity_jump_has_no_spikes(medium, porous_pressure):
    # "harmonic" (the default): ∇·((h/Δt)∇p) with the harmonic mean of h/Δt per pair, the
    # flux-continuous form; "local": the paper's eq. (12), the source divided by each particle's
    # own n/C_r, which jumps with the porosity (the pressure the surge needs to enter the sand
    # overshoots)
    sim = mf.cases.porous_dam_break(medium, spacing=0.02, porous_pressure=porous_pressure)
    L = sim.info["L"]
    H = 2 * L  # the column's height
    n_fluid = int(sim.fluid.sum())
    peak_speed, peak_p = 0.0, 0.0
    while sim.time < 1.5:
        sim.step(10)
        f = sim.fluid
        peak_speed = max(peak_speed, np.linalg.norm(sim.velocities[f], axis=1).max())
        peak_p = max(peak_p, np.percentile(sim.pressure[f], 99))
    x = sim.positions[sim.fluid]
    print(
        f"{medium.name}: peak speed {peak_speed:.2f} m/s (2√(gH) = {2 * np.sqrt(G * H):.2f}), 99th-percentile p {peak_p / (1000 * G * H):.2f} ρgH; "
        f"water past the block {np.mean(x[:, 0] > 3 * L):.2f}"
    )
    assert sim.fluid.sum() == n_fluid
    # no velocity spike: nothing outruns Ritter's dam-break front 2√(gH); no pressure spike: the
    # 99th percentile of the water's pressure stays below 2 ρ g H (a surge hitting a wall is ~1–1.5)
    assert peak_speed < 2 * np.sqrt(G * H)
    assert peak_p < 2 * 1000 * G * H
    if medium.porosity >= 0.49:
        # coarse media let the surge through: water reaches the far side of the block
        assert np.any(x[:, 0] > 3 * L)


def test_stability_study_tabulates_schemes_and_records_failures(tmp_path):
    from mpsflow.studies.stability import SCHEMES, stability_study

    rows = stability_study(
        quick=True,
        out=str(tmp_path),
        progress=False,
        schemes={k: SCHEMES[k] for k in ("paper", "standard (default)")},
        cases=["wall impact"],
    )
    paper, standard = rows
    # the paper's formulation is selectable and fails its health check here: recorded, not raised
    assert paper["scheme"] == "paper" and paper["error"].startswith("unstable at t =")
    assert standard["error"] == "" and standard["impact: max energy / E0"] <= 1 + 1e-9
    table = (tmp_path / "stability.md").read_text()
    assert "| paper | unstable |" in table and "standard (default)" in table
    assert (tmp_path / "stability.csv").read_text().startswith("scheme,case,error")


def test_a_fixed_step_near_the_courant_limit_stays_healthy():
    # C = Δt √(2 g · 2L) / l0 = 0.35 at the surge's velocity scale; the health check stops steps
    # that move a particle more than a spacing, and the run-up's splash moves faster than the
    # scale. Which step of a fixed-step run trips it depends on the trajectory, which a change at
    # the CG tolerance changes: of 5 runs at C = 0.45–0.65, 2 failed (at t = 0.69–0.84 s) with a
    # factorisation per step and 2 with the factor reused for 8 solves, and C = 0.5, which this
    # test used, is one of those that fail with the reuse. At C = 0.35 all of 6 runs (tolerance
    # 5e-7, 1e-6, 2e-6, each with and without the reuse) hold to 1 s; at C = 0.4, 5 of 6.
    l0 = 0.02
    sim = mf.cases.dam_break(spacing=l0, dt=0.35 * l0 / np.sqrt(2 * G * 2 * 0.14))
    n = int(sim.fluid.sum())
    sim.run(until=1.0)
    assert sim.fluid.sum() == n and np.isfinite(sim.positions).all()


def test_coarse_3d_dam_break_hits_the_far_wall_and_keeps_its_invariants():
    from mpsflow.studies.stability import mechanical_energy

    # the Koshizuka & Oka column, 0.1 m deep between side walls, l0 = 0.02 m (7 particles across
    # the column): released, run up the far wall (x = 4L) and falling back, to t = 1.2 s
    sim = mf.cases.dam_break(spacing=0.02, dim=3, depth=0.1)
    L, n = sim.info["L"], int(sim.fluid.sum())
    e0, e_max, reached = mechanical_energy(sim), -np.inf, 0.0
    inner = 0.5 * sim.spacing  # the innermost wall layer is half a spacing outside the tank's box
    while sim.time < 1.2:
        sim.step(10)
        x = sim.positions[sim.fluid]
        assert sim.fluid.sum() == n and np.isfinite(x).all() and np.isfinite(sim.pressure).all()
        # no wall penetration: every water particle stays inside the tank's box
        assert (x[:, 0] > -inner).all() and (x[:, 0] < 4 * L + inner).all()
        assert (x[:, 1] > -inner).all() and (x[:, 1] < 0.1 + inner).all() and (x[:, 2] > -inner).all()
        e_max = max(e_max, mechanical_energy(sim))
        reached = max(reached, x[:, 0].max())
    # the surge reached the far wall (within a spacing); viscosity, collisions and the wall take
    # energy out, nothing in the scheme may add it: the highest mechanical energy is the start's
    # (0.2 % margin: the first steps' compression of the column under its hydrostatic load)
    assert reached > 4 * L - 1.5 * sim.spacing
    assert e_max <= 1.002 * e0, f"mechanical energy rose to {e_max / e0:.4f} E0"


def test_3d_walls_leak_with_mps_basic_collision_distance():
    # the effect of the 3-D wall collision distance (0.8 l0, the default): with MPS-Basic's 0.5 l0
    # a thin layer running along a side wall slips between the wall particles (whose square
    # holes are 0.71 l0 from their corners) and the health check stops the run
    sim = mf.cases.dam_break(spacing=0.02, dim=3, depth=0.1, wall_collision_distance=0.5)
    with pytest.raises(mf.UnstableError, match="through a wall"):
        sim.run(until=1.2)


@pytest.mark.parametrize("spacing, until", [(0.02, 2.0), pytest.param(0.0025, 0.5, marks=pytest.mark.slow)])
def test_resolution_extremes_stay_healthy(spacing, until):
    # the coarsest (7 × 14 particles in the column) and the finest resolution of the study; the
    # health check runs every step (NaN, speed, Courant, wall penetration, domain)
    sim = mf.cases.dam_break(spacing=spacing)
    n = int(sim.fluid.sum())
    sim.run(until=until)
    assert sim.fluid.sum() == n
    assert sim.surge_front() > 3.5 * sim.info["L"], "the surge reached the far wall"


def test_seepage_discharge_is_steady_within_2_percent_through_the_hat_window():
    # issue 16, item 2, on 20 s (the slow test below holds it for 60 s): the middle section's
    # discharge over the last 10 s, sampled every 0.1 s. Through a 2-l0 box the samples spread by
    # ~4 % on this same flow: ~60 particles in the section, each entering or leaving moves q by
    # ~1.7 %; the hat weighs them in gradually (probes' docstring), and its spread (0.8 % when
    # measured) is the flow's own unsteadiness plus the particles' velocity noise
    from mpsflow.probes import Discharge

    sim = mf.cases.paper_seepage(mf.media.GLASS_BEADS, h2=0.30)
    box = Discharge(sim.info["L"] / 2, band=2 * sim.spacing, direction=-1)
    hat = Discharge(sim.info["L"] / 2, band=2 * sim.spacing, direction=-1, window="hat")
    sim.run(until=20.0, every=0.1, probes=[box, hat])
    spread = {p: p.values[p.times >= 10.0].std() / p.values[p.times >= 10.0].mean() for p in (box, hat)}
    assert spread[hat] <= 0.02
    # the two estimate the same discharge (their means over 10 s within 1 %: the box's noise
    # averages out over 100 samples) and the hat is the quieter by at least a factor 1.5
    assert hat.values[hat.times >= 10.0].mean() == pytest.approx(box.values[box.times >= 10.0].mean(), rel=0.01)
    assert spread[box] >= 1.5 * spread[hat]


@pytest.mark.slow
def test_seepage_at_its_steepest_gradient_holds_60_s():
    # glass beads, h2 = 0.30 m (the block's top): the steepest gradient of the paper's box
    from mpsflow.probes import Discharge

    sim = mf.cases.paper_seepage(mf.media.GLASS_BEADS, h2=0.30)
    n0 = int(sim.fluid.sum())
    box = Discharge(sim.info["L"] / 2, band=2 * sim.spacing, direction=-1)
    q = Discharge(sim.info["L"] / 2, band=2 * sim.spacing, direction=-1, window="hat")
    sim.run(until=60.0, every=0.1, probes=[box, q])
    entered, removed = sim.open_boundary_counts
    assert sim.fluid.sum() == n0 + entered - sim.absorbed_at_inflow - removed
    last = q.values[q.times >= 50.0]
    spread = last.std() / last.mean()
    print(
        f"discharge over the last 10 s: mean {last.mean():.3e} m²/s, spread {spread:.3f} (hat), {box.values[box.times >= 50.0].std() / last.mean():.3f} (box)"
    )
    # steady, not drifting or pulsing, within issue 16's 2 %: measured through the hat window,
    # whose samples are not dominated by particles entering and leaving the section (a 2-l0 box
    # holds ~60, each moving its q by ~1.7 %: its samples spread by ~4–6 % on the same flow)
    assert spread <= 0.02


def _periodic_tank(**options):
    """The tank of docs/stability/tank_instability.md: 0.2 m of water at rest, periodic along x
    (no side walls), l0 = 0.01 m — uniform along x, so at rest to rounding at the start."""
    scene = mf.Scene(spacing=0.01, dim=2)
    scene.set_periodic(0, 0.0, 0.4)
    scene.add_tank(mf.Box((0, 0), (0.4, 0.4)))
    scene.add_water(mf.Box((0, 0), (0.4, 0.2)))
    return mf.Simulation(scene, dt=1e-3, **options)


@pytest.mark.parametrize("model", ["laplacian", "constraint"])
def test_periodic_tank_settles_with_the_constraint_pressure_and_not_with_the_laplacian(model):
    from mpsflow.studies.stability import mechanical_energy

    sim = _periodic_tank(pressure_model=model)
    n = int(sim.fluid.sum())
    speed, energy = {}, {}
    for t in (0.5, 2.0):
        sim.step(round((t - sim.time) / sim.dt))
        v = sim.velocities[sim.fluid]
        speed[t] = np.sqrt((v**2).sum(axis=1).mean()) / np.sqrt(G * 0.2)
        energy[t] = mechanical_energy(sim) / n
    gain = energy[2.0] - energy[0.5]
    print(f"{model}: RMS speed {speed[0.5]:.2e} → {speed[2.0]:.2e} √(gH), energy gain {gain:+.2e} J/kg per particle")
    if model == "laplacian":
        # the instability of the tank_instability doc, kept here so that a fix shows: eqs. (5)
        # and (12) do net work on the water (measured +1.3e-2 J/kg per particle, the speed grows
        # ×330, from 1.6e-4 to 5.3e-2 √(gH))
        assert speed[2.0] >= 10 * speed[0.5]
        assert gain > 1e-3
    else:
        # the constraint's force does no net work: the energy falls (measured −7.9e-4 J/kg per
        # particle; a gain of a tenth of the Laplacian pair's would fail) and the motion of the
        # first settling decays (measured 1.5e-2 → 6.1e-3 √(gH), ×0.41; a growing mode fails)
        assert gain <= 1e-3
        assert speed[2.0] <= 0.7 * speed[0.5]
        assert sim.fluid.sum() == n


QUIET = {"pressure_model": "constraint", "constraint_weight": "smooth", "packing": "hexagonal"}
"""The scheme under which a tank at rest stays at rest: the constraint pressure (a force that does
no net work), its smooth weight (no jump where a pair crosses r_e) and the hexagonal packing (the
square lattice is not the densest arrangement at n0 and collapses under a force that does no work)."""


def test_tank_at_rest_stays_quiet_with_the_constraint_pressure_on_the_hexagonal_packing():
    from mpsflow.studies.stability import tank_at_rest

    quiet, default = tank_at_rest(dict(QUIET), quick=True), tank_at_rest({}, quick=True)
    print(f"quick tank (l0 = 0.02 m, 3 s): {quiet}; default: {default}")
    assert quiet["tank: particles lost"] == 0
    # the targets (its 10-s run is the slow test below): RMS speed ≤ 1e-3 √(gH) (measured
    # 7.3e-4; the default scheme: 0.103) and the bottom row's pressure within 2 % of hydrostatic
    # (measured −0.1 %)
    assert quiet["tank: RMS speed / √(gH)"] <= 1e-3
    assert abs(quiet["tank: bottom pressure error"]) <= 0.02
    assert default["tank: RMS speed / √(gH)"] > 30 * quiet["tank: RMS speed / √(gH)"]


def _porous_tank_at_rest(options, layer, spacing, until):
    """Water 0.2 m deep at rest in a tank 0.3 m wide whose gravel (gravel 1) fills it up to
    ``layer`` (0.1: a layer under free water; 0.25: all the water is in the medium). Returns the
    RMS speed / √(gH) at the end and its largest value after the first second, and the bottom row's
    mean pressure against ρ g (H − z) at each 0.1-s snapshot after the first second."""
    from mpsflow.media import GRAVEL_1

    options = dict(options)
    scene = mf.Scene(spacing=spacing, dim=2, packing=options.pop("packing", "square"))
    scene.add_tank(mf.Box((0, 0), (0.3, 0.4)))
    scene.add_water(mf.Box((0, 0), (0.3, 0.2)))
    scene.add_porous_zone(mf.Box((-0.1, -0.1), (0.4, layer)), GRAVEL_1)
    sim = mf.Simulation(scene, dt=1e-3, **options)
    n = int(sim.fluid.sum())
    rows = np.unique(np.round(sim.positions[sim.fluid, 1], 9))
    H = rows[-1] + (rows[1] - rows[0]) / 2  # half a row above the top row
    speed, bottom = [], []
    while sim.time < until - 1e-9:
        sim.step(100)
        v = sim.velocities[sim.fluid]
        speed.append(np.sqrt(np.mean(np.sum(v**2, axis=1)) / (G * H)))
        low = sim.fluid & (sim.positions[:, 1] < (rows[0] + rows[1]) / 2)
        bottom.append(sim.pressure[low].mean() / (1000 * G * (H - rows[0])) - 1)
    assert sim.fluid.sum() == n
    return speed[-1], max(speed[9:]), np.array(bottom[9:])


@pytest.mark.parametrize("layer", [0.1, 0.25], ids=["gravel_layer", "all_in_gravel"])
def test_porous_tank_at_rest_stays_quiet_with_the_quiet_scheme(layer):
    # issue 16 item 1's porous cases, quick (l0 = 0.02 m, 3 s; the slow test below runs the
    # issue's 10 s at 0.01 m). Measured: RMS speed 3.3e-4 (layer) and 7e-6 √(gH) (all in gravel);
    # the default scheme churns at 0.046 over the layer. The bottom row of this 10-row column
    # reads 2.4–3.0 % under hydrostatic at this resolution (within 1.5 % at 0.01 m): bounded here
    # by the hydrostatic test's 5 %
    end, largest, bottom = _porous_tank_at_rest(QUIET, layer, 0.02, 3.0)
    assert end <= 1e-3 and largest <= 1e-3
    assert np.abs(bottom).max() <= 0.05
    if layer < 0.2:
        assert _porous_tank_at_rest({}, layer, 0.02, 3.0)[0] > 30 * end


@pytest.mark.slow
@pytest.mark.parametrize("layer", [0.1, 0.25], ids=["gravel_layer", "all_in_gravel"])
def test_porous_tank_at_rest_for_10_s_meets_the_quiet_targets(layer):
    # the targets: RMS speed ≤ 1e-3 √(gH) and the bottom pressure within 2 % of
    # hydrostatic at every snapshot after the first second (measured: 4.2e-4 and +1.5 % over the
    # layer; 9e-7 and +0.8 % all in gravel)
    end, largest, bottom = _porous_tank_at_rest(QUIET, layer, 0.01, 10.0)
    assert end <= 1e-3 and largest <= 1e-3
    assert np.abs(bottom).max() <= 0.02


@pytest.mark.slow
@pytest.mark.parametrize(
    "options",
    [
        pytest.param(
            {},
            id="laplacian",
            marks=pytest.mark.xfail(
                strict=True,
                reason=(
                    "known: at l0 = 0.01 m the tank churns at 0.047 √(gH) RMS after 10 s (target 1e-3); its bottom "
                    "pressure (+0.7 %) and kinetic-energy slope (−3.8e-5) met the other targets in the last recording: "
                    "see docs/stability/tank_instability.md"
                ),
            ),
        ),
        pytest.param(QUIET, id="constraint_smooth_hexagonal"),
        pytest.param(
            {"pressure_model": "constraint"},
            id="constraint",
            marks=pytest.mark.xfail(
                strict=True,
                reason=(
                    "known: on the square lattice the constraint pressure settles to 0.0047 √(gH) RMS after 10 s, not to "
                    "1e-3 (the lattice collapses into a denser one); its bottom pressure and kinetic-energy slope vary "
                    "from run to run: see docs/validation.md"
                ),
            ),
        ),
    ],
)
def test_tank_at_rest_for_10_s_meets_the_quiet_targets(options):
    from mpsflow.studies.stability import tank_at_rest

    r = tank_at_rest(options, quick=False)
    print(r)
    assert r["tank: particles lost"] == 0
    # the targets: RMS speed ≤ 1e-3 √(gH), bottom pressure within 2 %, kinetic energy not
    # growing over the last half
    assert r["tank: RMS speed / √(gH)"] <= 1e-3
    assert abs(r["tank: bottom pressure error"]) <= 0.02
    assert r["tank: KE slope [J/kg/s per particle]"] <= 0.0
