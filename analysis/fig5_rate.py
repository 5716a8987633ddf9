"""Fig. 5 under the finite-rate shrink: onset strains against J at several rates.

The system is the default of ``mdwrinkle run`` (mdwrinkle/systems/default.toml:
N = 200, R0 = 15, a3 = 0.3, V = 50, 2, 1, bond normals, the equation's V
pairing, ``protocol.kind = "finite_rate"``, scheme "auto"), shrunk at three
rates spanning a decade (1e-4, 3e-4, 1e-3 strain per unit time) for J over
1.5 decades (0.003 .. 0.1).  Every (J, rate) is one point of one
:func:`mdwrinkle.sweep.run_sweep` (analysis/lib/common.py; cached in
analysis/output/sweeps/, a rerun reuses finished points).  Each point stops
at the breakdown or at its own ``protocol.max_strain``, set from the
linear-growth prediction (:func:`predicted_onset`, with the lag of the
mean compression behind a2(t), :func:`lagged_strain`) plus a margin, so that
slow points do not run to needlessly large strains.

Drawn and tabulated against J: the first-generation onset strain (Eq. sim's
rings, events of mdwrinkle.detect.events), the second generation where any, the
breakdown, the quasi-static linear onset ``s_c(J)`` of
:func:`mdwrinkle.theory.stability.linear_onset` (the zero-rate limit), and the
first-generation mode beside ``n_c(J)``.  Fits ``s = A J^beta`` (log-log
least squares, beta +- its standard error; analysis/lib/fits.py) per rate, over
all J and over the J whose first-generation mode is off the lattice limit
(``n < 0.45 N``).  The paper (section "Second Generation Wrinkling", Fig. 5):
both onsets follow "very similar quasi-power laws" in J.

    .venv/bin/python -m analysis.fig5_rate --quick --workers 1   # 7 J x 3 rates, ~3 min
    .venv/bin/python -m analysis.fig5_rate --tiny --workers 1    # N = 24, seconds (tests)

Writes OUTPUT/fig5_rate.png (``--out``, default analysis/output/; analysis/figures/
only with ``--update-figures``),
fig5_rate_table.csv (one row per point) and fig5_rate_fits.txt.
"""

from __future__ import annotations

import csv
import math

import numpy as np

from analysis.lib import common, fits, plotting, readings
from analysis.lib.rate_onset import (LATTICE_FRACTION, MAX_STRAIN_CAP, READING_TITLES, base_system,
                                     dispersion_table, point_max_strain, setups)
from mdwrinkle.config.schema import SystemParameters
from mdwrinkle.theory.stability import linear_onset, with_J

def no_second_generation_above(J, second) -> float | None:
    """Smallest J such that no J' >= J has a second generation (to breakdown or max_strain), or None.

    None if the largest J has one (no threshold in the range); the smallest J
    if no point has a second generation at all.
    """
    order = np.argsort(J)
    J, second = np.asarray(J, float)[order], np.asarray(second, float)[order]
    has = np.isfinite(second)
    if has[-1]:
        return None
    if not has.any():
        return float(J[0])
    return float(J[np.flatnonzero(has)[-1] + 1])


def fit_line(label: str, J, s) -> str:
    """``label: s = A J^beta, beta = .. +- .. (k points, J a .. b)`` or why there is no fit."""
    J, s = np.asarray(J, float), np.asarray(s, float)
    ok = np.isfinite(s)
    if ok.sum() < 3:
        return f"{label}: fewer than 3 points ({int(ok.sum())}), no fit"
    beta, err, A = fits.fit_power(J[ok], s[ok])
    return (f"{label}: s = {A:.4g} J^beta, beta = {beta:.4f} +- {err:.4f} "
            f"({int(ok.sum())} points, J {J[ok].min():g} .. {J[ok].max():g})")


def nan(value) -> float:
    return math.nan if value is None else float(value)



def run_reading(reading: dict, args) -> tuple[SystemParameters, dict, list[dict]]:
    """Sweep one reading over its (rate, J) grid; returns (base, linear onsets, table rows)."""
    base = base_system(reading["model"], reading["protocol"])
    lin = {J: linear_onset(with_J(base.model, J), max_strain=0.99) for J in reading["J"]}
    tables = {J: dispersion_table(with_J(base.model, J), MAX_STRAIN_CAP) for J in reading["J"]}
    points = []
    for rate in reading["rates"]:
        for J in reading["J"]:
            system = base.replace(model={"J": J}, protocol={"rate": rate})
            points.append({"protocol.rate": rate, "model.J": J, "protocol.max_strain":
                           point_max_strain(system, tables[J], reading["margin"])})
    name = f"fig5_rate_{common.mode_name(args)}"
    if reading["name"] != "default":
        name += f"_{reading['name']}"
    rows = common.run(name, base, points, args)
    table = []
    for r in rows:
        J = r["point"]["model.J"]
        table.append({"reading": reading["name"], "rate": r["point"]["protocol.rate"], "J": J,
                      "max_strain": r["point"]["protocol.max_strain"],
                      "first_strain": r["first_strain"], "first_mode": r["first_mode"],
                      "second_strain": r["second_strain"], "second_mode": r["second_mode"],
                      "breakdown_strain": r["breakdown_strain"], "status": r["status"],
                      "final_strain": r["final_strain"],
                      "s_c": lin[J].onset_strain, "n_c": lin[J].mode})
    return base, lin, table


def draw_reading(ax, bx, base, reading, table, lines) -> None:
    """One reading's strains (ax) and modes (bx) against J; appends its fit lines."""
    N, m = base.model.N, base.model
    J_all = np.array(reading["J"])
    dense = np.geomspace(J_all.min(), J_all.max(), 30)
    dense_lin = [linear_onset(with_J(base.model, J), max_strain=0.99) for J in dense]
    ax.plot(dense, [nan(p.onset_strain) for p in dense_lin], "-", color="0.4")
    bx.plot(dense, [nan(p.mode) for p in dense_lin], "-", color="0.4")
    bx.axhline(N / 2, color="0.7", ls=":")
    tag = reading["name"]
    lines.append(f"[{tag}] N = {N}, R0 = {m.R0:g}, a3 = {m.a3:g}, V = {m.V1:g}, {m.V2:g}, "
                 f"{m.V3:g}, bending {m.bending}, scheme {base.protocol.scheme}")
    s_c = np.array([nan(t["s_c"]) for t in table if t["rate"] == reading["rates"][0]])
    lines.append(fit_line(f"[{tag}] quasi-static s_c", J_all, s_c))
    kinds = set()
    for k, rate in enumerate(reading["rates"]):
        mine = [t for t in table if t["rate"] == rate]
        J = np.array([t["J"] for t in mine])
        first = np.array([nan(t["first_strain"]) for t in mine])
        second = np.array([nan(t["second_strain"]) for t in mine])
        broke = np.array([nan(t["breakdown_strain"]) for t in mine])
        mode = np.array([nan(t["first_mode"]) for t in mine])
        mode2 = np.array([nan(t["second_mode"]) for t in mine])
        color = f"C{k}"
        ax.plot(J, first, "o-", color=color)
        if np.isfinite(second).any():
            kinds.add("second")
            ax.plot(J, second, "s--", mfc="none", color=color)
            bx.plot(J, mode2, "s--", mfc="none", color=color)
        if np.isfinite(broke).any():
            kinds.add("breakdown")
            ax.plot(J, broke, "x:", color=color, ms=7)
        bx.plot(J, mode, "o-", color=color)
        off = np.isfinite(mode) & (mode < LATTICE_FRACTION * N)
        head = f"[{tag}] rate {rate:g}"
        lines.append(fit_line(f"{head} first generation, all J", J, first))
        lines.append(fit_line(f"{head} first generation, n < {LATTICE_FRACTION:g} N",
                              J[off], first[off]))
        lines.append(fit_line(f"{head} second generation", J, second))
        lines.append(fit_line(f"{head} breakdown", J, broke))
        above = no_second_generation_above(J, second)
        lines.append(f"{head}: second generation in {int(np.isfinite(second).sum())} of "
                     f"{len(J)} J values; " + (
                         "the largest J has one: no threshold in the range" if above is None else
                         f"none before breakdown or max_strain for J >= {above:g}"))
    first_rate = [t for t in table if t["rate"] == reading["rates"][0] and t["first_mode"] is not None]
    if first_rate:
        anchor = max(first_rate, key=lambda t: t["J"])
        plotting.paper_slope(bx, J_all, (anchor["J"], anchor["first_mode"]), -readings.PAPER_WAVELENGTH_EXPONENT,
                           "paper: $\\lambda \\propto J^{1/2}$, i.e. $n \\propto J^{-1/2}$ (law only)")
    for axis in (ax, bx):
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set_xlabel("bending constant J")
        plotting.plain_ticks(axis)
    ax.set_ylabel(r"strain $s = 1 - a_2/a_2^0$ at the event")
    bx.set_ylabel("mode n at the event")
    title = READING_TITLES[tag] + f": N = {N}, a3 = {m.a3:g}, V1, V2, V3 = {m.V1:g}, {m.V2:g}, {m.V3:g}"
    ax.set_title(f"{title}\nonset strains at a finite rate", fontsize=8)
    bx.set_title(f"{title}\nmodes of the events", fontsize=8)
    rates = {f"rate {rate:g}": f"C{k}" for k, rate in enumerate(reading["rates"])}
    events = {"first generation": {"marker": "o", "ls": "-"}}
    if "second" in kinds:
        events["second generation (detector)"] = {"marker": "s", "ls": "--", "mfc": "none"}
    if "breakdown" in kinds:
        events["breakdown: chains cross"] = {"marker": "x", "ls": ":"}
    from matplotlib.lines import Line2D

    s_c = Line2D([], [], color="0.4", label="quasi-static limit: linear $s_c$")
    plotting.key_legend(ax, rates, events, extra=[s_c], fontsize=7, loc="upper left")
    n_c = Line2D([], [], color="0.4", label="quasi-static limit: linear $n_c$")
    lattice = Line2D([], [], color="0.7", ls=":", label="lattice limit N/2")
    plotting.key_legend(bx, rates, {k: v for k, v in events.items() if not k.startswith("breakdown")},
                      extra=[n_c, lattice] + [line for line in bx.get_lines() if line.get_label().startswith("paper")],
                      fontsize=7, loc="upper right")


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("analysis.fig5_rate", args)
    readings = setups(args)
    plt = plotting.pyplot()
    fig, axes = plt.subplots(len(readings), 2, figsize=(11.5, 4.8 * len(readings)), squeeze=False)
    table, lines = [], [f"fig5_rate ({common.mode_name(args)}): fits s = A J^beta (+- stderr)"]
    for (ax, bx), reading in zip(axes, readings):
        base, _, rows = run_reading(reading, args)
        table += rows
        draw_reading(ax, bx, base, reading, rows, lines)
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    out = common.OUTPUT / "fig5_rate_table.csv"
    with out.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
    print(f"wrote {out}")
    for text in lines:
        print(text)
    fits = common.OUTPUT / "fig5_rate_fits.txt"
    fits.write_text("\n".join(lines) + "\n")
    print(f"wrote {fits}")
    fig.tight_layout()
    plotting.save(fig, "fig5_rate.png", args)
    clock.done(None)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
