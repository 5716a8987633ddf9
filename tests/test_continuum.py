"""Checks of the paper's continuum algebra (Sec. II, Eq. lambda, Sec. V).

Every expansion is compared with a numerical integration of the exact
integrand; closed forms are compared with numerical root solves.  No expected
value here is computed by the formula under test.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import fsolve, minimize_scalar

from mdwrinkle.theory import continuum as c
from mdwrinkle.errors import ParameterError

#: amplitudes (in units of R / n) at which the remainder of an expansion is sampled
AMPLITUDES = np.array([0.04, 0.02, 0.01])


def convergence_orders(remainder, n):
    """log2 of successive ratios of ``remainder(a)`` as ``a`` halves (``a = AMPLITUDES / n``)."""
    values = np.array([remainder(a) for a in AMPLITUDES / n])
    return np.log2(np.abs(values[:-1] / values[1:]))


def assert_fourth_order(remainder, n, order=4):
    """The remainder of an O(a^2) expansion is O(a^order), ``order`` = 4 unless stated.

    The paper writes O(a^3); for a whole ``n`` every odd power vanishes
    (``a -> -a`` is the shift ``phi -> phi + pi/n``), so the remainder is O(a^4).
    """
    orders = convergence_orders(remainder, n)
    assert np.all(np.abs(orders - order) < 0.1), orders


# --------------------------------------------------------------------------
# inextensibility and Eq. (radius)
# --------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 5, 12])
def test_strip_length_expansion_remainder_is_fourth_order(n):
    rbar = 1.3
    assert_fourth_order(lambda a: c.strip_length(rbar, a, n) - c.strip_length_expansion(rbar, a, n), n)


@pytest.mark.parametrize("n", [2, 5, 12])
def test_mean_radius_of_inextensible_strip_matches_eq_radius(n):
    R = 0.7
    assert_fourth_order(lambda a: c.mean_radius(R, a, n) - (c.radius(0.0, R, a, n) - a), n)


def test_radius_conserves_length_to_second_order():
    R, n = 1.0, 6
    for a in (1e-3, 1e-4):
        rbar = c.radius(np.pi / (2 * n), R, a, n)  # cos(n phi) = 0 there
        relative_change = c.strip_length(rbar, a, n) / (2 * np.pi * R) - 1
        assert abs(relative_change) < 2 * (n * a / R) ** 4


# --------------------------------------------------------------------------
# bending (Eqs. e1, dadl) and pressure energies
# --------------------------------------------------------------------------
def test_bending_integrand_is_kappa_squared_dl_in_the_papers_form():
    phi = np.linspace(0, 2 * np.pi, 37)
    rbar, a, n, B = 1.1, 0.03, 4, 2.5
    r = rbar + a * np.cos(n * phi)
    r1, r2 = -a * n * np.sin(n * phi), -a * n * n * np.cos(n * phi)
    printed = B / 2 * (r**2 + 2 * r1**2 - r * r2) ** 2 / (r**2 + r1**2) ** 2.5
    np.testing.assert_allclose(c.bending_energy_integrand(phi, B, rbar, a, n), printed, rtol=1e-13)


def test_curvature_of_a_circle_and_of_a_shifted_circle():
    phi = np.linspace(0, 2 * np.pi, 25)
    np.testing.assert_allclose(c.curvature(phi, 2.0, 0.0, 3), 0.5, rtol=1e-14)
    # n = 1 is a rigid shift only to first order: kappa - 1/R is O(a^2)
    deviation = [np.max(np.abs(c.curvature(phi, 1.0, a, 1) - 1.0)) for a in (1e-2, 5e-3)]
    assert 3.5 < deviation[0] / deviation[1] < 4.5


@pytest.mark.parametrize("n", [1, 2, 3, 8])
def test_bending_energy_expansion_against_quadrature(n):
    B, R = 1.7, 0.9
    assert_fourth_order(lambda a: c.bending_energy_exact(B, R, a, n) - c.bending_energy(B, R, a, n), n)


# for n = 2 the a^4 terms of rbar^2 cancel and the area's remainder is O(a^6)
@pytest.mark.parametrize("n,order", [(2, 6), (3, 4), (8, 4)])
def test_pressure_energy_expansion_against_quadrature(n, order):
    sigma, sin_alpha, R = 2.0, 0.1, 0.9
    assert_fourth_order(
        lambda a: c.pressure_energy_exact(sigma, sin_alpha, R, a, n)
        - c.pressure_energy(sigma, sin_alpha, R, a, n),
        n,
        order,
    )


def test_first_harmonic_costs_no_pressure_energy_at_second_order():
    sigma, sin_alpha, R = 1.0, 0.2, 1.0
    base = 2 * np.pi * R**2 * sigma * sin_alpha
    for a in (1e-2, 1e-3):
        assert abs(c.pressure_energy_exact(sigma, sin_alpha, R, a, 1) - base) < 10 * a**4


# --------------------------------------------------------------------------
# elastic energy (Eqs. Laplace, e3, E3)
# --------------------------------------------------------------------------
def test_decay_profile_solves_laplace_with_boundary_conditions():
    n, rbar, dz = 7, 1.5, 1e-4
    z = np.linspace(0.05, 1.0, 9)
    f = lambda x: c.decay_profile(x, n, rbar)  # noqa: E731
    second = (f(z + dz) - 2 * f(z) + f(z - dz)) / dz**2
    np.testing.assert_allclose(second, n**2 / rbar**2 * f(z), rtol=1e-5)
    assert f(0.0) == 1.0 and f(-50.0) < 1e-100 and f(50.0) < 1e-100


@pytest.mark.parametrize("rbar,n", [(1.0, 3), (2.5, 3), (0.4, 10)])
def test_elastic_energy_against_double_quadrature(rbar, n):
    sigma, a = 1.3, 0.02
    np.testing.assert_allclose(c.elastic_energy_exact(sigma, rbar, a, n), c.elastic_energy(sigma, a, n), rtol=1e-9)


def test_laplace_profile_minimises_the_membrane_energy():
    sigma, rbar, a, n = 1.0, 1.0, 0.01, 6
    best = minimize_scalar(
        lambda q: c.elastic_energy_exact(sigma, rbar, a, n, decay=q), bounds=(1.0, 30.0),
        method="bounded", options={"xatol": 1e-6},
    )
    assert best.x == pytest.approx(n, rel=1e-3)


# --------------------------------------------------------------------------
# total energy (Eq. E) and instability (Eq. n0)
# --------------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 6])
def test_total_energy_without_large_n_approximation_against_quadrature(n):
    B, R, sigma, sin_alpha = 1.0, 1.0, 3.0, 0.05
    constant = np.pi * B / R + 2 * np.pi * R**2 * sigma * sin_alpha

    def remainder(a):
        exact = (c.bending_energy_exact(B, R, a, n) + c.pressure_energy_exact(sigma, sin_alpha, R, a, n)
                 + c.elastic_energy(sigma, a, n) - constant)
        return exact - c.energy(a, n, B, R, sigma, sin_alpha, large_n=False)

    assert_fourth_order(remainder, n)


PARAMETER_SETS = [
    (1.0, 1.0, 1e3),  # n0 = 10
    (1.0, 1.0, 1e6),  # n0 = 100
    (1.28e-7, 0.15, 221.0),  # a paint strip on a balloon, n0 ~ 180
]


def scaled_conditions(x, B, R, sigma, large_n):
    """The two onset conditions in units of ``sigma n`` (unknowns ``n``, ``sin_alpha``)."""
    n, sin_alpha = x
    return np.array(c.instability_conditions(n, sin_alpha, B, R, sigma, large_n)) / (sigma * np.array([n, 1.0]))


@pytest.mark.parametrize("B,R,sigma", PARAMETER_SETS)
@pytest.mark.parametrize("start", [(0.7, 0.6), (1.4, 1.5)])
def test_closed_form_n0_solves_the_instability_conditions(B, R, sigma, start):
    guess = (start[0] * np.cbrt(sigma * R**3 / B) * 1.1, start[1] * 1.5 / np.cbrt(sigma * R**3 / B))
    root, info, ier, msg = fsolve(scaled_conditions, guess, args=(B, R, sigma, True), full_output=True, xtol=1e-13)
    assert ier == 1, msg
    assert root[0] == pytest.approx(c.n0(B, R, sigma), rel=1e-9)
    assert root[1] == pytest.approx(c.critical_sin_alpha(root[0]), rel=1e-9)


@pytest.mark.parametrize("B,R,sigma", PARAMETER_SETS)
def test_exact_onset_keeping_n2_minus_1_against_root_solve(B, R, sigma):
    n_exact, s_exact = c.critical_mode_exact(B, R, sigma)
    start = (float(c.n0(B, R, sigma)), float(c.critical_sin_alpha(c.n0(B, R, sigma))))
    root = fsolve(scaled_conditions, start, args=(B, R, sigma, False), xtol=1e-13)
    np.testing.assert_allclose(root, [n_exact, s_exact], rtol=1e-9)


@pytest.mark.parametrize("target", [10.0, 30.0, 100.0])
def test_large_n_approximation_shifts_n_by_one_over_n0(target):
    B, R = 1.0, 1.0
    sigma = target**3 * B / R**3
    n_exact, _ = c.critical_mode_exact(B, R, sigma)
    shift_times_n0 = (n_exact - c.n0(B, R, sigma)) * target
    assert abs(shift_times_n0 - 1.0) < 3.0 / target**2


@pytest.mark.parametrize("B,R,sigma", PARAMETER_SETS)
def test_energy_and_its_n_derivative_vanish_at_onset(B, R, sigma):
    a, n = 1e-4, float(c.n0(B, R, sigma))
    s = float(c.critical_sin_alpha(n))
    scale = np.pi * a**2 / 2 * sigma * n  # size of each term of Eq. (E)
    e = lambda m: c.energy(a, m, B, R, sigma, s)  # noqa: E731
    assert abs(e(n)) < 1e-10 * scale
    # central differences of a function with a nonzero slope do not shrink with the
    # step; here they fall like dn^2 (the third-derivative error), so dE/dn = 0
    steps = 1e-2 * n / np.array([1.0, 2.0, 4.0])
    slopes = np.array([(e(n + d) - e(n - d)) / (2 * d) for d in steps])
    np.testing.assert_allclose(slopes[:-1] / slopes[1:], 4.0, rtol=0.02)
    away = (e(1.1 * n + steps[0]) - e(1.1 * n - steps[0])) / (2 * steps[0])
    assert abs(slopes[0]) < 1e-3 * abs(away)
    d = steps[0]
    assert (e(n + d) - 2 * e(n) + e(n - d)) / d**2 > 0  # a minimum in n


@pytest.mark.parametrize("B,R,sigma", PARAMETER_SETS)
def test_onset_separates_stable_from_unstable_tension_angles(B, R, sigma):
    n_c = float(c.n0(B, R, sigma))
    n = np.linspace(1.0, 10 * n_c, 200001)
    s_c = float(c.critical_sin_alpha(n_c))
    assert np.min(c.energy(1.0, n, B, R, sigma, 0.99 * s_c)) > 0
    below = c.energy(1.0, n, B, R, sigma, 1.01 * s_c)
    assert np.min(below) < 0 and n[np.argmin(below)] == pytest.approx(n_c, rel=0.02)


# --------------------------------------------------------------------------
# Eq. (lambda) and the material relations
# --------------------------------------------------------------------------
def test_two_forms_of_the_wavelength_agree():
    rng = np.random.default_rng(3)
    E, w, nu = 2.7e8 * rng.uniform(0.5, 2, 5), rng.uniform(1e-3, 1e-2, 5), rng.uniform(0, 0.49, 5)
    h, R = rng.uniform(2e-5, 2e-4, 5), rng.uniform(0.1, 0.2, 5)
    R_f, P_f = R * rng.uniform(0.9, 1.0, 5), rng.uniform(2e3, 4e3, 5)
    B, sigma = c.bending_modulus(E, w, h, nu), c.tension(R_f, P_f)
    np.testing.assert_allclose(c.wavelength(B, R, R_f, sigma),
                               c.wavelength_material(E, w, nu, h, R, R_f, P_f), rtol=1e-13)


def test_wavelength_reduces_to_the_abstract_form_when_radius_is_unchanged():
    B, R, sigma = 3e-7, 0.15, 230.0
    assert c.wavelength(B, R, R, sigma) == pytest.approx(2 * np.pi * (B / sigma) ** (1 / 3), rel=1e-13)


def test_fig2b_caption_abscissa_belongs_to_the_arc_length_wavelength():
    # Eq. (lambda) uses 2 pi R_f / n0; the caption's (h^3/(R_f P_f))^(1/3) is 2 pi R / n0
    E, w, nu, h, R, R_f, P_f = 2.7e8, 5e-3, 0.35, 1e-4, 0.15, 0.1425, 3100.0
    n = c.n0(c.bending_modulus(E, w, h, nu), R, c.tension(R_f, P_f))
    caption = c.wavelength_slope(E, w, nu) * np.cbrt(h**3 / (R_f * P_f))
    assert caption == pytest.approx(2 * np.pi * R / n, rel=1e-13)
    assert c.wavelength_material(E, w, nu, h, R, R_f, P_f) == pytest.approx(caption * R_f / R, rel=1e-13)


def test_youngs_modulus_from_slope_inverts_the_slope():
    slope = c.wavelength_slope(2.7e8, 5e-3, 0.35)
    assert c.youngs_modulus_from_slope(slope, 5e-3, 0.35) == pytest.approx(2.7e8, rel=1e-13)


def test_bending_modulus_of_a_plate_strip():
    # a 1 m wide, 1 m thick plate with nu = 0: B = E/12 (beam theory, I = w h^3 / 12)
    assert c.bending_modulus(12.0, 1.0, 1.0, 0.0) == pytest.approx(1.0)


def test_extensible_wavelength_grows_like_square_root_of_b():
    B = np.array([1e-8, 1e-6])
    lam = 2 * np.pi * 0.15 / c.extensible_wavenumber(B, 0.15, 200.0)
    assert np.log(lam[1] / lam[0]) / np.log(B[1] / B[0]) == pytest.approx(0.5, rel=1e-12)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, np.inf])
def test_bad_inputs_name_the_parameter(bad):
    with pytest.raises(ParameterError, match="sigma"):
        c.n0(1.0, 1.0, bad)


def test_exact_ring_integrals_need_a_whole_number_of_wrinkles():
    with pytest.raises(ParameterError, match="n must be a whole number"):
        c.mean_radius(1.0, 0.01, 2.5)


# --------------------------------------------------------------------------
# Sec. V: Fourier form and long-range kernel
# --------------------------------------------------------------------------
def numerical_kernel_transform(k, t):
    """``int V(x) cos(k x) dx`` by quadrature (delta part analytic, smooth part by QAWF)."""
    smooth, _ = quad(lambda x: c.kernel_smooth(x, t), 0, np.inf, weight="cos", wvar=k)
    return 1.0 / t + 2.0 * smooth


@pytest.mark.parametrize("t", [0.3, 2.0])
@pytest.mark.parametrize("k", [0.01, 0.5, 3.0])
def test_kernel_fourier_transform_by_quadrature(k, t):
    assert numerical_kernel_transform(k, t) == pytest.approx(c.kernel_fourier(k, t), rel=1e-7, abs=1e-10)


def test_kernel_integrates_to_zero():
    t = 0.7
    total = 1.0 / t + 2.0 * quad(lambda x: c.kernel_smooth(x, t), 0, np.inf)[0]
    assert abs(total) < 1e-10


@pytest.mark.parametrize("kt", [1e-3, 1e-2, 1e-1])
def test_kernel_reproduces_the_abs_k_term_at_small_kt(kt):
    t = 0.5
    k = kt / t
    ratio = numerical_kernel_transform(k, t) / k
    assert ratio - 1.0 == pytest.approx(-kt / 2, rel=0.05)


@pytest.mark.parametrize("n", [3, 20, 57])
def test_fourier_energy_of_one_harmonic_is_eq_E(n):
    B, R, sigma, sin_alpha, a = 2e-7, 0.15, 200.0, 0.01, 1e-4
    phi = np.linspace(0, 2 * np.pi, 512, endpoint=False)
    u = a * np.cos(n * phi + 0.3)
    expected = c.energy(a, n, B, R, sigma, sin_alpha)
    assert c.fourier_energy(u, B, R, sigma, sin_alpha) == pytest.approx(expected, rel=1e-10)


def test_real_space_form_with_kernel_reproduces_eq_E():
    B, R, sigma, sin_alpha, a, n = 1.0, 1.0, 50.0, 0.03, 1e-2, 9
    k, length = n / R, 2 * np.pi * R
    u = lambda l: a * np.cos(k * l)  # noqa: E731
    def local_density(l):  # B/2 (u'')^2 - R sigma sin(alpha) (u')^2
        return B / 2 * (a * k**2 * np.cos(k * l)) ** 2 - R * sigma * sin_alpha * (a * k * np.sin(k * l)) ** 2

    local, _ = quad(local_density, 0, length, limit=200)
    # for u = a cos(k l), int dl2 V(l1 - l2) u(l2) = V_k u(l1) on the ring as on the line
    t = 1e-5
    nonlocal_, _ = quad(lambda l: u(l) ** 2, 0, length, limit=200)
    total = local + sigma * numerical_kernel_transform(k, t) * nonlocal_
    assert total == pytest.approx(c.energy(a, n, B, R, sigma, sin_alpha), rel=10 * k * t)
