"""Porous media against exact solutions: uniform Forchheimer flow, its start-up, the
Brinkman–Forchheimer channel, an n = 1 zone, the explicit/semi-implicit resistance, and a surge
running into a porous block."""

import mpsflow as mf
import numpy as np
import pytest
from mpsflow.media import GLASS_BEADS, GRAVEL_1, GRAVEL_2
from scipy.integrate import solve_bvp

G = 9.81
MEDIA = [GRAVEL_1, GRAVEL_2, GLASS_BEADS]
GRADIENTS = [0.1, 0.3, 1.0]


def start_up(medium, i, t):
    """Exact solution of du/dt = (n g/C_r)(i − a u − b u|u|), u(0) = 0 (a Riccati equation):
    u = (u₁ − r u₂)/(1 − r), r = (u₁/u₂) e^(−k √(a² + 4bi) t), u₁,₂ = (−a ± √(a² + 4bi))/(2b)."""
    a, b, k = medium.a, medium.b, medium.porosity * G / medium.inertia_coefficient
    s = np.sqrt(a * a + 4 * b * i)
    u1, u2 = (-a + s) / (2 * b), (-a - s) / (2 * b)
    r = (u1 / u2) * np.exp(-k * s * t)
    return (u1 - r * u2) / (1 - r)


@pytest.mark.parametrize("medium", MEDIA, ids=lambda m: m.name)
@pytest.mark.parametrize("i", GRADIENTS)
def test_uniform_flow_reaches_the_forchheimer_velocity(medium, i):
    sim = mf.cases.porous_channel(medium, i)
    sim.run(until=0.3)  # > 30 relaxation times C_r/(n g (a + 2 b u)) ≤ 9 ms for these media
    u = sim.velocities[sim.fluid, 0]
    exact = (-medium.a + np.sqrt(medium.a**2 + 4 * medium.b * i)) / (2 * medium.b)
    assert np.mean(u) == pytest.approx(exact, rel=0.01)  # the 1 %
    assert np.ptp(u) <= 1e-6 * exact  # uniform flow stays uniform


@pytest.mark.parametrize("medium", MEDIA, ids=lambda m: m.name)
@pytest.mark.parametrize("i", [0.1, 1.0])
def test_start_up_follows_the_exact_solution(medium, i):
    # Δt = 2e-4 s resolves the transient (time scale ≥ 7 ms): the first-order error is 0.4–0.6 %
    # of u∞ (at the paper's Δt = 1e-3 s it is 2–3 %, see README)
    sim = mf.cases.porous_channel(medium, i, dt=2e-4)
    u_inf = medium.filtration_velocity(i)
    worst = 0.0
    for t in np.linspace(0.002, 0.05, 25):
        sim.run(until=t)
        worst = max(worst, abs(np.mean(sim.velocities[sim.fluid, 0]) - start_up(medium, i, sim.time)) / u_inf)
    assert worst <= 0.02  # the 2 % over the transient


def brinkman_forchheimer(medium, i, nu, width):
    """Steady (ν/n) u'' = g (a u + b u|u| − i), u(0) = u(width) = 0, by scipy's collocation."""

    def rhs(y, s):
        return np.vstack([s[1], medium.porosity / nu * G * (medium.a * s[0] + medium.b * s[0] * np.abs(s[0]) - i)])

    y = np.linspace(0, width, 201)
    sol = solve_bvp(
        rhs, lambda a, b: np.array([a[0], b[0]]), y, np.vstack([np.full_like(y, 1e-5), np.zeros_like(y)]), tol=1e-8, max_nodes=100000
    )
    assert sol.success
    return sol


def test_brinkman_forchheimer_channel_profile():
    # A synthetic medium whose boundary layer √(ν/(n a g)) = 0.2 mm spans 4 particle rows of the
    # 1 mm channel, with the quadratic term worth 30 % of the linear one at the centre.
    medium = mf.Medium(porosity=0.5, a=5.0, b=1.5e4, name="synthetic")
    i, nu, width = 5e-4, 1e-6, 1e-3
    sol = brinkman_forchheimer(medium, i, nu, width)
    # r_e = 2.1 l0 for the Laplacian, as in the Poiseuille test (zero-velocity dummy layers)
    sim = mf.cases.brinkman_channel(medium, i, viscosity=nu, width=width, laplacian_radius=2.1, viscosity_radius=2.1)
    sim.run(until=0.5)  # > 10 relaxation times and > 5 viscous times δ²/ν_E
    z, u = sim.velocity_profile(x=8 * sim.spacing, width=16.5 * sim.spacing)
    exact = sol.sol(z)[0]
    assert len(z) == 19
    assert np.abs(u - exact).max() <= 0.03 * exact.max()  # the 3 % of the centre velocity
    # and the walls matter: the centre velocity is below the uniform-flow value
    assert u.max() < 0.95 * medium.filtration_velocity(i)


def test_free_water_zone_changes_nothing():
    """A zone with n = 1, a = b = 0 gives the same dam break as no zone, to rounding."""
    water = mf.Medium(porosity=1.0, a=0.0, b=0.0)
    plain = mf.cases.dam_break(spacing=0.02)
    zoned = mf.cases.dam_break(spacing=0.02)
    scene = zoned.scene
    scene.add_porous_zone(mf.Box((0.1, -0.1), (0.5, 0.2)), water)
    zoned = mf.Simulation(scene, dt=plain.dt)
    assert "porous_resistance" in zoned.effects and "porous_resistance" not in plain.effects
    plain.run(until=0.2)
    zoned.run(until=0.2)
    np.testing.assert_allclose(zoned.positions, plain.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(zoned.velocities, plain.velocities, rtol=0, atol=1e-12)


def test_fine_sand_needs_the_semi_implicit_resistance():
    """Fine sand (d50 = 0.5 mm, Ergun): at Δt = 4 ms the explicit eq. (10) has (nΔt/C_r) g a ≈ 3.6 > 2
    and blows up; the semi-implicit form stays stable and reaches the Forchheimer velocity."""
    sand = mf.Medium.from_grain(d50=0.5e-3, porosity=0.4, law="ergun")
    dt = 4e-3
    assert sand.porosity / sand.inertia_coefficient * dt * G * sand.a > 2
    explicit = mf.cases.porous_channel(sand, 0.5, dt=dt, resistance="explicit")
    with pytest.raises(mf.UnstableError, match="speed|finite"):
        explicit.run(until=1.0)
    stable = mf.cases.porous_channel(sand, 0.5, dt=dt)
    assert stable.parameters["resistance"] == "semi_implicit"
    stable.run(until=1.0)
    assert np.mean(stable.velocities[stable.fluid, 0]) == pytest.approx(sand.filtration_velocity(0.5), rel=1e-6)


def test_surge_into_a_porous_block_has_no_spikes():
    """A dam-break surge runs into a gravel block: crossing into the medium must not kick particles
    or pressures. Physical bounds, H = 2L the column height:
    - no fluid particle faster than Ritter's dam-break front celerity 2√(gH), the fastest a
      dam-break flow on a dry bed moves;
    - the 99th percentile of the fluid pressure below ρ g H + ½ ρ (2gH) = 2 ρ g H: the column's
      hydrostatic pressure plus the stagnation pressure of water that fell the column's height
      (the top 1 % are single-particle MPS noise at the wall impacts);
    - inside the block the filtration speed is below the free-fall speed √(2gH)."""
    sim = mf.cases.porous_dam_break(spacing=0.01)
    L = sim.info["L"]
    H = 2 * L
    x0, x1, top = sim.info["block"]
    vmax = p99 = v_block = 0.0
    entered = False
    while sim.time < 0.8:
        sim.step(5)
        fluid = sim.fluid
        v = np.linalg.norm(sim.velocities[fluid], axis=1)
        x = sim.positions[fluid]
        vmax = max(vmax, v.max())
        p99 = max(p99, np.percentile(sim.pressure[fluid], 99))
        inside = (x[:, 0] > x0) & (x[:, 0] < x1) & (x[:, 1] < top)
        if inside.any():
            entered = True
            v_block = max(v_block, v[inside].max())
    assert entered
    assert vmax <= 2 * np.sqrt(G * H)
    assert p99 <= 2 * 1000 * G * H
    assert v_block <= np.sqrt(2 * G * H)


def test_porous_inputs_are_validated():
    scene = mf.Scene(spacing=0.02, dim=2)
    scene.add_water(mf.Box((0, 0), (0.1, 0.1)))
    with pytest.raises(ValueError, match="medium"):
        scene.add_porous_zone(mf.Box((0, 0), (0.1, 0.1)), "gravel")
    with pytest.raises(ValueError, match="shape"):
        scene.add_porous_zone([(0, 0), (1, 1)], GRAVEL_1)
    with pytest.raises(ValueError, match="Polygon"):
        mf.Polygon([(0, 0), (1, 1)])
    with pytest.raises(ValueError, match="resistance"):
        mf.cases.porous_channel(GRAVEL_1, 0.1, resistance="implicit")
    scene3 = mf.Scene(spacing=0.02, dim=3)
    with pytest.raises(ValueError, match="shape"):
        scene3.add_porous_zone(mf.Polygon([(0, 0), (1, 0), (0, 1)]), GRAVEL_1)


def test_polygon_zone_sets_the_porosity():
    scene = mf.Scene(spacing=0.01, dim=2)
    scene.add_tank(mf.Box((0, 0), (0.2, 0.2)))
    scene.add_water(mf.Box((0, 0), (0.2, 0.1)))
    scene.add_porous_zone(mf.Polygon([(0.0, 0.0), (0.1, 0.0), (0.0, 0.1)]), GRAVEL_1)
    sim = mf.Simulation(scene, dt=1e-3, porosity_smoothing=False)
    sim.step(1)
    x, n = sim.positions[sim.fluid], sim.porosity[sim.fluid]
    inside = x[:, 0] + x[:, 1] < 0.1 - 0.005
    outside = x[:, 0] + x[:, 1] > 0.1 + 0.005
    assert np.allclose(n[inside], GRAVEL_1.porosity) and np.allclose(n[outside], 1.0)


@pytest.mark.parametrize("resistance", ["semi_implicit", "explicit"])
def test_water_at_rest_in_gravel_keeps_hydrostatic_pressure(resistance):
    """Water 0.2 m deep at rest in a tank of gravel: the pressure must still carry the weight,
    ρ g (H − z), whatever the drag integration (a drag that scaled the pressure correction
    differently from the explicit forces held only 88 % of it)."""
    scene = mf.Scene(spacing=0.01, dim=2)
    scene.add_tank(mf.Box((0, 0), (0.3, 0.4)))
    scene.add_water(mf.Box((0, 0), (0.3, 0.2)))
    scene.add_porous_zone(mf.Box((-0.01, -0.01), (0.31, 0.25)), GRAVEL_1)
    sim = mf.Simulation(scene, dt=1e-3, resistance=resistance)
    sim.run(until=1.0)
    x, p = sim.positions[sim.fluid], sim.pressure[sim.fluid]
    lower = x[:, 1] < 0.1
    ratio = np.mean(p[lower] / (1000 * G * (0.2 - x[lower, 1])))
    assert ratio == pytest.approx(1.0, abs=0.05)  # the hydrostatic test's 5 %
