"""Fig. 2 of the paper from balloon measurements (:mod:`mdwrinkle.theory.metrology`).

:func:`plot_fit` draws (a) the power law on log-log axes and (b) the linear
fit of ``lambda`` against ``X = (R_f^2 h^3/(R^3 P_f))^{1/3}`` (Eq. lambda).
The fits come from :func:`mdwrinkle.theory.metrology.fit_metrology`; this module only
draws.
"""

from __future__ import annotations

import numpy as np

from mdwrinkle.theory.metrology import BalloonData, MetrologyResult, format_uncertain
from mdwrinkle.plots.figure import image_path, new_figure, save

__all__ = ["image_path", "plot_fit"]


def plot_fit(data: BalloonData, result: MetrologyResult, path=None):
    """Draw Fig. 2: (a) log-log power law, (b) linear fit of ``lambda`` against ``X``.

    Balloons left out of the fit (``h < h_min``) are drawn as open symbols.

    Parameters
    ----------
    data : BalloonData
    result : MetrologyResult
        The fit of ``data`` (:func:`mdwrinkle.theory.metrology.fit_metrology`).
    path : path, optional
        Image file to write (without a suffix ``.png`` is appended; its folder is
        created); :func:`mdwrinkle.plots.figure.save` returns the name used.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = new_figure(10, 4.2)
    ax_a, ax_b = fig.subplots(1, 2)
    x, rel = data.scaling_variable, data.scaling_variable_rel_err
    lam_mm, err_mm = data.wavelength * 1e3, data.wavelength_err * 1e3
    used = data.h >= result.h_min
    for mask, face in ((used, None), (~used, "none")):
        if mask.any():
            style = dict(fmt="o", ms=5, capsize=2, mfc=face, color="C0")
            ax_a.errorbar(x[mask] ** 3, lam_mm[mask], xerr=3 * rel[mask] * x[mask] ** 3, yerr=err_mm[mask], **style)
            ax_b.errorbar(x[mask], lam_mm[mask], xerr=rel[mask] * x[mask], yerr=err_mm[mask], **style)
    y_line = np.geomspace((x.min() ** 3) / 1.5, (x.max() ** 3) * 1.5, 50)
    pw = result.power_law
    ax_a.plot(y_line, 1e3 * np.exp(pw.intercept) * y_line**pw.slope, "C1-",
              label=f"exponent {format_uncertain(pw.slope, pw.slope_err)}")
    ax_a.set(xscale="log", yscale="log", xlabel=r"$R_f^2 h^3 / (R^3 P_f)$  (m$^2$/Pa)",
             ylabel=r"$\lambda$ (mm)", title="(a) power law")
    x_line = np.linspace(0.0, 1.1 * x.max(), 50)
    ax_b.plot(x_line, 1e3 * result.slope * x_line, "C1-",
              label=f"E = {format_uncertain(result.youngs_modulus, result.youngs_modulus_err)} Pa")
    ax_b.set(xlim=(0, None), ylim=(0, None), xlabel=r"$(R_f^2 h^3 / (R^3 P_f))^{1/3}$  ((m$^2$/Pa)$^{1/3}$)",
             ylabel=r"$\lambda$ (mm)", title="(b) linear fit, Eq. (lambda)")
    for ax in (ax_a, ax_b):
        ax.legend(loc="upper left")
    if path is not None:
        save(fig, path, dpi=150)
    return fig
