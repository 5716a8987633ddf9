"""The bifurcation diagram of a continued branch (:mod:`mdwrinkle.theory.branch`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mdwrinkle.plots.figure import new_figure, save

__all__ = ["plot_branch"]


def plot_branch(branch, path: str | Path | None = None):
    """Amplitude, energy, the lowest Hessian eigenvalue and the gap between the chains
    along the branch against ``s - s_c``: stable parts solid, unstable dashed, the Landau
    prediction dotted, the secondary bifurcations as dots on the amplitude, the other
    events (folds, branch switches, contact, crossing) as lines, the first of each kind
    named.  Returns the Figure (written to ``path`` when given)."""
    e = branch.expansion
    ds = np.array([p.strain - e.onset_strain for p in branch.points])
    amplitude = np.array([p.amplitude for p in branch.points])
    energy = np.array([p.energy for p in branch.points])
    lowest = np.array([p.eigenvalues[0] for p in branch.points])
    gap = np.array([p.gap for p in branch.points])
    stable = np.array([p.stable for p in branch.points])
    fig = new_figure(6.4, 8.8)
    axes = fig.subplots(4, 1, sharex=True)
    lines = [event for event in branch.events if event["event"] != "secondary bifurcation"]
    for ax, values, label in zip(axes, (amplitude, energy, lowest, gap),
                                 ("amplitude a of mode n_c", "E - E(circle)", "lowest eigenvalue",
                                  "gap between the chains")):
        for part, style in ((stable, "-"), (~stable, "--")):
            shown = np.where(part, values, np.nan)
            ax.plot(ds, shown, style, color="C0", label="stable" if style == "-" else "unstable")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        for event in lines:
            ax.axvline(event["strain"] - e.onset_strain, color="C3", lw=0.8, alpha=0.7)
    if e.amplitude_prefactor is not None:
        grid = np.linspace(0.0, max(ds.max(), 0.0), 200)
        axes[0].plot(grid, e.amplitude_prefactor * np.sqrt(grid), ":", color="k",
                     label=f"Landau: {e.amplitude_prefactor:.3g} sqrt(s - s_c)")
    axes[0].legend(fontsize=8)
    axes[2].axhline(0.0, color="k", lw=0.6)
    secondary = [event for event in branch.events if event["event"] == "secondary bifurcation"]
    if secondary:
        axes[0].plot([event["strain"] - e.onset_strain for event in secondary],
                     [event["amplitude"] for event in secondary], ".", color="C3", ms=4)
    labelled = set()
    for event in branch.events:
        if event["event"] in labelled:  # each kind of event named once (the marks show every one)
            continue
        labelled.add(event["event"])
        label = event["event"] + (f" (n = {event['mode']})" if "mode" in event else "")
        axes[0].annotate(label, (event["strain"] - e.onset_strain, event["amplitude"]), fontsize=8,
                         color="C3", xytext=(4, 4), textcoords="offset points")
    axes[-1].set_xlabel("s - s_c")
    fig.suptitle(f"wrinkled branch from s_c = {e.onset_strain:.6g}, n_c = {e.mode} ({e.kind})",
                 fontsize=10)
    if path is not None:
        save(fig, path)
    return fig
