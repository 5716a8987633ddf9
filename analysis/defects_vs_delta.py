"""Defects of the first generation against the shrink step delta (claim C5).

The defect measure is summary["events"]["first_generation"]["defect"]
(mdwrinkle.detect.spectra.defect_measure: std / mean of the local wavelength along
the outer chain; 0 for a uniform pattern).  For two systems, each delta is a
shrink run (mdwrinkle.sweep, cached): the literal model at J = 0.5 (Fig. 5
inset's J, N = 200) and the finite-mode variant "bond_stiff_soft" at J = 0.1.
The same runs give the onset strain and mode against delta (does a coarse
delta change the result?).  The rings at the first generation are drawn for
the smallest and largest delta.

The table also gives the Hessian eigenvalue of the growing mode
(``growing_eigenvalue``, mdwrinkle.protocols.quasistatic.softmode): a positive one means the state
it was computed at was stable, so that "growing mode" is only the softest
stable mode.

    .venv/bin/python -m analysis.defects_vs_delta --quick   # delta 1e-4 .. 5e-3 (literal: 5e-4 ..)
    .venv/bin/python -m analysis.defects_vs_delta           # delta 1e-5 .. 1e-2

Writes analysis/output/defects_vs_delta.png, defects_rings.png, defects_table.txt.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.lib import common, plotting, readings
from mdwrinkle.runner.summary import RunSummary
from mdwrinkle.plots import draw_rings


def _strain(value) -> str:
    """A strain for the table (rounded to 1e-6), or None."""
    return str(value) if value is None else f"{value:.6g}"


def setups(args):
    if args.tiny:
        return [("literal", 0.1, [1e-3, 5e-3], {"max_strain": 0.025}, {"N": 24, "R0": 3.0, "V3": 1.0})]
    if args.quick:  # the literal model's runs cost ~0.5 s per step here: coarse deltas only
        return [("bond_stiff_soft", 0.1, [1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3], {"max_strain": 0.2}, {}),
                ("literal", 0.5, [5e-4, 2e-3, 5e-3], {"max_strain": 0.2}, {})]
    deltas = [1e-5, 3e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2]
    return [("bond_stiff_soft", 0.1, deltas, {"max_strain": 0.2}, {}),
            ("literal", 0.5, deltas, {"max_strain": 0.2}, {})]


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("analysis.defects_vs_delta", args)
    plt = plotting.pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    ring_fig, ring_axes = plt.subplots(len(setups(args)), 2, figsize=(7, 3.5 * len(setups(args))),
                                       squeeze=False)
    lines, estimate = [], 0.0
    for k, (variant, J, deltas, protocol, model) in enumerate(setups(args)):
        base = readings.base_system(variant, protocol=protocol, model={"J": J, **model})
        rows = common.run(f"delta_{variant}_J{J:g}_{common.mode_name(args)}", base,
                          [{"protocol.delta": d} for d in deltas], args)
        estimate += common.estimate_full(rows[:1], 1, 1e-5, 1)
        d = np.array([r["point"]["protocol.delta"] for r in rows])
        events = []
        for r in rows:
            events.append(RunSummary.read(r["folder"]).events.get("first_generation") or {})
        defect = np.array([e.get("defect", np.nan) for e in events], float)
        strain = np.array([np.nan if r["first_strain"] is None else r["first_strain"] for r in rows])
        label = f"{variant}, J={J:g}"
        axes[0].plot(d, defect, "o-", label=label)
        axes[1].plot(d, strain, "o-", label=f"{label} (sim.)")
        if rows[0]["linear_onset_strain"] is not None:
            axes[1].axhline(rows[0]["linear_onset_strain"], ls=":", color=f"C{k}",
                            label=f"{label}: linear $s_c$")
        axes[2].plot(d, [r["first_mode"] or np.nan for r in rows], "o-", label=f"{label} relaxed")
        axes[2].plot(d, [r["first_growing_mode"] or np.nan for r in rows], "s--", mfc="none",
                     label=f"{label} growing")
        lines.append(f"{label} (linear s_c = {rows[0]['linear_onset_strain']}, n_c = {rows[0]['linear_mode']})")
        lines.append("  delta     first_strain  mode  growing  eigenvalue  defect   amplitude  breakdown")
        for r, e in zip(rows, events):
            eig = e.get("growing_eigenvalue")
            lines.append(f"  {r['point']['protocol.delta']:<9g} {_strain(r['first_strain']):<13} "
                         f"{r['first_mode']!s:<5} {r['first_growing_mode']!s:<8} "
                         f"{'-' if eig is None else format(eig, '.2e'):<11} "
                         f"{e.get('defect', float('nan')):<8.3f} {e.get('amplitude', float('nan')):<10.3g} "
                         f"{_strain(r['breakdown_strain'])}")
        for col, index in enumerate((0, len(rows) - 1)):
            with np.load(Path(rows[index]["folder"]) / "final_state.npz") as data:
                if "first_generation_positions" in data.files:
                    draw_rings(ring_axes[k, col], data["first_generation_positions"],
                               f"{label}, delta={d[index]:g}\nfirst gen. n={rows[index]['first_mode']},"
                               f" defect={defect[index]:.2f}")
    for ax, ylabel in zip(axes, ("defect measure (std/mean local wavelength)",
                                 "first-generation strain", "first-generation mode n")):
        ax.set_xscale("log")
        ax.set_xlabel(r"shrink step $\delta = \delta a_2/a_2^0$")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=6)
    fig.tight_layout()
    ring_fig.tight_layout()
    plotting.save(fig, "defects_vs_delta.png", args)
    plotting.save(ring_fig, "defects_rings.png", args)
    text = "\n".join(lines)
    print(text)
    (common.OUTPUT / "defects_table.txt").write_text(text + "\n")
    clock.done(estimate, " (one delta = 1e-5 run per system dominates)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
