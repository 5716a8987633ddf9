"""Fig. 5 inset under a finite shrink rate (claim C3).

The paper's inset (N = 600, J = 0.5, other constants as Fig. 5) shows the
outer chain's Fourier power spectrum "shortly before and immediately after
the formation of second generation wrinkles"; the first-generation peak
(n ~ 27) "has been scaled by 10^7 for clarity", i.e. the peak after the
second generation is about 10^7 times the first-generation peak before it.

Reading: systems/fig5_inset_finite_mode.toml (bond normals, V = 50, 50, 3,
N = 600, J = 0.5: linear stability s_c = 0.254, n_c = 26, the finite-mode
reading closest to the paper's n ~ 27; the literal reading goes unstable in
the zigzag n = 300) with ``protocol.kind = "finite_rate"`` (scheme "auto").
The script checks the onset with :func:`mdwrinkle.theory.stability.linear_onset`.

Rates.  At N = 600 the breathing mode (n = 0) of the stiff rings relaxes
slowly (Hessian eigenvalue 0.011: time 91), so the rings lag the shrink by
about ``rate * 91`` of strain: at 1e-3 the circle is still stable at
s = 0.4 and nothing happens.  The chosen rate is **1e-5** (lag 0.001, 80 s
of wall time): the slowest affordable, whose first-generation mode is the
closest to the paper's n ~ 27 (time step 0.25, see ``FIXED_DT``; 1e-4 is run for comparison; the mode falls
toward n_c = 26 as the rate falls, and the quasi-static limit collapses at
onset, REPORT.md).

For each rate the spectra drawn are: the last recorded state before the
first generation, the first generation (the first state past the
threshold), and the last state (the breakdown, or max_strain); if a second
generation is recorded, the states just before and at it too.  Printed:
each spectrum's peak (``<rate>: <label> at s = ...: peak n = ..., power
...``) and the power ratios of the peaks.

    .venv/bin/python -m analysis.inset_rate --quick --workers 1   # rates 1e-5, 1e-4: ~2 min
    .venv/bin/python -m analysis.inset_rate --workers 1           # + 3e-6 and 3e-4, finer looks

Writes analysis/output/inset_rate.png and inset_rate.txt.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.lib import common, paths, plotting, readings
from mdwrinkle.config.schema import load_system
from mdwrinkle.detect.spectra import FIRST_SHAPE_MODE
from mdwrinkle.theory.stability import linear_onset

#: The paper's ratio of the peak after the second generation to the
#: first-generation peak before it (Fig. 5 caption: "scaled by 10^7").
PAPER_RATIO = 1e7

#: The rate whose spectra stand for the inset (see the module docstring).
CHOSEN_RATE = 1e-5

#: Time step of the linearly implicit scheme.  The automatic one (0.52 here,
#: set by the circle's fastest growth rate at max_strain) fails in the fold
#: after the first generation at rate 1e-5 ("I + dt H is not positive
#: definite ... fastest growth rate reached 1", s = 0.2804): the fold grows
#: faster than any mode of the circle.  0.25 gets through it to the breakdown.
FIXED_DT = 0.25


def setups(args):
    """(base system, rates, chosen rate)."""
    base = load_system(paths.ROOT / "systems" / "fig5_inset_finite_mode.toml")
    protocol = {"kind": "finite_rate", "scheme": "auto", "dt": FIXED_DT, "delta": 2.5e-4,
                "max_strain": 0.36, "report_every": 1, "trajectory_every": 100,
                "checkpoint_every": 400}
    if args.tiny:  # N = 60, R0 = 1.5, J = 0.05: linear s_c = 0.110, n_c = 9
        base = base.replace(model={"N": 60, "R0": 1.5, "J": 0.05},
                            protocol={**protocol, "dt": 0.0, "delta": 5e-4, "max_strain": 0.3})
        return base, [1e-3], 1e-3
    base = base.replace(protocol=protocol)
    if args.quick:
        return base, [CHOSEN_RATE, 1e-4], CHOSEN_RATE
    return base.replace(protocol={"delta": 1e-4}), [3e-6, CHOSEN_RATE, 1e-4, 3e-4], CHOSEN_RATE


def pick(strains, target, before):
    """Index of the last row strictly before (or the first at/after) ``target``."""
    if before:
        idx = np.nonzero(strains < target - 1e-12)[0]
        return int(idx[-1]) if len(idx) else 0
    idx = np.nonzero(strains >= target - 1e-12)[0]
    return int(idx[0]) if len(idx) else len(strains) - 1


def peak(power: np.ndarray) -> int:
    """The peak mode among n >= 2."""
    return FIRST_SHAPE_MODE + int(np.argmax(power[FIRST_SHAPE_MODE:]))


def chosen_rows(row: dict, strains: np.ndarray) -> list[tuple[int, str]]:
    """(spectra row, label) of the states drawn for one run."""
    chosen = []
    if row["first_strain"] is not None:
        chosen += [(pick(strains, row["first_strain"], True), "before first gen."),
                   (pick(strains, row["first_strain"], False), "at first gen.")]
    if row["second_strain"] is not None:
        chosen += [(pick(strains, row["second_strain"], True), "before second gen."),
                   (pick(strains, row["second_strain"], False), "at second gen.")]
    chosen.append((len(strains) - 1, "last state" + (" (breakdown)" if row["breakdown_strain"] else "")))
    out, seen = [], set()
    for i, label in chosen:
        if i not in seen:
            seen.add(i)
            out.append((i, label))
    return out


def short(strain) -> str:
    """A strain for a title: 4 decimals, or None."""
    return "None" if strain is None else f"{strain:.4f}"


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("analysis.inset_rate", args)
    plt = plotting.pyplot()
    base, rates, chosen_rate = setups(args)
    m = base.model
    prediction = linear_onset(m, base.protocol.max_strain)
    lines = [f"system: N={m.N} R0={m.R0:g} a3={m.a3:g} J={m.J:g} V={m.V1:g},{m.V2:g},{m.V3:g} "
             f"{m.bending}, finite_rate (scheme {base.protocol.scheme}), look every "
             f"{base.protocol.delta:g} of strain",
             f"linear_onset: s_c = {prediction.onset_strain}, n_c = {prediction.mode}"]
    if prediction.onset_strain is None:
        lines.append("linear_onset: the circle stays stable up to max_strain")
    rows = common.run(f"inset_rate_{common.mode_name(args)}", base,
                      [{"protocol.rate": r} for r in rates], args)
    fig, axes = plt.subplots(1, len(rates) + 1, figsize=(5.2 * (len(rates) + 1), 4.2), squeeze=False)
    axes = axes[0]
    for ax, rate, row in zip(axes, rates, rows):
        folder = Path(row["folder"])
        with np.load(folder / "spectra.npz") as data:
            n, strains, outer = data["mode"], data["strain"], data["outer"]
        lines.append(f"{rate:g}: first generation s = {row['first_strain']}, n = {row['first_mode']}; "
                     f"second generation s = {row['second_strain']}, n = {row['second_mode']}; "
                     f"breakdown s = {row['breakdown_strain']}")
        picked = chosen_rows(row, strains)
        powers = {}
        for i, label in picked:
            k = peak(outer[i])
            powers[label] = outer[i, k]
            ax.semilogy(n[FIRST_SHAPE_MODE:], outer[i, FIRST_SHAPE_MODE:], "-", lw=1,
                        label=f"{label}, s = {strains[i]:.4f} (peak n = {k})")
            lines.append(f"{rate:g}: {label} at s = {strains[i]:.5f}: peak n = {k}, power {outer[i, k]:.3g}")
        before = powers.get("before first gen.")
        if row["second_strain"] is not None:
            ratio = powers["at second gen."] / powers["before second gen."]
            lines.append(f"{rate:g}: ratio peak at second gen. / before second gen. = {ratio:.3g} "
                         f"(paper: {PAPER_RATIO:.0e})")
        else:
            lines.append(f"{rate:g}: no second generation up to s = {strains[-1]:.4f}")
        if before:
            for label in ("at first gen.", next(lb for _, lb in picked if lb.startswith("last"))):
                lines.append(f"{rate:g}: ratio peak {label} / before first gen. = "
                             f"{powers[label] / before:.3g} (paper's second-generation ratio: "
                             f"{PAPER_RATIO:.0e})")
        if prediction.mode is not None:
            ax.axvline(prediction.mode, color="0.5", ls=":", label=f"linear stability $n_c$ = {prediction.mode}")
        if m.N == 600 and m.J == 0.5:  # the paper's inset system
            ax.axvline(readings.PAPER_INSET_MODE, color="k", ls="--", lw=0.8,
                       label=f"paper's inset: first-generation peak n $\\approx$ {readings.PAPER_INSET_MODE}")
        ax.set_title(f"rate {rate:g}{' (chosen)' if rate == chosen_rate else ''}: first gen. "
                     f"s = {short(row['first_strain'])}, n = {row['first_mode']}\nsecond gen.: "
                     f"{short(row['second_strain'])}, breakdown: {short(row['breakdown_strain'])}",
                     fontsize=8)
        ax.set_xlabel("shape mode n")
        ax.set_ylabel("power of the outer chain's radial displacement")
        ax.set_xlim(0, min(n[-1], 4 * (prediction.mode or 30)))
        ax.legend(fontsize=6)
        # growth of the peak's power against strain
        axes[-1].semilogy(strains, outer[:, FIRST_SHAPE_MODE:].max(axis=1), "-", lw=1,
                          label=f"rate {rate:g}")
    if prediction.onset_strain is not None:
        axes[-1].axvline(prediction.onset_strain, color="0.5", ls=":", label="linear stability $s_c$")
    axes[-1].set_xlabel("strain s")
    axes[-1].set_ylabel("largest mode power (n >= 2)")
    axes[-1].set_title(f"Fig. 5 inset, finite-mode reading (bond normals): N = {m.N}, J = {m.J:g},\n"
                       f"V1, V2, V3 = {m.V1:g}, {m.V2:g}, {m.V3:g}; finite rate", fontsize=8)
    axes[-1].legend(fontsize=7)
    fig.tight_layout()
    text = "\n".join(lines)
    print(text)
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    (common.OUTPUT / "inset_rate.txt").write_text(text + "\n")
    plotting.save(fig, "inset_rate.png", args)
    clock.done(None)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
