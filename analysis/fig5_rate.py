"""Fig. 5 under the finite-rate shrink: onset strains against J at several rates (issue 10 item 1).

The system is the default of ``mdwrinkle run`` (mdwrinkle/systems/default.toml:
N = 200, R0 = 15, a3 = 0.3, V = 50, 2, 1, bond normals, the equation's V
pairing, ``protocol.kind = "finite_rate"``, scheme "auto"), shrunk at three
rates spanning a decade (1e-4, 3e-4, 1e-3 strain per unit time) for J over
1.5 decades (0.003 .. 0.1).  Every (J, rate) is one point of one
:func:`mdwrinkle.sweep.run_sweep` (analysis/common.py; cached in
analysis/output/sweeps/, a rerun reuses finished points).  Each point stops
at the breakdown or at its own ``protocol.max_strain``, set from the
linear-growth prediction (:func:`predicted_onset`) plus a margin, so that
slow points do not run to needlessly large strains.

Drawn and tabulated against J: the first-generation onset strain (Eq. sim's
rings, events of mdwrinkle.events), the second generation where any, the
breakdown, the quasi-static linear onset ``s_c(J)`` of
:func:`mdwrinkle.stability.linear_onset` (the zero-rate limit), and the
first-generation mode beside ``n_c(J)``.  Fits ``s = A J^beta`` (log-log
least squares, beta +- its standard error; analysis/common.py) per rate, over
all J and over the J whose first-generation mode is off the lattice limit
(``n < 0.45 N``).  The paper (section "Second Generation Wrinkling", Fig. 5):
both onsets follow "very similar quasi-power laws" in J.

    .venv/bin/python analysis/fig5_rate.py --quick --workers 1   # 7 J x 3 rates, ~3 min
    .venv/bin/python analysis/fig5_rate.py --tiny --workers 1    # N = 24, seconds (tests)

Writes analysis/output/fig5_rate.png (copy: analysis/figures/fig5_rate.png),
fig5_rate_table.csv (one row per point) and fig5_rate_fits.txt.
"""

from __future__ import annotations

import csv
import math

import numpy as np

import common
from mdwrinkle.events import OnsetCriteria
from mdwrinkle.parameters import ModelParameters, SystemParameters, load_system
from mdwrinkle.spectra import FIRST_SHAPE_MODE
from mdwrinkle.stability import dispersion, linear_onset, with_J

SYSTEM = common.ROOT / "mdwrinkle" / "systems" / "default.toml"

#: Amplitude each mode starts from in the linear-growth prediction (initial
#: noise RMS 1e-6 per coordinate spread over ~N/2 modes); used only to place
#: ``protocol.max_strain`` of each point, never as a result.
A0 = 1e-7
#: Strain past the predicted onset at which a point stops if it never breaks down.
MARGIN = 0.08
#: Largest max_strain of any point.
MAX_STRAIN_CAP = 0.9
#: A first-generation mode at or above this fraction of N is at the lattice limit (N/2).
LATTICE_FRACTION = 0.45

TINY_MODEL = {"N": 24, "R0": 1.8}  # the default's lattice spacing, 24 particles


def base_system(model: dict | None = None, protocol: dict | None = None) -> SystemParameters:
    """mdwrinkle/systems/default.toml with some [model] and [protocol] keys changed."""
    return load_system(SYSTEM).replace(model=model or {}, protocol=protocol or {})


def setups(args) -> dict:
    """J values, rates and model changes of a mode (tiny / quick / full)."""
    if args.tiny:
        return {"J": [0.005, 0.01, 0.03], "rates": [3e-4, 1e-3], "model": TINY_MODEL,
                "protocol": {"delta": 1e-3, "report_every": 1, "trajectory_every": 10,
                             "checkpoint_every": 100}}
    if args.quick:
        return {"J": [0.003, 0.005, 0.01, 0.02, 0.03, 0.05, 0.1], "rates": [1e-4, 3e-4, 1e-3],
                "model": {}, "protocol": {}}
    return {"J": [float(j) for j in np.geomspace(0.003, 0.1, 11)],
            "rates": [5e-5, 1e-4, 2e-4, 5e-4, 1e-3], "model": {}, "protocol": {}}


def growth_table(model: ModelParameters, max_strain: float, ds: float = 1e-3):
    """Accumulated linear growth of every mode of the circular state.

    In the overdamped flow (mobility 1) a small mode ``n`` of the circle grows
    as ``exp(sigma_n t)`` with ``sigma_n = -lambda_n(s)``, ``lambda_n`` the
    lowest Hessian eigenvalue of mode ``n`` (:func:`mdwrinkle.stability.dispersion`,
    Eq. sim).  With ``s = rate t`` the log-amplitude gained up to strain ``s``
    is ``G_n(s) / rate``, ``G_n(s) = int_0^s max(sigma_n, 0) ds'`` (decay is
    neglected: the noise keeps every mode at its floor).

    Returns
    -------
    strains : (K,) array
        ``ds, 2 ds, ... <= max_strain``.
    eigenvalues : (K, N//2 + 1) array
        ``lambda_n(s)`` (zero modes: +inf).
    growth : (K, N//2 + 1) array
        ``G_n(s)`` (rectangle rule), zero for ``n < 2`` (shift and drift).
    """
    strains = np.arange(ds, max_strain + ds / 2, ds)
    eig = np.array([np.nan_to_num(dispersion(model, s), nan=np.inf) for s in strains])
    sigma = np.clip(-eig, 0.0, None)
    sigma[:, :FIRST_SHAPE_MODE] = 0.0
    return strains, eig, np.cumsum(sigma, axis=0) * ds


def predicted_onset(strains, growth, rate: float, gain: float):
    """``(strain, mode)`` where the largest ``G_n / rate`` first reaches ``gain``, or None."""
    best = growth.max(axis=1) / rate
    hit = np.flatnonzero(best >= gain)
    if hit.size == 0:
        return None
    i = int(hit[0])
    return float(strains[i]), int(np.argmax(growth[i]))


def point_max_strain(system: SystemParameters, table) -> float:
    """``protocol.max_strain`` of a point: predicted onset + MARGIN (2 decimals)."""
    gain = math.log(OnsetCriteria.of(system).threshold / A0)
    found = predicted_onset(table[0], table[2], system.protocol.rate, gain)
    s = MAX_STRAIN_CAP if found is None else min(MAX_STRAIN_CAP, found[0] + MARGIN)
    return round(math.ceil(s * 100) / 100, 2)


def no_second_generation_above(J, second) -> float | None:
    """Smallest J of the run such that no J' >= J has a second generation, or None.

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
    beta, err, A = common.fit_power(J[ok], s[ok])
    return (f"{label}: s = {A:.4g} J^beta, beta = {beta:.4f} +- {err:.4f} "
            f"({int(ok.sum())} points, J {J[ok].min():g} .. {J[ok].max():g})")


def nan(value) -> float:
    return math.nan if value is None else float(value)


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("fig5_rate.py", args)
    setup = setups(args)
    base = base_system(setup["model"], setup["protocol"])
    N = base.model.N
    lin = {J: linear_onset(with_J(base.model, J), max_strain=0.99) for J in setup["J"]}
    tables = {J: growth_table(with_J(base.model, J), MAX_STRAIN_CAP) for J in setup["J"]}
    points = []
    for rate in setup["rates"]:
        for J in setup["J"]:
            system = base.replace(model={"J": J}, protocol={"rate": rate})
            points.append({"protocol.rate": rate, "model.J": J,
                           "protocol.max_strain": point_max_strain(system, tables[J])})
    rows = common.run(f"fig5_rate_{common.mode_name(args)}", base, points, args)

    table = []
    for r in rows:
        J, rate = r["point"]["model.J"], r["point"]["protocol.rate"]
        table.append({"rate": rate, "J": J, "max_strain": r["point"]["protocol.max_strain"],
                      "first_strain": r["first_strain"], "first_mode": r["first_mode"],
                      "second_strain": r["second_strain"], "second_mode": r["second_mode"],
                      "breakdown_strain": r["breakdown_strain"], "status": r["status"],
                      "s_c": lin[J].onset_strain, "n_c": lin[J].mode})
    out = common.OUTPUT / "fig5_rate_table.csv"
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
    print(f"wrote {out}")

    m = base.model
    lines = [f"fig5_rate ({common.mode_name(args)}): N = {N}, R0 = {m.R0:g}, a3 = {m.a3:g}, "
             f"V = {m.V1:g}, {m.V2:g}, {m.V3:g}, bending {m.bending}, scheme "
             f"{base.protocol.scheme}; fits s = A J^beta (+- stderr)"]
    J_all = np.array(setup["J"])
    s_c = np.array([nan(lin[J].onset_strain) for J in J_all])
    lines.append(fit_line("quasi-static s_c", J_all, s_c))
    plt = common.pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.5, 4.3))
    dense = np.geomspace(J_all.min(), J_all.max(), 30)
    dense_lin = [linear_onset(with_J(base.model, J), max_strain=0.99) for J in dense]
    ax.plot(dense, [nan(p.onset_strain) for p in dense_lin], "-", color="0.4",
            label="quasi-static $s_c$ (linear)")
    bx.plot(dense, [nan(p.mode) for p in dense_lin], "-", color="0.4", label="quasi-static $n_c$")
    bx.axhline(N / 2, color="0.7", ls=":", label="lattice limit N/2")
    for k, rate in enumerate(setup["rates"]):
        mine = [t for t in table if t["rate"] == rate]
        J = np.array([t["J"] for t in mine])
        first = np.array([nan(t["first_strain"]) for t in mine])
        second = np.array([nan(t["second_strain"]) for t in mine])
        broke = np.array([nan(t["breakdown_strain"]) for t in mine])
        mode = np.array([nan(t["first_mode"]) for t in mine])
        color = f"C{k}"
        ax.plot(J, first, "o-", color=color, label=f"first gen., rate {rate:g}")
        if np.isfinite(second).any():
            ax.plot(J, second, "s--", mfc="none", color=color, label=f"second gen., rate {rate:g}")
        ax.plot(J, broke, "x:", color=color, ms=7, label=f"breakdown, rate {rate:g}")
        bx.plot(J, mode, "o-", color=color, label=f"first-gen. mode, rate {rate:g}")
        off = np.isfinite(mode) & (mode < LATTICE_FRACTION * N)
        lines.append(fit_line(f"rate {rate:g} first generation, all J", J, first))
        lines.append(fit_line(f"rate {rate:g} first generation, n < {LATTICE_FRACTION:g} N",
                              J[off], first[off]))
        lines.append(fit_line(f"rate {rate:g} second generation", J, second))
        lines.append(fit_line(f"rate {rate:g} breakdown", J, broke))
        above = no_second_generation_above(J, second)
        lines.append(f"rate {rate:g}: second generation in {int(np.isfinite(second).sum())} of "
                     f"{len(J)} J values; " + (
                         "the largest J has one: no threshold in the range" if above is None else
                         f"none before breakdown for J >= {above:g}"))
    for text in lines:
        print(text)
    fits = common.OUTPUT / "fig5_rate_fits.txt"
    fits.write_text("\n".join(lines) + "\n")
    print(f"wrote {fits}")
    for axis in (ax, bx):
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set_xlabel("J")
    ax.set_ylabel(r"strain $s = 1 - a_2/a_2^0$")
    bx.set_ylabel("first-generation mode n")
    ax.set_title(f"finite rate: N={N}, V={m.V1:g},{m.V2:g},{m.V3:g}, {m.bending} normals",
                 fontsize=9)
    bx.set_title("selected mode (dominant at the first generation)", fontsize=9)
    ax.legend(fontsize=6, ncol=2)
    bx.legend(fontsize=6)
    fig.tight_layout()
    common.save(fig, "fig5_rate.png", args)
    clock.done(None)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
