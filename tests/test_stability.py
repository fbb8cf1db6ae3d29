"""Hard cases stay numerically stable (issue 6): invariants checked during the run, bounds stated
with their reasons. Long versions: ``python -m pytest -m slow tests/test_stability.py``."""

import numpy as np
import pytest

import mpsflow as mf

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
