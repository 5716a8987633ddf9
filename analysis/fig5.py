"""Fig. 5: onset strains of the first and second generation against J (log-log).

For the literal model (systems/fig5.toml: bending "neighbor", equation's V
pairing, N = 200, a3 = 0.3, R0 = 15, V = 50, 2, 30) and for a variant that
does give finite-mode wrinkles ("bond_stiff_soft": bending "bond",
V1 = V2 = 50, V3 = 1; see analysis/lib/readings.py), each J is a shrink run
(mdwrinkle.sweep, cached in analysis/output/sweeps/); beside the simulated
first onset the linear-stability onset s_c(J) is drawn as a line.

    .venv/bin/python -m analysis.fig5 --quick   # delta = 5e-4, 4 + 7 J values
    .venv/bin/python -m analysis.fig5           # delta = 1e-5 (paper), 13 J values each

Writes OUTPUT/fig5.png, fig5_table.csv and fig5_fits.txt (power laws in J; ``--out``, default analysis/output/; the
committed analysis/figures/fig5.png only with ``--update-figures``); the table's
last column is the Hessian eigenvalue of the growing mode (negative: unstable there).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from analysis.lib import common, plotting, readings
from analysis.lib.fig5_sweeps import setups, sweep_name
from analysis.lib.fits import fit_power
from mdwrinkle.runner.summary import RunSummary
from mdwrinkle.theory.stability import linear_onset

def growing_eigenvalue(row: dict) -> float | None:
    """Hessian eigenvalue of the first generation's growing mode (summary.json), or None.

    Negative: the mode was unstable where it was computed (mdwrinkle.protocols.quasistatic.softmode);
    positive: that state was stable and the "growing mode" is only its softest mode.
    """
    folder = Path(row.get("folder") or "")
    if not (folder / "summary.json").is_file():
        return None
    event = RunSummary.read(folder).events.get("first_generation") or {}
    return event.get("growing_eigenvalue")


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("analysis.fig5", args)
    plt = plotting.pyplot()
    cases = setups(args)
    fig, axes = plt.subplots(1, len(cases), figsize=(5.5 * len(cases), 4.8), squeeze=False)
    table, estimate, fits = [], 0.0, []
    for ax, (variant, J_values, protocol, model) in zip(axes[0], cases):
        base = readings.base_system(variant, protocol=protocol, model=model)
        rows = common.run(sweep_name(variant, protocol, common.mode_name(args)), base,
                          [{"model.J": J} for J in J_values], args)
        estimate += common.estimate_full(rows, 13, readings.PAPER_DELTA, args.workers)
        for r in rows:
            table.append({"variant": variant, "J": r["point"]["model.J"], **{
                k: r[k] for k in ("first_strain", "first_mode", "first_growing_mode",
                                  "second_strain", "second_mode", "breakdown_strain",
                                  "linear_onset_strain", "linear_mode", "status")},
                "delta": base.protocol.delta, "first_growing_eigenvalue": growing_eigenvalue(r)})
        J = np.array([r["point"]["model.J"] for r in rows])
        first = np.array([np.nan if r["first_strain"] is None else r["first_strain"] for r in rows])
        second = np.array([np.nan if r["second_strain"] is None else r["second_strain"] for r in rows])
        broke = np.array([np.nan if r["breakdown_strain"] is None else r["breakdown_strain"]
                          for r in rows])
        dense = np.geomspace(min(J_values), max(J_values), 40)
        lin = [linear_onset(base.model.__class__(**{**base.to_dict()["model"], "J": j}),
                            max_strain=0.99).onset_strain for j in dense]
        lin = np.array([np.nan if s is None else s for s in lin])
        ax.plot(dense, lin, "-", color="0.5", label="linear stability of the circle, $s_c$")
        ax.plot(J, first, "o", color="C0", ms=7, label="first generation (simulated)")
        if np.isfinite(second).any():
            ax.plot(J, second, "o", mfc="none", color="C1", ms=9, label="second generation (simulated)")
        if np.isfinite(broke).any():
            ax.plot(J, broke, "x", color="C3", ms=8, label="breakdown: chains cross (simulated)")
        for j, s, r in zip(J, first, rows):
            if np.isfinite(s):
                ax.annotate(f"n={r['first_mode']}/{r['first_growing_mode']}", (j, s), fontsize=7,
                            xytext=(3, -10), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        plotting.plain_ticks(ax)
        ax.set_xlabel("bending constant J")
        ax.set_ylabel(r"strain $\Delta a_2 / a_2^0$ at the event")
        m = base.model
        ax.set_title(readings.reading_title(variant, m) + f"; quasi-static, $\\delta$ = {base.protocol.delta:g}",
                     fontsize=8)
        ax.legend(fontsize=7, loc="upper left")
        n_second = int(np.isfinite(second).sum())
        print(f"{variant}: {len(rows)} J values, first generation in {int(np.isfinite(first).sum())},"
              f" second generation in {n_second}, breakdown in {int(np.isfinite(broke).sum())}")
        s_c = np.array([np.nan if r["linear_onset_strain"] is None else r["linear_onset_strain"] for r in rows])
        for label, values in (("first onset s1", first), ("linear s_c", s_c)):
            ok = np.isfinite(values)
            beta, err, _ = fit_power(J[ok], values[ok])
            fits.append(f"{variant}: {label} ~ J^beta: beta = {beta:.3f} +- {err:.3f} over "
                        f"{int(ok.sum())} J values" if ok.sum() >= 2 else f"{variant}: {label}: fewer than 2 values")
            print(fits[-1])
    fig.suptitle("Onsets against J, cf. Fig. 5 (its values are not in the paper's text: none drawn). "
                 "Labels: n = mode of the relaxed state / mode that grew", fontsize=8, color="0.3")
    fig.tight_layout()
    plotting.save(fig, "fig5.png", args)
    out = common.OUTPUT / "fig5_table.csv"
    with out.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
    print(f"wrote {out}")
    (common.OUTPUT / "fig5_fits.txt").write_text("\n".join(fits) + "\n")
    print(f"wrote {common.OUTPUT / 'fig5_fits.txt'}")
    clock.done(estimate, " (delta = 1e-5, upper bound)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
