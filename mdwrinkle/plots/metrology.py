"""Fig. 2 of the paper from balloon measurements (:mod:`mdwrinkle.metrology`).

:func:`plot_fit` draws (a) the power law on log-log axes and (b) the linear
fit of ``lambda`` against ``X = (R_f^2 h^3/(R^3 P_f))^{1/3}`` (Eq. lambda).
The fits come from :func:`mdwrinkle.metrology.fit_metrology`; this module only
draws.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mdwrinkle.errors import ParameterError
from mdwrinkle.metrology import BalloonData, MetrologyResult, format_uncertain

__all__ = ["image_path", "plot_fit"]

#: Format of an image path without a suffix (matplotlib's default, which
#: appends it).
DEFAULT_SUFFIX = ".png"


def image_path(path: str | Path, supported) -> Path:
    """The file matplotlib writes for ``path``: ``.png`` appended if it has no suffix.

    Parameters
    ----------
    path : path
    supported : iterable of str
        Accepted formats without the dot (a canvas's ``get_supported_filetypes()``).

    Raises
    ------
    ParameterError
        If the suffix is not an image format matplotlib writes.
    """
    path = Path(path)
    if not path.suffix:
        return path.with_name(path.name + DEFAULT_SUFFIX)
    formats = sorted(supported)
    if path.suffix[1:].lower() not in formats:
        raise ParameterError(
            f"--plot {path}: unknown image format {path.suffix!r}; accepted: "
            + ", ".join("." + f for f in formats)
        )
    return path


def plot_fit(data: BalloonData, result: MetrologyResult, path) -> Path:
    """Draw Fig. 2: (a) log-log power law, (b) linear fit of ``lambda`` against ``X``.

    Balloons left out of the fit (``h < h_min``) are drawn as open symbols.
    Uses the Agg canvas (no display needed).

    Parameters
    ----------
    data : BalloonData
    result : MetrologyResult
        The fit of ``data`` (:func:`mdwrinkle.metrology.fit_metrology`).
    path : path
        Image file; without a suffix ``.png`` is appended.  Its folder is created.

    Returns
    -------
    Path
        The file written (with the suffix actually used).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4.2), layout="constrained")
    canvas = FigureCanvasAgg(fig)
    path = image_path(path, canvas.get_supported_filetypes())
    path.parent.mkdir(parents=True, exist_ok=True)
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
    fig.savefig(path, dpi=150)
    return path
