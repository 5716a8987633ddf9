"""Figures of a run folder: the rings at each event, spectra around each onset, and
energy and dominant mode against strain.  Written to ``<run>/plots/`` as PNG."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mdwrinkle.geometry import split_chains  # noqa: E402
from mdwrinkle.outputs import read_observables  # noqa: E402
from mdwrinkle.spectra import FIRST_SHAPE_MODE, radial_displacement  # noqa: E402

CHAIN_STYLE = {"outer": ("tab:red", "outer chain 1 (strip)"), "inner": ("tab:blue", "inner chain 2 (membrane)")}


def magnified(chain: np.ndarray, factor: float) -> np.ndarray:
    """The chain with its radial displacement about the centroid multiplied by ``factor``."""
    centre = chain.mean(axis=0)
    rel = chain - centre
    radius = np.linalg.norm(rel, axis=1)
    u, mean = radial_displacement(chain)
    return centre + rel / radius[:, None] * (mean + factor * u)[:, None]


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


def _events(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())["events"]


def plot_rings(folder: Path, out: Path) -> None:
    with np.load(folder / "final_state.npz") as data:
        frames = [(f"{name.replace('_', ' ')} (s = {event['strain']:.4f})", data[f"{name}_positions"])
                  for name, event in _events(folder).items()]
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
    events = {k: v for k, v in _events(folder).items() if "mode" in v}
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
    for name, event in _events(folder).items():
        bottom.axvline(event["strain"], color="grey", lw=0.6, ls=":")
        bottom.text(event["strain"], bottom.get_ylim()[1], name.split("_")[0], fontsize=7, rotation=90,
                    va="top")
    bottom.set_xlabel("strain s = 1 - a2/a2_0")
    bottom.set_ylabel("mode n")
    twin.set_ylabel("amplitude", color="tab:red")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_run(folder: str | Path) -> list[Path]:
    """Draw every figure of a run folder into ``plots/``; returns their paths."""
    folder = Path(folder)
    if not (folder / "summary.json").exists():
        return []
    plots = folder / "plots"
    plots.mkdir(exist_ok=True)
    made = []
    for name, draw in (("rings.png", plot_rings), ("spectra.png", plot_spectra),
                       ("observables.png", plot_observables)):
        draw(folder, plots / name)
        made.append(plots / name)
    return made
