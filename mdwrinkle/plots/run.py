"""Figures of a run folder, written to ``<run>/plots/``.

* ``spectrogram.png``: log power of the outer chain's shape modes against
  strain, events marked (:mod:`mdwrinkle.plots.spectrogram`);
* ``rings.gif``: the rings over the run from ``trajectory.dcd``, radial
  displacement magnified by one factor (:mod:`mdwrinkle.plots.animation`);
* ``rings.png``: the rings at each event and at the end;
* ``spectra.png``: the spectrum just before and at each onset (cf. the inset
  of Fig. 5);
* ``observables.png``: energy terms and dominant mode against strain.

This module reads the run folder (the only place that knows its layout on the
plotting side: :func:`read_events`, :func:`frame_strains`,
:func:`read_frames`); the drawing modules take arrays.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mdtraj.formats import DCDTrajectoryFile  # noqa: E402

from mdwrinkle.summary import RunSummary  # noqa: E402
from mdwrinkle.geometry import split_chains  # noqa: E402
from mdwrinkle.outputs import read_observables  # noqa: E402
from mdwrinkle.plots.animation import (  # noqa: E402
    MAX_FRAMES, FrameSpectra, animate_rings, choose_frames, common_magnification, magnified,
)
from mdwrinkle.plots.spectrogram import colour_limits, plot_spectrogram, spectrogram_array  # noqa: E402
from mdwrinkle.spectra import FIRST_SHAPE_MODE, radial_displacement  # noqa: E402

__all__ = ["draw_rings", "frame_strains", "magnified", "magnification", "plot_run", "read_events",
           "read_frames", "read_summary"]

CHAIN_STYLE = {"outer": ("tab:red", "outer chain 1 (strip)"), "inner": ("tab:blue", "inner chain 2 (membrane)")}


def magnification(positions: np.ndarray, fraction: float = 0.08) -> float:
    """A factor that makes the largest radial displacement ``fraction`` of the radius."""
    outer = split_chains(positions)[0]
    u, mean = radial_displacement(outer)
    largest = float(np.max(np.abs(u)))
    return 1.0 if largest == 0 else max(1.0, fraction * mean / largest)


def draw_rings(ax, positions: np.ndarray, title: str) -> None:
    factor = magnification(positions)
    for chain, name in zip(split_chains(positions), CHAIN_STYLE):
        color, label = CHAIN_STYLE[name]
        shown = magnified(chain, factor)
        closed = np.vstack((shown, shown[:1]))
        ax.plot(closed[:, 0], closed[:, 1], "-", color=color, lw=0.8, label=label)
    ax.set_aspect("equal")
    ax.set_title(f"{title}\nradial displacement x{factor:.3g}", fontsize=9)
    ax.axis("off")


def read_summary(folder: str | Path) -> dict:
    """``summary.json`` of a run folder (through :class:`~mdwrinkle.summary.RunSummary`);
    a :class:`ParameterError` naming the folder if absent."""
    return RunSummary.read(folder).to_json()


def read_events(folder: str | Path) -> dict[str, dict]:
    """The events of a run, ``{name: {"strain": s, "step": k, "mode": n, ...}}``, in the order
    they happened (``summary.json`` ``events``; breakdown has no mode).  The one place
    where the plots read the events."""
    events = read_summary(folder).get("events") or {}
    return dict(sorted(events.items(), key=lambda item: item[1]["strain"]))


#: File of per-frame strains, if a run writes one; else :func:`frame_strains` reconstructs them.
FRAME_STRAIN_FILE = "trajectory_strain.npy"


def read_frames(folder: str | Path) -> np.ndarray:
    """The frames of ``trajectory.dcd`` as (frames, 2N, 2) positions in nm, outer chain first."""
    path = Path(folder) / "trajectory.dcd"
    if not path.is_file():
        return np.zeros((0, 0, 2))
    with DCDTrajectoryFile(str(path), "r") as handle:
        xyz = handle.read()[0]
    return xyz[:, :, :2].astype(float) / 10.0  # float32 Angstrom -> nm


def frame_strains(folder: str | Path, n_frames: int | None = None) -> np.ndarray:
    """The strain s = 1 - a2/a2_0 of each frame of ``trajectory.dcd``.

    The one place that knows which step a frame was taken at.  If the run
    folder holds :data:`FRAME_STRAIN_FILE`, that is read.  Otherwise the
    frames are those the run loop (``mdwrinkle.run``) writes: the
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
        strains = np.load(stored)
        return strains if len(strains) == n_frames else np.full(n_frames, np.nan)
    summary = read_summary(folder)
    unknown = np.full(n_frames, np.nan)
    every = summary.get("parameters", {}).get("protocol", {}).get("trajectory_every")
    last = summary.get("steps")
    if not every or last is None or not (folder / "observables.csv").is_file():
        return unknown
    events = read_events(folder).values()
    steps = set(range(0, last + 1, every)) | {e["step"] for e in events if "step" in e}
    if summary.get("status") == "failed" or any(e.get("relaxation") == "diverged" for e in events):
        steps.discard(last)
    steps = np.array(sorted(steps), dtype=float)
    if len(steps) != n_frames:
        return unknown
    obs = read_observables(folder / "observables.csv")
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


def onset_threshold(summary: dict) -> float:
    """The first-generation amplitude threshold of a run (``onset_fraction`` times a3)."""
    params = summary.get("parameters", {})
    fraction = (params.get("events", {}).get("onset_fraction")
                or params.get("protocol", {}).get("onset_fraction") or 0.01)
    return float(fraction) * float(params.get("model", {}).get("a3", 0.3))


def threshold_log_power(amplitude: float) -> float:
    """log10 of the power of a mode of ``amplitude`` A: power = (A/2)^2
    (:func:`mdwrinkle.spectra.power_spectrum`, 0 < n < N/2)."""
    return 2.0 * float(np.log10(0.5 * amplitude))


def plot_spectrogram_of(folder: Path, out: Path) -> None:
    """``spectrogram.png``: log10 power of the outer chain's modes n >= 2 against strain."""
    summary = read_summary(folder)
    with np.load(folder / "spectra.npz") as data:
        strain, mode, power = data["strain"], data["mode"], data["outer"]
    spectrogram = spectrogram_array(strain, mode, power)
    note = [f"powers below {spectrogram.floor:.1e} clipped"] if np.any(power[:, mode >= 2] <= 0) else []
    trace, threshold = None, onset_threshold(summary)
    if (folder / "observables.csv").is_file():
        obs = read_observables(folder / "observables.csv")
        pronounced = obs["outer_amplitude"] > threshold
        trace = (obs["strain"][pronounced], obs["outer_mode"][pronounced])
    plot_spectrogram(out, spectrogram, read_events(folder), summary.get("linear_stability"),
                     title=run_title(summary), note=note, trace=trace,
                     trace_label=f"dominant mode, where its amplitude > {threshold:.3g} (onset threshold)",
                     threshold=threshold_log_power(threshold))


def frame_spectra(folder: Path, strains: np.ndarray) -> FrameSpectra | None:
    """The spectrum (``spectra.npz`` row nearest in strain) beside each animation frame."""
    if not (folder / "spectra.npz").is_file() or not np.all(np.isfinite(strains)):
        return None
    with np.load(folder / "spectra.npz") as data:
        spectrogram = spectrogram_array(data["strain"], data["mode"], data["outer"])
    if len(spectrogram.strain) == 0:
        return None
    rows = np.abs(spectrogram.strain[None, :] - strains[:, None]).argmin(axis=1)
    threshold = threshold_log_power(onset_threshold(read_summary(folder)))
    low, high = colour_limits(spectrogram, at_least=threshold)
    return FrameSpectra(mode=spectrogram.mode, log_power=spectrogram.log_power[:, rows].T,
                        limits=(low - 0.5, high + 0.5), threshold=threshold)


def plot_animation(folder: Path, out: Path, cap: int = MAX_FRAMES, on_frame=None) -> int:
    """``rings.gif``: the rings over the run, radial displacement magnified by one factor.

    The factor makes the largest outer-chain displacement before breakdown
    :data:`~mdwrinkle.plots.animation.SHOWN_FRACTION` of the radius, never
    magnifying a displacement below the onset threshold beyond that, nor so
    much that a ring of any frame is drawn inside out
    (:func:`~mdwrinkle.plots.animation.common_magnification`).  Returns
    the number of frames written (0 if the run has no trajectory).
    """
    summary = read_summary(folder)
    frames = read_frames(folder)
    if len(frames) == 0:
        return 0
    strains = frame_strains(folder, len(frames))
    events = read_events(folder)
    event_frames = [int(np.argmin(np.abs(strains - e["strain"]))) for e in events.values()
                    if np.all(np.isfinite(strains))]
    chosen = choose_frames(len(frames), cap, keep=event_frames)
    frames, strains = frames[chosen], strains[chosen]
    n = frames.shape[1] // 2
    breakdown = events.get("breakdown", {}).get("strain")
    before = [f[:n] for f, s in zip(frames, strains) if breakdown is None or not s >= breakdown]
    factor = common_magnification(before or [f[:n] for f in frames], onset_threshold(summary),
                                  every_chain=[c for f in frames for c in (f[:n], f[n:])])
    return animate_rings(out, frames, strains, factor, events, frame_spectra(folder, strains),
                         title=run_title(summary), on_frame=on_frame)


def plot_rings(folder: Path, out: Path) -> None:
    with np.load(folder / "final_state.npz") as data:
        frames = [(f"{name.replace('_', ' ')} (s = {event['strain']:.4f})", data[f"{name}_positions"])
                  for name, event in read_events(folder).items()]
        frames.append((f"final (s = {float(data['strain']):.4f})", data["positions"]))
    fig, axes = plt.subplots(1, len(frames), figsize=(3.6 * len(frames), 3.8), squeeze=False)
    for ax, (title, positions) in zip(axes[0], frames):
        draw_rings(ax, positions, title)
    axes[0][0].legend(loc="lower left", fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_spectra(folder: Path, out: Path) -> None:
    """Outer-chain power spectrum just before and at each onset (cf. the inset of Fig. 5)."""
    events = {k: v for k, v in read_events(folder).items() if "mode" in v}
    with np.load(folder / "spectra.npz") as data:
        strain, power, modes = data["strain"], data["outer"], data["mode"]
    panels = max(1, len(events))
    fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 3.6), squeeze=False)
    for ax, (name, event) in zip(axes[0], events.items()):
        at = int(np.argmin(np.abs(strain - event["strain"])))
        before = max(0, at - 1)
        for row, style, label in ((before, "--", "before"), (at, "-", "at onset")):
            ax.semilogy(modes[FIRST_SHAPE_MODE:], power[row, FIRST_SHAPE_MODE:] + 1e-300, style,
                        lw=0.9, label=f"{label}, s = {strain[row]:.4f}")
        ax.axvline(event["mode"], color="grey", lw=0.5)
        ax.set_title(f"{name.replace('_', ' ')}: n = {event['mode']}", fontsize=9)
        ax.set_xlabel("mode n")
        ax.set_ylabel("power of radial displacement")
        ax.legend(fontsize=7)
    if not events:
        axes[0][0].text(0.5, 0.5, "no onset in this run", ha="center", transform=axes[0][0].transAxes)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_observables(folder: Path, out: Path) -> None:
    obs = read_observables(folder / "observables.csv")
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6, 5.5), sharex=True)
    for term in ("energy", "bending", "outer_springs", "inner_springs", "rungs"):
        values = obs[term] - (obs[term][0] if term in ("energy", "bending") else 0.0)
        top.plot(obs["strain"], values, lw=1, label=term + (" - initial" if term in ("energy", "bending") else ""))
    top.set_ylabel("energy (Eq. sim)")
    top.legend(fontsize=7)
    bottom.plot(obs["strain"], obs["outer_mode"], ".", ms=3, label="dominant mode, outer chain")
    twin = bottom.twinx()
    twin.semilogy(obs["strain"], obs["outer_amplitude"] + 1e-300, "-", color="tab:red", lw=0.8,
                  label="its amplitude")
    for name, event in read_events(folder).items():
        bottom.axvline(event["strain"], color="grey", lw=0.6, ls=":")
        bottom.text(event["strain"], bottom.get_ylim()[1], name.split("_")[0], fontsize=7, rotation=90,
                    va="top")
    bottom.set_xlabel("strain s = 1 - a2/a2_0")
    bottom.set_ylabel("mode n")
    twin.set_ylabel("amplitude", color="tab:red")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


#: Figures of a run: file name in plots/ and the function that draws it.
FIGURES = {
    "spectrogram.png": plot_spectrogram_of,
    "rings.gif": plot_animation,
    "rings.png": plot_rings,
    "spectra.png": plot_spectra,
    "observables.png": plot_observables,
}


def plot_run(folder: str | Path, gif: bool = True) -> list[Path]:
    """Draw every figure of a run folder into ``plots/`` (:data:`FIGURES`); returns their paths.

    ``gif = False`` leaves out the animation ``rings.gif`` (``mdwrinkle run --no-gif``).

    A folder without ``summary.json`` (no run finished or checkpointed there
    yet) gives no figures.
    """
    folder = Path(folder)
    if not (folder / "summary.json").exists():
        return []
    plots = folder / "plots"
    plots.mkdir(exist_ok=True)
    made = []
    for name, draw in FIGURES.items():
        if name.endswith(".gif") and not gif:
            continue
        draw(folder, plots / name)
        if (plots / name).exists():
            made.append(plots / name)
    return made
