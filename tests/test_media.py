"""Tests of mpsflow.media: porous media, Forchheimer coefficients, grain laws."""

import dataclasses
import math

import numpy as np
import pytest
from mpsflow import media
from mpsflow.errors import MpsError

Medium = media.Medium


# --------------------------------------------------------------------------- constants


@pytest.mark.parametrize(
    "medium, n, d50, k_s, b",
    [
        (media.GRAVEL_1, 0.46, 0.015, 0.027, 60.0),
        (media.GRAVEL_2, 0.46, 0.008, 0.027, 60.0),
        (media.GLASS_BEADS, 0.40, 0.005, 0.015, 110.0),
    ],
)
def test_table1_media(medium, n, d50, k_s, b):
    # Exact comparisons: the constants are defined as these literals and a as
    # the single division 1/k_s, so the very same float must come out.
    assert medium.porosity == n
    assert medium.d50 == d50
    assert medium.a == 1.0 / k_s
    assert medium.b == b
    assert medium.gamma == 0.34
    # k_s back from 1/(1/k_s): two correctly rounded divisions, <= ~2 ulp off.
    assert medium.hydraulic_conductivity == pytest.approx(k_s, rel=1e-15)


def test_table1_names_are_distinct():
    names = {media.GRAVEL_1.name, media.GRAVEL_2.name, media.GLASS_BEADS.name}
    assert len(names) == 3 and all(names)


def test_free_water():
    w = media.FREE_WATER
    assert (w.porosity, w.a, w.b) == (1.0, 0.0, 0.0)
    assert w.name == "free water"
    assert w.inertia_coefficient == 1.0  # 1 + gamma*0/1: exact
    assert w.hydraulic_conductivity == math.inf
    assert w.is_free_water
    assert not media.GRAVEL_1.is_free_water


def test_free_water_has_no_steady_velocity():
    with pytest.raises(ValueError, match="a = 0 and b = 0"):
        media.FREE_WATER.filtration_velocity(0.1)


def test_inertia_coefficient_by_hand():
    # C_r = 1 + 0.34 * 0.54 / 0.46 = 1 + 0.1836 / 0.46 = 1.39913043478260869...
    # Three float operations, each <= 0.5 ulp: 1e-15 relative is ~4.5 ulp of
    # margin, far below any change of formula (e.g. n^2 instead of n: 1.87).
    assert media.GRAVEL_1.inertia_coefficient == pytest.approx(1.3991304347826087, rel=1e-15)
    assert Medium(0.46, 0.0, 0.0).inertia_coefficient == pytest.approx(1.3991304347826087, rel=1e-15)


def test_laws_tuple():
    assert media.LAWS == ("ergun", "engelund", "van_gent", "sidiropoulou")


def test_all_names_exist():
    for name in media.__all__:
        assert hasattr(media, name)


def test_frozen_and_revalidated_on_replace():
    with pytest.raises(dataclasses.FrozenInstanceError):
        media.GRAVEL_1.a = 1.0  # type: ignore[misc]
    with pytest.raises(MpsError, match="porosity"):
        dataclasses.replace(media.GRAVEL_1, porosity=0.0)


def test_numpy_scalars_are_stored_as_floats():
    m = Medium(np.float32(0.5), np.int64(2), np.float64(3.0))
    assert type(m.porosity) is float and type(m.a) is float and type(m.b) is float
    assert m.a == 2.0


# ------------------------------------------------------------------ steady uniform flow


def _media_for_inversion():
    return [
        media.GRAVEL_1,
        media.GLASS_BEADS,
        Medium(0.4, 5.0, 0.0),  # Darcy limit b = 0
        Medium(0.4, 0.0, 80.0),  # purely quadratic a = 0
        Medium(0.4, 1e4, 1e-3),  # strongly linear: 4 b i << a^2, cancellation-prone
    ]


# Gradients over 13 decades, both signs, zero included.
GRADIENTS = np.concatenate([-np.logspace(-9, 3, 41), [0.0], np.logspace(-9, 3, 41)])


@pytest.mark.parametrize("medium", _media_for_inversion(), ids=lambda m: f"a={m.a:g},b={m.b:g}")
def test_filtration_velocity_inverts_hydraulic_gradient(medium):
    u = medium.filtration_velocity(GRADIENTS)
    assert isinstance(u, np.ndarray) and u.shape == GRADIENTS.shape
    back = medium.hydraulic_gradient(u)
    # Relative 1e-12: the root and the gradient are each a few correctly
    # rounded operations (~1e-16 each) and i(u(i)) has a relative condition
    # number <= 1 (i a u + b u^2 is monotone), so rounding gives ~1e-15;
    # 1e-12 keeps a margin of 1000 while any real error (a wrong root, lost
    # digits from -a + sqrt(a^2 + 4 b i)) is far larger. atol=0: i = 0 must
    # come back as exactly 0.
    np.testing.assert_allclose(back, GRADIENTS, rtol=1e-12, atol=0.0)
    # Sign symmetry u(-i) = -u(i) holds exactly: |i| is used inside the root.
    np.testing.assert_array_equal(medium.filtration_velocity(-GRADIENTS), -u)
    assert np.all(np.sign(u) == np.sign(GRADIENTS))


@pytest.mark.parametrize("medium", _media_for_inversion(), ids=lambda m: f"a={m.a:g},b={m.b:g}")
def test_hydraulic_gradient_inverts_filtration_velocity(medium):
    u = np.concatenate([-np.logspace(-8, 1, 31), [0.0], np.logspace(-8, 1, 31)])
    # Same argument as above: the relative condition number of u(i) is <= 1.
    np.testing.assert_allclose(medium.filtration_velocity(medium.hydraulic_gradient(u)), u, rtol=1e-12, atol=0.0)


def test_darcy_limit_is_i_over_a():
    m = Medium(0.4, 5.0, 0.0)
    # u = 2 i / (a + sqrt(a^2)) = 2 i / (2 a): exact for these values.
    assert m.filtration_velocity(0.5) == 0.1
    assert m.filtration_velocity(-0.5) == -0.1


def test_quadratic_root_by_hand():
    m = Medium(0.4, 1.0, 2.0)
    # i = 3: u = (-1 + sqrt(1 + 24)) / 4 = 1 exactly; i = u + 2u^2 checks out.
    assert m.filtration_velocity(3.0) == 1.0
    assert m.filtration_velocity(-3.0) == -1.0
    assert m.hydraulic_gradient(-1.0) == -3.0


def test_scalar_in_scalar_out():
    u = media.GRAVEL_1.filtration_velocity(0.1)
    assert isinstance(u, float)
    assert isinstance(media.GRAVEL_1.hydraulic_gradient(u), float)
    assert isinstance(media.GRAVEL_1.filtration_velocity(np.float64(0.1)), float)


def test_array_shape_kept():
    i = np.linspace(-1.0, 1.0, 12).reshape(3, 4)
    assert media.GRAVEL_2.filtration_velocity(i).shape == (3, 4)
    assert media.GRAVEL_2.hydraulic_gradient(i).shape == (3, 4)
    assert media.GRAVEL_2.filtration_velocity([0.1, 0.2]).shape == (2,)


def test_infinite_gradient_gives_infinite_velocity():
    u = media.GRAVEL_1.filtration_velocity([np.inf, -np.inf])
    assert u[0] == np.inf and u[1] == -np.inf


# ------------------------------------------------------------------------ grain laws


def test_ergun_by_hand():
    # d = 0.5 mm, n = 0.4, nu = 1e-6, g = 9.81:
    # a = 150 * 1e-6 * 0.6^2 / (9.81 * 0.4^3 * (5e-4)^2) = 5.4e-5 / 1.5696e-7
    #   = 344.0366972477064...  s/m
    # b = 1.75 * 0.6 / (9.81 * 0.4^3 * 5e-4) = 1.05 / 3.1392e-4
    #   = 3344.801223241590...  s^2/m^2
    # Relative 1e-12: about ten float operations (~1e-15), while a wrong
    # constant or exponent changes the result by tens of percent.
    m = Medium.from_grain(d50=0.5e-3, porosity=0.4, law="ergun")
    assert m.a == pytest.approx(344.0366972477064, rel=1e-12)
    assert m.b == pytest.approx(3344.8012232415902, rel=1e-12)
    assert m.porosity == 0.4 and m.d50 == 0.5e-3 and m.gamma == 0.34
    assert Medium.from_grain(0.5e-3, 0.4) == m  # ergun is the default law


def test_engelund_and_van_gent_by_hand():
    d, n, nu, g = 0.01, 0.45, 1e-6, 9.81
    # Same operation count and tolerance argument as for Ergun.
    e = Medium.from_grain(d, n, law="engelund")
    assert e.a == pytest.approx(1000 * (1 - n) ** 3 / n**2 * nu / (g * d**2), rel=1e-12)
    assert e.b == pytest.approx(2.8 * (1 - n) / n**3 / (g * d), rel=1e-12)
    v = Medium.from_grain(d, n, law="van_gent")
    assert v.a == pytest.approx(1000 * (1 - n) ** 2 / n**3 * nu / (g * d**2), rel=1e-12)
    assert v.b == pytest.approx(1.1 * (1 - n) / n**3 / (g * d), rel=1e-12)


def test_sidiropoulou_by_hand():
    d, n = 0.015, 0.46
    m = Medium.from_grain(d, n, law="sidiropoulou")
    # Two powers and two products each: 1e-12 as above.
    assert m.a == pytest.approx(0.003333 * d**-1.500403 * n**0.060350, rel=1e-12)
    assert m.b == pytest.approx(0.194325 * d**-1.265775 * n**-1.141124, rel=1e-12)
    # The dimensional regression ignores nu and g.
    assert Medium.from_grain(d, n, law="sidiropoulou", nu=2e-6, g=9.0).a == m.a


def test_alpha_beta_override():
    base = Medium.from_grain(0.01, 0.4, law="engelund")
    angular = Medium.from_grain(0.01, 0.4, law="engelund", beta=3.6)
    assert angular.a == base.a
    # b is linear in beta; 1e-14 covers the one extra rounding of the ratio.
    assert angular.b / base.b == pytest.approx(3.6 / 2.8, rel=1e-14)
    with pytest.raises(ValueError, match="alpha"):
        Medium.from_grain(0.01, 0.4, law="sidiropoulou", alpha=100.0)
    with pytest.raises(ValueError, match="beta"):
        Medium.from_grain(0.01, 0.4, law="van_gent", beta=-1.0)


@pytest.mark.parametrize("law", media.LAWS)
def test_each_law_positive_finite(law):
    for d in (0.5e-3, 5e-3, 15e-3, 0.1):
        for n in (0.3, 0.4, 0.46):
            m = Medium.from_grain(d, n, law=law, gamma=0.3)
            assert math.isfinite(m.a) and m.a > 0
            assert math.isfinite(m.b) and m.b > 0
            assert m.gamma == 0.3 and m.d50 == d and law in m.name


@pytest.mark.parametrize("law", media.LAWS)
def test_coarser_grain_less_resistance(law):
    sizes = [0.5e-3, 2e-3, 5e-3, 8e-3, 15e-3, 50e-3]
    a = [Medium.from_grain(d, 0.42, law=law).a for d in sizes]
    b = [Medium.from_grain(d, 0.42, law=law).b for d in sizes]
    assert all(x > y for x, y in zip(a, a[1:]))
    assert all(x > y for x, y in zip(b, b[1:]))
    # The linear term falls faster with d than the quadratic one (d^-2 vs
    # d^-1 in the physical laws, d^-1.50 vs d^-1.27 in the regression), so
    # flows through coarser grains are more inertial.
    assert all(x / y > p / q for x, y, p, q in zip(a, b, a[1:], b[1:]))


@pytest.mark.parametrize("law", ["ergun", "engelund", "van_gent"])
def test_looser_packing_less_resistance(law):
    # Only the physically based laws: the Sidiropoulou regression's a grows
    # (weakly, n^0.06) with porosity.
    a = [Medium.from_grain(5e-3, n, law=law).a for n in (0.3, 0.4, 0.5)]
    assert a[0] > a[1] > a[2]


def test_laws_agree_in_order_of_magnitude_for_gravel():
    # Gravel 1 grain and porosity: the four estimates of b lie within a
    # factor of 3 of each other (41-106 s^2/m^2 with these constants) and
    # of the paper's fitted 60; a factor of 3 tolerates the laws' known
    # spread while catching a unit slip (mm for m gives factors >= 1000).
    b = [Medium.from_grain(0.015, 0.46, law=law).b for law in media.LAWS]
    assert max(b) / min(b) < 3
    assert all(60 / 3 < x < 60 * 3 for x in b)


# -------------------------------------------------------------------- invalid inputs


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(porosity=1.2, a=1.0, b=1.0), "porosity"),
        (dict(porosity=0.0, a=1.0, b=1.0), "porosity"),
        (dict(porosity=-0.1, a=1.0, b=1.0), "porosity"),
        (dict(porosity=math.nan, a=1.0, b=1.0), "porosity"),
        (dict(porosity=math.inf, a=1.0, b=1.0), "porosity"),
        (dict(porosity="0.4", a=1.0, b=1.0), "porosity"),
        (dict(porosity=True, a=1.0, b=1.0), "porosity"),
        (dict(porosity=0.4, a=-1.0, b=1.0), "a"),
        (dict(porosity=0.4, a=math.nan, b=1.0), "a"),
        (dict(porosity=0.4, a=math.inf, b=1.0), "a"),
        (dict(porosity=0.4, a=None, b=1.0), "a"),
        (dict(porosity=0.4, a=1.0, b=-1e-9), "b"),
        (dict(porosity=0.4, a=1.0, b=math.nan), "b"),
        (dict(porosity=0.4, a=1.0, b=-math.inf), "b"),
        (dict(porosity=0.4, a=1.0, b=1.0, gamma=-0.34), "gamma"),
        (dict(porosity=0.4, a=1.0, b=1.0, gamma=math.nan), "gamma"),
        (dict(porosity=0.4, a=1.0, b=1.0, d50=0.0), "d50"),
        (dict(porosity=0.4, a=1.0, b=1.0, d50=-5e-3), "d50"),
        (dict(porosity=0.4, a=1.0, b=1.0, d50=math.inf), "d50"),
        (dict(porosity=0.4, a=1.0, b=1.0, name=3), "name"),
    ],
)
def test_invalid_medium(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field} = ") as info:
        Medium(**kwargs)
    message = str(info.value)
    assert repr(kwargs[field]) in message  # the value given
    assert "is not allowed" in message and f"{field} must" in message  # what is allowed


def test_invalid_message_example():
    with pytest.raises(ValueError) as info:
        Medium(1.2, 1.0, 1.0)
    assert str(info.value) == "porosity = 1.2 is not allowed: porosity must be in (0, 1]"


@pytest.mark.parametrize(
    "args, kwargs, field",
    [
        ((0.0, 0.4), {}, "d50"),
        ((-1e-3, 0.4), {}, "d50"),
        ((math.nan, 0.4), {}, "d50"),
        ((math.inf, 0.4), {}, "d50"),
        ((None, 0.4), {}, "d50"),
        ((1e-3, 0.0), {}, "porosity"),
        ((1e-3, 1.0), {}, "porosity"),
        ((1e-3, 1.5), {}, "porosity"),
        ((1e-3, math.nan), {}, "porosity"),
        ((1e-3, 0.4), dict(nu=0.0), "nu"),
        ((1e-3, 0.4), dict(g=-9.81), "g"),
        ((1e-3, 0.4), dict(gamma=-1.0), "gamma"),
        ((1e-3, 0.4), dict(law="kozeny"), "law"),
        ((1e-3, 0.4), dict(law="Ergun"), "law"),
    ],
)
def test_invalid_from_grain(args, kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field} = "):
        Medium.from_grain(*args, **kwargs)


def test_unknown_law_lists_allowed_names():
    with pytest.raises(ValueError) as info:
        Medium.from_grain(1e-3, 0.4, law="darcy")
    for law in media.LAWS:
        assert repr(law) in str(info.value)
