"""Which rate the paper ran: its conjugate gradients against the finite-rate series (claim C5).

The paper shrinks a2 by delta = 1e-5 of a2_0 per step and then relaxes with
Numerical Recipes' conjugate gradients (``frprmn``).  ``protocol.kind =
"paper_cg"`` is that loop (Polak-Ribiere CG in NumPy, stopped by frprmn's
rule ``2 |F_new - F_old| <= ftol (|F_new| + |F_old| + 1e-10)``).  Near a
saddle that rule stops long before the minimum, so the loop behaves like a
finite rate; this script names the rate.

System: the base finite-mode system (mdwrinkle/systems/default.toml: N = 200,
R0 = 15, a3 = 0.3, V = 50, 2, 1, J = 0.01, bond normals; linear s_c = 0.0892,
n_c = 33), symmetry broken by the initial noise only
(``noise.symmetry_breaking = "initial"``, the paper's round-off; no kicks).

Cost.  delta = 1e-5 means 10^4 steps to the onset, and the collapse step near
the saddle costs ~10^5 CG iterations (~100 s at N = 200): too slow for 2
cores.  So the runs use a coarse delta (--quick: 1e-3 at three ftol values,
and 5e-4 at ftol 1e-8, the cheapest) and the rest is extrapolated:

1. **CG iterations per step on the circle** (before the onset) against delta,
   measured directly with :func:`mdwrinkle.model.reference.conjugate_gradient`
   (20 steps from the circular equilibrium at s = 0.05, the stepper's call),
   fitted by a power law and extrapolated to delta = 1e-5;
2. **near the saddle**: the runs' ``work`` column (CG iterations per step)
   between s_c and the collapse, and the collapse step itself;
3. **onset**: the strain where the largest mode's power first exceeds
   ``GROWTH`` times its level on the circle (median of the rows with
   s < s_c), and the mode there (the pattern that grows), for paper_cg and
   for finite-rate runs of the same system at rates over a decade; also the
   run's first-generation event (amplitude > 0.01 a3) and its breakdown;
4. **equivalent rate**: the finite rate whose growth onset equals paper_cg's
   (log-linear interpolation in the rate), and the same from the mode.

    .venv/bin/python -m analysis.paper_cg_rate --quick --workers 1   # ~6 min on one core
    .venv/bin/python -m analysis.paper_cg_rate --workers 1           # + delta 2.5e-4, 4 ftols

Writes analysis/output/paper_cg_rate.png and paper_cg_rate.txt.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from analysis.lib import common, fits, paths, plotting, readings
from analysis.lib.tables import fmt_spec
from mdwrinkle.model import reference
from mdwrinkle.model.geometry import ring, seeded_noise
from mdwrinkle.config.schema import load_system
from mdwrinkle.detect.spectra import FIRST_SHAPE_MODE
from mdwrinkle.theory.stability import circular_equilibrium, linear_onset

#: Power over the circle's level that marks the growth onset (amplitude x 5.5):
#: low enough that paper_cg's pattern (n = 52 grows ~x100 in power before the
#: collapse step at ftol 1e-10) is caught before it collapses.
GROWTH = 30.0

#: The paper's shrink step.
PAPER_DELTA = readings.PAPER_DELTA

#: Strain of the circle the per-step CG cost is measured on (below s_c = 0.089).
CIRCLE_STRAIN = 0.05

#: Steps of the per-step CG cost measurement.
CIRCLE_STEPS = 20


def setups(args):
    """(base, cg points, finite rates, deltas of the circle cost, ftols of the circle cost)."""
    base = load_system(paths.ROOT / "mdwrinkle" / "systems" / "default.toml")
    protocol = {"max_strain": 0.2, "report_every": 1, "trajectory_every": 100,
                "checkpoint_every": 200}
    noise = {"symmetry_breaking": "initial"}
    if args.tiny:  # N = 60, base lattice spacing: linear s_c = 0.100, n_c = 14
        base = base.replace(model={"N": 60, "R0": 4.5}, protocol=protocol, noise=noise)
        cg = [{"protocol.ftol": 1e-8, "protocol.delta": 2e-3}]
        return base, cg, [3e-4, 3e-3], [2e-3, 1e-3], [1e-8]
    base = base.replace(protocol=protocol, noise=noise)
    cg = [{"protocol.ftol": f, "protocol.delta": 1e-3} for f in (1e-8, 1e-10, 1e-12)]
    cg.append({"protocol.ftol": 1e-8, "protocol.delta": 5e-4})
    rates = [3e-5, 5e-5, 1e-4, 2e-4, 3e-4]
    deltas = [1e-3, 5e-4, 2.5e-4, 1.25e-4]
    ftols = [1e-8, 1e-10, 1e-12]
    if not args.quick:
        cg.append({"protocol.ftol": 1e-10, "protocol.delta": 2.5e-4})
        cg.append({"protocol.ftol": 1e-9, "protocol.delta": 1e-3})
        rates = [2e-5, 3e-5, 5e-5, 1e-4, 2e-4, 3e-4, 1e-3]
        deltas = [1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5, 3.125e-5]
    return base, cg, rates, deltas, ftols


def circle_cost(base, delta: float, ftol: float, steps: int = CIRCLE_STEPS) -> tuple[float, float]:
    """Mean CG iterations and seconds per shrink step on the circle at CIRCLE_STRAIN.

    The start is the circular equilibrium (two regular N-gons) plus the run's
    initial noise, relaxed once; then ``steps`` steps of ``delta``, each a
    call of :func:`mdwrinkle.model.reference.conjugate_gradient` with ``ftol`` from
    the previous state, as :class:`mdwrinkle.protocols.paper_cg.stepper.PaperCGStepper` does.
    """
    model = base.model
    r1, r2 = circular_equilibrium(model, CIRCLE_STRAIN)
    x = np.vstack((ring(r1, model.N), ring(r2, model.N)))
    x = x + seeded_noise(2 * model.N, base.noise.amplitude, base.noise.seed, draw=0)
    x = reference.conjugate_gradient(x, model, model.a2_at(CIRCLE_STRAIN), ftol=ftol).positions
    iterations, started = 0, time.perf_counter()
    for k in range(1, steps + 1):
        result = reference.conjugate_gradient(x, model, model.a2_at(CIRCLE_STRAIN + k * delta),
                                              ftol=ftol)
        x, iterations = result.positions, iterations + result.iterations
    return iterations / steps, (time.perf_counter() - started) / steps


def growth_onset(folder: Path, s_c: float) -> tuple[float | None, int | None, float]:
    """(strain, mode) where the largest power (n >= 2) first exceeds GROWTH x its circle level.

    The circle level is the median of that power over the rows with ``0 < s < s_c``.
    Returns (None, None, level) if it never does.
    """
    with np.load(folder / "spectra.npz") as data:
        strains, outer = data["strain"], data["outer"][:, FIRST_SHAPE_MODE:]
    top = outer.max(axis=1)
    circle = (strains > 0) & (strains < s_c)
    level = float(np.median(top[circle]))
    above = np.nonzero((strains >= s_c) & (top > GROWTH * level))[0]
    if not len(above):
        return None, None, level
    i = int(above[0])
    return float(strains[i]), FIRST_SHAPE_MODE + int(np.argmax(outer[i])), level


def work_column(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """(strain, work) of the rows of observables.csv (work = CG iterations of the step)."""
    data = np.genfromtxt(folder / "observables.csv", delimiter=",", names=True, comments="#")
    return np.atleast_1d(data["strain"]), np.atleast_1d(data["work"])


def equivalent_rate(rates, values, target) -> float | None:
    """The rate where ``values`` (monotone in log rate) reaches ``target`` (log-linear
    interpolation between the bracketing rates; None outside the range)."""
    pairs = [(r, v) for r, v in zip(rates, values) if v is not None and np.isfinite(v)]
    if target is None or len(pairs) < 2:
        return None
    r, v = np.log10([p[0] for p in pairs]), np.array([p[1] for p in pairs], float)
    for i in range(len(v) - 1):
        lo, hi = sorted((v[i], v[i + 1]))
        if lo <= target <= hi and v[i] != v[i + 1]:
            return float(10 ** (r[i] + (target - v[i]) * (r[i + 1] - r[i]) / (v[i + 1] - v[i])))
    return None


def fmt(value, spec=".4f") -> str:
    """``value`` in ``spec``, ``None`` where there is none (None or NaN)."""
    return fmt_spec(value, spec, missing="None")


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("analysis.paper_cg_rate", args)
    plt = plotting.pyplot()
    base, cg_points, rates, deltas, ftols = setups(args)
    m = base.model
    prediction = linear_onset(m, base.protocol.max_strain)
    s_c = prediction.onset_strain
    lines = [f"system: N={m.N} R0={m.R0:g} a3={m.a3:g} J={m.J:g} V={m.V1:g},{m.V2:g},{m.V3:g} "
             f"{m.bending}; symmetry breaking: {base.noise.symmetry_breaking}; linear s_c = "
             f"{s_c:.4f}, n_c = {prediction.mode}; growth onset: power > {GROWTH:g} x circle level"]

    # 1. CG iterations per step on the circle against delta
    lines.append(f"1. CG per step on the circle (s = {CIRCLE_STRAIN}, {CIRCLE_STEPS} steps)")
    lines.append("ftol      delta      iterations/step  seconds/step")
    cost = {}
    for ftol in ftols:
        for delta in deltas:
            cost[ftol, delta] = circle_cost(base, delta, ftol)
            lines.append(f"{ftol:<9g} {delta:<10g} {cost[ftol, delta][0]:<16.2f} "
                         f"{cost[ftol, delta][1]:.4f}")
    extrapolated = {}
    for ftol in ftols:
        its = [cost[ftol, d][0] for d in deltas]
        secs = [cost[ftol, d][1] / max(cost[ftol, d][0], 1) for d in deltas]
        if min(its) > 0:
            beta, err, amp = fits.fit_power(deltas, its)
            at = max(1.0, amp * PAPER_DELTA ** beta)  # a CG call does at least one iteration
        else:
            beta, err, at = float("nan"), float("nan"), 0.0
        per_iteration = float(np.median(secs))
        steps = (s_c or 0.0) / PAPER_DELTA
        extrapolated[ftol] = at
        lines.append(f"ftol {ftol:g}: iterations/step ~ delta^{beta:.3f} +- {err:.3f}; at delta = "
                     f"{PAPER_DELTA:g}: {at:.2f} per step; {steps:.0f} steps to s_c: "
                     f"{steps * at * per_iteration:.0f} s ({per_iteration * 1e3:.3f} ms per iteration)")

    # 2-3. paper_cg runs
    cg_rows = common.run(f"paper_cg_{common.mode_name(args)}", base.replace(protocol={"kind": "paper_cg"}),
                         cg_points, args)
    lines.append("2-3. paper_cg runs")
    lines.append("ftol      delta     grow_strain  grow_mode  first_strain  first_mode  breakdown  "
                 "work<s_c  work(s_c..)  max_work  wall_s")
    cg_results = []
    for point, row in zip(cg_points, cg_rows):
        folder = Path(row["folder"])
        grow, mode, _ = growth_onset(folder, s_c)
        strain, work = work_column(folder)
        before = work[(strain > 0) & (strain < s_c)]
        after = work[strain >= s_c]
        cg_results.append({"grow": grow, "mode": mode, "row": row, "point": point,
                           "strain": strain, "work": work})
        lines.append(f"{point['protocol.ftol']:<9g} {point['protocol.delta']:<9g} {fmt(grow):<12} "
                     f"{mode!s:<10} {fmt(row['first_strain']):<13} {row['first_mode']!s:<11} "
                     f"{fmt(row['breakdown_strain']):<10} {np.median(before):<9.0f} "
                     f"{(np.median(after) if len(after) else float('nan')):<12.0f} "
                     f"{work.max():<9.0f} {fmt(row['wall_seconds'], '.1f')}")
        with np.load(folder / "spectra.npz") as data:
            last = [i for i, st in enumerate(data["strain"]) if row["breakdown_strain"] is None
                    or st < row["breakdown_strain"] - 1e-12]
            if last:
                i = last[-1]
                k = FIRST_SHAPE_MODE + int(np.argmax(data["outer"][i, FIRST_SHAPE_MODE:]))
                lines.append(f"    last state before the breakdown: s = {data['strain'][i]:.4f}, "
                             f"peak n = {k}, power {data['outer'][i, k]:.3g}")
        if row["message"]:
            lines.append(f"    {row['message']}")

    # finite-rate series on the same system
    fr_base = base.replace(protocol={"kind": "finite_rate", "scheme": "auto", "dt": 0.0,
                                     "delta": 5e-4})
    fr_rows = common.run(f"paper_cg_finite_rate_{common.mode_name(args)}", fr_base,
                         [{"protocol.rate": r} for r in rates], args)
    lines.append("finite-rate series (same system, look every 5e-4)")
    lines.append("rate      grow_strain  grow_mode  first_strain  first_mode  breakdown")
    fr_grow, fr_mode = [], []
    for rate, row in zip(rates, fr_rows):
        grow, mode, _ = growth_onset(Path(row["folder"]), s_c)
        fr_grow.append(grow)
        fr_mode.append(mode)
        lines.append(f"{rate:<9g} {fmt(grow):<12} {mode!s:<10} {fmt(row['first_strain']):<13} "
                     f"{row['first_mode']!s:<11} {fmt(row['breakdown_strain'])}")

    # 4. equivalent rates
    lines.append("4. equivalent finite rate of each paper_cg run")
    for res in cg_results:
        by_strain = equivalent_rate(rates, fr_grow, res["grow"])
        by_mode = equivalent_rate(rates, fr_mode, res["mode"])
        by_first = equivalent_rate(rates, [r["first_strain"] for r in fr_rows],
                                   res["row"]["first_strain"])
        res["rate"] = by_strain
        p = res["point"]
        lines.append(f"ftol {p['protocol.ftol']:g}, delta {p['protocol.delta']:g}: from the growth "
                     f"strain {fmt(by_strain, '.3g')}, from the mode {fmt(by_mode, '.3g')}, from the "
                     f"first-generation strain {fmt(by_first, '.3g')} "
                     f"(None: outside the rates {rates[0]:g} .. {rates[-1]:g})")
    text = "\n".join(lines)
    print(text)
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    (common.OUTPUT / "paper_cg_rate.txt").write_text(text + "\n")

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for k, ftol in enumerate(ftols):
        axes[0].loglog(deltas, [max(cost[ftol, d][0], 1e-2) for d in deltas], "o-", color=f"C{k}",
                       label=f"ftol {ftol:g} (-> {extrapolated[ftol]:.1f} at 1e-5)")
    axes[0].axvline(PAPER_DELTA, color="0.5", ls=":")
    axes[0].set_xlabel("delta")
    axes[0].set_ylabel("CG iterations per step (circle)")
    axes[0].legend(fontsize=7)
    for k, res in enumerate(cg_results):
        p = res["point"]
        axes[1].semilogy(res["strain"], np.maximum(res["work"], 0.5), "-", lw=0.8, color=f"C{k}",
                         label=f"ftol {p['protocol.ftol']:g}, delta {p['protocol.delta']:g}")
    axes[1].axvline(s_c, color="0.5", ls=":", label="linear $s_c$")
    axes[1].set_xlabel("strain s")
    axes[1].set_ylabel("CG iterations per step (paper_cg runs)")
    axes[1].legend(fontsize=6)
    ax = axes[2]
    ax.semilogx(rates, [np.nan if g is None else g for g in fr_grow], "s-", color="k",
                label="finite rate: growth onset")
    ax.axhline(s_c, color="0.5", ls=":", label="linear $s_c$")
    for k, res in enumerate(cg_results):
        if res["grow"] is not None:
            p = res["point"]
            ax.axhline(res["grow"], color=f"C{k}", ls="--", lw=0.8,
                       label=f"paper_cg ftol {p['protocol.ftol']:g} delta {p['protocol.delta']:g}: "
                             f"n={res['mode']}")
    ax.set_xlabel("finite rate (strain per unit time)")
    ax.set_ylabel("growth-onset strain")
    ax.legend(fontsize=6)
    for axis in (axes[0], ax):
        plotting.plain_ticks(axis)
    axes[0].set_xlabel("shrink step delta")
    axes[1].set_xlabel("strain s")
    fig.suptitle("the paper's conjugate-gradient loop (Numerical Recipes' frprmn rule) against finite rates: "
                 "default system (bond normals, V1, V2, V3 = 50, 2, 1, J = 0.01)", fontsize=8)
    fig.tight_layout()
    plotting.save(fig, "paper_cg_rate.png", args)
    clock.done(None)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
