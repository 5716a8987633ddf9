"""Defects of the first generation against the shrink rate (claim C4).

The paper: a rapid shrink leaves *defects*, regions of different local
wavelength (Fig. 3b; the balloons deflated fast).  Here the base finite-mode
system (mdwrinkle/systems/default.toml: N = 200, R0 = 15, a3 = 0.3,
V = 50, 2, 1, J = 0.01, bond normals, ``protocol.kind = "finite_rate"``,
scheme "auto") is shrunk at rates over 1.5 decades, a few noise seeds each
(an ``mdwrinkle sweep`` over ``protocol.rate`` x ``noise.seed``, cached under
analysis/output/sweeps/).  ``max_strain`` is raised to 0.35 so that the fast
rates, whose first generation comes late (none before 0.25 at 3e-3), can
wrinkle at all.

Two measures, both at the first-generation event (the dominant mode's
amplitude first exceeds ``events.onset_fraction * a3``; the rings there are
``final_state.npz`` ``first_generation_positions``):

* **defect** (:func:`mdwrinkle.detect.spectra.defect_measure`): std / mean of the
  local wavelength ``N / n_loc(i)`` along the outer chain, ``n_loc`` the local
  mode number from the phase of the analytic signal of the radial
  displacement (:func:`mdwrinkle.detect.spectra.local_mode_number`); 0 for one
  uniform wavelength, large where domains of different wavelength meet (the
  phase slips of Fig. 3b count as the whole ring's wavelength);
* **band width**: the power-weighted standard deviation of the mode number
  over the outer chain's spectrum (modes n >= 2 with at least 1 % of the peak
  power) divided by the peak mode: how many wavelengths the pattern mixes.

The rings are drawn at the slowest and the fastest rate (seed 0): the outer
chain's radial displacement around the ring and its local mode number.

    .venv/bin/python -m analysis.defects_vs_rate --quick --workers 1  # 6 rates x 3 seeds, ~2 min
    .venv/bin/python -m analysis.defects_vs_rate --workers 1          # 9 rates x 6 seeds

Writes analysis/output/defects_vs_rate.png and defects_vs_rate.txt (the
table: one line per run, then mean +- std over seeds per rate).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.lib import common, paths, plotting
from analysis.lib.tables import fmt_spec
from mdwrinkle.model.geometry import split_chains
from mdwrinkle.config.schema import load_system
from mdwrinkle.detect.spectra import FIRST_SHAPE_MODE, defect_measure, local_mode_number, radial_displacement

#: Modes whose power is at least this fraction of the peak make up the band.
BAND_FRACTION = 0.01

#: Protocol of every run here (max_strain raised so that fast rates wrinkle).
PROTOCOL = {"max_strain": 0.35, "report_every": 1, "trajectory_every": 50,
            "checkpoint_every": 400}


def setups(args):
    """(base system, rates, seeds) of the mode."""
    base = load_system(paths.ROOT / "mdwrinkle" / "systems" / "default.toml")
    if args.tiny:  # N = 60 with the base lattice spacing (R0 = 15 * 60 / 200)
        base = base.replace(model={"N": 60, "R0": 4.5}, protocol={**PROTOCOL, "max_strain": 0.3})
        return base, [3e-4, 3e-3], [0]
    base = base.replace(protocol=PROTOCOL)
    if args.quick:
        return base, [1e-4, 2e-4, 3e-4, 6e-4, 1e-3, 3e-3], [0, 1, 2]
    return base, [1e-4, 1.5e-4, 2e-4, 3e-4, 6e-4, 1e-3, 1.5e-3, 2e-3, 3e-3], [0, 1, 2, 3, 4, 5]


def band_width(power: np.ndarray) -> float:
    """Power-weighted std of n over the band (power >= BAND_FRACTION * peak, n >= 2) / peak n."""
    p = np.asarray(power, float)[FIRST_SHAPE_MODE:]
    n = np.arange(FIRST_SHAPE_MODE, FIRST_SHAPE_MODE + len(p))
    peak = int(np.argmax(p))
    band = p >= BAND_FRACTION * p[peak]
    w = p[band] / p[band].sum()
    mean = float(np.sum(w * n[band]))
    return float(np.sqrt(np.sum(w * (n[band] - mean) ** 2)) / n[peak])


def event_row(folder: Path, strain: float) -> int:
    """Index of the spectra.npz row at ``strain`` (the event row)."""
    with np.load(folder / "spectra.npz") as data:
        return int(np.argmin(np.abs(data["strain"] - strain)))


def measures(row: dict) -> dict:
    """defect and band width at the first generation of one sweep row (nan if none)."""
    folder = Path(row["folder"])
    if row["first_strain"] is None:
        return {"defect": np.nan, "band": np.nan, "outer": None}
    with np.load(folder / "final_state.npz") as state:
        outer = split_chains(state["first_generation_positions"])[0]
    with np.load(folder / "spectra.npz") as data:
        power = data["outer"][event_row(folder, row["first_strain"])]
    return {"defect": defect_measure(outer), "band": band_width(power), "outer": outer}


def fmt(value, spec: str) -> str:
    """``value`` in ``spec``, ``None`` where there is none (None or NaN)."""
    return fmt_spec(value, spec, missing="None")


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("analysis.defects_vs_rate", args)
    plt = plotting.pyplot()
    base, rates, seeds = setups(args)
    points = [{"protocol.rate": r, "noise.seed": s} for r in rates for s in seeds]
    rows = common.run(f"rate_defects_{common.mode_name(args)}", base, points, args)
    found = [measures(r) for r in rows]
    m = base.model
    lines = [f"base: N={m.N} R0={m.R0:g} a3={m.a3:g} J={m.J:g} V={m.V1:g},{m.V2:g},{m.V3:g} "
             f"{m.bending}; max_strain={base.protocol.max_strain:g}; linear s_c = "
             f"{fmt(rows[0]['linear_onset_strain'], '.4f')}, n_c = {rows[0]['linear_mode']}",
             "rate      seed  first_strain  mode  defect  band   breakdown"]
    for r, f in zip(rows, found):
        lines.append(f"{r['point']['protocol.rate']:<9g} {r['point']['noise.seed']:<5d} "
                     f"{fmt(r['first_strain'], '.4f'):<13} {r['first_mode']!s:<5} "
                     f"{fmt(f['defect'], '.3f'):<7} {fmt(f['band'], '.3f'):<6} "
                     f"{fmt(r['breakdown_strain'], '.4f')}")
    lines.append("per rate (mean +- std over seeds with a first generation)")
    lines.append("rate      runs  first_strain     mode         defect         band")
    stats = []
    for rate in rates:
        idx = [i for i, r in enumerate(rows) if r["point"]["protocol.rate"] == rate
               and r["first_strain"] is not None]
        cols = {k: np.array([v for v in vals]) for k, vals in {
            "strain": [rows[i]["first_strain"] for i in idx],
            "mode": [rows[i]["first_mode"] for i in idx],
            "defect": [found[i]["defect"] for i in idx],
            "band": [found[i]["band"] for i in idx]}.items()}
        stat = {k: (float(np.mean(v)), float(np.std(v))) if len(v) else (np.nan, np.nan)
                for k, v in cols.items()}
        stats.append(stat)
        lines.append(f"{rate:<9g} {len(idx):<5d} " + "  ".join(
            f"{stat[k][0]:.4g}+-{stat[k][1]:.2g}".ljust(13) for k in ("strain", "mode", "defect", "band")))
    # trend: least-squares slope of the defect against log10(rate) over all runs with an onset
    ok = [i for i, f in enumerate(found) if np.isfinite(f["defect"])]
    x = np.log10([rows[i]["point"]["protocol.rate"] for i in ok])
    if len(set(x)) >= 2:
        y = [found[i]["defect"] for i in ok]
        if len(ok) > 3:
            (slope, _), cov = np.polyfit(x, y, 1, cov=True)
            err = float(np.sqrt(cov[0, 0]))
        else:
            slope, err = float(np.polyfit(x, y, 1)[0]), float("nan")
        lines.append(f"trend: d(defect)/d(log10 rate) = {slope:.3f} +- {err:.3f} ({len(ok)} runs)")
    text = "\n".join(lines)
    print(text)
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    (common.OUTPUT / "defects_vs_rate.txt").write_text(text + "\n")

    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    rate_arr = np.array(rates)
    for ax, key, label in zip(axes[0], ("defect", "band", "mode"),
                              ("defect measure (std/mean local wavelength)",
                               "band width (std n / peak n)", "first-generation mode n")):
        for r, f in zip(rows, found):
            value = r["first_mode"] if key == "mode" else f[key]
            if value is not None and np.isfinite(value):
                ax.plot(r["point"]["protocol.rate"], value, "o", color="0.6", ms=3)
        mean = np.array([s[key][0] for s in stats])
        std = np.array([s[key][1] for s in stats])
        ax.errorbar(rate_arr, mean, yerr=std, fmt="s-", color="C0", capsize=3, label="mean +- std")
        ax.set_xscale("log")
        ax.set_xlabel("rate (strain per unit time)")
        ax.set_ylabel(label)
    axes[0, 2].axhline(rows[0]["linear_mode"] or np.nan, color="0.5", ls=":", label="linear n_c")
    axes[0, 2].legend(fontsize=7)
    axes[0, 0].set_title(f"N={m.N}, J={m.J:g}, V={m.V1:g},{m.V2:g},{m.V3:g}, {len(seeds)} seed(s)",
                         fontsize=9)
    chosen = [(rates[0], "C0"), (rates[-1], "C3")]
    for rate, color in chosen:
        i = next((i for i, r in enumerate(rows) if r["point"]["protocol.rate"] == rate
                  and r["point"]["noise.seed"] == seeds[0]), None)
        if i is None or found[i]["outer"] is None:
            continue
        outer, label = found[i]["outer"], f"rate {rate:g}: s={rows[i]['first_strain']:.4f}"
        u, _ = radial_displacement(outer)
        index = np.arange(len(u))
        axes[1, 0].plot(index, u / np.max(np.abs(u)), "-", color=color, lw=0.8, label=label)
        axes[1, 1].plot(index, local_mode_number(outer), "-", color=color, lw=0.8,
                        label=f"{label}, n={rows[i]['first_mode']}, defect={found[i]['defect']:.2f}")
        theta = 2 * np.pi * index / len(u)
        axes[1, 2].plot(np.cos(theta) * (1 + 0.25 * u / np.max(np.abs(u)) + (color == "C3") * 0.7),
                        np.sin(theta) * (1 + 0.25 * u / np.max(np.abs(u)) + (color == "C3") * 0.7),
                        "-", color=color, lw=0.7, label=f"rate {rate:g}")
    axes[1, 0].set_xlabel("particle i (outer chain)")
    axes[1, 0].set_ylabel("radial displacement / max")
    axes[1, 1].set_xlabel("particle i (outer chain)")
    axes[1, 1].set_ylabel("local mode number")
    axes[1, 2].set_aspect("equal")
    axes[1, 2].axis("off")
    axes[1, 2].set_title("outer chain at the first generation\n(radial displacement normalized, "
                         "fast rate drawn outside)", fontsize=8)
    for ax in axes[1]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    plotting.save(fig, "defects_vs_rate.png", args)
    clock.done(None)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
