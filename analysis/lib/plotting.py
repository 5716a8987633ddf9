"""Figures of the analysis scripts: Matplotlib without a display, guides, legends, ticks, saving.

:func:`save` writes ``<out>/<name>`` (the output folder :mod:`analysis.lib.common`
points at ``--out``) and, only with ``--update-figures``, the committed copy in
``analysis/figures/`` (the figures REPORT.md shows).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from analysis.lib import common
from analysis.lib.paths import FIGURES


def paper_slope(ax, x, anchor: tuple[float, float], exponent: float, label: str) -> None:
    """A dotted guide ``y ~ x^exponent`` through ``anchor`` over the range of ``x`` (log axes):
    a law the paper states without data points."""
    x = np.array([np.min(x), np.max(x)], dtype=float)
    ax.plot(x, anchor[1] * (x / anchor[0]) ** exponent, ":", color="black", lw=1.4, label=label)


def key_legend(ax, colours: dict[str, str], markers: dict[str, dict], extra=(), **kwargs):
    """A legend with one entry per colour (e.g. a rate) and one per marker (e.g. an event
    kind), instead of one per combination; ``extra``: further handles, first."""
    from matplotlib.lines import Line2D

    handles = list(extra) + [Line2D([], [], color=c, lw=1.5, label=label) for label, c in colours.items()]
    handles += [Line2D([], [], color="black", label=label, **style) for label, style in markers.items()]
    return ax.legend(handles=handles, **kwargs)


def plain_ticks(ax, axes: str = "xy") -> None:
    """Plain numbers (0.05, 20) instead of powers of ten on log axes.  Minor ticks are
    labelled where the axis spans under a decade (all), or under 1.7 decades (2, 3 and 5
    times a power of ten); call it after the data are drawn."""
    from matplotlib.ticker import FuncFormatter

    def formatter(axis_range):
        low, high = sorted(axis_range)
        decades = math.log10(high / low) if low > 0 else 10.0
        mantissas = None if decades < 1 else (1, 2, 3, 5) if decades < 1.7 else (1,)

        def label(value, _):
            if value <= 0:
                return ""
            mantissa = value / 10.0 ** math.floor(math.log10(value) + 1e-9)
            if mantissas is None or min(abs(mantissa - m) for m in mantissas) < 1e-6:
                return f"{value:.3g}"
            return ""
        return FuncFormatter(label)

    for name, axis, limits in (("x", ax.xaxis, ax.get_xlim()), ("y", ax.yaxis, ax.get_ylim())):
        if name in axes and axis.get_scale() == "log":
            axis.set_major_formatter(formatter(limits))
            axis.set_minor_formatter(formatter(limits))
    ax.tick_params(which="both", labelsize=8)


def save(fig, name: str, args) -> Path:
    """``OUTPUT/<name>`` (dpi 110) and, with ``--update-figures``, analysis/figures/ (dpi 80)."""
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    path = common.OUTPUT / name
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")
    if getattr(args, "update_figures", False):
        FIGURES.mkdir(parents=True, exist_ok=True)
        fig.savefig(FIGURES / name, dpi=80)
        print(f"updated {FIGURES / name}")
    return path


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
