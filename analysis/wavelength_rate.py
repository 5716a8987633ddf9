"""Wavelength of the first generation against J under the finite-rate shrink.

The system is the default of ``mdwrinkle run`` (bond normals, V = 50, 2, 1,
a3 = 0.3) at N = 600, R0 = 45 (the default's lattice spacing, three times
its radius: three times as many modes, the same n/N), shrunk at a fixed rate
(1e-4 and 1e-3 strain per unit time in --quick) for J = 0.01 .. 0.3 (1.5
decades; the circle goes unstable below s = 0.5 for all of them).  The runs
are one :func:`mdwrinkle.sweep.run_sweep` (analysis/lib/common.py, cached).

For each run, at the observed first-generation strain ``s1`` (mode ``n1``),
``lambda = 2 pi R1 / n``, R1 the outer radius the run measured there, for

* ``n1``, the simulated first generation read as a band: its
  power-weighted centroid (``first_centroid``; the fits of ``lambda_centroid``,
  the exponent of REPORT's C2), and its peak mode, the argmax
  (``first_mode``, ``lambda_first``), which can jump between two near-equal
  peaks of the band from one setting to the next;
* ``n_fast``, the fastest-growing mode of the linear dispersion at ``s1``:
  ``argmin_n lambda_n(s1)``, :func:`mdwrinkle.theory.stability.dispersion` (Eq. sim);
* ``n_fast(s_eff)``, the same at the strain ``s_eff`` that the circular
  state has really reached (its circular equilibrium has the run's measured
  outer radius): the mean compression lags behind a2(t) by about
  ``rate tau``, tau the breathing time ``~ R^2`` (:func:`rate_onset.breathing_time`);
* ``n_acc``, the mode with the largest accumulated linear growth
  ``int_0^s1 max(-lambda_n(s_eff(s)), 0) ds`` (:func:`rate_onset.growth_table`,
  lag model :func:`rate_onset.lagged_strain`), what linear growth from a flat
  noise spectrum selects;
* ``n_c`` at ``s_c``, the quasi-static linear onset
  (:func:`mdwrinkle.theory.stability.linear_onset`).

Fits ``lambda = A J^beta`` (beta +- its standard error, analysis/lib/fits.py)
of each, over all J and over the J with ``n1 < N/4`` (wavelength at least 4
lattice spacings).  The right panel gives the exponent that the linear-growth
prediction alone (:func:`rate_onset.predicted_onset`) gives at each rate,
with the simulated ones.  Paper: lambda ~ J^(1/2), not the Winkler J^(1/4).

    .venv/bin/python -m analysis.wavelength_rate --quick --workers 1   # ~3 min
    .venv/bin/python -m analysis.wavelength_rate --tiny --workers 1    # seconds (tests)

Writes OUTPUT/wavelength_rate.png (``--out``, default analysis/output/; analysis/figures/
only with ``--update-figures``),
wavelength_rate_table.csv and wavelength_rate_fits.txt.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from analysis.lib import common, fits, plotting, rate_onset, readings
from analysis.lib.bands import first_generation_band
from mdwrinkle.detect.events import OnsetCriteria
from mdwrinkle.theory.stability import circular_equilibrium, dispersion, linear_onset, with_J

#: Fraction of N below which a mode counts as off the lattice limit (lambda >= 4 spacings).
OFF_LATTICE = 0.25


def setups(args) -> dict:
    """J values, rates, model changes and the rates of the theory curve, per mode."""
    if args.tiny:  # the points of analysis.fig5_rate --tiny (reused when run after it)
        tiny = rate_onset.setups(args)[0]
        return {**tiny, "theory_rates": [1e-4, 1e-3]}  # same points: sweep.csv stays whole
    J = [0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 0.3] if args.quick else \
        [float(j) for j in np.geomspace(0.01, 0.3, 11)]
    return {"J": J, "rates": [1e-4, 1e-3] if args.quick else [3e-5, 1e-4, 3e-4, 1e-3],
            "model": {"N": 600, "R0": 45.0}, "protocol": {},
            "theory_rates": [float(r) for r in np.geomspace(1e-5, 1e-2, 13)]}


def wavelength(model, strain: float, n) -> float:
    """``2 pi R1(strain) / n`` (nan if n is None)."""
    if n is None:
        return math.nan
    return 2.0 * math.pi * circular_equilibrium(model, strain)[0] / n


def fastest_mode(model, strain: float) -> int:
    """``argmin_n lambda_n(strain)`` over the shape modes n >= 2."""
    eig = np.nan_to_num(dispersion(model, strain), nan=np.inf)
    return 2 + int(np.argmin(eig[2:]))


def effective_strain(model, radius: float) -> float:
    """The strain whose circular equilibrium has outer radius ``radius`` (the lagged state)."""
    return float(brentq(lambda s: circular_equilibrium(model, s)[0] - radius, -0.5, 0.99,
                        xtol=1e-12))


def outer_radius_at(folder: str, strain: float) -> float:
    """The outer chain's mean radius that the run recorded at ``strain`` (observables.csv)."""
    data = np.genfromtxt(Path(folder) / "observables.csv", delimiter=",", names=True,
                         comments="#")
    i = int(np.argmin(np.abs(data["strain"] - strain)))
    if abs(data["strain"][i] - strain) > 1e-9:
        raise ValueError(f"{folder}: no observables row at strain {strain}")
    return float(data["outer_radius"][i])


def accumulated_mode(growth, strain: float) -> int:
    """The mode with the largest accumulated growth up to ``strain`` (rate_onset.growth_table)."""
    strains, growth = growth
    i = int(np.clip(np.searchsorted(strains, strain, side="right") - 1, 0, len(strains) - 1))
    return int(np.argmax(growth[i]))


def fit_text(label, J, lam) -> tuple[str, float, float]:
    J, lam = np.asarray(J, float), np.asarray(lam, float)
    ok = np.isfinite(lam)
    if ok.sum() < 3:
        return f"{label}: fewer than 3 points ({int(ok.sum())}), no fit", math.nan, math.nan
    beta, err, A = fits.fit_power(J[ok], lam[ok])
    return (f"{label}: lambda = {A:.4g} J^beta, beta = {beta:.4f} +- {err:.4f} "
            f"({int(ok.sum())} points, J {J[ok].min():g} .. {J[ok].max():g})", beta, err)


#: The modes drawn for each rate: (table key, marker, legend entry).
MODE_KINDS = (("lambda_centroid", "o-", "simulated first generation, band centroid $n_1$"),
              ("lambda_first", "x", "simulated first generation, peak mode"),
              ("lambda_fastest", "^", "fastest-growing mode at $s_1$"),
              ("lambda_fastest_lagged", "<", "fastest-growing, lagged state"),
              ("lambda_accumulated", "v", "most grown up to $s_1$"))


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("analysis.wavelength_rate", args)
    setup = setups(args)
    base = rate_onset.base_system(setup["model"], setup["protocol"])
    N = base.model.N
    models = {J: with_J(base.model, J) for J in setup["J"]}
    tables = {J: rate_onset.dispersion_table(models[J], rate_onset.MAX_STRAIN_CAP) for J in setup["J"]}
    taus = {J: rate_onset.breathing_time(models[J]) for J in setup["J"]}
    lin = {J: linear_onset(models[J], max_strain=0.99) for J in setup["J"]}
    points = []
    for rate in setup["rates"]:
        for J in setup["J"]:
            system = base.replace(model={"J": J}, protocol={"rate": rate})
            points.append({"protocol.rate": rate, "model.J": J,
                           "protocol.max_strain": rate_onset.point_max_strain(system, tables[J],
                                                                          rate_onset.MARGIN)})
    name = ("fig5_rate_tiny" if args.tiny else f"wavelength_rate_{common.mode_name(args)}")
    rows = common.run(name, base, points, args)

    table = []
    for r in rows:
        J, rate, s1, n1 = (r["point"]["model.J"], r["point"]["protocol.rate"], r["first_strain"],
                           r["first_mode"])
        model, p = models[J], lin[J]
        band = first_generation_band(r["folder"]) if s1 is not None else None
        row = {"rate": rate, "J": J, "first_strain": s1, "first_mode": n1,
               "first_centroid": None if band is None else band.centroid,
               "first_width": None if band is None else band.width,
               "effective_strain": None, "fastest_mode": None, "fastest_mode_lagged": None,
               "accumulated_mode": None, "s_c": p.onset_strain, "n_c": p.mode,
               "lambda_centroid": math.nan, "lambda_first": math.nan, "lambda_fastest": math.nan,
               "lambda_fastest_lagged": math.nan, "lambda_accumulated": math.nan,
               "lambda_c": wavelength(model, p.onset_strain, p.mode) if p.mode else math.nan}
        if s1 is not None:
            radius = outer_radius_at(r["folder"], s1)
            s_eff = effective_strain(model, radius)
            row["effective_strain"] = s_eff
            row["fastest_mode"] = fastest_mode(model, s1)
            row["fastest_mode_lagged"] = fastest_mode(model, s_eff)
            row["accumulated_mode"] = accumulated_mode(
                rate_onset.growth_table(tables[J], rate, taus[J]), s1)
            for key, n in (("lambda_centroid", band.centroid), ("lambda_first", n1),
                           ("lambda_fastest", row["fastest_mode"]),
                           ("lambda_fastest_lagged", row["fastest_mode_lagged"]),
                           ("lambda_accumulated", row["accumulated_mode"])):
                row[key] = 2.0 * math.pi * radius / n
        table.append(row)
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    out = common.OUTPUT / "wavelength_rate_table.csv"
    with out.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
    print(f"wrote {out}")
    for t in table:
        print(f"rate {t['rate']:g} J {t['J']:g}: s1 = {t['first_strain']}, n1 = {t['first_mode']} "
              f"(band centroid {t['first_centroid']}, width {t['first_width']}), "
              f"s_eff = {t['effective_strain']}, n_fast(s1) = {t['fastest_mode']}, "
              f"n_fast(s_eff) = {t['fastest_mode_lagged']}, n_acc(s1) = {t['accumulated_mode']}, "
              f"s_c = {t['s_c']:.4f}, n_c = {t['n_c']}")

    m = base.model
    lines = [f"wavelength_rate ({common.mode_name(args)}): N = {N}, R0 = {m.R0:g}, a3 = {m.a3:g}, "
             f"V = {m.V1:g}, {m.V2:g}, {m.V3:g}, bending {m.bending}; lambda = 2 pi R1 / n (R1 measured at s1); "
             "fits lambda = A J^beta (+- stderr)"]
    J_all = np.array(setup["J"])
    lines.append(fit_text("quasi-static n_c at s_c", J_all,
                          [t["lambda_c"] for t in table if t["rate"] == setup["rates"][0]])[0])
    plt = plotting.pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.5, 4.3))
    lam_c = np.array([t["lambda_c"] for t in table if t["rate"] == setup["rates"][0]])
    ax.plot(J_all, lam_c, "-", color="0.4")
    simulated = {}
    for k, rate in enumerate(setup["rates"]):
        mine = [t for t in table if t["rate"] == rate]
        J = np.array([t["J"] for t in mine])
        off = np.array([t["first_centroid"] is not None and t["first_centroid"] < OFF_LATTICE * N
                        for t in mine])
        color = f"C{k}"
        for key, marker, label in MODE_KINDS:
            lam = np.array([t[key] for t in mine])
            ax.plot(J, lam, marker, color=color, mfc="none" if marker != "o-" else color)
            text, beta, err = fit_text(f"rate {rate:g} {key}, all J", J, lam)
            lines.append(text)
            text, beta, err = fit_text(f"rate {rate:g} {key}, n1 < {OFF_LATTICE:g} N",
                                       J[off], lam[off])
            lines.append(text)
            if key == "lambda_centroid":
                simulated[rate] = (beta, err)
        seen = [t for t in mine if t["first_mode"] is not None]
        for key in ("fastest_mode", "fastest_mode_lagged", "accumulated_mode"):
            dev = [t[key] / t["first_mode"] - 1 for t in seen]
            lines.append(f"rate {rate:g}: {key} / n1 - 1 over {len(seen)} runs: " + (
                f"mean {np.mean(dev):+.3f}, range {min(dev):+.3f} .. {max(dev):+.3f}" if dev else "-"))
    # theory: exponent of the linear-growth prediction at each rate (no simulation)
    gain = math.log(OnsetCriteria.of(base).threshold / rate_onset.A0)
    theory = []
    for rate in setup["theory_rates"]:
        lam, Js = [], []
        for J in setup["J"]:
            found = rate_onset.predicted_onset(*rate_onset.growth_table(tables[J], rate, taus[J]),
                                              rate, gain)
            if found is not None and found[1] < OFF_LATTICE * N:
                Js.append(J)
                lam.append(wavelength(models[J], found[0], found[1]))
        text, beta, err = fit_text(f"linear-growth prediction, rate {rate:.3g}, n < "
                                   f"{OFF_LATTICE:g} N", Js, lam)
        lines.append(text)
        theory.append((rate, beta, err))
    for text in lines:
        print(text)
    fits = common.OUTPUT / "wavelength_rate_fits.txt"
    fits.write_text("\n".join(lines) + "\n")
    print(f"wrote {fits}")

    ref = np.array([J_all.min(), J_all.max()])
    for slope, style, name in ((readings.PAPER_WAVELENGTH_EXPONENT, "--", "paper: $\\lambda \\propto J^{1/2}$ (law only)"),
                               (0.25, ":", "Winkler foundation: $J^{1/4}$")):
        ax.plot(ref, lam_c[0] * 0.8 * (ref / ref[0]) ** slope, style, color="k", lw=0.8, label=name)
    ax.axhline(2 * math.pi * circular_equilibrium(base.model, 0.0)[0] / (N / 2), color="0.7",
               ls="-.", lw=0.8, label="lattice limit (n = N/2, s = 0)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    plotting.plain_ticks(ax)
    ax.set_xlabel("bending constant J")
    ax.set_ylabel(r"wavelength $\lambda = 2\pi R_1 / n$")
    ax.set_title(f"first generation at a finite rate: default system's springs (bond normals),\n"
                 f"N = {N}, R0 = {m.R0:g}, V1, V2, V3 = {m.V1:g}, {m.V2:g}, {m.V3:g}", fontsize=8)
    from matplotlib.lines import Line2D

    extra = [Line2D([], [], color="0.4", label="quasi-static limit: linear $n_c$ at $s_c$")]
    extra += [line for line in ax.get_lines() if line.get_label() and not line.get_label().startswith("_")]
    kinds = {label: {"marker": marker[0], "ls": "-" if marker.endswith("-") else "none",
                     "mfc": "black" if marker.endswith("-") else "none"} for _, marker, label in MODE_KINDS}
    plotting.key_legend(ax, {f"rate {rate:g}": f"C{k}" for k, rate in enumerate(setup["rates"])}, kinds,
                      extra=extra, fontsize=6.5, ncol=2)
    r, b, e = (np.array(v, float) for v in zip(*theory))
    ok = np.isfinite(b)
    if ok.any():
        bx.errorbar(r[ok], b[ok], yerr=np.nan_to_num(e[ok]), fmt="s-", color="0.4", ms=4,
                    label="linear-growth prediction (with lag)")
    for k, (rate, (beta, err)) in enumerate(simulated.items()):
        if np.isfinite(beta):
            bx.errorbar([rate], [beta], yerr=[err], fmt="o", color=f"C{k}",
                        label=f"simulated, rate {rate:g}")
    bx.set_xlim(min(setup["theory_rates"]) / 2, max(setup["theory_rates"]) * 2)
    for slope, style, name in ((readings.PAPER_WAVELENGTH_EXPONENT, "--", "paper: 1/2"), (0.25, ":", "Winkler: 1/4")):
        bx.axhline(slope, ls=style, color="k", lw=0.8, label=name)
    bx.set_xscale("log")
    bx.set_xlabel("rate (strain per unit time)")
    bx.set_ylabel(r"fitted $\beta$ of $\lambda \propto J^\beta$")
    bx.set_title(f"exponent against rate (n < {OFF_LATTICE:g} N)", fontsize=9)
    bx.legend(fontsize=7)
    fig.tight_layout()
    plotting.save(fig, "wavelength_rate.png", args)
    clock.done(None)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
