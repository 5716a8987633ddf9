"""Wavelength of the first generation against J, with fitted exponents.

lambda = 2 pi R1 / n, R1 the outer radius of the circular state at the onset
strain (mdwrinkle.theory.stability.circular_equilibrium), for three modes:

* the simulated *growing* mode (summary "growing_mode": the mode that grew
  first when the circle went unstable),
* the simulated *relaxed* mode (summary "mode": dominant mode of the relaxed
  state at the onset),
* the linear-stability n_c (mdwrinkle.theory.stability.linear_onset).

Fits lambda ~ J^beta (log-log least squares, beta +- its standard error),
over the J values where the mode is finite (n < N/2).  Paper: beta = 1/2
(simulations), 1/3 (inextensible theory).  Uses the sweeps of analysis.fig5 for
the finite-mode variant (cached), plus a dense linear-stability curve for
the other readings.

    .venv/bin/python -m analysis.wavelength_vs_J --quick

Writes analysis/output/wavelength_vs_J.png and wavelength_fits.txt.
"""

from __future__ import annotations

import math

import numpy as np

from analysis.lib import common, fig5_sweeps, fits, plotting, readings
from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.theory.stability import circular_equilibrium, linear_onset


def wavelength(model: ModelParameters, strain: float, n: int) -> float:
    return 2.0 * math.pi * circular_equilibrium(model, strain)[0] / n


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("analysis.wavelength_vs_J", args)
    plt = plotting.pyplot()
    setups = fig5_sweeps.setups(args)
    variant, J_values, protocol, model = setups[-1]  # the finite-mode variant (tiny: literal)
    base = readings.base_system(variant, protocol=protocol, model=model)
    rows = common.run(fig5_sweeps.sweep_name(variant, protocol, common.mode_name(args)), base,
                      [{"model.J": J} for J in J_values], args)
    fig, ax = plt.subplots(figsize=(7, 5.2))
    lines = [f"lambda = 2 pi R1(s) / n at the first onset; fits lambda ~ J^beta (+- stderr); "
             f"mode {common.mode_name(args)}, delta = {base.protocol.delta:g}"]
    half = base.model.N // 2

    def model_at(J, changes=None):
        return ModelParameters(**{**base.to_dict()["model"], "J": J, **(changes or {})})

    series = {}
    for key, label in (("first_growing_mode", "sim. growing mode"), ("first_mode", "sim. relaxed mode"),
                       ("linear_mode", "linear n_c (at s_c)")):
        pts = []
        for r in rows:
            n = r[key]
            s = r["linear_onset_strain"] if key == "linear_mode" else r["first_strain"]
            if n is not None and s is not None and 2 <= n < half:
                pts.append((r["point"]["model.J"], wavelength(model_at(r["point"]["model.J"]), s, n), n))
        series[label] = pts
    dense = {}
    for name in ("bond_stiff_soft", "bond_stiff", "literal"):
        if args.tiny and name != variant:
            continue
        pts = []
        reading = base.to_dict()["model"] if args.tiny else readings.base_system(name).to_dict()["model"]
        for J in np.geomspace(1e-3, 10, 9 if args.tiny else 25):
            p = linear_onset(ModelParameters(**{**reading, "J": J}), max_strain=0.99)
            if p.mode is not None and 2 <= p.mode < half:
                pts.append((J, p.wavelength, p.mode))
        dense[f"linear n_c, {name} (dense J)"] = pts
    markers = iter("osD^v<>")
    names = {"sim. growing mode": "simulated: mode that grew", "sim. relaxed mode": "simulated: relaxed state's mode",
             "linear n_c (at s_c)": "linear stability $n_c$ at these J"}
    for label, pts in {**series, **dense}.items():
        if len(pts) == 0:
            lines.append(f"{label}: no finite mode")
            continue
        J, lam, n = map(np.array, zip(*pts))
        beta, err, _ = fits.fit_power(J, lam)
        lines.append(f"{label}: beta = {beta:.3f} +- {err:.3f} over J = {J.min():.3g} .. {J.max():.3g}"
                     f" ({len(J)} points, n = {int(n.max())} .. {int(n.min())})")
        if "dense" in label:
            reading = label.split(", ")[1].split(" (")[0]
            ax.plot(J, lam, "-", lw=1, label=f"linear stability $n_c$, {readings.READING_NAMES[reading]}: "
                    f"$\\beta$={beta:.2f}")
        else:
            ax.plot(J, lam, next(markers), ms=7, mfc="none",
                    label=f"{names[label]}: $\\beta$={beta:.2f}$\\pm${err:.2f}")
    finite = [pt for pts in series.values() for pt in pts]
    if finite:
        J_ref, lam_ref, _ = max(finite, key=lambda pt: pt[0])
        plotting.paper_slope(ax, [1e-3, 10], (J_ref, lam_ref), readings.PAPER_WAVELENGTH_EXPONENT,
                           "paper: $\\lambda \\propto J^{1/2}$ (its text gives the law, no points)")
        for power, style, name in ((1 / 3, "--", "Eq. (lambda), inextensible strip"),
                                   (0.25, "-.", "Winkler foundation")):
            ax.plot([1e-3, 10], lam_ref * (np.array([1e-3, 10]) / J_ref) ** power, style, color="0.6",
                    lw=0.8, label=f"$J^{{{power:.2g}}}$: {name}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    plotting.plain_ticks(ax)
    ax.set_xlabel("bending constant J")
    ax.set_ylabel(r"wavelength $\lambda = 2\pi R_1/n$")
    m = base.model
    ax.set_title("simulated: " + readings.reading_title(variant, m)
                 + f"\nquasi-static, $\\delta$ = {base.protocol.delta:g}", fontsize=8)
    ax.legend(fontsize=6.5, loc="lower right")
    fig.tight_layout()
    plotting.save(fig, "wavelength_vs_J.png", args)
    text = "\n".join(lines)
    print(text)
    (common.OUTPUT / "wavelength_fits.txt").write_text(text + "\n")
    clock.done(common.estimate_full(rows, 13, readings.PAPER_DELTA, args.workers),
               " (the variant's sweep of analysis.fig5; shared)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
