"""Fig. 5 inset: Fourier power spectra of the outer chain around the wrinkling events.

The paper shows spectra "shortly before and immediately after the formation
of second generation wrinkles" (N = 600, J = 0.5, other parameters as Fig. 5,
first-generation peak at n ~ 27).  The models here give no second generation
(REPORT.md), so the closest thing is drawn: the spectrum of the last recorded
state before the first-generation onset, the one at the onset, and the last
recorded state of the run (just before breakdown, or at max_strain); if a
second generation is recorded, the spectra just before and at it are added.

Two systems: the literal inset (systems/fig5_inset.toml: "neighbor",
V = 50, 2, 30; zigzag n = 300) and systems/fig5_inset_finite_mode.toml
("bond", V = 50, 50, 3: linear n_c = 26).

    .venv/bin/python -m analysis.fig5_inset --quick   # delta 5e-4 (coarse), ~5 min on 2 cores
    .venv/bin/python -m analysis.fig5_inset           # delta 1e-5 (paper)

Writes analysis/output/fig5_inset.png.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.lib import common, paths, plotting, readings
from mdwrinkle.config.schema import load_system


#: Shrink step of --quick.  Kept below noise.kick_interval (1e-3): with one
#: kick every step the relaxer never learns the shrink response (its guess is
#: the previous state), and the growing mode, computed at the onset step's
#: starting guess, is then that of a stable state (positive eigenvalue).
QUICK_DELTA = 5e-4


def setups(args):
    root = paths.ROOT / "systems"
    P = dict(readings.QUICK_PROTOCOL)
    if args.tiny:
        s = load_system(root / "fig5_inset.toml").replace(
            model={"N": 24, "R0": 3.0, "V3": 1.0}, protocol={**P, "max_strain": 0.025})
        return [("literal (tiny)", s, 1e-3)]
    lit = load_system(root / "fig5_inset.toml").replace(protocol={**P, "max_strain": 0.2})
    fin = load_system(root / "fig5_inset_finite_mode.toml").replace(protocol={**P, "max_strain": 0.3})
    if args.quick:  # delta < noise.kick_interval (1e-3): see QUICK_DELTA
        return [("literal", lit, QUICK_DELTA), ("finite_mode", fin, QUICK_DELTA)]
    return [("literal", lit, 1e-5), ("finite_mode", fin, 1e-5)]


def pick(strains, target, before):
    """Index of the last row strictly before (or the first at/after) ``target``."""
    if before:
        idx = np.nonzero(strains < target - 1e-12)[0]
        return int(idx[-1]) if len(idx) else 0
    idx = np.nonzero(strains >= target - 1e-12)[0]
    return int(idx[0]) if len(idx) else len(strains) - 1


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("analysis.fig5_inset", args)
    plt = plotting.pyplot()
    cases = setups(args)
    fig, axes = plt.subplots(1, len(cases), figsize=(6 * len(cases), 4.2), squeeze=False)
    estimate = 0.0
    for ax, (name, system, delta) in zip(axes[0], cases):
        rows = common.run(f"inset_{name.split()[0]}_{common.mode_name(args)}", system,
                          [{"protocol.delta": delta}], args)
        r = rows[0]
        estimate += common.estimate_full(rows, 1, 1e-5, 1)
        with np.load(Path(r["folder"]) / "spectra.npz") as data:
            n, strains, outer = data["mode"], data["strain"], data["outer"]
        chosen = []
        if r["first_strain"] is not None:
            chosen += [(pick(strains, r["first_strain"], True), "before first gen."),
                       (pick(strains, r["first_strain"], False), "at first gen.")]
        if r["second_strain"] is not None:
            chosen += [(pick(strains, r["second_strain"], True), "before second gen."),
                       (pick(strains, r["second_strain"], False), "at second gen.")]
        chosen.append((len(strains) - 1, "last state" + (" (breakdown)" if r["breakdown_strain"] else "")))
        seen = set()
        for i, label in chosen:
            if i in seen:
                continue
            seen.add(i)
            ax.semilogy(n[2:], outer[i, 2:], "-", lw=1, label=f"{label}, s = {strains[i]:.4f}")
            peak = 2 + int(np.argmax(outer[i, 2:]))
            print(f"{name}: {label} at s = {strains[i]:.5f}: peak n = {peak}, power {outer[i, peak]:.3g}")
        if r["linear_mode"] is not None:
            ax.axvline(r["linear_mode"], color="0.5", ls=":", label=f"linear stability $n_c$ = {r['linear_mode']}")
        m = system.model
        if m.N == 600 and m.J == 0.5:  # the paper's inset: N = 600, J = 0.5
            ax.axvline(readings.PAPER_INSET_MODE, color="black", ls="--", lw=1,
                       label=f"paper's inset: first-generation peak n $\\approx$ {readings.PAPER_INSET_MODE}")
        reading = "literal" if m.bending == "neighbor" else "bond_stiff_soft"
        second = "none" if r["second_strain"] is None else f"s = {r['second_strain']}"
        ax.set_title(readings.reading_title(reading, m).replace("both chains stiff, soft rungs", "both chains stiff")
                     + f", J = {m.J:g}\nquasi-static, $\\delta$ = {delta:g}; first generation s = {r['first_strain']}, "
                     f"n = {r['first_mode']} (mode that grew {r['first_growing_mode']}); second: {second}",
                     fontsize=7.5)
        ax.set_xlabel("shape mode n")
        ax.set_ylabel("power of the outer chain's radial displacement")
        ax.legend(fontsize=7)
    fig.tight_layout()
    plotting.save(fig, "fig5_inset.png", args)
    clock.done(estimate, " (delta = 1e-5, upper bound)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
