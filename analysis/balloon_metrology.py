"""Fig. 2 of Concha et al. from synthetic balloons, and the theory's wavelength range.

Generates a synthetic set of balloons from the paper's numbers
(:func:`mdwrinkle.theory.metrology.synthetic_data`), fits Young's modulus (Fig. 2(b))
and the power-law exponent (Fig. 2(a)), draws both panels and writes the data
to the output folder (``--out``, default ``analysis/output/``), prints the wavelength range Eq. (lambda) predicts for
the paper's balloons (h = 25..160 um), and checks over an ensemble of
synthetic sets that the fitted values scatter as their stated uncertainties
say (comparing with the same fit on linear axes).

Usage::

    .venv/bin/python -m analysis.balloon_metrology [--quick] [--seed S] [--balloons N]

``--quick`` uses an ensemble of 50 sets instead of 1000.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from analysis.lib import common
from mdwrinkle.theory import continuum
from mdwrinkle.theory import metrology as m
from mdwrinkle.plots.metrology import plot_fit



def paper_predictions(params: m.PaperBalloons = m.PAPER) -> None:
    """Print n0, sin(alpha) and lambda of Eq. (lambda) for the paper's thinnest and thickest strips."""
    R_f = (1 - params.shrink) * params.R
    sigma = continuum.tension(R_f, params.P_f)
    print(f"paper's balloons: R = {params.R} m, R_f = {R_f:.4g} m, P_f = {params.P_f:g} Pa "
          f"(sigma = R_f P_f/2 = {sigma:.4g} N/m), w = {params.w * 1e3:g} mm, nu = {params.nu}, "
          f"E = {m.format_uncertain(params.E, params.E_err)} Pa")
    for h in (params.h_min, params.h_max):
        B = continuum.bending_modulus(params.E, params.w, h, params.nu)
        n = float(continuum.n0(B, params.R, sigma))
        n_exact, _ = continuum.critical_mode_exact(B, params.R, sigma)
        lam = float(continuum.wavelength(B, params.R, R_f, sigma))
        print(f"  h = {h * 1e6:5.0f} um: B = {B:.3e} N m^2, n0 = {n:.1f} (keeping n^2-1: +{n_exact - n:.1e}), "
              f"sin(alpha) = {float(continuum.critical_sin_alpha(n)):.4f}, lambda = {lam * 1e3:.2f} mm")
    lo, hi = m.predicted_wavelength_range(params)
    lo_minus, hi_minus = m.predicted_wavelength_range(params, E=params.E - params.E_err)
    lo_plus, hi_plus = m.predicted_wavelength_range(params, E=params.E + params.E_err)
    print(f"  predicted wavelength range: {lo * 1e3:.2f} mm to {hi * 1e3:.2f} mm "
          f"({lo_minus * 1e3:.2f}-{lo_plus * 1e3:.2f} mm to {hi_minus * 1e3:.2f}-{hi_plus * 1e3:.2f} mm "
          f"for E -/+ its uncertainty)")


def fit_synthetic(n: int, seed: int, out: Path) -> None:
    """Fit one synthetic set, print the result, write its CSV and Fig. 2 into ``out``."""
    data = m.synthetic_data(n, seed)
    csv_path = m.write_csv(data, out / "balloons_synthetic.csv")
    result = m.fit_metrology(data)
    png = out / "fig2_metrology.png"
    plot_fit(data, result, png)
    print(f"\nsynthetic set: {n} balloons, seed {seed} (written to {csv_path})")
    print("  " + result.summary().replace("\n", "\n  "))
    print(f"  figure: {png}")


def linear_axes_modulus(data: m.BalloonData) -> tuple[float, float]:
    """``E`` and its uncertainty from the same errors-in-both-axes fit on linear axes."""
    x = data.scaling_variable
    fit = m.fit_line(x, data.wavelength, data.scaling_variable_rel_err * x, data.wavelength_err, intercept=0.0)
    E = float(continuum.youngs_modulus_from_slope(fit.slope, m.PAPER.w, m.PAPER.nu))
    return E, 3 * E * fit.slope_err / fit.slope


def ensemble(n: int, sets: int) -> None:
    """Scatter of the fitted values over ``sets`` synthetic data sets, in units of their uncertainties."""
    pulls = {"E (log axes, used)": [], "E (linear axes)": [], "exponent": []}
    for seed in range(1000, 1000 + sets):
        data = m.synthetic_data(n, seed)
        result = m.fit_metrology(data)
        E_lin, E_lin_err = linear_axes_modulus(data)
        pulls["E (log axes, used)"].append((result.youngs_modulus - m.PAPER.E) / result.youngs_modulus_err)
        pulls["E (linear axes)"].append((E_lin - m.PAPER.E) / E_lin_err)
        pulls["exponent"].append((result.exponent - 1 / 3) / result.exponent_err)
    print(f"\nensemble: {sets} synthetic sets of {n} balloons; pull = (fit - truth) / stated uncertainty")
    for name, values in pulls.items():
        v = np.array(values)
        print(f"  {name:20s} mean pull {v.mean():+.2f}, std {v.std():.2f}, "
              f"within 1 sigma {100 * np.mean(np.abs(v) < 1):.0f} %")


def main(argv: list[str] | None = None) -> int:
    parser = common.AnalysisParser(description=__doc__.split("\n\n")[0], figures=False)
    parser.add_argument("--quick", action="store_true", help="ensemble of 50 synthetic sets instead of 1000")
    parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic set drawn (default 0)")
    parser.add_argument("--balloons", type=int, default=20, help="balloons per synthetic set (default 20)")
    args = parser.parse_args(argv)
    paper_predictions()
    fit_synthetic(args.balloons, args.seed, common.OUTPUT)
    ensemble(args.balloons, 50 if args.quick else 1000)
    return 0


if __name__ == "__main__":
    sys.exit(main())
