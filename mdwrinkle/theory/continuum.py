"""Continuum theory of the onset of wrinkling (Concha et al., Sec. II and Sec. V).

A stiff, inextensible strip of bending modulus ``B`` and length ``2 pi R``
circumscribes a membrane under tension ``sigma``.  The strip's radius is
``r(phi) = rbar + a cos(n phi)``.  This module holds every formula of the
paper's section "Calculation of the Instability Wavenumber", the wavelength
prediction of "Measurements of Initial Instability" (Eq. ``lambda``), and the
Fourier / long-range-kernel form of the energy of "Concluding Remarks".

For each O(a^2) expansion the paper prints, the module also gives the exact
integrand (and its numerical integral over the ring), so that the expansions
can be checked rather than restated; ``tests/test_continuum.py`` does that.

Conventions: SI units throughout (``B`` in N m^2, ``sigma`` in N/m, lengths in
m, pressures in Pa); ``n`` is the number of wrinkles around the strip; angles
enter only through ``sin_alpha``.

Where the paper's printed algebra is wrong or approximate, the docstring of
the function concerned says so ("Notes"); ``docs/continuum.md`` collects
these remarks.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.integrate import dblquad, quad
from scipy.optimize import brentq

from mdwrinkle.errors import ParameterError

__all__ = [
    "require_positive",
    "strip_length_integrand",
    "strip_length",
    "strip_length_expansion",
    "mean_radius",
    "radius",
    "curvature",
    "bending_energy_integrand",
    "bending_energy_exact",
    "bending_energy",
    "pressure",
    "pressure_energy_integrand",
    "pressure_energy_exact",
    "pressure_energy",
    "decay_profile",
    "elastic_energy_integrand",
    "elastic_energy_exact",
    "elastic_energy",
    "energy",
    "instability_conditions",
    "n0",
    "critical_sin_alpha",
    "critical_mode_exact",
    "bending_modulus",
    "tension",
    "wavelength",
    "wavelength_material",
    "scaling_variable",
    "wavelength_slope",
    "youngs_modulus_from_slope",
    "extensible_wavenumber",
    "fourier_energy_density",
    "fourier_energy",
    "kernel_smooth",
    "kernel_fourier",
]

#: Relative tolerance of the ring integrals (``scipy.integrate.quad``).
QUAD_RTOL = 1e-13


# --------------------------------------------------------------------------
# input checks
# --------------------------------------------------------------------------
def require_positive(name: str, value) -> np.ndarray:
    """Return ``value`` as a float array after checking it is positive and finite.

    Parameters
    ----------
    name : str
        Name of the quantity, used in the error message.
    value : float or array_like
        The value(s) to check.

    Raises
    ------
    ParameterError
        If any element is not a finite number > 0.
    """
    arr = np.asarray(value, dtype=float)
    if arr.size == 0 or not np.all(np.isfinite(arr)) or not np.all(arr > 0):
        raise ParameterError(f"{name} must be a finite number > 0 (got {value!r})")
    return arr


def _require_mode(n) -> int:
    """Check that ``n`` is a whole number of wrinkles >= 1 (exact ring integrals)."""
    if not float(n).is_integer() or n < 1:
        raise ParameterError(
            f"n must be a whole number >= 1 for the exact ring integrals (got {n!r})"
        )
    return int(n)


def _ring_integral(integrand: Callable[[float], float]) -> float:
    """Integrate ``integrand(phi)`` over ``phi`` in ``[0, 2 pi]`` with ``quad``."""
    value, _ = quad(integrand, 0.0, 2.0 * np.pi, epsabs=0.0, epsrel=QUAD_RTOL, limit=500)
    return value


def _shape(phi, rbar, a, n):
    """``r``, ``r' = dr/dphi`` and ``r''`` for ``r(phi) = rbar + a cos(n phi)``."""
    cos, sin = np.cos(n * phi), np.sin(n * phi)
    return rbar + a * cos, -a * n * sin, -a * n**2 * cos


# --------------------------------------------------------------------------
# inextensibility: first equation of Sec. II and Eq. (radius)
# --------------------------------------------------------------------------
def strip_length_integrand(phi, rbar, a, n):
    """Element of strip length ``dl/dphi = sqrt(r^2 + r'^2)`` (first equation, Sec. II).

    Parameters
    ----------
    phi : float or ndarray
        Polar angle.
    rbar, a, n : float
        Mean radius, amplitude and wavenumber of ``r = rbar + a cos(n phi)``.
    """
    r, dr, _ = _shape(phi, rbar, a, n)
    return np.sqrt(r**2 + dr**2)


def strip_length(rbar: float, a: float, n: int) -> float:
    """Exact length ``int_0^{2 pi} sqrt(r^2 + r'^2) dphi`` of the wrinkled strip.

    First (unlabelled) equation of Sec. II, integrated numerically; ``n`` must
    be whole so that the curve closes.
    """
    n = _require_mode(n)
    return _ring_integral(lambda phi: strip_length_integrand(phi, rbar, a, n))


def strip_length_expansion(rbar, a, n):
    """Strip length to O(a^2): ``2 pi rbar + pi a^2 n^2 / (2 rbar)``.

    First (unlabelled) equation of Sec. II.  The paper writes the remainder as
    O(a^3); for a whole ``n`` it is O(a^4), because ``a -> -a`` is the shift
    ``phi -> phi + pi/n``, which leaves the integral over a full turn unchanged,
    so every odd power of ``a`` vanishes.
    """
    return 2.0 * np.pi * rbar + np.pi * a**2 * n**2 / (2.0 * rbar)


def mean_radius(R: float, a: float, n: int) -> float:
    """Exact mean radius ``rbar`` of a strip of length ``2 pi R`` wrinkled with ``(a, n)``.

    Solves ``strip_length(rbar, a, n) = 2 pi R`` (inextensibility, first
    equation of Sec. II) with ``brentq``.  To O(a^2) the root is
    ``R - n^2 a^2 / (4 R)`` (Eq. ``radius``).

    Parameters
    ----------
    R : float
        Radius of the unwrinkled strip (its length is ``2 pi R``).
    a : float
        Wrinkle amplitude, ``|a| n < R``.
    n : int
        Number of wrinkles.
    """
    n = _require_mode(n)
    target = 2.0 * np.pi * R
    # the length grows with rbar and exceeds 2 pi rbar, so the root lies below R
    low = max(R - (n * a) ** 2 / R - abs(a), 1e-3 * R)
    return brentq(lambda rb: strip_length(rb, a, n) - target, low, R, xtol=1e-15 * R, rtol=1e-15)


def radius(phi, R, a, n):
    """Strip radius to O(a^2): ``r(phi) = R + a cos(n phi) - n^2 a^2 / (4 R)``.

    Eq. (``radius``): the mean radius shrinks by ``n^2 a^2/(4R)`` so that the
    length ``2 pi R`` of the inextensible strip is conserved.
    """
    return R + a * np.cos(n * phi) - n**2 * a**2 / (4.0 * R)


# --------------------------------------------------------------------------
# bending energy: Eqs. (e1), (dadl) and their expansion
# --------------------------------------------------------------------------
def curvature(phi, rbar, a, n):
    """Local curvature ``kappa = (r^2 + 2 r'^2 - r r'') / (r^2 + r'^2)^{3/2}``.

    Eq. (``dadl``) for ``r(phi) = rbar + a cos(n phi)``.
    """
    r, dr, d2r = _shape(phi, rbar, a, n)
    return (r**2 + 2.0 * dr**2 - r * d2r) / (r**2 + dr**2) ** 1.5


def bending_energy_integrand(phi, B, rbar, a, n):
    """Integrand of ``E_bending = B/2 int kappa^2 dl`` per unit ``phi``.

    Eq. (``e1``) with Eq. (``dadl``) and ``dl = sqrt(r^2 + r'^2) dphi``:
    ``B/2 (r^2 + 2 r'^2 - r r'')^2 / (r^2 + r'^2)^{5/2}``.
    """
    r, dr, _ = _shape(phi, rbar, a, n)
    return 0.5 * B * curvature(phi, rbar, a, n) ** 2 * np.sqrt(r**2 + dr**2)


def bending_energy_exact(B: float, R: float, a: float, n: int) -> float:
    """Bending energy (Eq. ``e1``) of the inextensible strip, integrated numerically.

    The mean radius is the exact root of the length constraint
    (:func:`mean_radius`), not its O(a^2) form.
    """
    rbar = mean_radius(R, a, n)
    return _ring_integral(lambda phi: bending_energy_integrand(phi, B, rbar, a, n))


def bending_energy(B, R, a, n):
    """Bending energy to O(a^2): ``pi B / R + pi B a^2 (n^2 - 1)^2 / (2 R^3)``.

    Unlabelled equation after Eq. (``dadl``), with ``r(phi)`` from
    Eq. (``radius``).  Checked numerically against
    :func:`bending_energy_exact`: correct, and (for a whole ``n``) the
    remainder is O(a^4), not O(a^3) as printed.  ``n = 1`` (a rigid shift)
    costs nothing.
    """
    return np.pi * B / R + np.pi * B * a**2 * (n**2 - 1) ** 2 / (2.0 * R**3)


# --------------------------------------------------------------------------
# pressure energy
# --------------------------------------------------------------------------
def pressure(sigma, sin_alpha):
    """Inward force per unit length on the strip, ``p = -2 sigma sin(alpha)`` (Sec. II).

    ``alpha`` is the angle between strip and rubber at the strip's edges (inset
    of Fig. 2(a)); the rubber pulls on both edges, hence the factor 2.
    """
    return -2.0 * sigma * sin_alpha


def pressure_energy_integrand(phi, sigma, sin_alpha, rbar, a, n):
    """Integrand of ``E_pressure = -p A = -p/2 int r^2 dphi`` per unit ``phi``."""
    r, _, _ = _shape(phi, rbar, a, n)
    return -0.5 * pressure(sigma, sin_alpha) * r**2


def pressure_energy_exact(sigma: float, sin_alpha: float, R: float, a: float, n: int) -> float:
    """``-p/2 int_0^{2 pi} r(phi)^2 dphi`` for the inextensible strip, numerically.

    Exact form of the unlabelled ``E_pressure`` equation of Sec. II, with the
    mean radius from :func:`mean_radius`.
    """
    rbar = mean_radius(R, a, n)
    return _ring_integral(
        lambda phi: pressure_energy_integrand(phi, sigma, sin_alpha, rbar, a, n)
    )


def pressure_energy(sigma, sin_alpha, R, a, n):
    """Pressure energy to O(a^2): ``2 pi R^2 sigma sin(a) - pi (n^2-1) a^2 sigma sin(a)``.

    Unlabelled ``E_pressure`` equation of Sec. II.  Correct; the remainder is
    O(a^4) for a whole ``n`` (it comes only from the O(a^4) term of the mean
    radius).  Valid before the instability only (``p`` independent of ``phi``).
    """
    return 2.0 * np.pi * R**2 * sigma * sin_alpha - np.pi * (n**2 - 1) * a**2 * sigma * sin_alpha


# --------------------------------------------------------------------------
# elastic energy of the membrane: Eqs. (Laplace), (e3), (E3)
# --------------------------------------------------------------------------
def decay_profile(z, n, rbar, decay=None):
    """Membrane deformation profile ``f(z) = exp(-q |z| / rbar)`` with ``q = |n|``.

    With ``q = |n|`` this is the solution of ``f'' - n^2 f / rbar^2 = 0`` with
    ``f(0) = 1`` and ``f(+-inf) = 0``, i.e. Eq. (``Laplace``) for the ansatz
    ``u = f(z) a cos(n phi)``.  ``decay`` sets another ``q`` (a trial function
    for variational checks).
    """
    q = abs(n) if decay is None else decay
    return np.exp(-q * np.abs(z) / rbar)


def elastic_energy_integrand(z, phi, sigma, rbar, a, n, decay=None):
    """Integrand of Eq. (``e3``), ``rbar sigma/2 [u_z^2 + u_phi^2 / rbar^2]``.

    For ``u(z, phi) = f(z) a cos(n phi)`` with ``f`` from :func:`decay_profile`;
    integrate over ``phi`` in ``[0, 2 pi]`` and ``z`` over the whole line
    (the membrane on both sides of the strip).
    """
    q = abs(n) if decay is None else decay
    f = decay_profile(z, n, rbar, q)
    du_dz = -q / rbar * np.sign(z) * f * a * np.cos(n * phi)
    du_dphi = -n * f * a * np.sin(n * phi)
    return rbar * 0.5 * sigma * (du_dz**2 + du_dphi**2 / rbar**2)


def elastic_energy_exact(sigma: float, rbar: float, a: float, n: int, decay=None) -> float:
    """Eq. (``e3``) integrated numerically (``dblquad``; ``z`` over both sides)."""
    half, _ = dblquad(
        lambda z, phi: elastic_energy_integrand(z, phi, sigma, rbar, a, n, decay),
        0.0, 2.0 * np.pi, 0.0, np.inf, epsabs=0.0, epsrel=1e-11,
    )
    return 2.0 * half


def elastic_energy(sigma, a, n):
    """Elastic energy of the membrane, ``pi sigma a^2 |n|`` (Eq. ``E3``).

    Within the linear (Laplace) membrane model this is exact, not only
    O(a^2): the energy (Eq. ``e3``) is quadratic in ``u``, and ``rbar`` cancels.
    The strip's width is neglected (the membrane starts at ``z = 0``).
    """
    return np.pi * sigma * a**2 * np.abs(n)


# --------------------------------------------------------------------------
# total energy and the instability: Eqs. (E), (n0)
# --------------------------------------------------------------------------
def _harmonic(n, large_n: bool):
    """``n^2`` (paper's large-n approximation) or the exact ``n^2 - 1``."""
    return n**2 if large_n else n**2 - 1


def energy(a, n, B, R, sigma, sin_alpha, large_n: bool = True):
    """Total O(a^2) energy ``E(a, n) = pi a^2/2 (B m^2/R^3 - 2 m sigma sin(a) + 2 sigma |n|)``.

    Eq. (``E``) with ``m = n^2`` (``large_n=True``, as printed).  With
    ``large_n=False``, ``m = n^2 - 1``: the exact sum of the O(a^2) parts of
    the bending, pressure and elastic energies, without the paper's
    approximation ``n^2 - 1 ~ n^2``.  The ``a``-independent terms
    ``pi B/R + 2 pi R^2 sigma sin(alpha)`` are dropped, as in the paper.
    """
    m = _harmonic(n, large_n)
    return 0.5 * np.pi * a**2 * (
        B * m**2 / R**3 - 2.0 * m * sigma * sin_alpha + 2.0 * sigma * np.abs(n)
    )


def instability_conditions(n, sin_alpha, B, R, sigma, large_n: bool = True):
    """Residuals of ``E(a, n) = 0`` and ``dE/dn = 0`` divided by ``pi a^2 / 2``.

    Unlabelled pair of equations before Eq. (``n0``):
    ``B n^4/R^3 - 2 n^2 sigma sin(a) + 2 sigma n`` and
    ``4 B n^3/R^3 - 4 n sigma sin(a) + 2 sigma`` for ``large_n=True``;
    with ``large_n=False`` the same with ``n^2 -> n^2 - 1`` (``n > 0``).

    Returns
    -------
    tuple of float
        ``(E / (pi a^2/2), dE/dn / (pi a^2/2))``.
    """
    m = _harmonic(n, large_n)
    value = B * m**2 / R**3 - 2.0 * m * sigma * sin_alpha + 2.0 * sigma * n
    slope = 4.0 * B * n * m / R**3 - 4.0 * n * sigma * sin_alpha + 2.0 * sigma
    return value, slope


def n0(B, R, sigma):
    """Instability wavenumber ``n0 = (sigma R^3 / B)^{1/3}`` (Eq. ``n0``).

    Closed-form solution of :func:`instability_conditions` in the paper's
    large-n approximation.  Subtracting the first condition from ``n/2`` times
    the second gives ``B n^4/R^3 = sigma n``.
    """
    B, R, sigma = (require_positive(k, v) for k, v in (("B", B), ("R", R), ("sigma", sigma)))
    return np.cbrt(sigma * R**3 / B)


def critical_sin_alpha(n):
    """Pulling angle at onset, ``sin(alpha) = 3 / (2 n)`` (equation after Eq. ``n0``)."""
    return 1.5 / np.asarray(n, dtype=float)


def critical_mode_exact(B: float, R: float, sigma: float) -> tuple[float, float]:
    """Onset ``(n, sin_alpha)`` keeping ``n^2 - 1`` instead of ``n^2``.

    Eliminating ``sin(alpha)`` from the two conditions with ``m = n^2 - 1``
    gives ``n (n^2 - 1)^2 / (n^2 + 1) = sigma R^3 / B`` and
    ``sin(alpha) = B (n^2 - 1)/(sigma R^3) + 1/(2 n)``.  Since the left side is
    ``n^3 (1 - 3/n^2 + ...)``, ``n = n0 + 1/n0 + O(n0^-3)``: the paper's
    approximation shifts ``n`` by about ``1/n0`` (for the balloons,
    ``n0 ~ 100-700``, a relative error below 1e-4).
    """
    target = float(n0(B, R, sigma)) ** 3

    def excess(n):
        return n * (n * n - 1.0) ** 2 / (n * n + 1.0) - target

    n = brentq(excess, 1.0, max(3.0, 2.0 * np.cbrt(target)), xtol=1e-14, rtol=1e-15)
    return n, B * (n * n - 1.0) / (sigma * R**3) + 0.5 / n


# --------------------------------------------------------------------------
# material parameters and the wavelength: Eq. (lambda), Sec. III
# --------------------------------------------------------------------------
def bending_modulus(E, w, h, nu):
    """Strip bending modulus ``B = E w h^3 / (12 (1 - nu^2))`` (Sec. III, after Landau).

    Parameters
    ----------
    E : float
        Young's modulus of the strip (Pa).
    w : float
        Strip width (m).
    h : float or ndarray
        Strip thickness (m).
    nu : float
        Poisson ratio, ``-1 < nu < 1`` here (``1 - nu^2 > 0``).
    """
    return E * w * h**3 / (12.0 * (1.0 - nu**2))


def tension(R_f, P_f):
    """Membrane tension from Laplace's law for a sphere, ``sigma = R_f P_f / 2`` (Sec. III)."""
    return 0.5 * R_f * P_f


def wavelength(B, R, R_f, sigma):
    """Wavelength at onset, ``lambda = 2 pi R_f / n0 = 2 pi R_f (B / (R^3 sigma))^{1/3}``.

    First form of Eq. (``lambda``).

    Notes
    -----
    The paper divides the final balloon radius ``R_f`` (not the strip radius
    ``R``, which the inextensible strip keeps) by ``n0``; the arc length between
    wrinkles along the strip is ``2 pi R / n0 = 2 pi (B/sigma)^{1/3}``, larger
    by ``R/R_f ~ 1.05``.  That form is the abstract's, and with
    ``sigma = R_f P_f/2`` it is ``S (h^3/(R_f P_f))^{1/3}``, the abscissa
    printed in the caption of Fig. 2(b); the text's Eq. (``lambda``) and its
    abscissa ``(R_f^2 h^3/(R^3 P_f))^{1/3}`` go with ``2 pi R_f / n0``.  We
    implement Eq. (``lambda``) as printed, since it defines the fit of
    Fig. 2(b); the other reading would lower the fitted ``E`` by a factor
    ``(R_f/R)^3 ~ 0.86``.
    """
    return 2.0 * np.pi * R_f / n0(B, R, sigma)


def scaling_variable(h, R, R_f, P_f):
    """Abscissa of Fig. 2(b), ``X = (R_f^2 h^3 / (R^3 P_f))^{1/3}``, in (m^2/Pa)^{1/3}.

    Notes
    -----
    The caption of Fig. 2(b) prints ``(h^3/(R_f P_f))^{1/3}``; that differs
    from the text's ``(R_f^2 h^3/(R^3 P_f))^{1/3}`` by ``R/R_f``, and belongs
    to ``lambda = 2 pi R / n0`` (see :func:`wavelength`).  The text's form
    follows from Eq. (``lambda``) as printed and is used here.
    """
    return np.cbrt(R_f**2 * h**3 / (R**3 * P_f))


def wavelength_slope(E, w, nu):
    """Slope of ``lambda`` against :func:`scaling_variable`, ``2 pi (E w/(6 (1-nu^2)))^{1/3}``.

    Second form of Eq. (``lambda``), in (Pa m)^{1/3}.
    """
    return 2.0 * np.pi * np.cbrt(E * w / (6.0 * (1.0 - nu**2)))


def youngs_modulus_from_slope(slope, w, nu):
    """Invert :func:`wavelength_slope`: ``E = 6 (1 - nu^2) (slope / (2 pi))^3 / w``."""
    return 6.0 * (1.0 - nu**2) * (slope / (2.0 * np.pi)) ** 3 / w


def wavelength_material(E, w, nu, h, R, R_f, P_f):
    """``lambda = 2 pi (E w / (6 (1-nu^2)))^{1/3} (R_f^2 h^3 / (R^3 P_f))^{1/3}``.

    Second form of Eq. (``lambda``), in terms of measured quantities; equal to
    :func:`wavelength` with ``B`` from :func:`bending_modulus` and ``sigma``
    from :func:`tension`.
    """
    return wavelength_slope(E, w, nu) * scaling_variable(h, R, R_f, P_f)


def extensible_wavenumber(B, R, sigma):
    """Wavenumber scaling for an extensible strip, ``n ~ (sigma R^3 / B)^{1/2}`` (Sec. III).

    Notes
    -----
    The paper prints ``lambda ~ (sigma R^3/B)^{1/2}`` for thin, extensible
    strips (citing unpublished work).  As printed, ``lambda`` would *decrease*
    with ``B``, contradicting both the inextensible result (``lambda ~
    B^{1/3}``) and the simulations (``lambda ~ J^{1/2}``, Sec. IV).  The
    printed quantity must be the wavenumber, not the wavelength, so we
    implement ``n ~ (sigma R^3/B)^{1/2}``, i.e. ``lambda = 2 pi R / n ~
    B^{1/2}``.  The O(1) prefactor is not given in the paper and is set to 1:
    use this for scaling only.
    """
    B, R, sigma = (require_positive(k, v) for k, v in (("B", B), ("R", R), ("sigma", sigma)))
    return np.sqrt(sigma * R**3 / B)


# --------------------------------------------------------------------------
# Fourier form and long-range kernel: Sec. V (Concluding Remarks)
# --------------------------------------------------------------------------
def fourier_energy_density(k, B, R, sigma, sin_alpha):
    """Energy per mode, ``B k^4/2 - R sigma sin(alpha) k^2 + sigma |k|``.

    The integrand of the Fourier form of Eq. (``E``) in Sec. V, ``k`` being
    the wavevector along the strip (``k = n/R``).

    Notes
    -----
    The paper prints ``B k^4/2 + k^2 - R sigma sin(alpha) + sigma |k|``: the
    ``k^2`` must multiply ``-R sigma sin(alpha)`` (as printed, the terms do not
    even share units).  The corrected form reproduces Eq. (``E``) term by
    term, and the paper's own real-space form
    ``B/2 (u'')^2 - R sigma sin(alpha) (u')^2``.
    """
    return 0.5 * B * k**4 - R * sigma * sin_alpha * k**2 + sigma * np.abs(k)


def fourier_energy(u, B, R, sigma, sin_alpha):
    """Energy (large-n form of Eq. ``E``) of an arbitrary ring deformation ``u``.

    ``E = 2 pi R sum_n F(n/R) |c_n|^2`` with ``c_n`` the Fourier-series
    coefficients of ``u(l) = sum_n c_n exp(i n l/R)`` and ``F`` the
    :func:`fourier_energy_density`.  This is the discrete (ring) reading of
    the paper's ``2 pi R int dk/2pi (...) |u_k|^2``.

    Parameters
    ----------
    u : array_like
        ``u(l) = r - rbar`` sampled at ``N`` equally spaced points around the strip.
    B, R, sigma, sin_alpha : float
        As in :func:`energy`.
    """
    u = np.asarray(u, dtype=float)
    c = np.fft.fft(u) / u.size
    k = np.fft.fftfreq(u.size, d=1.0 / u.size) / R
    return 2.0 * np.pi * R * float(np.sum(fourier_energy_density(k, B, R, sigma, sin_alpha) * np.abs(c) ** 2))


def kernel_smooth(x, t):
    """Smooth part of the long-range kernel, ``-1 / (pi (x^2 + t^2))`` (Sec. V).

    The full kernel is ``V(x) = delta(x)/t - 1/(pi (x^2 + t^2))``, ``t`` an
    ultraviolet cutoff; the delta part is kept analytic in :func:`kernel_fourier`.
    """
    return -1.0 / (np.pi * (x**2 + t**2))


def kernel_fourier(k, t):
    """Fourier transform of ``V(x)``: ``V_k = (1 - exp(-|k| t)) / t``.

    The transform of ``1/(pi (x^2 + t^2))`` is ``exp(-|k| t)/t``, so
    ``V_k = |k| - k^2 t/2 + O(k^3 t^2)``: the ``sigma |k|`` term of the
    Fourier energy for ``|k| t << 1``, and ``V_0 = 0``.  (Note the ``1/t`` on the
    exponential: ``1/t - exp(-|k| t)`` would not vanish at ``k = 0``.)
    """
    return -np.expm1(-np.abs(k) * t) / t
