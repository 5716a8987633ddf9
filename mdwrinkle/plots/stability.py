"""Figures of the linear stability of the circular state (:mod:`mdwrinkle.stability`).

* :func:`plot_dispersion`: the lowest eigenvalue of the mode Hessian ``H(n)``
  of Eq. (sim) against the mode ``n`` at a few strains;
* :func:`plot_onset_map`: onset strain ``s_c`` and mode ``n_c`` against the
  bending constant J.

The numbers come from :mod:`mdwrinkle.stability`; this module only draws.
Output folders are created if missing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from mdwrinkle.parameters import ModelParameters
from mdwrinkle.stability import OnsetPrediction, dispersion

__all__ = ["plot_dispersion", "plot_onset_map"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _target(path: str | Path) -> Path:
    """``path`` as a Path, its folder created."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def plot_dispersion(model: ModelParameters, strains: Sequence[float], path: str | Path) -> Path:
    """Draw the lowest eigenvalue of ``H(n)`` (Eq. sim) against ``n >= 1`` at each strain.

    Parameters
    ----------
    model : ModelParameters
    strains : sequence of float
        Strains ``s = 1 - a2/a2_0`` (e.g. :func:`mdwrinkle.stability.dispersion_strains`).
    path : path
        Image file to write (its folder is created).

    Returns
    -------
    Path
        The file written.
    """
    path = _target(path)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    modes = np.arange(1, model.N // 2 + 1)
    for strain in strains:
        ax.plot(modes, dispersion(model, strain)[1:], label=f"s = {strain:.4g}")
    ax.set_xscale("log")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("mode n")
    ax.set_ylabel("lowest eigenvalue of H(n)")
    ax.set_title(f"N = {model.N}, J = {model.J:g}, V = {model.V1:g}/{model.V2:g}/{model.V3:g}, "
                 f"{model.bending}", fontsize=9)
    ax.set_yscale("symlog", linthresh=1e-7)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_onset_map(predictions: Sequence[OnsetPrediction], path: str | Path) -> Path:
    """Draw ``s_c`` and ``n_c`` against J (log-log) for a list of predictions.

    Parameters
    ----------
    predictions : sequence of OnsetPrediction
        E.g. from :func:`mdwrinkle.stability.onset_map`; those without an
        onset are left out.
    path : path
        Image file to write (its folder is created).

    Returns
    -------
    Path
        The file written.
    """
    path = _target(path)
    plt = _pyplot()
    found = [p for p in predictions if p.onset_strain is not None]
    J = [p.model.J for p in found]
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(5.0, 6.0))
    top.loglog(J, [p.onset_strain for p in found], "o-")
    top.set_ylabel("onset strain s_c")
    bottom.loglog(J, [p.mode for p in found], "s-")
    bottom.set_ylabel("onset mode n_c")
    bottom.set_xlabel("J")
    if predictions:
        m = predictions[0].model
        top.set_title(f"N = {m.N}, V = {m.V1:g}/{m.V2:g}/{m.V3:g}, {m.bending}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
