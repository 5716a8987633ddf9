"""An animation of the rings over a run (``plots/rings.gif``).

Each frame shows both chains of Eq. (sim) with their radial displacement
about each chain's own centroid multiplied by ONE factor for the whole
animation, so that a wrinkle's growth is seen as growth (a factor chosen per
frame would make every frame look alike).  The mean radii are drawn true; only
the displacement from the mean circle is magnified.  Next to the rings, the
outer chain's power spectrum at the frame's strain (from ``spectra.npz``, in
double precision) on fixed axes shows which modes are growing.

This module only draws arrays; :mod:`mdwrinkle.plots.run` reads the frames
(``trajectory.dcd``) and their strains from the run folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from mdwrinkle.detect.spectra import radial_displacement

#: Most frames a GIF holds (the run's frames are subsampled evenly beyond).
MAX_FRAMES = 120

#: The largest displacement shown is this fraction of the outer chain's mean radius.
SHOWN_FRACTION = 0.08

#: Frames per second of the GIF.
FPS = 12

#: Colours of each GIF frame.
GIF_COLORS = 64

#: Resolution of the GIF (dots per inch of a small figure).
DPI = 80

CHAIN_COLORS = ("tab:red", "tab:blue")
CHAIN_LABELS = ("outer chain 1 (strip)", "inner chain 2 (membrane)")

#: Colour of the label of the latest event in a frame.
EVENT_COLORS = {"first_generation": "#1f77b4", "second_generation": "#2ca02c", "breakdown": "#b0157a"}


def magnified(chain: np.ndarray, factor: float) -> np.ndarray:
    """The chain with its radial displacement about the centroid multiplied by ``factor``.

    Particle i at distance r_i = R + u_i from the centroid (R the mean) is
    drawn at distance R + factor u_i, in the same direction.
    """
    centre = chain.mean(axis=0)
    rel = chain - centre
    radius = np.linalg.norm(rel, axis=1)
    u, mean = radial_displacement(chain)
    return centre + rel / radius[:, None] * (mean + factor * u)[:, None]


def common_magnification(outer_chains: Sequence[np.ndarray], smallest_shown: float = 0.0,
                         fraction: float = SHOWN_FRACTION,
                         every_chain: Sequence[np.ndarray] = ()) -> float:
    """One factor for all frames: the largest outer radial displacement becomes ``fraction`` R.

    Parameters
    ----------
    outer_chains : sequence of (N, 2) arrays
        The outer chain of each frame that sets the scale (e.g. the frames
        before breakdown).
    smallest_shown : float
        A displacement scale (a length) that is never magnified beyond
        ``fraction`` R, e.g. the first-generation threshold, so that a run
        that never wrinkles does not show its round-off noise magnified into
        apparent wrinkles.
    fraction : float
        See :data:`SHOWN_FRACTION`.
    every_chain : sequence of (N, 2) arrays
        Every chain that will be drawn with the factor (e.g. both chains of
        every frame, breakdown included): the factor is lowered, if needed,
        so that no drawn radius R + factor u_i falls below a tenth of R (a
        drawing with negative radii would turn the ring inside out).

    Returns
    -------
    float
        The factor, at least 1 (a displacement is never shrunk).
    """
    largest, radius = smallest_shown, 0.0
    for chain in outer_chains:
        u, mean = radial_displacement(chain)
        largest = max(largest, float(np.max(np.abs(u))))
        radius = max(radius, mean)
    factor = 1.0 if largest <= 0.0 else fraction * radius / largest
    for chain in every_chain:
        u, mean = radial_displacement(chain)
        inward = float(-u.min())
        if inward > 0:
            factor = min(factor, 0.9 * mean / inward)
    return max(1.0, factor)


def choose_frames(n_frames: int, cap: int = MAX_FRAMES, keep: Sequence[int] = ()) -> np.ndarray:
    """``min(cap, n_frames)`` increasing frame indices spread evenly over the run.

    Each index in ``keep`` (e.g. the frame of an event) replaces the nearest
    chosen index, so that it is shown; the count does not change.
    """
    if n_frames <= cap:
        return np.arange(n_frames)
    chosen = np.unique(np.round(np.linspace(0, n_frames - 1, cap)).astype(int))
    for index in keep:
        if 0 <= index < n_frames and index not in chosen:
            nearest = int(np.argmin(np.abs(chosen - index)))
            chosen[nearest] = index
            chosen = np.unique(chosen)
    # a replacement can only collide with an index already kept; refill evenly
    missing = cap - len(chosen)
    if missing:
        spare = np.setdiff1d(np.arange(n_frames), chosen)
        chosen = np.union1d(chosen, spare[np.round(np.linspace(0, len(spare) - 1, missing)).astype(int)])
    return chosen


def gif_frame(canvas):
    """The Agg canvas's current image as a GIF frame of :data:`GIF_COLORS` colours.

    Pillow's fast octree quantizer, frame by frame as they come: several times
    faster than its adaptive conversion of RGB frames at the end, and a smaller
    file (the figures are lines and text).
    """
    from PIL import Image

    rgba = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
    return rgba.convert("RGB").quantize(colors=GIF_COLORS, method=Image.Quantize.FASTOCTREE)


def save_gif(out: Path, images: list, fps: int) -> None:
    """Write Pillow images as a looping GIF at ``fps`` frames per second."""
    images[0].save(str(out), save_all=True, append_images=images[1:],
                   duration=int(round(1000 / fps)), loop=0)


@dataclass(frozen=True)
class FrameSpectra:
    """The outer chain's spectrum to show beside each frame (optional panel).

    Attributes
    ----------
    mode : (modes,) array
        Mode numbers n >= 2.
    log_power : (frames, modes) array
        log10 power of the spectrum nearest each shown frame's strain.
    limits : (float, float)
        Fixed y range of the panel (log10 power).
    threshold : float, optional
        log10 of the power of a mode whose amplitude is the onset threshold
        (a dashed line).
    """

    mode: np.ndarray
    log_power: np.ndarray
    limits: tuple[float, float]
    threshold: float | None = None


def animate_rings(out: Path, frames: np.ndarray, strains: np.ndarray, factor: float,
                  events: dict[str, dict] | None = None, spectra: FrameSpectra | None = None,
                  title: str = "", fps: int = FPS, dpi: int = DPI,
                  on_frame: Callable[[int, list[np.ndarray], str], None] | None = None) -> int:
    """Write the GIF of ``frames`` (already chosen) to ``out``; returns the number of frames.

    Parameters
    ----------
    frames : (frames, 2N, 2) array
        Positions, outer chain first.
    strains : (frames,) array
        Strain s = 1 - a2/a2_0 of each frame; NaN where unknown (the label
        then gives the frame number).
    factor : float
        The magnification of the radial displacement, the same for every frame.
    events : dict, optional
        ``summary.json`` events; a frame at or after an event names the latest one.
    spectra : FrameSpectra, optional
        Draws a second panel with the spectrum of each frame.
    on_frame : callable, optional
        Called for each drawn frame with (frame number, [outer, inner] as
        drawn, label); for tests.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    events = events or {}
    n = frames.shape[1] // 2
    # the rings shrink, so the first frame is the widest; the factor keeps shown displacements
    # below SHOWN_FRACTION of the radius (before breakdown)
    outer0 = frames[0][:n]
    extent = 1.1 * (1 + SHOWN_FRACTION) * float(np.linalg.norm(outer0 - outer0.mean(axis=0), axis=1).max())
    width = 3.6 if spectra is None else 7.4
    fig = Figure(figsize=(width, 4.0), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ring_ax = fig.add_axes((0.02, 0.10, 3.3 / width, 0.74))
    lines = [ring_ax.plot([], [], "-", color=color, lw=1.0, label=label)[0]
             for color, label in zip(CHAIN_COLORS, CHAIN_LABELS)]
    ring_ax.set_xlim(-extent, extent)
    ring_ax.set_ylim(-extent, extent)
    ring_ax.set_aspect("equal")
    ring_ax.axis("off")
    ring_ax.legend(loc="upper center", fontsize=7, frameon=False, ncol=2, bbox_to_anchor=(0.5, 0.0),
                   handlelength=1.5, columnspacing=1.0)
    fig.text(0.5, 0.985, title, fontsize=7, va="top", ha="center", color="0.35")
    label = fig.text(0.02, 0.93, "", fontsize=9, va="top", ha="left")
    fig.text(0.02, 0.875, f"radial displacement about each centroid x {factor:.3g} "
             "(one factor for all frames)", fontsize=7, va="top", ha="left", color="0.3")
    status = ring_ax.text(0.5, 0.5, "", transform=ring_ax.transAxes, ha="center", va="center",
                          fontsize=8, zorder=5,
                          bbox={"boxstyle": "round,pad=0.3", "fc": "white", "ec": "none", "alpha": 0.8})
    spectrum_line = None
    if spectra is not None:
        spec_ax = fig.add_axes((0.58, 0.13, 0.39, 0.70))
        spectrum_line = spec_ax.plot([], [], "-", color="tab:red", lw=0.9)[0]
        if spectra.threshold is not None:
            spec_ax.axhline(spectra.threshold, color="0.4", lw=0.8, ls="--")
            spec_ax.text(spectra.mode[0], spectra.threshold, " onset threshold", fontsize=6.5,
                         color="0.4", ha="left", va="bottom")
        spec_ax.set_xlim(spectra.mode[0], spectra.mode[-1])
        spec_ax.set_ylim(*spectra.limits)
        spec_ax.locator_params(nbins=5)
        spec_ax.tick_params(labelsize=7)
        spec_ax.set_xlabel("shape mode n", fontsize=8)
        spec_ax.set_ylabel("log10 power, outer chain", fontsize=8)
        spec_ax.set_title("spectrum of the radial displacement", fontsize=8)
    ordered = sorted(events.items(), key=lambda item: item[1]["strain"])

    def draw(k: int, notify: bool = True):
        positions = frames[k]
        drawn = []
        for line, chain in zip(lines, (positions[:n], positions[n:])):
            shown = magnified(chain, factor)
            drawn.append(shown)
            centred = shown - chain.mean(axis=0)
            closed = np.vstack((centred, centred[:1]))
            line.set_data(closed[:, 0], closed[:, 1])
        strain = strains[k]
        where = f"frame {k + 1}/{len(frames)}" if not np.isfinite(strain) else f"s = {strain:.4f}"
        text = f"{where}   (displacement x {factor:.3g})"
        label.set_text(where)
        passed = [(name, event) for name, event in ordered
                  if np.isfinite(strain) and strain >= event["strain"] - 1e-12]
        if passed:
            name, event = passed[-1]
            mode = f"\nn = {event['mode']}" if "mode" in event else ""
            crossed = " (chains crossed)" if name == "breakdown" else ""
            status.set_text(f"{name.replace('_', ' ')}{crossed} since s = {event['strain']:.4f}{mode}")
            status.set_color(EVENT_COLORS.get(name, "0.2"))
        else:
            status.set_text("")
        if spectrum_line is not None:
            spectrum_line.set_data(spectra.mode, spectra.log_power[k])
        if notify and on_frame is not None:
            on_frame(k, drawn, text)
        return [*lines, label, status] + ([spectrum_line] if spectrum_line is not None else [])

    # blitting: the axes, ticks, legend and fixed texts are drawn once; each frame
    # restores that background and draws only what changes (drawing text is
    # what a full redraw spends its time on)
    moving = draw(0, notify=False)
    for artist in moving:
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for k in range(len(frames)):
        moving = draw(k)
        canvas.restore_region(background)
        for artist in moving:
            fig.draw_artist(artist)
        images.append(gif_frame(canvas))
    save_gif(out, images, fps)
    return len(frames)
