"""The spectrogram of a run: log power of the outer chain's shape modes against strain.

The paper identifies both wrinkling generations by "the sudden appearance of
pronounced peaks in the Fourier power spectrum of the particle displacements"
(section "Second Generation Wrinkling", inset of Fig. 5).  Drawn as mode n
against strain s = 1 - a2/a2_0 with colour = log10 power, a first generation
is a bright band at large n that switches on suddenly and a second generation
a bright band at smaller n that takes over later: both are seen at a glance.

This module only draws arrays; :mod:`mdwrinkle.plots.run` reads them from the
run folder (``spectra.npz``, written by :mod:`mdwrinkle.runner.shrink_run`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from mdwrinkle.detect.spectra import FIRST_SHAPE_MODE

#: Colormap of the spectrogram (perceptually uniform, readable in grey scale).
COLORMAP = "magma"

#: Power used where no positive power exists at all (an exactly circular run).
EMPTY_FLOOR = 1e-30

#: Strain width given to the single column of a one-row spectrogram.
ONE_ROW_WIDTH = 1e-3

#: Percentile of the log powers at the bottom of the colour scale (see :func:`colour_limits`).
LOW_PERCENTILE = 1.0

#: Colour of the linear-stability marker.
PREDICTION_COLOR = "#00e5a0"

#: Marker style of each event (the outer chain's mode at the event).
EVENT_STYLE = {
    "first_generation": ("o", "#3fd0ff", "1st generation"),
    "second_generation": ("s", "#7dff6a", "2nd generation"),
    "breakdown": (None, "#ff6ad5", "breakdown"),
}

#: Dark outline that keeps marks visible on both ends of the colormap.
def _outline(width: float = 2.6):
    from matplotlib import patheffects

    return [patheffects.withStroke(linewidth=width, foreground="black")]


@dataclass(frozen=True)
class Spectrogram:
    """The array a spectrogram draws.

    Attributes
    ----------
    strain : (rows,) array
        Strain s = 1 - a2/a2_0 of each spectrum, as recorded.
    mode : (modes,) array
        Shape mode numbers n >= 2 (:data:`mdwrinkle.detect.spectra.FIRST_SHAPE_MODE`).
    log_power : (modes, rows) array
        log10 of the power of the outer chain's radial displacement per mode
        (``mdwrinkle.detect.spectra.power_spectrum``), clipped below at ``floor``.
    floor : float
        The power below which values are clipped.
    """

    strain: np.ndarray
    mode: np.ndarray
    log_power: np.ndarray
    floor: float


def spectrogram_array(strain: np.ndarray, mode: np.ndarray, power: np.ndarray,
                      floor: float | None = None) -> Spectrogram:
    """log10 power of the shape modes (n >= 2), modes down the rows, strain across.

    Parameters
    ----------
    strain : (rows,) array
    mode : (N//2 + 1,) array
        Mode numbers of the columns of ``power`` (0 .. N//2).
    power : (rows, N//2 + 1) array
        Power of the radial displacement per mode (``spectra.npz`` ``outer``).
    floor : float, optional
        Lower clip of the power, so that zero powers (an exactly circular
        state) have a finite logarithm.  Default: the smallest positive power
        among the shape modes, or :data:`EMPTY_FLOOR` if there is none.
    """
    strain = np.asarray(strain, dtype=float)
    power = np.asarray(power, dtype=float).reshape(len(strain), -1)
    keep = np.asarray(mode) >= FIRST_SHAPE_MODE
    shape = power[:, keep]
    if floor is None:
        positive = shape[shape > 0]
        floor = float(positive.min()) if positive.size else EMPTY_FLOOR
    return Spectrogram(strain=strain, mode=np.asarray(mode)[keep],
                       log_power=np.log10(np.maximum(shape, floor)).T, floor=float(floor))


def edges(centres: np.ndarray, single_width: float) -> np.ndarray:
    """Cell edges around increasing centres (midpoints; half a cell beyond each end)."""
    centres = np.asarray(centres, dtype=float)
    if len(centres) == 1:
        return centres[0] + np.array([-0.5, 0.5]) * single_width
    middle = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate(([2 * centres[0] - middle[0]], middle, [2 * centres[-1] - middle[-1]]))


def colour_limits(spectrogram: Spectrogram, at_least: float | None = None) -> tuple[float, float]:
    """Colour range: the largest log power (and at least ``at_least``, e.g. the power of
    a mode at the onset threshold, so that bright means a pronounced wrinkle even in a
    run without one) down to the 1st percentile, so that a few clipped or exceptionally
    small powers do not take most of the colour scale."""
    values = spectrogram.log_power
    if values.size == 0:
        return 0.0, 1.0
    high = float(values.max()) if at_least is None else max(float(values.max()), at_least)
    low = min(float(np.percentile(values, LOW_PERCENTILE)), high - 1.0)
    return low, high


def zoom_window(spectrogram: Spectrogram, events: dict[str, dict],
                prediction: dict | None) -> tuple[float, float] | None:
    """Strain range around the events (and the predicted onset) if it is a small part of the run.

    From a tenth of the events' span (at least 5 % of the run) before the first
    of the linear-stability onset and the events, to the end of the run; None if
    there are no events or that range is more than half of the run.
    """
    strain = spectrogram.strain
    if not events or len(strain) < 2:
        return None
    marks = [e["strain"] for e in events.values()]
    if prediction and prediction.get("onset_strain") is not None:
        marks.append(prediction["onset_strain"])
    lo_run, hi_run = float(strain.min()), float(strain.max())
    span = hi_run - lo_run
    start = min(marks) - max(0.1 * (hi_run - min(marks)), 0.05 * span)
    if span <= 0 or hi_run - start > 0.5 * span:
        return None
    last_edge = edges(np.sort(strain), ONE_ROW_WIDTH)[-1]
    return max(start, lo_run), last_edge


def draw_spectrogram(ax, spectrogram: Spectrogram, events: dict[str, dict],
                     prediction: dict | None = None, xlim: tuple[float, float] | None = None,
                     labels: bool = True, legend: bool = True,
                     trace: tuple[np.ndarray, np.ndarray] | None = None,
                     trace_label: str = "dominant mode", limits: tuple[float, float] | None = None):
    """Draw ``spectrogram`` on ``ax`` with the events marked; returns the mesh (for a colourbar).

    Parameters
    ----------
    events : dict
        ``{name: {"strain": s, "mode": n, ...}}`` (``summary.json`` ``events``):
        each is a dashed vertical line at its strain, labelled (if ``labels``),
        and its mode a marker on the line (breakdown has no mode).
    prediction : dict, optional
        ``{"onset_strain": s_c, "mode": n_c}`` of the linear stability of the
        circle (``summary.json`` ``linear_stability``): a cross at (s_c, n_c).
    xlim : (float, float), optional
        Strain range shown (default: the whole run).
    trace : (strains, modes), optional
        Dominant modes to mark with white dots (e.g. where a wrinkle is
        pronounced): they trace the generations.
    trace_label : str
        Legend entry of the trace.
    limits : (float, float), optional
        Colour range (log10 power); default :func:`colour_limits`.
    """
    s = spectrogram
    order = np.argsort(s.strain, kind="stable")
    x = edges(s.strain[order], ONE_ROW_WIDTH)
    y = edges(s.mode.astype(float), 1.0)
    vmin, vmax = limits if limits is not None else colour_limits(s)
    mesh = ax.pcolormesh(x, y, s.log_power[:, order], cmap=COLORMAP, shading="flat", rasterized=True,
                         vmin=vmin, vmax=vmax)
    left, right = xlim if xlim is not None else (x[0], x[-1])
    ax.set_xlim(left, right)
    ax.set_ylim(y[0], y[-1])
    handles = []
    if trace is not None and len(trace[0]):
        handles.append(ax.plot(trace[0], trace[1], ".", ms=2.5, color="white", alpha=0.85,
                               label=trace_label)[0])
    for rank, (name, event) in enumerate(events.items()):
        marker, color, label = EVENT_STYLE.get(name, ("D", "white", name.replace("_", " ")))
        strain = event["strain"]
        ax.axvline(strain, color=color, lw=1.0, ls="--", path_effects=_outline())
        if labels:
            on_right = (strain - left) < 0.7 * (right - left)
            text = label + (f"\nn = {event['mode']}" if "mode" in event else "")
            ax.annotate(text, (min(max(strain, left), right), 1.0), xycoords=("data", "axes fraction"),
                        xytext=(4 if on_right else -4, -4 - 24 * rank), textcoords="offset points",
                        va="top", ha="left" if on_right else "right", fontsize=8, color=color,
                        bbox={"boxstyle": "round,pad=0.2", "fc": "black", "ec": "none", "alpha": 0.6})
        if marker is not None and "mode" in event:
            handles.append(ax.plot(strain, event["mode"], marker, ms=8, mfc="none", mec=color, mew=1.8,
                                   clip_on=False, path_effects=_outline(3.5),
                                   label=f"{label}: s = {strain:.4f}, n = {event['mode']}")[0])
            grown = event.get("growing_mode", event["mode"])
            if grown != event["mode"]:
                handles.append(ax.plot(strain, grown, "^", ms=7, mfc="none", mec=color, mew=1.4,
                                       clip_on=False, path_effects=_outline(3.0), label=f"mode that grew first: n = {grown}")[0])
    if prediction and prediction.get("onset_strain") is not None and prediction.get("mode") is not None:
        handles.append(ax.plot(prediction["onset_strain"], prediction["mode"], "x", ms=9, mew=2,
                               color=PREDICTION_COLOR, clip_on=False, path_effects=_outline(3.5),
                               label=f"linear stability: s_c = {prediction['onset_strain']:.4f}, "
                                     f"n_c = {prediction['mode']}")[0])
    if handles and legend:
        ax.legend(handles=handles, loc="lower left", fontsize=7, framealpha=0.75)
    ax.set_xlabel("strain s = 1 - a2/a2_0")
    return mesh


def plot_spectrogram(out, spectrogram: Spectrogram, events: dict[str, dict],
                     prediction: dict | None = None, title: str | None = None,
                     note: Sequence[str] = (), trace: tuple[np.ndarray, np.ndarray] | None = None,
                     trace_label: str = "dominant mode", threshold: float | None = None,
                     chain: str = "outer"):
    """The spectrogram figure, written to ``out`` (PNG) unless ``out`` is None.

    If the events lie in a small part of the run (:func:`zoom_window`), a
    second panel shows that part enlarged, on the same colour scale.
    ``threshold`` is log10 of the power of a mode at the onset threshold: the
    colour scale reaches at least up to it, and the colourbar marks it.
    ``chain`` names the chain of the spectra (``"outer"`` or ``"inner"``) in the
    colourbar's label.

    Returns
    -------
    matplotlib.figure.Figure
        Not registered with pyplot (the caller owns it).
    """
    from matplotlib.figure import Figure

    limits = colour_limits(spectrogram, at_least=threshold)
    common = {"trace": trace, "trace_label": trace_label, "limits": limits, "legend": False}
    zoom = zoom_window(spectrogram, events, prediction)
    # fixed margins (no layout engine, no tight bounding box: each draws the figure twice)
    if zoom is None:
        fig = Figure(figsize=(7.5, 5.6))
        ax = fig.subplots()
        fig.subplots_adjust(left=0.1, right=0.86, bottom=0.25, top=0.87)
        axes = [ax]
        mesh = draw_spectrogram(ax, spectrogram, events, prediction, **common)
    else:
        fig = Figure(figsize=(11.5, 5.6))
        axes = fig.subplots(1, 2, sharey=True, gridspec_kw={"width_ratios": [1.0, 1.25]})
        fig.subplots_adjust(left=0.065, right=0.91, bottom=0.25, top=0.87, wspace=0.05)
        mesh = draw_spectrogram(axes[0], spectrogram, events, prediction, labels=False, **common)
        axes[0].axvspan(*zoom, ymin=0.0, ymax=1.0, fc="none", ec="white", lw=1.2, ls="-")
        axes[0].set_title("whole run (white box: enlarged on the right)", fontsize=9)
        draw_spectrogram(axes[1], spectrogram, events, prediction, xlim=zoom, **common)
        axes[1].set_title("around the events", fontsize=9)
    axes[0].set_ylabel("shape mode n (wavelengths around the ring)")
    bar = fig.colorbar(mesh, ax=axes, pad=0.015, extend="min", fraction=0.04)
    bar.set_label(f"log10 power of the {chain} chain's radial displacement"
                  + ("\n(cyan line: a mode at the onset threshold)" if threshold is not None else ""))
    if threshold is not None:
        bar.ax.axhline(threshold, color="#3fd0ff", lw=2)
    if not events:
        axes[-1].text(0.5, 0.97, f"no event up to s = {spectrogram.strain.max():.4g}"
                      if len(spectrogram.strain) else "no spectra recorded",
                      transform=axes[-1].transAxes, ha="center", va="top", fontsize=8, color="white",
                      bbox={"boxstyle": "round,pad=0.2", "fc": "black", "ec": "none", "alpha": 0.6})
    handles, labels = axes[-1].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.45, 0.14), ncol=2, fontsize=8,
                   frameon=False)
    if title:
        fig.suptitle(title, fontsize=9, y=0.99, va="top")
    for line in note:
        axes[-1].text(0.99, 0.01, line, transform=axes[-1].transAxes, ha="right", va="bottom",
                      fontsize=7, color="white")
    if out is not None:
        from mdwrinkle.plots.figure import save

        save(fig, out)
    return fig
