"""Figures of a run folder, written to ``<run>/plots/``.

* ``spectrogram.png``: log power of the outer chain's shape modes against
  strain, events marked (:mod:`mdwrinkle.plots.spectrogram`);
* ``rings.gif``: the rings over the run from ``trajectory.dcd``, radial
  displacement magnified by a factor that follows the amplitude, stated in
  each frame with the strain and the latest event (:mod:`mdwrinkle.plots.animation`);
* ``rings.png``: the rings at each event and at the end, to one length scale,
  with scale bars;
* ``spectra.png``: the spectrum just before and at each onset (cf. the inset
  of Fig. 5);
* ``observables.png``: energy terms and dominant mode against strain;
* ``inner_spectrogram.png``: the inner chain's spectrogram;
* ``dispersion.png``: the lowest eigenvalue of H(n) against n at the linear
  onset (n_c marked) and at the first generation.

What keeps the figures of a run cheap (timed in analysis/BENCHMARK.md):
fixed margins (a layout engine draws a figure twice), plain-text tick labels
(no mathtext), no minor ticks on log axes, PNG at zlib level 1, and a GIF drawn
by blitting with its texts cached and one palette.

Each ``plot_*`` function takes the run folder and an optional output file,
and returns the :class:`matplotlib.figure.Figure` (drawn without pyplot, so
it can be shown in a notebook or saved again).  This module reads the run folder (the only place that knows its layout on the
plotting side: :func:`read_events`, :func:`frame_strains`,
:func:`read_frames`); the drawing modules take arrays.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from mdwrinkle.errors import ParameterError  # noqa: E402
from mdwrinkle.runner.summary import RunSummary  # noqa: E402
from mdwrinkle.runner.untrusted import (  # noqa: E402
    checked_npz, read_array, read_dcd_frames, read_observables_checked as read_observables)
from mdwrinkle.model.geometry import split_chains  # noqa: E402
from mdwrinkle.util.atomic_files import atomic_path  # noqa: E402
from mdwrinkle.runner.folder import (  # noqa: E402
    FINAL_STATE_FILE, OBSERVABLES_FILE, PLOTS, SPECTRA_FILE, SUMMARY_FILE, TRAJECTORY_FILE, RunFolder,
    TRAJECTORY_STRAIN_FILE)
from mdwrinkle.plots.animation import (  # noqa: E402
    MAX_FRAMES, FrameSpectra, animate_rings, choose_frames, frame_magnifications, magnified,
)
from mdwrinkle.plots.figure import new_figure, plain_log_labels, save  # noqa: E402
from mdwrinkle.plots.spectrogram import colour_limits, plot_spectrogram, spectrogram_array  # noqa: E402
from mdwrinkle.detect.spectra import FIRST_SHAPE_MODE, radial_displacement  # noqa: E402

__all__ = ["draw_rings", "frame_strains", "magnified", "magnification", "plot_run", "read_events",
           "read_frames", "read_summary"]

CHAIN_STYLE = {"outer": ("tab:red", "outer chain 1 (strip)"), "inner": ("tab:blue", "inner chain 2 (membrane)")}


def magnification(positions: np.ndarray, fraction: float = 0.08) -> float:
    """A factor that makes the largest radial displacement ``fraction`` of the radius."""
    outer = split_chains(positions)[0]
    u, mean = radial_displacement(outer)
    largest = float(np.max(np.abs(u)))
    return 1.0 if largest == 0 else max(1.0, fraction * mean / largest)


def nice_length(value: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above ``value`` (> 0): a scale bar's length."""
    decade = 10.0 ** np.floor(np.log10(value))
    return float(max(m * decade for m in (1, 2, 5) if m * decade <= value * (1 + 1e-12)))


def draw_rings(ax, positions: np.ndarray, title: str, factor: float | None = None,
               bars: bool = False, length_bar: float | None = None) -> float:
    """Draw both chains on ``ax`` about the outer chain's centroid, radial displacement
    magnified by ``factor`` (default :func:`magnification`); the title states the factor.

    With ``bars``, two scale bars: beside the ring (right), a radial displacement of
    the panel's own scale (the largest of 1, 2, 5 x 10^k not above the outer chain's
    largest displacement) drawn as magnified, labelled with its true length; below
    the ring, a length ``length_bar`` (default: a fifth of the radius, rounded) drawn
    true.  Returns the factor.
    """
    factor = magnification(positions) if factor is None else factor
    chains = split_chains(positions)
    centre = chains[0].mean(axis=0)
    for chain, name in zip(chains, CHAIN_STYLE):
        color, label = CHAIN_STYLE[name]
        shown = magnified(chain, factor) - centre
        closed = np.vstack((shown, shown[:1]))
        ax.plot(closed[:, 0], closed[:, 1], "-", color=color, lw=0.8, label=label)
    ax.set_aspect("equal")
    ax.set_title(f"{title}\nradial displacement x {factor:.3g}", fontsize=10)
    ax.axis("off")
    if bars:
        u, radius = radial_displacement(chains[0])
        edge = float(np.max(np.linalg.norm(magnified(chains[0], factor) - centre, axis=1)))
        largest = float(np.max(np.abs(u)))
        if largest > 0:
            shown_u = nice_length(largest)
            x = 1.06 * edge
            ax.plot([x, x], [-0.5 * factor * shown_u, 0.5 * factor * shown_u], "-", color="0.2",
                    lw=2.0, marker="_", ms=9, mew=1.5, solid_capstyle="butt")
            ax.text(x + 0.07 * edge, 0.0, f"u = {shown_u:.2g}\n(drawn x {factor:.3g})", fontsize=8,
                    va="center", ha="left", color="0.2")
        length = nice_length(0.2 * radius) if length_bar is None else length_bar
        ax.plot([-0.5 * length, 0.5 * length], [-1.12 * edge] * 2, "-", color="0.2", lw=2.0,
                marker="|", ms=9, mew=1.5, solid_capstyle="butt")
        ax.text(0.0, -1.19 * edge, f"length {length:g} (true)", fontsize=8, va="top", ha="center",
                color="0.2")
    return factor


def read_summary(folder: str | Path) -> dict:
    """``summary.json`` of a run folder (through :class:`~mdwrinkle.runner.summary.RunSummary`);
    a :class:`ParameterError` naming the folder if absent."""
    return RunSummary.read(folder).to_json()


def read_events(folder: str | Path) -> dict[str, dict]:
    """The events of a run, ``{name: {"strain": s, "step": k, "mode": n, ...}}``, in the order
    they happened (``summary.json`` ``events``; breakdown has no mode).  The one place
    where the plots read the events."""
    events = read_summary(folder).get("events") or {}
    return dict(sorted(events.items(), key=lambda item: item[1]["strain"]))


#: File of per-frame strains, if a run writes one; else :func:`frame_strains` reconstructs them.
FRAME_STRAIN_FILE = TRAJECTORY_STRAIN_FILE


def read_frames(folder: str | Path) -> np.ndarray:
    """The frames of ``trajectory.dcd`` as (frames, 2N, 2) positions in nm, outer chain first."""
    path = Path(folder) / TRAJECTORY_FILE
    if not path.is_file():
        return np.zeros((0, 0, 2))
    xyz = read_dcd_frames(path)  # a damaged file: one line
    return xyz[:, :, :2].astype(float) / 10.0  # float32 Angstrom -> nm


def frame_strains(folder: str | Path, n_frames: int | None = None) -> np.ndarray:
    """The strain s = 1 - a2/a2_0 of each frame of ``trajectory.dcd``.

    The one place that knows which step a frame was taken at.  If the run
    folder holds :data:`FRAME_STRAIN_FILE`, that is read.  Otherwise the
    frames are those the run loop (``mdwrinkle.runner.shrink_run``) writes: the
    start (step 0), every ``protocol.trajectory_every`` steps, and each step at
    which an event fired; not the last step if its relaxation failed or
    diverged (no state was kept).  The strain of step k is read from
    ``observables.csv`` (its ``step`` and ``strain`` columns), interpolated
    linearly in the step between recorded rows and beyond the last (the
    schedule is linear in the step).

    Returns
    -------
    (frames,) array
        All NaN if the reconstruction does not give ``n_frames`` frames (the
        number in ``trajectory.dcd`` when not given): the strains are then
        unknown rather than guessed.
    """
    folder = Path(folder)
    if n_frames is None:
        n_frames = len(read_frames(folder))
    stored = folder / FRAME_STRAIN_FILE
    if stored.is_file():
        strains = read_array(stored)
        return strains if len(strains) == n_frames else np.full(n_frames, np.nan)
    summary = read_summary(folder)
    unknown = np.full(n_frames, np.nan)
    every = summary.get("parameters", {}).get("protocol", {}).get("trajectory_every")
    last = summary.get("steps")
    if not every or last is None or not (folder / OBSERVABLES_FILE).is_file():
        return unknown
    events = read_events(folder).values()
    steps = set(range(0, last + 1, every)) | {e["step"] for e in events if "step" in e}
    if summary.get("status") == "failed" or any(e.get("relaxation") == "diverged" for e in events):
        steps.discard(last)
    steps = np.array(sorted(steps), dtype=float)
    if len(steps) != n_frames:
        return unknown
    obs = read_observables(folder / OBSERVABLES_FILE)
    known_steps, known_strains = obs["step"], obs["strain"]
    if len(known_steps) == 0:
        return unknown
    if len(known_steps) == 1:
        return np.where(steps == known_steps[0], known_strains[0], np.nan)
    slope = (known_strains[-1] - known_strains[-2]) / (known_steps[-1] - known_steps[-2])
    strains = np.interp(steps, known_steps, known_strains)
    beyond = steps > known_steps[-1]
    strains[beyond] = known_strains[-1] + slope * (steps[beyond] - known_steps[-1])
    return strains


def run_title(summary: dict) -> str:
    """One line naming the model of a run (for figure titles)."""
    m = summary.get("parameters", {}).get("model", {})
    if not m:
        return ""
    return (f"N = {m.get('N')}, R0 = {m.get('R0')}, a3 = {m.get('a3')}, J = {m.get('J')}, "
            f"V = {m.get('V1')}, {m.get('V2')}, {m.get('V3')}, bending = {m.get('bending')}")


def protocol_title(summary: dict) -> str:
    """One line naming the protocol of a run and its rate or step (for figure titles)."""
    p = summary.get("parameters", {}).get("protocol", {})
    kind = p.get("kind")
    if not kind:
        return ""
    from mdwrinkle.protocols.registry import get_protocol, protocol_kinds

    text = get_protocol(kind).title(p) if kind in protocol_kinds() else str(kind)
    return text + (f", step delta = {p['delta']:g}" if p.get("delta") is not None else "")


def titles(summary: dict) -> str:
    """The model and the protocol of a run, one line each."""
    return "\n".join(line for line in (run_title(summary), protocol_title(summary)) if line)


def onset_threshold(summary: dict) -> float:
    """The first-generation amplitude threshold of a run (``onset_fraction`` times a3)."""
    params = summary.get("parameters", {})
    fraction = (params.get("events", {}).get("onset_fraction")
                or params.get("protocol", {}).get("onset_fraction") or 0.01)
    return float(fraction) * float(params.get("model", {}).get("a3", 0.3))


def threshold_log_power(amplitude: float) -> float:
    """log10 of the power of a mode of ``amplitude`` A: power = (A/2)^2
    (:func:`mdwrinkle.detect.spectra.power_spectrum`, 0 < n < N/2)."""
    return 2.0 * float(np.log10(0.5 * amplitude))


def plot_spectrogram_of(folder: str | Path, out: str | Path | None = None, chain: str = "outer") -> Figure:
    """``spectrogram.png``: log10 power of the ``chain``'s modes n >= 2 against strain
    (``spectra.npz``, the outer chain by default), titled with the model and the
    protocol (its rate or step); the dominant mode of that chain where its amplitude
    passes the onset threshold as dots."""
    folder = Path(folder)
    summary = read_summary(folder)
    with checked_npz(folder / SPECTRA_FILE) as data:
        strain, mode, power = data["strain"], data["mode"], data[chain]
    spectrogram = spectrogram_array(strain, mode, power)
    note = [f"powers below {spectrogram.floor:.1e} clipped"] if np.any(power[:, mode >= 2] <= 0) else []
    trace, threshold = None, onset_threshold(summary)
    if (folder / OBSERVABLES_FILE).is_file():
        obs = read_observables(folder / OBSERVABLES_FILE)
        pronounced = obs[f"{chain}_amplitude"] > threshold
        trace = (obs["strain"][pronounced], obs[f"{chain}_mode"][pronounced])
    title = titles(summary) + ("\nthe inner chain (2, the membrane)" if chain == "inner" else "")
    return plot_spectrogram(out, spectrogram, read_events(folder), summary.get("linear_stability"),
                     title=title, note=note, trace=trace,
                     trace_label=f"dominant mode, where its amplitude > {threshold:.3g} (onset threshold)",
                     threshold=threshold_log_power(threshold), chain=chain)


def plot_inner_spectrogram(folder: str | Path, out: str | Path | None = None) -> Figure:
    """``inner_spectrogram.png``: :func:`plot_spectrogram_of` of the inner chain (the
    membrane, chain 2 of Eq. sim), whose modes follow the outer chain's through the rungs."""
    return plot_spectrogram_of(folder, out, chain="inner")


def frame_spectra(folder: Path, strains: np.ndarray) -> FrameSpectra | None:
    """The spectrum (``spectra.npz`` row nearest in strain) beside each animation frame."""
    if not (folder / SPECTRA_FILE).is_file() or not np.all(np.isfinite(strains)):
        return None
    with checked_npz(folder / SPECTRA_FILE) as data:
        spectrogram = spectrogram_array(data["strain"], data["mode"], data["outer"])
    if len(spectrogram.strain) == 0:
        return None
    rows = np.abs(spectrogram.strain[None, :] - strains[:, None]).argmin(axis=1)
    threshold = threshold_log_power(onset_threshold(read_summary(folder)))
    low, high = colour_limits(spectrogram, at_least=threshold)
    return FrameSpectra(mode=spectrogram.mode, log_power=spectrogram.log_power[:, rows].T,
                        limits=(low - 0.5, high + 0.5), threshold=threshold)


def plot_animation(folder: Path, out: Path, cap: int = MAX_FRAMES, on_frame=None) -> list[float]:
    """``rings.gif``: the rings over the run, radial displacement magnified by a factor
    that follows the amplitude, stated in each frame with its strain and latest event.

    Each frame's factor draws its largest outer-chain displacement as about
    :data:`~mdwrinkle.plots.animation.SHOWN_FRACTION` of the radius (a round
    1, 2 or 5 x 10^k), never magnifying round-off, nor so much that a ring is
    drawn inside out (:func:`~mdwrinkle.plots.animation.frame_magnifications`).
    At most ``cap`` frames, each event's kept.

    Returns
    -------
    list of float
        The factor of each frame written (empty if the run has no trajectory).
    """
    summary = read_summary(folder)
    frames = read_frames(folder)
    if len(frames) == 0:
        return []
    strains = frame_strains(folder, len(frames))
    events = read_events(folder)
    event_frames = [int(np.argmin(np.abs(strains - e["strain"]))) for e in events.values()
                    if np.all(np.isfinite(strains))]
    chosen = choose_frames(len(frames), cap, keep=event_frames)
    frames, strains = frames[chosen], strains[chosen]
    return animate_rings(out, frames, strains, frame_magnifications(frames), events,
                         frame_spectra(folder, strains), title=run_title(summary), on_frame=on_frame)


def ring_panels(folder: Path) -> list[tuple[str, np.ndarray]]:
    """(title, positions) of each event in order and of the final state; the final state
    is not a panel of its own where it is the last event's state (a run that stopped there)."""
    with checked_npz(folder / FINAL_STATE_FILE) as data:
        panels = [(f"{name.replace('_', ' ')} (s = {event['strain']:.4f})", data[f"{name}_positions"])
                  for name, event in read_events(folder).items() if f"{name}_positions" in data.files]
        final = data["positions"]
        strain = float(data["strain"])
    if panels and np.array_equal(panels[-1][1], final):
        panels[-1] = (panels[-1][0] + ", final state", final)
    else:
        panels.append((f"final state (s = {strain:.4f})", final))
    return panels


def plot_rings(folder: str | Path, out: str | Path | None = None) -> Figure:
    """``rings.png``: the rings at each event and at the end, to one scale.

    Every panel draws the rings to the same length scale (the same axes
    limits, and the same true-length scale bar below each ring), so the
    shrinking is seen; the radial displacement about the chain's centroid is
    magnified by each panel's own factor (the largest outer-chain displacement
    drawn as 8 % of the radius, :func:`magnification`), stated in its title and
    by a displacement scale bar beside the ring: a first generation of
    amplitude 0.003 and a fold of amplitude 1 are both visible, and their
    sizes read off the bars side by side.
    """
    folder = Path(folder)
    panels = ring_panels(folder)
    width, height = 3.8 * len(panels), 4.6
    fig = new_figure(width, height, layout=None)
    radius = max(float(np.max(np.linalg.norm(p[: len(p) // 2] - p[: len(p) // 2].mean(axis=0), axis=1)))
                 for _, p in panels)
    length = nice_length(0.2 * radius)
    axes = []
    for k, (title, positions) in enumerate(panels):
        ax = fig.add_axes((k / len(panels) + 0.01, 0.12, 1 / len(panels) - 0.02, 0.68))
        draw_rings(ax, positions, title, bars=True, length_bar=length)
        axes.append(ax)
    extent = 1.12 * (1 + 0.08) * radius
    for ax in axes:  # one length scale: the same limits in every panel (room for the bars)
        ax.set_xlim(-extent, 1.55 * extent)
        ax.set_ylim(-1.25 * extent, extent)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=9, frameon=False,
               bbox_to_anchor=(0.5, 0.0))
    fig.suptitle(titles(read_summary(folder)) + "\nrings to one length scale; radial displacement "
                 "magnified by each panel's factor (bar beside each ring)", fontsize=8, color="0.3",
                 y=0.99, va="top")
    if out is not None:
        save(fig, out)
    return fig


def plot_spectra(folder: str | Path, out: str | Path | None = None) -> Figure:
    """``spectra.png``: the outer chain's power spectrum just before and at each onset
    (cf. the inset of Fig. 5), with the detected mode and the onset threshold marked.

    Power of mode n: ``P_n = |(1/N) sum_i u_i exp(-2 pi i n i/N)|^2`` of the
    outer chain's radial displacement ``u_i`` (:func:`mdwrinkle.detect.spectra.power_spectrum`),
    so that a wrinkle ``u_i = A cos(2 pi n i/N)`` has ``P_n = A^2/4``.
    """
    folder = Path(folder)
    summary = read_summary(folder)
    events = {k: v for k, v in read_events(folder).items() if "mode" in v}
    with checked_npz(folder / SPECTRA_FILE) as data:
        strain, power, modes = data["strain"], data["outer"], data["mode"]
    threshold = onset_threshold(summary)
    panels = max(1, len(events))
    fig = new_figure(6.4 * panels, 5.4, layout=None)  # fixed margins: a layout engine draws twice
    axes = fig.subplots(1, panels, squeeze=False)[0]
    fig.subplots_adjust(left=0.12 / panels, right=1 - 0.03 / panels, bottom=0.3, top=0.86, wspace=0.3)
    for ax, (name, event) in zip(axes, events.items()):
        at = int(np.argmin(np.abs(strain - event["strain"])))
        before = max(0, at - 1)
        for row, style, label in ((before, "--", "last spectrum before"), (at, "-", "at the onset")):
            ax.semilogy(modes[FIRST_SHAPE_MODE:], power[row, FIRST_SHAPE_MODE:] + 1e-300, style,
                        lw=0.9, label=f"{label}, s = {strain[row]:.4f}")
        ax.axvline(event["mode"], color="grey", lw=0.8, ls=":", label=f"detected mode n = {event['mode']}")
        grown = event.get("growing_mode")
        if grown is not None and grown != event["mode"]:
            ax.axvline(grown, color="tab:green", lw=0.8, ls="-.", label=f"mode that grew first, n = {grown}")
        ax.axhline(10.0 ** threshold_log_power(threshold), color="tab:red", lw=0.8,
                   label=f"onset threshold: amplitude {threshold:.3g} (power {0.25 * threshold ** 2:.2g})")
        ax.set_title(f"{name.replace('_', ' ')}: n = {event['mode']}", fontsize=9)
        ax.set_xlabel("shape mode n")
        ax.set_ylabel("power P_n (outer chain's radial displacement)")
        plain_log_labels(ax.yaxis)
        ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1, frameon=False)
    if not events:
        axes[0].text(0.5, 0.5, "no onset in this run", ha="center", transform=axes[0].transAxes)
        axes[0].set_axis_off()
    fig.suptitle(titles(summary) + "\nP_n = |(1/N) sum_i u_i exp(-2 pi i n i/N)|^2: "
                 "a wrinkle u_i = A cos(2 pi n i/N) has P_n = A^2/4", fontsize=8, color="0.3")
    if out is not None:
        save(fig, out)
    return fig


def plot_dispersion_of(folder: str | Path, out: str | Path | None = None) -> Figure:
    """``dispersion.png``: the lowest eigenvalue of the mode Hessian H(n) of Eq. (sim)
    against the mode n at the run's linear onset s_c, where it touches zero at n_c
    (marked), and at the run's first generation, with its detected mode marked
    (:func:`mdwrinkle.theory.stability.dispersion`, drawn by
    :func:`mdwrinkle.plots.stability.plot_dispersion`).  A negative eigenvalue is
    a mode that grows; the most negative grows fastest.  Without an onset up to
    ``protocol.max_strain``: at that strain.
    """
    from mdwrinkle.config.schema import system_from_dict
    from mdwrinkle.plots.stability import plot_dispersion

    folder = Path(folder)
    summary = read_summary(folder)
    system = system_from_dict(summary["parameters"])
    prediction = summary.get("linear_stability") or {}
    onset, n_c = prediction.get("onset_strain"), prediction.get("mode")
    first = read_events(folder).get("first_generation")
    strains = [onset if onset is not None else system.protocol.max_strain]
    if first is not None and first["strain"] != strains[0]:
        strains.append(first["strain"])
    fig = new_figure(7.0, 5.0, layout=None)  # fixed margins: a layout engine draws twice
    ax = fig.subplots()
    fig.subplots_adjust(left=0.13, right=0.97, bottom=0.11, top=0.88)
    plot_dispersion(system.model, strains, ax=ax)
    names = ["linear onset s_c" if onset is not None else "protocol.max_strain (no onset)",
             "first generation"]
    for line, name in zip(ax.get_lines()[:len(strains)], names):  # the curves, not the zero line
        line.set_label(f"{name}: {line.get_label()}")
    if n_c is not None:
        ax.axvline(n_c, color="tab:blue", lw=0.9, ls="--", label=f"n_c = {n_c} (zero at s_c)")
    if first is not None and "mode" in first:
        ax.axvline(first["mode"], color="tab:orange", lw=0.9, ls=":",
                   label=f"first generation's mode n = {first['mode']}")
    ax.set_ylabel("lowest eigenvalue of H(n) (< 0: the mode grows)")
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(titles(summary), fontsize=8, color="0.3")
    if out is not None:
        save(fig, out)
    return fig


#: Style of each energy term of observables.png: (label, colour, line style).
ENERGY_STYLE = {
    "energy": ("total F - F(0)", "black", "-"),
    "inner_springs": ("inner springs (V2)", "tab:blue", "--"),
    "outer_springs": ("outer springs (V1)", "tab:red", "-."),
    "rungs": ("rungs (V3)", "tab:purple", ":"),
    "bending": ("bending (J) - its start", "tab:green", "-"),
}

#: observables.png: energies below this fraction of the largest are drawn on a linear scale.
ENERGY_LINEAR_RANGE = 1e-5

#: Colour and line style of an event's line in observables.png (dashed where events
#: often fall on the same strain: both stay visible), and the linear-stability onset's colour.
EVENT_LINE = {"first_generation": ("tab:cyan", "-"), "second_generation": ("tab:olive", "-."),
              "breakdown": ("tab:pink", (0, (4, 3)))}
ONSET_LINE = "0.45"


def plot_observables(folder: str | Path, out: str | Path | None = None) -> Figure:
    """``observables.png``: the energy terms of Eq. (sim) (top) and the outer chain's
    dominant mode and its amplitude (bottom) against strain, with the events and the
    linear-stability onset s_c marked.

    The energies are drawn above their value at zero strain (bending and
    total: minus their start; the springs start at zero) on a logarithmic
    scale that turns linear (grey band) below :data:`ENERGY_LINEAR_RANGE`
    times the largest, so that a term that stays at zero is a visible line too.
    """
    folder = Path(folder)
    summary = read_summary(folder)
    obs = read_observables(folder / OBSERVABLES_FILE)
    strain = np.asarray(obs["strain"], dtype=float)
    fig = new_figure(9.0, 6.4, layout=None)  # fixed margins: a layout engine draws twice
    top, bottom = fig.subplots(2, 1, sharex=True)
    fig.subplots_adjust(left=0.1, right=0.66, bottom=0.09, top=0.92, hspace=0.08)
    largest = 0.0
    for term, (label, color, style) in ENERGY_STYLE.items():
        values = np.asarray(obs[term], dtype=float)
        if term in ("energy", "bending"):
            values = values - values[0]
        largest = max(largest, float(np.nanmax(values)) if len(values) else 0.0)
        top.plot(strain, values, style, color=color, lw=1.6 if term == "energy" else 1.1, label=label)
    linear_below = ENERGY_LINEAR_RANGE * largest if largest > 0 else 1e-12
    top.set_yscale("symlog", linthresh=linear_below, linscale=1.0)
    top.set_ylim(-0.5 * linear_below, 3 * max(largest, linear_below))
    top.axhspan(-0.5 * linear_below, linear_below, color="0.93", lw=0, zorder=0)
    plain_log_labels(top.yaxis)
    top.set_ylabel("energy above the start (Eq. sim)\n(grey: linear scale)")
    mode_line = bottom.plot(strain, obs["outer_mode"], ".", ms=3, color="tab:blue",
                            label="dominant mode n (left axis)")
    twin = bottom.twinx()
    amplitude_line = twin.semilogy(strain, np.asarray(obs["outer_amplitude"], dtype=float) + 1e-300, "-",
                                   color="tab:red", lw=0.9, label="its amplitude (right axis)")
    plain_log_labels(twin.yaxis)
    threshold = onset_threshold(summary)
    threshold_line = twin.axhline(threshold, color="tab:red", lw=0.7, ls=":",
                                  label=f"onset threshold {threshold:.3g}")
    marks = []
    onset = (summary.get("linear_stability") or {}).get("onset_strain")
    if onset is not None and (not len(strain) or onset <= strain.max()):
        n_c = summary["linear_stability"].get("mode")
        for ax in (top, bottom):
            line = ax.axvline(onset, color=ONSET_LINE, lw=1.2, ls="--",
                              label=f"linear stability: s_c = {onset:.4f}" + (f", n_c = {n_c}" if n_c else ""))
        marks.append(line)
    for name, event in read_events(folder).items():
        for ax in (top, bottom):
            color, style = EVENT_LINE.get(name, ("grey", ":"))
            line = ax.axvline(event["strain"], color=color, ls=style, lw=1.4,
                              label=f"{name.replace('_', ' ')}: s = {event['strain']:.4f}"
                              + (f", n = {event['mode']}" if "mode" in event else ""))
        marks.append(line)
    top.legend(handles=top.get_lines()[:len(ENERGY_STYLE)] + marks, fontsize=7.5, loc="upper left",
               bbox_to_anchor=(1.02, 1.0), frameon=False)
    bottom.legend(handles=mode_line + amplitude_line + [threshold_line], fontsize=7, loc="upper left")
    bottom.set_xlabel("strain s = 1 - a2/a2_0")
    bottom.set_ylabel("dominant mode n", color="tab:blue")
    twin.set_ylabel("amplitude of the dominant mode", color="tab:red")
    fig.suptitle(titles(summary), fontsize=8, color="0.3")
    if out is not None:
        save(fig, out)
    return fig


#: Figures of a run: file name in plots/ and the function that draws it.
FIGURES = {
    "spectrogram.png": plot_spectrogram_of,
    "rings.gif": plot_animation,
    "rings.png": plot_rings,
    "spectra.png": plot_spectra,
    "observables.png": plot_observables,
    "inner_spectrogram.png": plot_inner_spectrogram,
    "dispersion.png": plot_dispersion_of,
}


def plot_run(folder: str | Path, gif: bool = True) -> list[Path]:
    """Draw every figure of a run folder into ``plots/`` (:data:`FIGURES`); returns their paths.

    ``gif = False`` leaves out the animation ``rings.gif`` (``mdwrinkle run --no-gif``).

    A folder without ``summary.json`` (no run finished or checkpointed there
    yet) gives no figures.
    """
    folder = Path(folder)
    if not (folder / SUMMARY_FILE).exists():
        return []
    if not read_observables(folder / OBSERVABLES_FILE)["step"].size:
        raise ParameterError(f"{folder / OBSERVABLES_FILE}: holds no rows, only its header: "
                             "nothing to plot (rerun the run, starting afresh (overwrite=True))")
    run_folder = RunFolder(folder)
    run_folder.check_members()  # nothing read or written through a link
    run_folder.figures_folder()
    names = [name for name in FIGURES if gif or not name.endswith(".gif")]
    # each figure is named in the manifest before it is drawn; a user's file there is refused
    paths = run_folder.claim(f"{PLOTS}/{name}" for name in names)
    made = []
    for name, path in zip(names, paths):
        with atomic_path(path) as tmp:  # a killed plot leaves the old figure or none
            FIGURES[name](folder, tmp)
        if path.exists():
            made.append(path)
    return made
