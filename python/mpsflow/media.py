"""Porous media: porosity, Forchheimer coefficients and added mass.

mpsflow writes the resistance of a porous medium, after Izumi & Mizuta (2018,
eqs. 2-3), as a hydraulic gradient in the filtration (Darcy) velocity ``u``::

    i = a u + b u |u|            a [s/m],  b [s^2/m^2]
    C_r = 1 + gamma (1 - n) / n  inertia (added-mass) coefficient

The momentum equation of a fluid particle then reads (``DESIGN.md`` section 1)::

    (C_r / n) Du/Dt = -(1/rho) grad p + nu_E lap u - a g u - b g u |u| + g

so that ``a = 1 / k_s`` with ``k_s`` the hydraulic conductivity [m/s] (the
paper's choice) and ``b`` the quadratic (Forchheimer) term.  The paper's text
quotes ``b`` in "m^-1"; with ``i`` dimensionless and ``u`` in m/s its unit is
s^2/m^2, as the paper's own nomenclature states.

:class:`Medium` holds one medium; the module constants hold free water and the
three media of the paper's Table 1; :meth:`Medium.from_grain` estimates ``a``
and ``b`` from grain size and porosity with one of the laws in :data:`LAWS`.

Only numpy is imported: the module can be used, and tested, before the Rust
engine is built.
"""

# No ``from __future__ import annotations``: the dataclass below must also work
# when this file is loaded by path without being registered in ``sys.modules``
# (string annotations make ``dataclasses`` look the module up there).
import math
from dataclasses import dataclass
from numbers import Real
from typing import Final, Optional, Union, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .constants import G
from .errors import InvalidParameterError

__all__ = [
    "LAWS",
    "Medium",
    "FREE_WATER",
    "GRAVEL_1",
    "GRAVEL_2",
    "GLASS_BEADS",
]

#: Names accepted by :meth:`Medium.from_grain` for its ``law`` argument.
LAWS: Final[tuple[str, ...]] = ("ergun", "engelund", "van_gent", "sidiropoulou")

#: Dimensionless constants (alpha, beta) of the laws written in the form
#: ``a = alpha f_a(n) nu / (g d^2)``, ``b = beta f_b(n) / (g d)``.
#: Sources and the checks made are given in :meth:`Medium.from_grain`.
_ALPHA_BETA: Final[dict[str, tuple[float, float]]] = {
    "ergun": (150.0, 1.75),
    "engelund": (1000.0, 2.8),
    "van_gent": (1000.0, 1.1),
}

#: Sidiropoulou, Moutsopoulos & Tsihrintzis (2007) regression, SI units:
#: ``a = C_a d50^p_a n^q_a`` [s/m], ``b = C_b d50^p_b n^q_b`` [s^2/m^2], d50 in m.
_SIDIROPOULOU_A: Final[tuple[float, float, float]] = (0.003333, -1.500403, 0.060350)
_SIDIROPOULOU_B: Final[tuple[float, float, float]] = (0.194325, -1.265775, -1.141124)

_Number = Union[float, NDArray[np.float64]]


def _not_allowed(field: str, value: object, rule: str) -> ValueError:
    """The error for every rejected input of this module: an :class:`~mpsflow.InvalidParameterError`
    (a ``ValueError`` and an ``MpsError``)."""
    return InvalidParameterError(f"{field} = {value!r} is not allowed: {field} {rule}", field, repr(value), f"{field} {rule}")


def _real(field: str, value: object) -> float:
    """Return ``value`` as a finite float, or raise ValueError naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise _not_allowed(field, value, "must be a real number")
    x = float(value)
    if not math.isfinite(x):
        raise _not_allowed(field, value, "must be finite")
    return x


def _non_negative(field: str, value: object) -> float:
    x = _real(field, value)
    if x < 0.0:
        raise _not_allowed(field, value, "must be >= 0")
    return x


def _positive(field: str, value: object, what: str) -> float:
    x = _real(field, value)
    if x <= 0.0:
        raise _not_allowed(field, value, f"must be {what} > 0")
    return x


def _as_result(x: NDArray[np.float64]) -> _Number:
    """Return a Python float for 0-d results, the array otherwise."""
    return float(x) if x.ndim == 0 else x


@dataclass(frozen=True)
class Medium:
    """A homogeneous porous medium (or free water) seen by the fluid.

    Parameters
    ----------
    porosity : float
        Porosity ``n``, in (0, 1]; 1 is free water.
    a : float
        Linear (Darcy) Forchheimer coefficient [s/m], >= 0; ``a = 1 / k_s``.
    b : float
        Quadratic Forchheimer coefficient [s^2/m^2], >= 0.
    gamma : float, optional
        Added-mass coefficient, >= 0.  Default 0.34 (van Gent 1995), the
        value used by Izumi & Mizuta (2018).
    name : str, optional
        Label for output and plots.
    d50 : float or None, optional
        Median grain diameter [m] if known (> 0), recorded only; the
        coefficients ``a`` and ``b`` are what the engine uses.

    Raises
    ------
    ValueError
        If any field is out of range or not finite; the message names the
        field, the value given and what is allowed.

    Notes
    -----
    The resistance is a hydraulic gradient in the filtration velocity ``u``:
    ``i = a u + b u |u|``.  Instances are immutable; numeric fields are stored
    as Python floats.

    Examples
    --------
    >>> m = Medium(porosity=0.46, a=1 / 0.027, b=60.0, name="gravel")
    >>> round(m.inertia_coefficient, 6)
    1.39913
    >>> round(m.hydraulic_conductivity, 6)
    0.027
    """

    porosity: float
    a: float
    b: float
    gamma: float = 0.34
    name: str = ""
    d50: Optional[float] = None

    def __post_init__(self) -> None:
        n = _real("porosity", self.porosity)
        if not 0.0 < n <= 1.0:
            raise _not_allowed("porosity", self.porosity, "must be in (0, 1]")
        checked = {
            "porosity": n,
            "a": _non_negative("a", self.a),
            "b": _non_negative("b", self.b),
            "gamma": _non_negative("gamma", self.gamma),
        }
        if not isinstance(self.name, str):
            raise _not_allowed("name", self.name, "must be a str")
        if self.d50 is not None:
            checked["d50"] = _positive("d50", self.d50, "None or a grain diameter in metres")
        if not math.isfinite(checked["gamma"] * (1.0 - n) / n):
            raise _not_allowed(
                "porosity", self.porosity, f"must give a finite inertia coefficient C_r = 1 + gamma (1 - n)/n (gamma = {checked['gamma']})"
            )
        for key, value in checked.items():
            object.__setattr__(self, key, value)

    # ------------------------------------------------------------------ properties

    @property
    def inertia_coefficient(self) -> float:
        """Inertia coefficient ``C_r = 1 + gamma (1 - n) / n`` (paper eq. 3).

        Returns
        -------
        float
            ``C_r`` >= 1; exactly 1 in free water (``n = 1``).
        """
        n = self.porosity
        return 1.0 + self.gamma * (1.0 - n) / n

    @property
    def hydraulic_conductivity(self) -> float:
        """Hydraulic conductivity ``k_s = 1 / a`` [m/s].

        Returns
        -------
        float
            ``1 / a``; ``inf`` when ``a == 0`` (no linear resistance).
        """
        return math.inf if self.a == 0.0 else 1.0 / self.a

    @property
    def is_free_water(self) -> bool:
        """True for ``n = 1, a = b = 0``: no porous effects to simulate."""
        return self.porosity == 1.0 and self.a == 0.0 and self.b == 0.0

    # --------------------------------------------------------------------- methods

    @overload
    def hydraulic_gradient(self, velocity: float) -> float: ...

    @overload
    def hydraulic_gradient(self, velocity: ArrayLike) -> _Number: ...

    def hydraulic_gradient(self, velocity: ArrayLike) -> _Number:
        """Hydraulic gradient of steady uniform flow at a filtration velocity.

        Parameters
        ----------
        velocity : float or array_like
            Filtration (Darcy) velocity ``u`` [m/s], any sign.

        Returns
        -------
        float or numpy.ndarray
            ``i = a u + b u |u|`` (dimensionless), with the sign of ``u``; a
            float for scalar input, an array of the input's shape otherwise.
        """
        u = np.asarray(velocity, dtype=np.float64)
        return _as_result(self.a * u + self.b * u * np.abs(u))

    @overload
    def filtration_velocity(self, hydraulic_gradient: float) -> float: ...

    @overload
    def filtration_velocity(self, hydraulic_gradient: ArrayLike) -> _Number: ...

    def filtration_velocity(self, hydraulic_gradient: ArrayLike) -> _Number:
        """Steady uniform filtration velocity under a hydraulic gradient.

        Solves ``i = a u + b u |u|`` for ``u``: for ``i >= 0``,
        ``u = (-a + sqrt(a^2 + 4 b i)) / (2 b)``, the Darcy limit ``u = i / a``
        when ``b == 0``, and ``u(-i) = -u(i)``.

        Parameters
        ----------
        hydraulic_gradient : float or array_like
            Hydraulic gradient ``i`` (dimensionless), any sign.

        Returns
        -------
        float or numpy.ndarray
            Filtration velocity ``u`` [m/s] with the sign of ``i``; a float
            for scalar input, an array of the input's shape otherwise.

        Raises
        ------
        ValueError
            If ``a == b == 0`` (free water): there is no resistance and no
            finite steady velocity.

        Notes
        -----
        The root is evaluated in the rationalised form
        ``u = 2 i / (a + sqrt(a^2 + 4 b |i|))``, algebraically identical to the
        one above but free of the cancellation ``-a + sqrt(a^2 + ...)`` when
        ``4 b |i| << a^2``, and continuous through ``b = 0``.  Infinite
        gradients give infinite velocities of the same sign.
        """
        if self.a == 0.0 and self.b == 0.0:
            raise InvalidParameterError(
                f"filtration_velocity is undefined for medium {self.name!r} with "
                "a = 0 and b = 0: without resistance there is no finite steady velocity"
            )
        i = np.asarray(hydraulic_gradient, dtype=np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            denominator = self.a + np.sqrt(self.a * self.a + 4.0 * self.b * np.abs(i))
            u = np.where(denominator > 0.0, 2.0 * i / np.where(denominator > 0.0, denominator, 1.0), 0.0)
            u = np.where(np.isinf(i), i, u)
        return _as_result(np.asarray(u, dtype=np.float64))

    # ---------------------------------------------------------------- constructors

    @classmethod
    def from_grain(
        cls,
        d50: float,
        porosity: float,
        law: str = "ergun",
        gamma: float = 0.34,
        nu: float = 1e-6,
        g: float = G,
        *,
        alpha: Optional[float] = None,
        beta: Optional[float] = None,
        name: Optional[str] = None,
    ) -> "Medium":
        r"""Estimate a medium's Forchheimer coefficients from grain size and porosity.

        Parameters
        ----------
        d50 : float
            Median (or equivalent sphere) grain diameter ``d`` [m], > 0.
        porosity : float
            Porosity ``n`` of the packing, in (0, 1).
        law : str, optional
            One of :data:`LAWS`: ``"ergun"`` (default), ``"engelund"``,
            ``"van_gent"``, ``"sidiropoulou"``; see Notes.
        gamma : float, optional
            Added-mass coefficient of the returned medium, default 0.34.
        nu : float, optional
            Kinematic viscosity of water [m^2/s], default 1e-6 (about 20 C).
        g : float, optional
            Gravitational acceleration [m/s^2], default 9.81.
        alpha, beta : float, optional
            Override the dimensionless constants of ``"ergun"``,
            ``"engelund"`` or ``"van_gent"`` (defaults below); not allowed with
            ``"sidiropoulou"``, whose regression has no such constants.
        name : str, optional
            Label of the returned medium; by default the law, ``d50`` and ``n``.

        Returns
        -------
        Medium
            With the estimated ``a`` [s/m] and ``b`` [s^2/m^2], ``d50`` recorded.

        Raises
        ------
        ValueError
            If ``law`` is not in :data:`LAWS` (the message lists them), if
            ``d50`` is not a finite number > 0, if ``porosity`` is not in
            (0, 1), if ``nu`` or ``g`` is not a finite number > 0, or if
            ``alpha``/``beta`` are negative, non-finite or given with
            ``"sidiropoulou"``.

        Notes
        -----
        All laws give ``i = a u + b u |u|`` in the filtration velocity ``u``.
        In the three physically based laws (``n`` porosity, ``d`` = ``d50``):

        ``"ergun"`` -- Ergun, S. (1952) Fluid flow through packed columns,
        Chem. Eng. Prog. 48(2), 89-94; alpha = 150, beta = 1.75:

        .. math:: a = \alpha \frac{(1-n)^2}{n^3} \frac{\nu}{g d^2}, \qquad
                  b = \beta \frac{1-n}{n^3} \frac{1}{g d}

        ``"engelund"`` -- Engelund, F. (1953) On the laminar and turbulent
        flows of ground water through homogeneous sand, Trans. Danish Acad.
        Tech. Sci. 3(4); note the different porosity function of the linear
        term:

        .. math:: a = \alpha \frac{(1-n)^3}{n^2} \frac{\nu}{g d^2}, \qquad
                  b = \beta \frac{1-n}{n^3} \frac{1}{g d}

        with alpha = 1000, beta = 2.8, the mean values Soulsby (1997,
        Dynamics of Marine Sands, Thomas Telford, Table 6) takes from the
        range Engelund reports.  The range usually quoted for Engelund's
        constants (e.g. Burcharth & Andersen 1995, Coastal Eng. 24, 233-257)
        is alpha about 780-1500 and beta = 1.8 (uniform rounded grains) to 3.6
        (irregular angular grains); pass ``beta=3.6`` for angular material.

        ``"van_gent"`` -- van Gent, M.R.A. (1995) Wave interaction with
        permeable coastal structures, PhD thesis, Delft University of
        Technology; the Ergun-type form with alpha = 1000, beta = 1.1 for
        stationary flow (van Gent's factor ``1 + 7.5/KC`` on ``b`` for
        oscillatory flow tends to 1 as the Keulegan-Carpenter number
        ``KC -> inf`` and is omitted).

        ``"sidiropoulou"`` -- Sidiropoulou, M.G., Moutsopoulos, K.N. &
        Tsihrintzis, V.A. (2007) Determination of Forchheimer equation
        coefficients a and b, Hydrological Processes 21(4), 534-554; their
        empirical regression on literature data, dimensional (SI: ``d50`` in
        m, ``a`` in s/m, ``b`` in s^2/m^2), so ``nu`` and ``g`` are not used:

        .. math:: a = 0.003333\, d_{50}^{-1.500403}\, n^{0.060350}, \qquad
                  b = 0.194325\, d_{50}^{-1.265775}\, n^{-1.141124}

        Note that this regression makes ``a`` grow slightly with porosity,
        unlike the three laws above; it is meant for granular media within
        the range of its source data, not for extrapolation.

        What was checked, and where (mpsflow development, via a code and
        document search index):

        * Ergun: alpha = 150, beta = 1.75 and the porosity functions
          ``(1-n)^2/n^3``, ``(1-n)/n^3`` agree with Soulsby (1997) Table 6
          (an OCR copy in the index).
        * Engelund: the form, with ``(1-n)^3/n^2`` in the linear term, agrees
          with the waves2Foam manual (resistance formulation
          ``engelund1953``, which takes alpha and beta from the user) and
          with Soulsby (1997) Table 6, which also gives alpha = 1000,
          beta = 2.8.  The 780-1500 and 1.8-3.6 ranges above were not found
          in a text the index holds.
        * van Gent: the form, including the ``1 + 7.5/KC`` factor, agrees
          with waves2Foam's ``vanGent1995`` coefficients and its manual;
          SWASH (``SwashPorousStruc``) cites the same thesis for the same
          structure.  Both take alpha and beta as input, so alpha = 1000,
          beta = 1.1 were not confirmed against a source.
        * Sidiropoulou et al.: the regression form and constants agree, to
          the digits given there, with the US Army ERDC Coastal Modeling
          System (erdc/cms2d, ``source/structures/struct_lib.f90``,
          ``rubble_sidiropoulou``: ``a = 0.00333 d^-1.5 n^0.06``,
          ``b = 0.194 d^-1.265 n^-1.14``, d in m).  The full-precision
          constants used here are the ones widely quoted from the paper; the
          paper's own table could not be read (only its abstract is indexed).

        Examples
        --------
        >>> m = Medium.from_grain(d50=0.5e-3, porosity=0.4)   # Ergun
        >>> round(m.a, 3), round(m.b, 1)
        (344.037, 3344.8)
        """
        if not isinstance(law, str) or law not in LAWS:
            allowed = ", ".join(repr(x) for x in LAWS)
            raise _not_allowed("law", law, f"must be one of {allowed}")
        d = _positive("d50", d50, "a finite grain diameter in metres")
        n = _real("porosity", porosity)
        if not 0.0 < n < 1.0:
            raise _not_allowed("porosity", porosity, "must be in (0, 1) for a granular medium")
        nu_ = _positive("nu", nu, "a kinematic viscosity in m^2/s")
        g_ = _positive("g", g, "an acceleration in m/s^2")

        if law == "sidiropoulou":
            for key, value in (("alpha", alpha), ("beta", beta)):
                if value is not None:
                    raise _not_allowed(key, value, "must be None with law 'sidiropoulou'")
        else:
            alpha0, beta0 = _ALPHA_BETA[law]
            alpha_ = alpha0 if alpha is None else _non_negative("alpha", alpha)
            beta_ = beta0 if beta is None else _non_negative("beta", beta)
        try:
            if law == "sidiropoulou":
                ca, pa, qa = _SIDIROPOULOU_A
                cb, pb, qb = _SIDIROPOULOU_B
                a = ca * d**pa * n**qa
                b = cb * d**pb * n**qb
            else:
                linear = (1.0 - n) ** 3 / n**2 if law == "engelund" else (1.0 - n) ** 2 / n**3
                a = alpha_ * linear * nu_ / (g_ * d * d)
                b = beta_ * (1.0 - n) / n**3 / (g_ * d)
        except (ZeroDivisionError, OverflowError):
            a = b = math.inf
        if not (math.isfinite(a) and math.isfinite(b)):
            raise _not_allowed(
                "d50, porosity",
                (d50, porosity),
                f"must give finite Forchheimer coefficients with law {law!r} (grain or porosity far too small)",
            )

        label = name if name is not None else f"{law} (d50 = {d:g} m, n = {n:g})"
        return cls(porosity=n, a=a, b=b, gamma=gamma, name=label, d50=d)


#: Plain water: ``n = 1``, no resistance, ``C_r = 1``.
FREE_WATER: Final[Medium] = Medium(1.0, 0.0, 0.0, name="free water")

# Izumi & Mizuta (2018), Table 1 (n, d50, k_s) with a = 1/k_s and the fitted b
# of their results section; gamma 0.34 as in their Table 2.

#: Gravel 1: n 0.46, d50 15 mm, k_s 0.027 m/s, b 60 s^2/m^2.
GRAVEL_1: Final[Medium] = Medium(0.46, 1.0 / 0.027, 60.0, gamma=0.34, name="gravel 1", d50=0.015)
#: Gravel 2: n 0.46, d50 8 mm, k_s 0.027 m/s, b 60 s^2/m^2.
GRAVEL_2: Final[Medium] = Medium(0.46, 1.0 / 0.027, 60.0, gamma=0.34, name="gravel 2", d50=0.008)
#: Glass beads: n 0.40, d50 5 mm, k_s 0.015 m/s, b 110 s^2/m^2.
GLASS_BEADS: Final[Medium] = Medium(0.40, 1.0 / 0.015, 110.0, gamma=0.34, name="glass beads", d50=0.005)
