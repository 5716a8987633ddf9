"""Wrinkle metrology: a strip's Young's modulus from its wrinkle wavelength (Fig. 2).

The paper's practical result (Sec. III, Eq. ``lambda``) is that the onset
wavelength of a paint strip on a deflating balloon is

    lambda = S X,   S = 2 pi (E w / (6 (1 - nu^2)))^{1/3},
    X = (R_f^2 h^3 / (R^3 P_f))^{1/3},

independent of the rubber's elasticity.  Given measurements of ``h``, ``R``,
``R_f``, ``P_f`` and ``lambda`` on several balloons, this module

* fits the line ``lambda = S X`` through the origin (Fig. 2(b)) and returns
  ``E`` (and ``B = E w h^3 / (12 (1 - nu^2))``) with the uncertainty
  propagated from the slope, ``dE/E = 3 dS/S``;
* fits ``log lambda`` against ``log (R_f^2 h^3/(R^3 P_f))`` (Fig. 2(a)) and
  returns the power-law exponent (theory: 1/3) with its uncertainty.

Errors are in both axes: the abscissa's (mostly the ~10 % variability of the
paint thickness) are larger than the ordinate's.  :func:`fit_line` minimises
the effective-variance chi-square ``sum (y - f(x))^2 / (sy^2 + f'(x)^2 sx^2)``,
which for a straight line is exactly the orthogonal-distance (Deming / ODR)
objective with the true abscissae profiled out (``scipy.odr`` itself is
deprecated since SciPy 1.17).  Parameter uncertainties are scaled by
``sqrt(chi2/dof)``, like ``scipy.odr``'s ``sd_beta``.

Both fits are done on logarithms.  The uncertainties are relative (10 % of
``h``); on linear axes the weights ``1/(0.1 h_obs)^2`` then depend on the
noise itself, and over 1000 synthetic sets of 20 balloons an ODR fit of
``lambda = S X`` on linear axes put ``E`` high by 0.5 standard deviations
(about 3.5 %).  On logarithmic axes the relative errors are the constant
weights, ``lambda = S X`` is ``ln lambda = ln S + ln X`` (a line of slope 1),
and the bias drops to 0.1 standard deviations (see ``docs/continuum.md``).

CSV format (SI units, one balloon per row, ``#`` starts a comment line, other
columns are ignored):

============== ===== ======== =============================================
column         unit  required meaning
============== ===== ======== =============================================
h              m     yes      strip (paint) thickness
h_err          m     yes      its uncertainty (> 0)
R              m     yes      strip radius before deflation (circumference/2 pi)
R_f            m     yes      balloon radius at the onset of wrinkling
P_f            Pa    yes      balloon over-pressure at the onset
wavelength     m     yes      mean wrinkle wavelength lambda
wavelength_err m     yes      its uncertainty (> 0)
R_err          m     no       uncertainty of R (default 0)
R_f_err        m     no       uncertainty of R_f (default 0)
P_f_err        Pa    no       uncertainty of P_f (default 0)
============== ===== ======== =============================================

This module only computes: Fig. 2 is drawn by :mod:`mdwrinkle.plots.metrology`,
and the command ``mdwrinkle metrology data.csv [--plot out.png] [--synthetic N
--seed S]`` lives in :mod:`mdwrinkle.cli.metrology`.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from mdwrinkle.theory import continuum
from mdwrinkle.errors import MdwrinkleError, ParameterError
from mdwrinkle.config.text_files import decode_utf8

__all__ = [
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "UNITS",
    "PaperBalloons",
    "PAPER",
    "BalloonData",
    "LineFit",
    "MetrologyResult",
    "MIN_BALLOONS",
    "check_spread",
    "fit_line",
    "fit_metrology",
    "synthetic_data",
    "predicted_wavelength_range",
    "read_csv",
    "write_csv",
    "format_uncertain",
]

REQUIRED_COLUMNS = ("h", "h_err", "R", "R_f", "P_f", "wavelength", "wavelength_err")
OPTIONAL_COLUMNS = ("R_err", "R_f_err", "P_f_err")
UNITS = {
    "h": "m", "h_err": "m", "R": "m", "R_f": "m", "P_f": "Pa",
    "wavelength": "m", "wavelength_err": "m", "R_err": "m", "R_f_err": "m", "P_f_err": "Pa",
}


@dataclass(frozen=True)
class PaperBalloons:
    """The experiment of Sec. III: paint strips on rubber balloons.

    Attributes
    ----------
    E, E_err : float
        Young's modulus of the paint from the wrinkling fit, ``(2.7 +- 0.3) 10^8 Pa``.
    nu : float
        Poisson ratio assumed for the acrylic paint.
    w : float
        Strip width (m).
    R : float
        Initial balloon (strip) radius, "approximately 0.15 m".
    P_f : float
        Pressure scale, "approximately 3100 Pa".
    shrink : float
        ``1 - R_f/R``: "R_f typically about 5 % smaller than R".
    h_min, h_max : float
        Range of paint thickness, 25 um to 160 um.
    h_scatter : float
        Relative variability of the thickness of a strip, "less than 10 %".
    """

    E: float = 2.7e8
    E_err: float = 0.3e8
    nu: float = 0.35
    w: float = 5e-3
    R: float = 0.15
    P_f: float = 3100.0
    shrink: float = 0.05
    h_min: float = 25e-6
    h_max: float = 160e-6
    h_scatter: float = 0.10


PAPER = PaperBalloons()


# --------------------------------------------------------------------------
# data
# --------------------------------------------------------------------------
def _column(name: str, values, allow_zero: bool) -> np.ndarray:
    """Validate one column: a 1-d array of finite numbers > 0 (>= 0 if ``allow_zero``)."""
    arr = np.array(values, dtype=float, ndmin=1)
    if arr.ndim != 1:
        raise ParameterError(f"column '{name}' must be one-dimensional (got shape {arr.shape})")
    ok = np.isfinite(arr) & ((arr >= 0) if allow_zero else (arr > 0))
    if not np.all(ok):
        row = int(np.flatnonzero(~ok)[0])
        bound = ">= 0" if allow_zero else "> 0"
        raise ParameterError(
            f"column '{name}' row {row + 1}: {float(arr[row])!r} is not a finite number {bound} "
            f"(SI units: {UNITS[name]})"
        )
    arr.setflags(write=False)
    return arr


#: The physical range of a balloon (one row), each ``(name, accepted range in words, test)``:
#: the balloon deflates to the onset (``R_f <= R``), the strip is thin (``h <= R_f / 10``:
#: Eqs. 1-13 are those of a thin strip), a wavelength fits on the balloon
#: (``lambda = 2 pi R_f / n_0 <= 2 pi R_f``, Eq. 11), and an uncertainty is smaller
#: than its value.
PHYSICAL_ROWS = (
    ("R_f", "R_f <= R (the radius at the onset of wrinkling, after deflation)",
     lambda d: d.R_f <= d.R),
    ("h", "h <= R_f / 10 (a thin strip)", lambda d: d.h <= 0.1 * d.R_f),
    ("wavelength", "wavelength <= 2 pi R_f (at least one wave around the balloon)",
     lambda d: d.wavelength <= 2.0 * math.pi * d.R_f),
    ("h_err", "h_err < h", lambda d: d.h_err < d.h),
    ("wavelength_err", "wavelength_err < wavelength", lambda d: d.wavelength_err < d.wavelength),
    ("R_err", "R_err < R", lambda d: d.R_err < d.R),
    ("R_f_err", "R_f_err < R_f", lambda d: d.R_f_err < d.R_f),
    ("P_f_err", "P_f_err < P_f", lambda d: d.P_f_err < d.P_f),
)


def check_physical_rows(data: "BalloonData") -> None:
    """Refuse the first balloon (row) outside :data:`PHYSICAL_ROWS`, naming the row, the
    column, its value and the accepted range."""
    for name, accepted, test in PHYSICAL_ROWS:
        bad = np.flatnonzero(~np.asarray(test(data), dtype=bool))
        if bad.size:
            row = int(bad[0])
            raise ParameterError(f"column '{name}' row {row + 1}: {float(getattr(data, name)[row])!r} "
                                 f"is not physical; accepted: {accepted} (SI units: {UNITS[name]})")


@dataclass(frozen=True)
class BalloonData:
    """Measurements on a set of balloons, one element per balloon (SI units).

    Columns are described in the module docstring; the optional uncertainties
    default to zero.  Arrays are validated and made read-only.
    """

    h: np.ndarray
    h_err: np.ndarray
    R: np.ndarray
    R_f: np.ndarray
    P_f: np.ndarray
    wavelength: np.ndarray
    wavelength_err: np.ndarray
    R_err: np.ndarray | None = None
    R_f_err: np.ndarray | None = None
    P_f_err: np.ndarray | None = None

    def __post_init__(self):
        size = None
        for name in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
            values = getattr(self, name)
            if values is None:
                values = np.zeros(size)
            arr = _column(name, values, allow_zero=name in OPTIONAL_COLUMNS)
            if size is None:
                size = arr.size
            elif arr.size != size:
                raise ParameterError(f"column '{name}' has {arr.size} rows, column 'h' has {size}")
            object.__setattr__(self, name, arr)
        check_physical_rows(self)

    def __len__(self) -> int:
        return self.h.size

    @property
    def scaling_variable(self) -> np.ndarray:
        """``X = (R_f^2 h^3 / (R^3 P_f))^{1/3}``, the abscissa of Fig. 2(b)."""
        return continuum.scaling_variable(self.h, self.R, self.R_f, self.P_f)

    @property
    def scaling_variable_rel_err(self) -> np.ndarray:
        """Relative uncertainty of ``X = R_f^{2/3} h R^{-1} P_f^{-1/3}`` (independent errors)."""
        return np.sqrt(
            (self.h_err / self.h) ** 2 + (self.R_err / self.R) ** 2
            + (2 / 3 * self.R_f_err / self.R_f) ** 2 + (1 / 3 * self.P_f_err / self.P_f) ** 2
        )

    def select(self, mask) -> "BalloonData":
        """The balloons where ``mask`` is true."""
        return BalloonData(**{f.name: getattr(self, f.name)[mask] for f in fields(self)})


# --------------------------------------------------------------------------
# fits
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class LineFit:
    """Result of a straight-line fit ``y = intercept + slope x``.

    Attributes
    ----------
    slope, slope_err, intercept, intercept_err : float
        Parameters and their uncertainties (scaled by ``sqrt(reduced_chi2)``);
        a parameter held fixed has uncertainty 0.
    reduced_chi2 : float
        Effective-variance chi-square per degree of freedom.
    dof : int
        Degrees of freedom.
    """

    slope: float
    slope_err: float
    intercept: float
    intercept_err: float
    reduced_chi2: float
    dof: int


def _initial_line(x, y, sx, sy, slope, intercept):
    """Free parameters of a weighted least-squares line (starting point of :func:`fit_line`)."""
    if slope is not None:
        wt = 1.0 / (sy**2 + (slope * sx) ** 2)
        return np.array([np.sum(wt * (y - slope * x)) / np.sum(wt)])
    wt = 1.0 / sy**2
    if intercept is not None:
        return np.array([np.sum(wt * x * (y - intercept)) / np.sum(wt * x * x)])
    design = np.stack([x, np.ones_like(x)], axis=1) * np.sqrt(wt)[:, None]
    return np.linalg.lstsq(design, y * np.sqrt(wt), rcond=None)[0]


def fit_line(x, y, sx, sy, slope: float | None = None, intercept: float | None = None) -> LineFit:
    """Fit a straight line with errors in both axes (effective variance = ODR for lines).

    Minimises ``chi2 = sum (y - b - m x)^2 / (sy^2 + m^2 sx^2)``, the
    orthogonal-distance objective with the true abscissae eliminated; the
    result is symmetric under exchanging the axes.

    Parameters
    ----------
    x, y : array_like
        Data.
    sx, sy : array_like
        Standard uncertainties of ``x`` (>= 0) and ``y`` (> 0).
    slope, intercept : float, optional
        Hold this parameter fixed at the given value (not both).

    Returns
    -------
    LineFit

    Raises
    ------
    MdwrinkleError
        If the minimisation does not converge.
    """
    if slope is not None and intercept is not None:
        raise ValueError("fit_line: at most one of slope and intercept may be fixed")
    x, y, sx, sy = (np.asarray(v, dtype=float) for v in (x, y, sx, sy))

    def line(beta):
        free = iter(beta)
        return (next(free) if slope is None else slope), (next(free) if intercept is None else intercept)

    def residuals(beta):
        m, b = line(beta)
        return (y - b - m * x) / np.sqrt(sy**2 + (m * sx) ** 2)

    start = _initial_line(x, y, sx, sy, slope, intercept)
    sol = least_squares(residuals, start, jac="3-point", x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    if not sol.success:
        raise MdwrinkleError(f"line fit did not converge: {sol.message}")
    dof = x.size - start.size
    reduced = float(2.0 * sol.cost / dof)
    err = iter(np.sqrt(np.diag(np.linalg.inv(sol.jac.T @ sol.jac) * reduced)))
    m, b = line(sol.x)
    return LineFit(
        slope=float(m), slope_err=float(next(err)) if slope is None else 0.0,
        intercept=float(b), intercept_err=float(next(err)) if intercept is None else 0.0,
        reduced_chi2=reduced, dof=dof,
    )


@dataclass(frozen=True)
class MetrologyResult:
    """Young's modulus and power-law exponent from wrinkle wavelengths (Fig. 2).

    Attributes
    ----------
    youngs_modulus, youngs_modulus_err : float
        ``E`` (Pa) from the slope ``S`` of Fig. 2(b),
        ``E = 6 (1-nu^2) (S/2 pi)^3 / w``, and ``3 E dS / S``.
    proportional : LineFit
        Fig. 2(b): ``ln lambda = ln S + ln X`` (slope held at 1), i.e. the line
        ``lambda = S X`` through the origin, ``X = (R_f^2 h^3/(R^3 P_f))^{1/3}``.
    power_law : LineFit
        Fig. 2(a): ``ln lambda`` against ``ln (R_f^2 h^3/(R^3 P_f))``; the slope
        is the exponent.
    wavelength_range : tuple of float
        Smallest and largest wavelength (m) that Eq. (``lambda``) with the fitted
        ``E`` predicts for the balloons used in the fit.
    w, nu, h_min : float
        Strip width and Poisson ratio assumed; thinnest strip kept in the fit.
    n_used, n_total : int
        Balloons used in the fits and in the data.
    """

    youngs_modulus: float
    youngs_modulus_err: float
    proportional: LineFit
    power_law: LineFit
    wavelength_range: tuple[float, float]
    w: float
    nu: float
    h_min: float
    n_used: int
    n_total: int

    @property
    def slope(self) -> float:
        """Slope ``S = 2 pi (E w/(6 (1-nu^2)))^{1/3}`` of Fig. 2(b), in (Pa m)^{1/3}."""
        return math.exp(self.proportional.intercept)

    @property
    def slope_err(self) -> float:
        """Uncertainty of :attr:`slope`."""
        return self.slope * self.proportional.intercept_err

    @property
    def exponent(self) -> float:
        """Power-law exponent of Fig. 2(a) (theory: 1/3)."""
        return self.power_law.slope

    @property
    def exponent_err(self) -> float:
        """Uncertainty of :attr:`exponent`."""
        return self.power_law.slope_err

    @property
    def bending_coefficient(self) -> float:
        """``B / h^3 = E w / (12 (1 - nu^2))`` in N/m (Sec. III)."""
        return float(continuum.bending_modulus(self.youngs_modulus, self.w, 1.0, self.nu))

    @property
    def bending_coefficient_err(self) -> float:
        """Uncertainty of :attr:`bending_coefficient` (from that of ``E``)."""
        return self.bending_coefficient * self.youngs_modulus_err / self.youngs_modulus

    def bending_modulus(self, h):
        """Bending modulus ``B = E w h^3 / (12 (1 - nu^2))`` (N m^2) of a strip of thickness ``h``."""
        return self.bending_coefficient * np.asarray(h, dtype=float) ** 3

    def summary(self) -> str:
        """Human-readable report of the fit."""
        lo, hi = self.wavelength_range
        pr, pw = self.proportional, self.power_law
        return "\n".join([
            f"balloons: {self.n_total} ({self.n_used} used, h >= {self.h_min * 1e6:g} um); "
            f"w = {self.w * 1e3:g} mm, nu = {self.nu:g}",
            f"Fig. 2(b): lambda = S (R_f^2 h^3/(R^3 P_f))^(1/3), "
            f"S = {format_uncertain(self.slope, self.slope_err)} (Pa m)^(1/3), "
            f"chi2/dof = {pr.reduced_chi2:.2f} ({pr.dof})",
            f"  Young's modulus E = {format_uncertain(self.youngs_modulus, self.youngs_modulus_err)} Pa",
            f"  bending modulus B = E w h^3/(12(1-nu^2)) = "
            f"{format_uncertain(self.bending_coefficient, self.bending_coefficient_err)} N/m * h^3",
            f"Fig. 2(a): lambda ~ (R_f^2 h^3/(R^3 P_f))^m, "
            f"m = {format_uncertain(pw.slope, pw.slope_err)} (theory 1/3), "
            f"chi2/dof = {pw.reduced_chi2:.2f} ({pw.dof})",
            f"predicted wavelength (Eq. lambda, fitted E): {lo * 1e3:.3g} mm to {hi * 1e3:.3g} mm "
            f"(+/- {100 * self.youngs_modulus_err / (3 * self.youngs_modulus):.1f} % from E)",
        ])


def _check_material(w: float, nu: float) -> None:
    """Validate strip width and Poisson ratio."""
    if not (math.isfinite(w) and w > 0):
        raise ParameterError(f"w (strip width) must be a finite number > 0 in m (got {w!r})")
    if not (math.isfinite(nu) and -1.0 < nu <= 0.5):
        raise ParameterError(f"nu (Poisson ratio) must lie in (-1, 0.5] (got {nu!r})")


#: Fewest balloons the fits accept (the power law has two parameters: one
#: degree of freedom left).
MIN_BALLOONS = 3


def _largest_h_min(h: np.ndarray) -> float:
    """The largest ``h_min`` that keeps :data:`MIN_BALLOONS` balloons."""
    return float(np.sort(h)[-MIN_BALLOONS])


def check_spread(ln_x: np.ndarray, rel_x: np.ndarray) -> None:
    """Refuse abscissae that do not determine a slope (Fig. 2(a)).

    The power-law exponent is the slope of ``ln lambda`` against ``3 ln X``;
    it is determined only if the ``ln X`` of the balloons spread over more
    than their typical uncertainty (the median relative error of ``X``).
    Identical balloons, for instance, would otherwise fit any exponent with a
    vanishing chi-square and report an error of round-off size.

    Raises
    ------
    ParameterError
        If ``max(ln X) - min(ln X)`` is not larger than ``median(dX/X)``.
    """
    spread = float(np.ptp(ln_x))
    scale = float(np.median(rel_x))
    if not spread > scale:
        raise ParameterError(
            "data: the balloons' X = (R_f^2 h^3/(R^3 P_f))^(1/3) span "
            f"{100 * math.expm1(spread):.3g} %, not more than their typical uncertainty "
            f"({100 * scale:.3g} %): the exponent is undetermined; accepted: balloons whose X "
            "differ (e.g. strips of different thickness h)"
        )


def fit_metrology(data: BalloonData, w: float = PAPER.w, nu: float = PAPER.nu,
                  h_min: float = 0.0) -> MetrologyResult:
    """Fit ``E`` (Fig. 2(b)) and the power-law exponent (Fig. 2(a)) from measurements.

    Parameters
    ----------
    data : BalloonData
        The balloons.
    w : float
        Strip width (m).
    nu : float
        Poisson ratio of the strip.
    h_min : float
        Leave out strips thinner than this (m); the paper leaves out the three
        thinnest, which were not inextensible.

    Returns
    -------
    MetrologyResult

    Raises
    ------
    ParameterError
        For a bad ``w``, ``nu`` or ``h_min``, fewer than 3 balloons to fit,
        or balloons whose abscissae do not spread (:func:`check_spread`).
    """
    _check_material(w, nu)
    if not (math.isfinite(h_min) and h_min >= 0):
        raise ParameterError(f"h_min must be a finite number >= 0 in m (got {h_min!r})")
    if len(data) < MIN_BALLOONS:
        raise ParameterError(
            f"data: {len(data)} balloon(s); the fits need at least {MIN_BALLOONS}"
        )
    used = data.select(data.h >= h_min)
    if len(used) < MIN_BALLOONS:
        raise ParameterError(
            f"h_min: only {len(used)} of {len(data)} balloons have h >= {h_min!r} m; the fits "
            f"need at least {MIN_BALLOONS}; accepted: h_min <= {_largest_h_min(data.h)!r} m"
        )
    ln_x, rel_x = np.log(used.scaling_variable), used.scaling_variable_rel_err
    check_spread(ln_x, rel_x)
    ln_lam, rel_lam = np.log(used.wavelength), used.wavelength_err / used.wavelength
    proportional = fit_line(ln_x, ln_lam, rel_x, rel_lam, slope=1.0)
    power_law = fit_line(3.0 * ln_x, ln_lam, 3.0 * rel_x, rel_lam)
    slope = math.exp(proportional.intercept)
    E = float(continuum.youngs_modulus_from_slope(slope, w, nu))
    predicted = continuum.wavelength_material(E, w, nu, used.h, used.R, used.R_f, used.P_f)
    return MetrologyResult(
        youngs_modulus=E, youngs_modulus_err=3.0 * E * proportional.intercept_err,
        proportional=proportional, power_law=power_law,
        wavelength_range=(float(predicted.min()), float(predicted.max())),
        w=w, nu=nu, h_min=h_min, n_used=len(used), n_total=len(data),
    )


# --------------------------------------------------------------------------
# synthetic data and predictions
# --------------------------------------------------------------------------
def synthetic_data(n: int, seed: int = 0, params: PaperBalloons = PAPER,
                   wavelength_scatter: float = 0.05, spread: float = 0.02) -> BalloonData:
    """Balloons drawn from Eq. (``lambda``) with the paper's numbers.

    True thicknesses are spaced evenly in ``log h`` over
    ``[params.h_min, params.h_max]``; the *recorded* ``h`` scatters about the
    true one by ``params.h_scatter`` (normal, relative) and ``h_err`` is that
    fraction of the recorded ``h``.  ``R`` and ``P_f`` scatter by ``spread``
    about the paper's values, ``R_f = (1 - shrink) R``; they are recorded
    without error.  The wavelength follows Eq. (``lambda``) for the true ``h``,
    times ``1 + wavelength_scatter * N(0, 1)``, with ``wavelength_err`` that
    fraction of it.

    Parameters
    ----------
    n : int
        Number of balloons (>= 3).
    seed : int
        Seed of ``numpy.random.default_rng``.
    params : PaperBalloons
        Material and geometry.
    wavelength_scatter, spread : float
        Relative scatter of the wavelength and of ``R``, ``P_f``.
    """
    if int(n) != n or n < 3:
        raise ParameterError(f"synthetic: the number of balloons must be a whole number >= 3 (got {n!r})")
    rng = np.random.default_rng(seed)
    h_true = np.geomspace(params.h_min, params.h_max, int(n))
    h = h_true * (1.0 + params.h_scatter * rng.standard_normal(n))
    R = params.R * (1.0 + spread * rng.standard_normal(n))
    R_f = (1.0 - params.shrink) * R
    P_f = params.P_f * (1.0 + spread * rng.standard_normal(n))
    lam = continuum.wavelength_material(params.E, params.w, params.nu, h_true, R, R_f, P_f)
    lam = lam * (1.0 + wavelength_scatter * rng.standard_normal(n))
    return BalloonData(h=h, h_err=params.h_scatter * h, R=R, R_f=R_f, P_f=P_f,
                       wavelength=lam, wavelength_err=wavelength_scatter * lam)


def predicted_wavelength_range(params: PaperBalloons = PAPER, E: float | None = None) -> tuple[float, float]:
    """Wavelengths (m) Eq. (``lambda``) predicts for the thinnest and thickest strips.

    Uses ``R = params.R``, ``R_f = (1 - params.shrink) R``, ``P_f = params.P_f``
    and ``E`` (default ``params.E``).
    """
    E = params.E if E is None else E
    R_f = (1.0 - params.shrink) * params.R
    lam = continuum.wavelength_material(E, params.w, params.nu, np.array([params.h_min, params.h_max]),
                                        params.R, R_f, params.P_f)
    return float(lam[0]), float(lam[1])


# --------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------
def _parse(name: str, row: int, text) -> float:
    """One CSV cell as a float, or a ParameterError naming column and row."""
    try:
        return float(text)
    except (TypeError, ValueError):
        raise ParameterError(f"column '{name}' row {row}: {text!r} is not a number") from None


#: Largest metrology CSV read (bytes): a table of balloons is a few kB.
MAX_CSV_BYTES = 16 * 2**20


def read_csv(path) -> BalloonData:
    """Read measurements from a CSV file (columns in the module docstring).

    Raises
    ------
    ParameterError
        If the file is missing or larger than :data:`MAX_CSV_BYTES`, a column appears
        twice, a required column is absent, or a value is not a finite positive number.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_CSV_BYTES:
            raise ParameterError(f"csv: {path} has {size} bytes; accepted: at most {MAX_CSV_BYTES} "
                                 "(a table of balloons, not a data dump)")
        with path.open("rb") as handle:
            lines = decode_utf8(handle.read(MAX_CSV_BYTES + 1), path, "a CSV file").splitlines()
    except OSError as exc:
        raise ParameterError(f"csv: cannot read {path}: {exc.strerror or exc}") from None
    reader = csv.DictReader(line for line in lines if line.strip() and not line.lstrip().startswith("#"))
    header = [name.strip() for name in (reader.fieldnames or [])]
    repeated = sorted({name for name in header if header.count(name) > 1})
    if repeated:
        raise ParameterError(f"column '{repeated[0]}' appears {header.count(repeated[0])} times in "
                             f"{path}; accepted: each column once")
    missing = [name for name in REQUIRED_COLUMNS if name not in header]
    if missing:
        raise ParameterError(
            f"column '{missing[0]}' is missing from {path}; required columns: {', '.join(REQUIRED_COLUMNS)}"
        )
    reader.fieldnames = header
    rows = list(reader)
    if not rows:
        raise ParameterError(f"csv: {path} has a header but no data rows")
    columns = {
        name: [_parse(name, i + 1, row.get(name)) for i, row in enumerate(rows)]
        for name in REQUIRED_COLUMNS + OPTIONAL_COLUMNS if name in header
    }
    return BalloonData(**columns)


def write_csv(data: BalloonData, path) -> Path:
    """Write ``data`` as CSV (all columns, full precision) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
    with path.open("w", newline="") as handle:
        handle.write("# mdwrinkle metrology data, SI units: "
                     + ", ".join(f"{n} [{UNITS[n]}]" for n in names) + "\n")
        writer = csv.writer(handle)
        writer.writerow(names)
        for i in range(len(data)):
            writer.writerow([repr(float(getattr(data, n)[i])) for n in names])
    return path


# --------------------------------------------------------------------------
# text
# --------------------------------------------------------------------------
def format_uncertain(value: float, err: float) -> str:
    """``value +/- err`` with two significant digits of ``err`` and a common power of ten."""
    exponent = int(math.floor(math.log10(abs(value)))) if value else 0
    if -2 <= exponent <= 2:
        exponent = 0
    scale = 10.0**exponent
    digits = max(0, 1 - int(math.floor(math.log10(err / scale)))) if err > 0 else 3
    text = f"{value / scale:.{digits}f} +/- {err / scale:.{digits}f}"
    return f"({text}) x 10^{exponent}" if exponent else text
