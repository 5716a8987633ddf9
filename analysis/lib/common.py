"""Shared helpers of the figure scripts of analysis/.

* the model readings compared (``VARIANTS``): the literal model of Fig. 5 and
  the variants that do give finite-mode wrinkles;
* base systems with a coarse, quick protocol (platform Reference);
* sweeps cached under ``analysis/output/sweeps/`` through
  :func:`mdwrinkle.sweep.run_sweep` (a rerun reuses finished points, so the
  scripts share runs);
* power-law fits with an uncertainty, figure saving, timing and full-mode
  estimates.

Every script writes into its output folder only: ``--out DIR``, default
``$MDWRINKLE_ANALYSIS_OUT`` or ``analysis/output/`` (ignored by git).  The
committed figures in ``analysis/figures/`` (those REPORT.md shows) are
rewritten only with ``--update-figures``.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np

from analysis.lib.paths import FIGURES, ROOT, default_output
from mdwrinkle import sweep
from mdwrinkle.cli.sweep import format_row
from mdwrinkle.config.schema import SystemParameters, load_system

#: Output folder of the scripts: ``--out`` (:class:`AnalysisParser` sets it), default
#: ``$MDWRINKLE_ANALYSIS_OUT`` or analysis/output/.
OUTPUT = default_output()

#: The paper's shrink step (section "Second Generation Wrinkling").
PAPER_DELTA = 1e-5

#: Readings of the model (changes to systems/fig5.toml's [model]).
VARIANTS = {
    # Eq. (sim) as written, Fig. 5 constants, equation's V pairing
    "literal": {},
    # the text's V pairing ("V1 and V2 ... of the inner and outer chains")
    "literal_text": {"V1": 2.0, "V2": 50.0},
    # bond-normal bending, Fig. 5 constants: stable (docs/stability.md)
    "bond": {"bending": "bond"},
    # bond-normal bending and both chains stiff (V1 = V2 = 50): finite modes
    # n_c = 77 .. 13 for J = 0.02 .. 4.6 at N = 200 (linear stability)
    "bond_stiff": {"bending": "bond", "V1": 50.0, "V2": 50.0},
    # bond-normal bending, V1 = V2 = 50 and soft rungs V3 = 1: finite modes
    # n_c = 67 .. 6 over all of J = 0.001 .. 10 at strains below 0.23
    "bond_stiff_soft": {"bending": "bond", "V1": 50.0, "V2": 50.0, "V3": 1.0},
}

#: The readings as a figure names them (for a reader of the paper, not of this code).
READING_NAMES = {
    "literal": "Eq. (sim) as written",
    "literal_text": "Eq. (sim), the text's V pairing",
    "bond": "bond-angle bending",
    "bond_stiff": "bond-angle bending, both chains stiff",
    "bond_stiff_soft": "bond-angle bending, both chains stiff, soft rungs",
}

#: What the paper's text gives that a figure can show (section "Second Generation
#: Wrinkling" and the caption of Fig. 5; its figure's data points are not in the text).
#: The first-generation peak of the inset (N = 600, J = 0.5): n "approximately 27".
PAPER_INSET_MODE = 27
#: The simulated wavelength "scales with bending constant as lambda ~ J^(1/2)".
PAPER_WAVELENGTH_EXPONENT = 0.5


def reading_title(variant: str, model) -> str:
    """A two-line figure title naming a reading and its constants."""
    normal = "neighbour normals" if model.bending == "neighbor" else "bond normals"
    return (f"{READING_NAMES.get(variant, variant)} ({normal})\n"
            f"V1, V2, V3 = {model.V1:g}, {model.V2:g}, {model.V3:g}, N = {model.N}")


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


#: Protocol of the quick modes: coarse delta (documented in REPORT.md).
QUICK_PROTOCOL = {"delta": 5e-4, "platform": "Reference", "report_every": 10,
                  "trajectory_every": 200, "checkpoint_every": 500}


def base_system(variant: str = "literal", *, protocol: dict | None = None,
                model: dict | None = None) -> SystemParameters:
    """systems/fig5.toml with a variant's model changes and a protocol."""
    system = load_system(ROOT / "systems" / "fig5.toml")
    return system.replace(model={**VARIANTS[variant], **(model or {})},
                          protocol={**QUICK_PROTOCOL, **(protocol or {})})


class AnalysisParser(argparse.ArgumentParser):
    """The arguments every analysis script takes: ``--out`` and ``--update-figures``.

    :meth:`parse_args` points :data:`OUTPUT` at ``--out``, so that everything
    a script writes goes there.
    """

    def __init__(self, *args, figures: bool = True, **kwargs):
        """``figures``: the script has committed figures (then ``--update-figures`` exists)."""
        super().__init__(*args, **kwargs)
        self.add_argument("--out", type=Path, default=OUTPUT,
                          help="output folder (default: $MDWRINKLE_ANALYSIS_OUT or analysis/output/)")
        if figures:
            self.add_argument("--update-figures", action="store_true",
                              help="also rewrite the committed copies of the figures in analysis/figures/")

    def parse_args(self, args=None, namespace=None):
        global OUTPUT
        parsed = super().parse_args(args, namespace)
        if getattr(parsed, "update_figures", False) and getattr(parsed, "tiny", False):
            self.error("--update-figures: not with --tiny (its figures are test systems)")
        OUTPUT = Path(parsed.out)
        return parsed


def parser(description: str) -> AnalysisParser:
    """An :class:`AnalysisParser` with the modes (``--quick``, ``--tiny``, full) and the workers."""
    p = AnalysisParser(description=description)
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true",
                      help="coarse delta, few points: a few minutes on 2 cores")
    mode.add_argument("--tiny", action="store_true", help="seconds; for the tests only")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address")
    return p


def mode_name(args) -> str:
    """The script's mode: ``"tiny"``, ``"quick"`` or ``"full"``."""
    return "tiny" if args.tiny else "quick" if args.quick else "full"


def run(name: str, base: SystemParameters, points, args) -> list[dict]:
    """A cached sweep into OUTPUT/sweeps/<name>; prints one line per point."""
    folder = OUTPUT / "sweeps" / name
    print(f"sweep {name}: {len(points)} point(s) -> {folder}", flush=True)
    return sweep.run_sweep(base, points, folder, workers=args.workers, scheduler=args.scheduler,
                           on_result=lambda i, row: print("  " + format_row(row), flush=True))


def fit_power(x, y) -> tuple[float, float, float]:
    """Least squares ``log y = log A + beta log x``: (beta, stderr of beta, A).

    stderr is nan for two points (no residual left).
    """
    x, y = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    if len(x) < 2:
        return math.nan, math.nan, math.nan
    if len(x) == 2:
        beta = (y[1] - y[0]) / (x[1] - x[0])
        return float(beta), math.nan, float(math.exp(y[0] - beta * x[0]))
    coeffs, cov = np.polyfit(x, y, 1, cov=True)
    return float(coeffs[0]), float(math.sqrt(cov[0, 0])), float(math.exp(coeffs[1]))


def save(fig, name: str, args) -> Path:
    """``OUTPUT/<name>`` (dpi 110) and, with ``--update-figures``, analysis/figures/ (dpi 80)."""
    OUTPUT.mkdir(parents=True, exist_ok=True)
    path = OUTPUT / name
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")
    if getattr(args, "update_figures", False):
        FIGURES.mkdir(parents=True, exist_ok=True)
        fig.savefig(FIGURES / name, dpi=80)
        print(f"updated {FIGURES / name}")
    return path


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


class Clock:
    """Prints the elapsed time and an estimate of the full mode at the end."""

    def __init__(self, script: str, args):
        self.script, self.args, self.started = script, args, time.perf_counter()

    def seconds(self) -> float:
        return time.perf_counter() - self.started

    def done(self, full_estimate_s: float | None, note: str = "") -> None:
        mode = mode_name(self.args)
        print(f"{self.script} ({mode} mode) took {self.seconds():.1f} s")
        if full_estimate_s is not None and mode != "full":
            print(f"estimated full mode: {full_estimate_s / 3600:.2f} h of CPU on "
                  f"{self.args.workers or os.cpu_count()} core(s) ({full_estimate_s:.0f} s){note}")


def estimate_full(rows: list[dict], full_points: int, full_delta: float,
                  workers: int | None) -> float:
    """Wall seconds of a full sweep from the quick rows.

    Seconds per step measured in the quick rows (fresh runs only) times the
    number of steps at ``full_delta`` (same strain reached), spread over the
    workers.  At delta = 1e-5 one step costs about 0.5x a coarse step
    (REPORT.md, measured), which is *not* taken into account: an upper bound.
    """
    fresh = [r for r in rows if r.get("wall_seconds") and r.get("steps")]
    if not fresh:
        return math.nan
    per_step = np.mean([r["wall_seconds"] / r["steps"] for r in fresh])
    strain = np.mean([r["final_strain"] for r in fresh])
    steps = strain / full_delta
    return float(per_step * steps * full_points / max(1, workers or os.cpu_count() or 1))
