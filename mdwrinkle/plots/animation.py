"""An animation of the rings over a run (``plots/rings.gif``).

Each frame shows both chains of Eq. (sim) with their radial displacement
about each chain's own centroid magnified by a factor that follows the
amplitude (:func:`frame_magnifications`): the largest outer displacement of
the frame is drawn as about :data:`SHOWN_FRACTION` of the radius, so the shape
of the wrinkles is seen in every frame, the round-off noise of the trajectory
file never magnified (:data:`SMALLEST_SHOWN`).  Each frame states its factor,
its strain and the latest event (a caption).  The mean radii are drawn true;
only the displacement from the mean circle is magnified.  Next to the rings,
the outer chain's power spectrum at the frame's strain (from ``spectra.npz``,
in double precision) on fixed axes shows which modes are growing and how much.

This module only draws arrays; :mod:`mdwrinkle.plots.run` reads the frames
(``trajectory.dcd``) and their strains from the run folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from mdwrinkle.detect.spectra import radial_displacement

#: Most frames a GIF holds (the run's frames are subsampled evenly beyond, every event kept).
MAX_FRAMES = 40

#: The largest displacement shown is this fraction of the outer chain's mean radius.
SHOWN_FRACTION = 0.08

#: A displacement below this fraction of the radius is never magnified beyond
#: ``SHOWN_FRACTION`` of the radius: about 10 times the float32 resolution of
#: ``trajectory.dcd`` (1.2e-7 of a coordinate), so round-off is not shown as a shape.
SMALLEST_SHOWN = 1e-6

#: Frames per second of the GIF.
FPS = 6

#: Colours of each GIF frame.
GIF_COLORS = 64

#: Resolution of the GIF (dots per inch of a 8 x 4.5 inch figure: 640 x 360 pixels).
DPI = 80

#: Font sizes of the GIF (points): the caption, the other texts.
CAPTION_SIZE = 12
TEXT_SIZE = 9.5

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
                         every_chain: Sequence[np.ndarray] = (), start: float | None = None) -> float:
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
    start : float, optional
        The factor before that lowering, instead of the one ``outer_chains`` give.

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
    factor = factor if start is None else start
    for chain in every_chain:
        u, mean = radial_displacement(chain)
        inward = float(-u.min())
        if inward > 0:
            factor = min(factor, 0.9 * mean / inward)
    return max(1.0, factor)


def round_down_125(value: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above ``value`` (``value`` itself below 1)."""
    if value < 1.0:
        return value
    decade = 10.0 ** np.floor(np.log10(value))
    return float(max(m * decade for m in (1, 2, 5) if m * decade <= value * (1 + 1e-12)))


def factor_text(factor: float) -> str:
    """``factor`` as it is stated in a frame: ``x 20000``, ``x 2``, ``x 4.18``."""
    return f"x {factor:.0f}" if factor >= 10 else f"x {factor:.3g}"


def frame_magnifications(frames: np.ndarray, smallest_shown: float = SMALLEST_SHOWN,
                         fraction: float = SHOWN_FRACTION) -> list[float]:
    """A factor for each frame that follows its amplitude.

    The factor of a frame draws the largest radial displacement of its outer
    chain as ``fraction`` of its mean radius R, rounded down to 1, 2 or 5 x
    10^k (:func:`round_down_125`, a number to read), so the drawn amplitude is
    between 0.4 and 1 times ``fraction`` R; it is lowered, if needed, so that
    no drawn radius R + factor u_i of either chain falls below a tenth of R
    (:func:`common_magnification`'s rule: never inside out), and never below 1.

    Parameters
    ----------
    frames : (frames, 2N, 2) array
        Positions, outer chain first.
    smallest_shown : float
        A displacement below ``smallest_shown`` R is magnified as one of
        ``smallest_shown`` R (:data:`SMALLEST_SHOWN`: round-off is not shown
        as a shape).
    fraction : float
        See :data:`SHOWN_FRACTION`.

    Returns
    -------
    list of float
        One factor per frame.
    """
    n = frames.shape[1] // 2
    factors = []
    for positions in frames:
        u, radius = radial_displacement(positions[:n])
        largest = max(float(np.max(np.abs(u))), smallest_shown * radius)
        factor = round_down_125(fraction * radius / largest) if largest > 0 else 1.0
        factors.append(common_magnification([], 0.0, fraction, every_chain=(positions[:n], positions[n:]),
                                            start=factor))
    return factors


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


def canvas_image(canvas):
    """The Agg canvas's current image as a Pillow RGB image."""
    from PIL import Image

    rgba = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
    return rgba.convert("RGB")


def gif_palette(image, colours: Sequence[str] = ()):
    """One palette of :data:`GIF_COLORS` colours for every frame: Pillow's fast octree
    quantizer of ``image`` (the first frame) beside ramps from white to each of
    ``colours`` (those that later frames add: the captions' colours, antialiased)."""
    from matplotlib.colors import to_rgb
    from PIL import Image

    ramps = np.array([[255 - t * (255 - 255 * np.array(to_rgb(c))) for t in np.linspace(0, 1, 16)]
                      for c in colours] or np.full((1, 1, 3), 255.0))
    strip = Image.fromarray(np.clip(np.round(ramps), 0, 255).astype(np.uint8), "RGB")
    both = Image.new("RGB", (max(image.width, strip.width), image.height + strip.height), "white")
    both.paste(image, (0, 0))
    both.paste(strip, (0, image.height))
    return both.quantize(colors=GIF_COLORS, method=Image.Quantize.FASTOCTREE)


def gif_frame(canvas, palette):
    """The Agg canvas's current image as a GIF frame in ``palette`` (:func:`gif_palette`):
    nearest colours, no dithering (the figures are lines and text), about ten times
    faster than quantizing each frame anew."""
    from PIL import Image

    return canvas_image(canvas).quantize(palette=palette, dither=Image.Dither.NONE)


def save_gif(out: Path, images: list, fps: int) -> None:
    """Write Pillow images (of one palette) as a looping GIF at ``fps`` frames per second.

    Whole frames (``optimize = False``): Pillow's search for the changed box of
    each frame costs four times the writing, for a file about half the size."""
    images[0].save(str(out), save_all=True, append_images=images[1:],
                   duration=int(round(1000 / fps)), loop=0, optimize=False)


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


def event_caption(strain: float, ordered: Sequence[tuple[str, dict]]) -> tuple[str, str]:
    """The caption of a frame at ``strain`` and its colour: the latest event passed (its
    strain and mode), or that none has happened yet (the next one's strain)."""
    passed = [(name, event) for name, event in ordered
              if np.isfinite(strain) and strain >= event["strain"] - 1e-12]
    if not passed:
        upcoming = f"\n({ordered[0][0].replace('_', ' ')} at s = {ordered[0][1]['strain']:.4f})" \
            if ordered else ""
        return "circular: no event yet" + upcoming, "0.25"
    name, event = passed[-1]
    mode = f", n = {event['mode']}" if "mode" in event else ""
    crossed = " (chains crossed)" if name == "breakdown" else ""
    return (f"{name.replace('_', ' ')}{crossed}\nsince s = {event['strain']:.4f}{mode}",
            EVENT_COLORS.get(name, "0.2"))


def animate_rings(out: Path, frames: np.ndarray, strains: np.ndarray, factors: Sequence[float],
                  events: dict[str, dict] | None = None, spectra: FrameSpectra | None = None,
                  title: str = "", fps: int = FPS, dpi: int = DPI,
                  on_frame: Callable[[int, list[np.ndarray], str], None] | None = None) -> list[float]:
    """Write the GIF of ``frames`` (already chosen) to ``out``; returns each frame's factor.

    Parameters
    ----------
    frames : (frames, 2N, 2) array
        Positions, outer chain first.
    strains : (frames,) array
        Strain s = 1 - a2/a2_0 of each frame; NaN where unknown (the label
        then gives the frame number).
    factors : sequence of float
        The magnification of the radial displacement of each frame
        (:func:`frame_magnifications`), stated in the frame.
    events : dict, optional
        ``summary.json`` events; the caption of a frame names the latest one passed.
    spectra : FrameSpectra, optional
        Draws a second panel with the spectrum of each frame.
    on_frame : callable, optional
        Called for each drawn frame with (frame number, [outer, inner] as
        drawn, the frame's label stating its strain and factor); for tests.

    Returns
    -------
    list of float
        The factor drawn in each frame (``factors``).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    events = events or {}
    factors = [float(f) for f in factors]
    n = frames.shape[1] // 2
    # the rings shrink, so the first frame is the widest; each factor keeps the shown
    # displacements below SHOWN_FRACTION of the radius
    outer0 = frames[0][:n]
    extent = 1.08 * (1 + SHOWN_FRACTION) * float(np.linalg.norm(outer0 - outer0.mean(axis=0), axis=1).max())
    width, height = (4.2 if spectra is None else 8.0), 4.5
    fig = Figure(figsize=(width, height), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ring_ax = fig.add_axes((0.02, 0.09, 3.3 / width, 3.3 / height))
    lines = [ring_ax.plot([], [], "-", color=color, lw=1.2, label=label)[0]
             for color, label in zip(CHAIN_COLORS, CHAIN_LABELS)]
    ring_ax.set_xlim(-extent, extent)
    ring_ax.set_ylim(-extent, extent)
    ring_ax.set_aspect("equal")
    ring_ax.axis("off")
    fig.legend(handles=lines, loc="lower left", fontsize=TEXT_SIZE - 1.5, frameon=False, ncol=2,
               bbox_to_anchor=(0.0, 0.0), handlelength=1.5, columnspacing=1.0)
    fig.text(0.5, 0.985, title, fontsize=7.5, va="top", ha="center", color="0.35")
    left = 0.03 if spectra is not None else 0.05
    label = fig.text(left, 0.905, "", fontsize=CAPTION_SIZE, va="top", ha="left")
    factor_label = fig.text(left + 2.1 / width, 0.905, "", fontsize=CAPTION_SIZE, va="top", ha="left")
    status = ring_ax.text(0.5, 0.5, "", transform=ring_ax.transAxes, ha="center", va="center",
                          fontsize=CAPTION_SIZE - 1, linespacing=1.3)
    spectrum_line = None
    if spectra is not None:
        spec_ax = fig.add_axes((0.60, 0.25, 0.37, 0.58))
        spectrum_line = spec_ax.plot([], [], "-", color="tab:red", lw=1.0,
                                     label="outer chain's spectrum at this strain")[0]
        if spectra.threshold is not None:
            spec_ax.axhline(spectra.threshold, color="0.4", lw=0.9, ls="--",
                            label="onset threshold (first generation)")
        spec_ax.set_xlim(spectra.mode[0], spectra.mode[-1])
        spec_ax.set_ylim(*spectra.limits)
        spec_ax.locator_params(nbins=5)
        spec_ax.tick_params(labelsize=TEXT_SIZE - 1)
        spec_ax.set_xlabel("shape mode n", fontsize=TEXT_SIZE)
        spec_ax.set_ylabel("log10 power", fontsize=TEXT_SIZE)
        spec_ax.set_title("spectrum of the radial displacement", fontsize=TEXT_SIZE)
        spec_ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.15), fontsize=TEXT_SIZE - 1.5,
                       frameon=False)
    ordered = sorted(events.items(), key=lambda item: item[1]["strain"])

    def draw(k: int, notify: bool = True):
        positions, factor = frames[k], factors[k]
        drawn = []
        for line, chain in zip(lines, (positions[:n], positions[n:])):
            shown = magnified(chain, factor)
            drawn.append(shown)
            centred = shown - chain.mean(axis=0)
            closed = np.vstack((centred, centred[:1]))
            line.set_data(closed[:, 0], closed[:, 1])
        strain = strains[k]
        where = f"frame {k + 1}/{len(frames)}" if not np.isfinite(strain) else f"strain s = {strain:.4f}"
        text = f"{where}    radial displacement {factor_text(factor)}"
        label.set_text(where)
        factor_label.set_text(f"radial displacement {factor_text(factor)}")
        caption, colour = event_caption(strain, ordered)
        status.set_text(caption)
        status.set_color(colour)
        if spectrum_line is not None:
            spectrum_line.set_data(spectra.mode, spectra.log_power[k])
        if notify and on_frame is not None:
            on_frame(k, drawn, text)
        return [label, factor_label, status], [*lines] + ([spectrum_line] if spectrum_line is not None else [])

    # blitting: the axes, ticks, legend and fixed texts are drawn once; each frame
    # restores that background and draws only what changes; a text shown before
    # (the factor, the caption: a few values over the run) is copied, not drawn again
    # (drawing text is what a frame spends its time on)
    texts, curves = draw(0, notify=False)
    for artist in texts + curves:
        artist.set_animated(True)
    canvas.draw()
    renderer = canvas.get_renderer()
    background = canvas.copy_from_bbox(fig.bbox)
    rendered = {}
    palette = gif_palette(canvas_image(canvas), [*EVENT_COLORS.values(), *CHAIN_COLORS, "0.25", "black"])
    images = []
    for k in range(len(frames)):
        texts, curves = draw(k)
        canvas.restore_region(background)
        for artist in texts:
            key = (id(artist), artist.get_text(), str(artist.get_color()))
            if key in rendered:
                canvas.restore_region(rendered[key])
            elif artist.get_text():
                fig.draw_artist(artist)
                rendered[key] = canvas.copy_from_bbox(artist.get_window_extent(renderer).padded(2))
        for artist in curves:
            fig.draw_artist(artist)
        images.append(gif_frame(canvas, palette))
    save_gif(out, images, fps)
    return factors
