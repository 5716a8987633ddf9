"""Figures of the linear stability of the circular state (:mod:`mdwrinkle.theory.stability`).

* :func:`plot_dispersion`: the lowest eigenvalue of the mode Hessian ``H(n)``
  of Eq. (sim) against the mode ``n`` at a few strains;
* :func:`plot_onset_map`: onset strain ``s_c`` and mode ``n_c`` against the
  bending constant J.

The numbers come from :mod:`mdwrinkle.theory.stability`; this module only draws.
Each function returns its Figure; output folders are created if missing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.plots.figure import axes_or_new, new_figure, plain_log_axis, plain_log_labels, save
from mdwrinkle.theory.stability import OnsetPrediction, dispersion, power_law_exponent

__all__ = ["plot_dispersion", "plot_onset_map"]



#: Decades between labelled ticks of the eigenvalue axis at most this many ticks a side.
MAX_DECADE_TICKS = 4


def symlog_ticks(linthresh: float, largest: float) -> list[float]:
    """Ticks of a symmetric-log axis: 0 and +-10^k from ``linthresh`` up to ``largest``,
    every few decades so that at most :data:`MAX_DECADE_TICKS` are labelled a side."""
    low = int(np.floor(np.log10(linthresh)))
    high = max(low, int(np.ceil(np.log10(max(largest, linthresh)))))
    step = max(1, int(np.ceil((high - low + 1) / MAX_DECADE_TICKS)))
    decades = [10.0 ** k for k in range(high, low - 1, -step)]
    return sorted([-d for d in decades] + [0.0] + decades)


def mode_ticks(largest: int) -> list[int]:
    """Ticks 1, 2, 5, 10, 20, 50, ... up to ``largest`` (a logarithmic mode axis)."""
    ticks, decade = [], 1
    while decade <= largest:
        ticks += [t for t in (decade, 2 * decade, 5 * decade) if t <= largest]
        decade *= 10
    return ticks


def plot_dispersion(model: ModelParameters, strains: Sequence[float], path: str | Path | None = None,
                    *, ax=None):
    """Draw the lowest eigenvalue of ``H(n)`` (Eq. sim) against ``n >= 1`` at each strain.

    Parameters
    ----------
    model : ModelParameters
    strains : sequence of float
        Strains ``s = 1 - a2/a2_0`` (e.g. :func:`mdwrinkle.theory.stability.dispersion_strains`).
    path : path, optional
        Image file to write (its folder is created).
    ax : matplotlib Axes, optional
        Draw on this axes (default: a new figure).

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on.
    """
    ax = axes_or_new(ax, 6.0, 4.2)
    modes = np.arange(1, model.N // 2 + 1)
    largest, smallest = 0.0, np.inf
    for strain in strains:
        values = dispersion(model, strain)[1:]
        ax.plot(modes, values, label=f"s = {strain:.4g}")
        nonzero = np.abs(values[values != 0])
        largest = max(largest, float(nonzero.max()) if nonzero.size else 0.0)
        smallest = min(smallest, float(nonzero.min()) if nonzero.size else np.inf)
    linthresh = max(1e-7, 1e-6 * largest) if np.isfinite(smallest) else 1e-7
    ax.set_xscale("log")
    ax.set_xticks(mode_ticks(model.N // 2), [str(t) for t in mode_ticks(model.N // 2)])
    ax.set_xticks([], minor=True)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("mode n")
    ax.set_ylabel("lowest eigenvalue of H(n)")
    ax.set_title(f"N = {model.N}, J = {model.J:g}, V = {model.V1:g}/{model.V2:g}/{model.V3:g}, "
                 f"{model.bending}", fontsize=9)
    ax.set_yscale("symlog", linthresh=linthresh)
    ax.set_yticks(symlog_ticks(linthresh, largest))
    ax.set_yticks([], minor=True)
    plain_log_labels(ax.yaxis)
    ax.legend(fontsize=8)
    if path is not None:
        save(ax.figure, path, dpi=120)
    return ax.figure


def plot_onset_map(predictions: Sequence[OnsetPrediction], path: str | Path | None = None):
    """Draw ``s_c`` and ``n_c`` against J (log-log) for a list of predictions, each with the
    power law ``y = A J^beta`` fitted through the points (:func:`power_law_exponent`).

    Ticks are at the points' own values (or a 1-2-5 subset, :func:`log_ticks`), in plain
    numbers, so that no two tick labels overlap.

    Parameters
    ----------
    predictions : sequence of OnsetPrediction
        E.g. from :func:`mdwrinkle.theory.stability.onset_map`; those without an
        onset are left out.
    path : path, optional
        Image file to write (its folder is created).

    Returns
    -------
    matplotlib.figure.Figure
    """
    found = [p for p in predictions if p.onset_strain is not None]
    J = [p.model.J for p in found]
    fig = new_figure(5.0, 6.0)
    top, bottom = fig.subplots(2, 1, sharex=True)
    for ax, values, marker, name in ((top, [p.onset_strain for p in found], "o", "s_c"),
                                     (bottom, [p.mode for p in found], "s", "n_c")):
        ax.loglog(J, values, marker, label=name)
        positive = [(j, v) for j, v in zip(J, values) if j > 0 and v > 0]
        if len(positive) >= 2 and len({j for j, _ in positive}) >= 2:
            beta, prefactor = power_law_exponent(*zip(*positive))
            line = np.geomspace(min(j for j, _ in positive), max(j for j, _ in positive), 50)
            ax.loglog(line, prefactor * line ** beta, "-", lw=0.9, color="0.45",
                      label=f"fit {name} = {prefactor:.3g} J^{beta:.3f}")
            ax.legend(fontsize=8, frameon=False)
        plain_log_axis(ax.yaxis, values)
    top.set_ylabel("onset strain s_c")
    bottom.set_ylabel("onset mode n_c")
    bottom.set_xlabel("bending constant J")
    plain_log_axis(bottom.xaxis, J)
    top.tick_params(axis="x", labelbottom=False)
    if predictions:
        m = predictions[0].model
        top.set_title(f"N = {m.N}, V = {m.V1:g}/{m.V2:g}/{m.V3:g}, {m.bending}", fontsize=9)
    stable = [p.model.J for p in predictions if p.onset_strain is None]
    if stable:
        bottom.text(0.02, 0.02, "circle stable over the range searched at J = "
                    + ", ".join(f"{j:g}" for j in stable), transform=bottom.transAxes, fontsize=7)
    if path is not None:
        save(fig, path, dpi=120)
    return fig
