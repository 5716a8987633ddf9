"""Fig. 5 and its inset under the paper's protocol: Numerical Recipes' CG at delta = 1e-5, read by the paper's detector.

Every run is ``protocol.kind = "paper_cg"`` (mdwrinkle.protocols.paper_cg.numerical_recipes:
frprmn with linmin, ITMAX = 200 and "continue" at the cap, no kicks) read with
``events.detector = "prominence"`` (a peak that stands out of the spectrum and
grew in each of the last four intervals of 1e-3 strain, from s = 0.01 on).  Beside it, the
amplitude reading of the same run (the first report whose dominant outer mode
exceeds onset_fraction a3 = 0.003, from observables.csv).

Two readings of the model:

* the default finite-mode reading of the paper_cg protocol (systems/paper_cg.toml: bond
  normals, V = 50, 2, 1, N = 200) at J where the circle goes unstable before
  s = 0.3 (J = 0.002 .. 0.1: s_c = 0.040 .. 0.283);
* the inset's finite-mode reading (systems/fig5_inset_finite_mode.toml: N = 600,
  J = 0.5, V = 50, 50, 3; s_c = 0.254, n_c = 26 against the inset's n ~ 27).

For each run, against J: the linear s_c and n_c, the first onset (prominence)
and its mode n1, the amplitude onset, the second onset and its mode, the
breakdown (crossing or winding), the gap from the first onset to what ends it,
the steps that reached ITMAX, and the inset's ratio: the power of the peak just
after an event over the peak just before it (summary.json ``power_ratio``),
for the second generation if there is one, else for the breakdown, and
(``ratio_1st``) the peak power of that event over the first generation's peak
at its onset, the inset's comparison; and the first generation read as a band:
its power-weighted centroid c1 (analysis/lib/bands.py).  Power-law
fits s1 ~ J^beta1 and s2 ~ J^beta2 over the default reading at each (ftol, delta),
and of the first generation's wavelength lambda1 = 2 pi R1 / c1 ~ J^x (REPORT's
C2; R1 the outer radius the run measured at the event), beside the same fit of
the peak mode n1, which can hop between two near-equal peaks of the band.
The inset picture is drawn from the spectra recorded around the second
generation (or the breakdown) of the run named in the figure.

    .venv/bin/python -m analysis.fig5_paper_cg --tiny              # seconds (the tests)
    .venv/bin/python -m analysis.fig5_paper_cg --quick --workers 2  # 6 J at 1e-5 (3 J at 2 ftol, 3 deltas)
    .venv/bin/python -m analysis.fig5_paper_cg --workers 2          # 7 J x 3 ftol at 1e-5, 1e-4/1e-3 trend, inset

Writes OUTPUT/fig5_paper_cg.txt (the table), fig5_paper_cg.png (onsets against J)
and fig5_paper_cg_inset.png (``--out``, default analysis/output/).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from analysis.lib import common, fits, paths, plotting
from analysis.lib.bands import first_generation_band
from analysis.lib.tables import fmt_spec
from mdwrinkle.config.schema import load_system
from mdwrinkle.runner.summary import RunSummary

#: The paper's detector, as a system change.
PROMINENCE = {"detector": "prominence"}


def setups(args):
    """[(name, base system, points)]: sweeps of (J or nothing) x ftol x delta."""
    default = load_system(paths.ROOT / "systems" / "paper_cg.toml").replace(
        protocol={"max_strain": 0.3}, events=PROMINENCE)
    inset = load_system(paths.ROOT / "systems" / "fig5_inset_finite_mode.toml").replace(
        protocol={"kind": "paper_cg", "max_strain": 0.3, "report_every": 100,
                  "trajectory_every": 1000, "checkpoint_every": 2000},
        noise={"symmetry_breaking": "auto"}, events=PROMINENCE)
    if args.tiny:
        tiny = default.replace(model={"N": 64, "R0": 5.0}, protocol={
            "delta": 1e-4, "max_strain": 0.1, "report_every": 10, "trajectory_every": 1000,
            "checkpoint_every": 1000}, events={"rise_interval": 1e-3})
        return [("default", tiny, grid([0.003, 0.005], [1e-8], [1e-4])), ("inset", None, [])]
    if args.quick:
        return [("default", default, grid(QUICK_C2_J, [1e-10], [1e-5])
                 + grid([0.005, 0.02, 0.05], [1e-8], [1e-5])
                 + grid([0.005, 0.02, 0.05], [1e-10], [1e-4, 1e-3])),
                ("inset", inset, [{"protocol.ftol": 1e-10, "protocol.delta": 1e-4}])]
    js = [0.002, 0.005, 0.01, 0.02, 0.035, 0.05, 0.1]
    return [("default", default, grid(js, [1e-10, 1e-8, 1e-6], [1e-5]) + grid(js, [1e-10], [1e-4, 1e-3])),
            ("inset", inset, [{"protocol.ftol": f, "protocol.delta": 1e-5} for f in (1e-10, 1e-8)])]


#: The J of --quick at ftol 1e-10, delta = 1e-5: those of REPORT's table and C2 fit.
QUICK_C2_J = [0.002, 0.005, 0.01, 0.02, 0.035, 0.05]


def grid(js, ftols, deltas) -> list[dict]:
    return [{"model.J": j, "protocol.ftol": f, "protocol.delta": d}
            for f in ftols for d in deltas for j in js]


def amplitude_onset(folder: Path, threshold: float) -> tuple[float | None, int | None]:
    """First recorded state whose dominant outer mode exceeds ``threshold`` (observables.csv)."""
    with open(folder / "observables.csv") as handle:
        for row in csv.DictReader(line for line in handle if not line.startswith("#")):
            if float(row["outer_amplitude"]) > threshold:
                return float(row["strain"]), int(row["outer_mode"])
    return None, None


def reading(row: dict) -> dict:
    """What one run says (from its folder)."""
    folder = Path(row["folder"])
    summary = RunSummary.read(folder)
    p = summary.parameters
    events = summary.events
    first, second, down = (events.get(k) for k in ("first_generation", "second_generation", "breakdown"))
    amp_strain, amp_mode = amplitude_onset(folder, p["events"]["onset_fraction"] * p["model"]["a3"])
    ender = second if second is not None else down
    band = first_generation_band(folder) if first is not None else None
    inset_event = "second_generation" if second is not None else "breakdown" if down else None
    return {
        "J": p["model"]["J"], "N": p["model"]["N"], "ftol": p["protocol"]["ftol"],
        "delta": p["protocol"]["delta"],
        "s_c": summary.linear_stability.get("onset_strain"), "n_c": summary.linear_stability.get("mode"),
        "s1": None if first is None else first["strain"], "n1": None if first is None else first.get("mode"),
        "s1_amp": amp_strain, "n1_amp": amp_mode,
        "s2": None if second is None else second["strain"], "n2": None if second is None else second["mode"],
        "breakdown": None if down is None else down["strain"],
        "kind": None if down is None else down.get("kind", down.get("relaxation")),
        "gap": None if first is None or ender is None else ender["strain"] - first["strain"],
        "ratio": None if inset_event is None else events[inset_event].get("power_ratio"),
        "ratio_of": inset_event, "at_itmax": summary.stepper.get("steps_at_itmax"),
        "ratio_first": peak_power_ratio(ender, first),
        "wall": row.get("wall_seconds"), "folder": str(folder),
        "c1": None if band is None else band.centroid,
        "lambda1": None if band is None else first["wavelength"] * first["mode"] / band.centroid,
        "lambda1_peak": None if first is None else first["wavelength"],
    }


def peak_power_ratio(later: dict | None, earlier: dict | None) -> float | None:
    """The dominant shape peak's power at ``later`` over that at ``earlier`` (their
    ``spectrum_after``): for the event that ends a first generation over the first
    generation at its onset, the inset's comparison of the two generations."""
    if later is None or earlier is None or "spectrum_after" not in later or "spectrum_after" not in earlier:
        return None
    low = float(np.max(earlier["spectrum_after"][2:]))
    return float(np.max(later["spectrum_after"][2:])) / low if low > 0 else None


def fmt(value, spec) -> str:
    """``value`` in ``spec``, ``-`` where there is none (None or NaN)."""
    return fmt_spec(value, spec)


TABLE_HEADER = ("J       N    ftol    delta   s_c     n_c  s1      n1   s1_amp  n1a  s2      n2   "
                "breakdown kind      gap      ratio     of   itmax  wall_s  ratio_1st c1")


def table_line(r: dict) -> str:
    of = {"second_generation": "2nd", "breakdown": "bd", None: "-"}[r["ratio_of"]]
    return (f"{r['J']:<7g} {r['N']:<4d} {r['ftol']:<7.0e} {r['delta']:<7.0e} {fmt(r['s_c'], '<7.4f')} "
            f"{fmt(r['n_c'], '<4d')} {fmt(r['s1'], '<7.4f')} {fmt(r['n1'], '<4d')} "
            f"{fmt(r['s1_amp'], '<7.4f')} {fmt(r['n1_amp'], '<4d')} {fmt(r['s2'], '<7.4f')} "
            f"{fmt(r['n2'], '<4d')} {fmt(r['breakdown'], '<9.5f')} {fmt(r['kind'], '<9s')} "
            f"{fmt(r['gap'], '<8.5f')} {fmt(r['ratio'], '<9.2e')} {of:<4s} "
            f"{fmt(r['at_itmax'], '<6d')} {fmt(r['wall'], '<7.1f')} {fmt(r['ratio_first'], '<9.2e')} "
            f"{fmt(r['c1'], '.2f')}")


def exponents(rows: list[dict]) -> list[str]:
    """s1 ~ J^beta1 and s2 ~ J^beta2 at each (ftol, delta) of the default reading."""
    lines = []
    for key in sorted({(r["ftol"], r["delta"]) for r in rows}):
        group = [r for r in rows if (r["ftol"], r["delta"]) == key]
        parts = []
        for name, label in (("s1", "s1"), ("s2", "s2"), ("lambda1", "lambda1 (band centroid)"),
                            ("lambda1_peak", "lambda1 (peak mode)")):
            pts = [(r["J"], r[name]) for r in group if r[name]]
            if len(pts) >= 2:
                beta, err, _ = fits.fit_power(*zip(*pts))
                parts.append(f"{label} ~ J^{beta:.3f} +- {err:.3f} ({len(pts)} J)")
            else:
                parts.append(f"{name}: {len(pts)} point(s), no fit")
        lines.append(f"ftol {key[0]:g}, delta {key[1]:g}: " + "; ".join(parts))
    return lines


def inset_figure(r: dict, args):
    """The spectra just before and just after the event of ``r["ratio_of"]``, on a log scale."""
    plt = plotting.pyplot()
    event = RunSummary.read(r["folder"]).events[r["ratio_of"]]
    fig, ax = plt.subplots(figsize=(6, 4))
    after = np.array(event["spectrum_after"])
    modes = np.arange(len(after))
    if "spectrum_before" in event:
        before = np.array(event["spectrum_before"])
        ax.semilogy(modes[2:], before[2:], label=f"just before (peak n = {event['peak_mode_before']})")
    ax.semilogy(modes[2:], after[2:], label=f"at the {r['ratio_of'].replace('_', ' ')} (s = {event['strain']:.5f})")
    ax.set_xlabel("mode n")
    ax.set_ylabel("power of the outer radial displacement")
    ratio = event.get("power_ratio")
    ax.set_title(f"paper_cg, J = {r['J']:g}, N = {r['N']}, ftol {r['ftol']:g}, delta {r['delta']:g}: "
                 f"peak power ratio {fmt(ratio, '.2e')}", fontsize=8)
    ax.legend(fontsize=8)
    fig.tight_layout()
    plotting.save(fig, "fig5_paper_cg_inset.png", args)


def onsets_figure(rows: list[dict], args):
    plt = plotting.pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for (ftol, delta), marker in zip(sorted({(r["ftol"], r["delta"]) for r in rows}), "osd^v<>p"):
        group = sorted((r for r in rows if (r["ftol"], r["delta"]) == (ftol, delta)), key=lambda r: r["J"])
        label = f"ftol {ftol:g}, delta {delta:g}"
        for name, fill in (("s1", "full"), ("s2", "none"), ("breakdown", "none")):
            pts = [(r["J"], r[name]) for r in group if r[name]]
            if pts:
                ax.loglog(*zip(*pts), marker=marker, fillstyle=fill, linestyle="",
                          label=f"{name} {label}" if name != "breakdown" else None,
                          color="k" if name == "breakdown" else None)
    lin = sorted({(r["J"], r["s_c"]) for r in rows if r["s_c"]})
    if lin:
        ax.loglog(*zip(*lin), "-", color="gray", label="linear s_c")
    ax.set_xlabel("J")
    ax.set_ylabel("strain")
    ax.set_title("paper_cg (NR frprmn/linmin), prominence detector; black: breakdown", fontsize=8)
    ax.legend(fontsize=6)
    fig.tight_layout()
    plotting.save(fig, "fig5_paper_cg.png", args)


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("analysis.fig5_paper_cg", args)
    results = {}
    for name, base, points in setups(args):
        if not points:
            continue
        rows = common.run(f"fig5_paper_cg_{name}_{common.mode_name(args)}", base, points, args)
        results[name] = [reading(row) for row in rows]
    lines = ["paper_cg (NR frprmn, linmin, ITMAX 200 and continue, no kicks), detector 'prominence'; "
             "s1_amp/n1a: amplitude reading (0.01 a3) of the same run; ratio: peak power after / before "
             "the event named in 'of' (2nd: second generation, bd: breakdown); itmax: steps at ITMAX; "
             "ratio_1st: peak power of that event over the first generation's peak at its onset"]
    for name, rows in results.items():
        lines += ["", f"{name} reading", TABLE_HEADER, *map(table_line, rows)]
        if name == "default":
            lines += exponents(rows)
    text = "\n".join(lines)
    print(text)
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    (common.OUTPUT / "fig5_paper_cg.txt").write_text(text + "\n")
    every = [r for rows in results.values() for r in rows]
    onsets_figure(results["default"], args)
    pictured = [r for r in every if r["ratio_of"] and r["ratio"]]
    if pictured:
        # the run at the paper's delta with the tightest ftol, second generation first
        inset_figure(min(pictured, key=lambda r: (r["ratio_of"] != "second_generation", r["delta"],
                                                  r["ftol"], -r["N"])), args)
    clock.done(None)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
