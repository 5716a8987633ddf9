"""Search for a genuine second generation under the finite-rate shrink.

For each candidate system (changes to :data:`BASE`, a finite-rate bond-normal
ring) the script

1. places the linear onset ``s_c, n_c`` (:func:`mdwrinkle.theory.stability.linear_onset`)
   and the *linear-growth prediction* of the first generation: every mode n
   of the circle grows as ``exp(-int lambda_n(s) ds / rate)``
   (:func:`mdwrinkle.theory.stability.dispersion`) from an amplitude :data:`A0`;
   the predicted onset is where the first mode passes ``onset_fraction * a3``;
2. runs the shrink (``protocol.kind = "finite_rate"``, :func:`mdwrinkle.runner.shrink_run.run_shrink`);
3. reads the events (summary.json) and judges the second generation honestly:

   * ``pr``: participation ratio ``(sum u^2)^2 / (N sum u^4)`` of the outer
     chain's radial displacement ``u`` (shrink and drift, n = 0, 1, removed)
     at the second generation: 2/3 for a pattern spread uniformly around the
     ring (any sinusoid), about ``w/N`` for a fold of width ``w`` particles;
   * ``spread``: fraction of particles where the Hilbert envelope of ``u``
     exceeds half its maximum (1 for an extended pattern, small for a fold);
   * ``gap``: strain from the second generation to the breakdown (or to the
     end of the run if the chains never cross).

   A second generation counts as **genuine** when ``pr >= PR_EXTENDED``,
   ``spread >= SPREAD_EXTENDED`` and ``gap >= GAP_MIN``.

Usage::

    .venv/bin/python -m analysis.finite_rate_explore            # every candidate
    .venv/bin/python -m analysis.finite_rate_explore --only A B  # some of them
    .venv/bin/python -m analysis.finite_rate_explore --tiny      # CI smoke test, ~5 s
    .venv/bin/python -m analysis.finite_rate_explore --quick     # every candidate, implicit scheme, tally
    .venv/bin/python -m analysis.finite_rate_explore --plot NAME # rings + spectrogram of a run

Results: ``OUT/NAME/`` run folders, ``OUT/explore.jsonl`` (one line per run),
``OUT/NAME.png`` with ``--plot``.  ``OUT`` is ``--out`` (default
``$MDWRINKLE_ANALYSIS_OUT/finite_rate_explore``, else
``analysis/output/finite_rate_explore``).  One simulation runs at a time.
Results and verdict: ``analysis/finite_rate_exploration.md``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from analysis.lib.localization import localization, shape
from analysis.lib.paths import default_output
from mdwrinkle.runner.summary import RunSummary
from mdwrinkle.detect.events import OnsetCriteria
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.runner.shrink_run import run_shrink
from mdwrinkle.detect.spectra import FIRST_SHAPE_MODE
from mdwrinkle.theory.stability import dispersion, linear_onset

#: The lead's rate-series system (/tmp/fr/base.toml): bond normals, equation's
#: pairing V = 50, 2, 1, N = 200, R0 = 15, a3 = 0.3, J = 0.01, rate 2e-4.
#: The explicit scheme (OpenMM CustomIntegrator, dt = 1/lambda_max) is the
#: reference here; ``--scheme implicit`` reruns a candidate with the
#: linearly implicit Euler of ``protocol.scheme = "auto"``.
BASE = {
    "model": {"N": 200, "R0": 15.0, "a3": 0.3, "J": 0.01, "V1": 50.0, "V2": 2.0, "V3": 1.0,
              "bending": "bond"},
    "protocol": {"kind": "finite_rate", "scheme": "explicit", "rate": 2e-4, "dt": 0.0, "delta": 5e-4,
                 "max_strain": 0.25, "report_every": 2, "trajectory_every": 20,
                 "checkpoint_every": 100000, "platform": "Reference"},
    "noise": {"amplitude": 1e-6, "temperature": 1.6667e-16, "seed": 0},
}

#: Candidates: name -> (changes to BASE, why).  max_strain is set per candidate
#: to a little past the predicted events so that each run stays under ~2 min.
CANDIDATES = {
    # the lead's base, for reference
    "base": ({}, "lead's base: first gen n=71 then a fold"),
    # both chains stiff (V1 = V2): early onset, finite n well below N/2
    "stiff_J0.1_V3_1": ({"model": {"V2": 50.0, "J": 0.1}, "protocol": {"max_strain": 0.12}},
                        "V1=V2=50, J=0.1: n_c 18, predicted first gen n~42"),
    "stiff_J0.1_V3_3": ({"model": {"V2": 50.0, "V3": 3.0, "J": 0.1},
                         "protocol": {"max_strain": 0.14}},
                        "V1=V2=50, V3=3, J=0.1: n_c 24, predicted n~47"),
    "stiff_J0.1_V3_10": ({"model": {"V2": 50.0, "V3": 10.0, "J": 0.1},
                          "protocol": {"max_strain": 0.18}},
                         "V1=V2=50, V3=10 (stiff rungs), J=0.1: n_c 32, predicted n~55"),
    "stiff_J0.1_V3_1_a3_1": ({"model": {"V2": 50.0, "J": 0.1, "a3": 1.0},
                              "protocol": {"max_strain": 0.12}},
                             "V1=V2=50, J=0.1, thick a3=1"),
    "stiff_J0.1_V3_1_a3_2": ({"model": {"V2": 50.0, "J": 0.1, "a3": 2.0},
                              "protocol": {"max_strain": 0.15}},
                             "V1=V2=50, J=0.1, a3=2"),
    "stiff_J0.1_V3_1_a3_1_slow": ({"model": {"V2": 50.0, "J": 0.1, "a3": 1.0},
                                   "protocol": {"max_strain": 0.1, "rate": 5e-5}},
                                  "V1=V2=50, J=0.1, a3=1, rate 5e-5"),
    "neighbor_fig5_J0.5": ({"model": {"bending": "neighbor", "V3": 30.0, "J": 0.5},
                            "protocol": {"max_strain": 0.13}},
                           "literal Fig. 5 (neighbor, 50/2/30, J=0.5) at rate 2e-4"),
    "neighbor_J0.01": ({"model": {"bending": "neighbor"}, "protocol": {"max_strain": 0.08}},
                       "neighbor, 50/2/1, J=0.01"),
    "neighbor_stiff_J0.1": ({"model": {"bending": "neighbor", "V2": 50.0, "J": 0.1},
                             "protocol": {"max_strain": 0.08}},
                            "neighbor, 50/50/1, J=0.1"),
    "stiff_J0.1_V3_1_a3_1_fast": ({"model": {"V2": 50.0, "J": 0.1, "a3": 1.0},
                                   "protocol": {"max_strain": 0.12, "rate": 1e-3}},
                                  "V1=V2=50, J=0.1, a3=1, rate 1e-3"),
    "stiff_J0.3_V3_3_a3_1": ({"model": {"V2": 50.0, "J": 0.3, "V3": 3.0, "a3": 1.0},
                              "protocol": {"max_strain": 0.16}},
                             "V1=V2=50, J=0.3, V3=3, a3=1"),
    "stiff_J1_V3_3_a3_1": ({"model": {"V2": 50.0, "J": 1.0, "V3": 3.0, "a3": 1.0},
                            "protocol": {"max_strain": 0.25}},
                           "V1=V2=50, J=1, V3=3, a3=1"),
    "stiff_J0.3_V3_1_a3_2": ({"model": {"V2": 50.0, "J": 0.3, "a3": 2.0},
                              "protocol": {"max_strain": 0.15}},
                             "V1=V2=50, J=0.3, V3=1, a3=2"),
    "stiff_J0.3_V3_10_a3_1": ({"model": {"V2": 50.0, "J": 0.3, "V3": 10.0, "a3": 1.0},
                               "protocol": {"max_strain": 0.2}},
                              "V1=V2=50, J=0.3, V3=10, a3=1"),
    "stiff_J0.3_V3_30": ({"model": {"V2": 50.0, "J": 0.3, "V3": 30.0},
                          "protocol": {"max_strain": 0.26}},
                         "V1=V2=50, J=0.3, V3=30 (Fig. 5's rungs)"),
    "stiff_J3_V3_3_a3_1": ({"model": {"V2": 50.0, "J": 3.0, "V3": 3.0, "a3": 1.0},
                            "protocol": {"max_strain": 0.3}},
                           "V1=V2=50, J=3, V3=3, a3=1"),
    "stiff_J1_V3_1_a3_2": ({"model": {"V2": 50.0, "J": 1.0, "a3": 2.0},
                            "protocol": {"max_strain": 0.2}},
                           "V1=V2=50, J=1, V3=1, a3=2"),
    # few wavelengths around the ring (n_c ~ 6-8): no room for a localized fold?
    "soft10_J1_V3_0.1_a3_1": ({"model": {"V1": 10.0, "V2": 10.0, "J": 1.0, "V3": 0.1, "a3": 1.0},
                               "protocol": {"max_strain": 0.26, "rate": 5e-5}},
                              "V1=V2=10, J=1, V3=0.1, a3=1, rate 5e-5: n_c 8"),
    "soft10_J1_V3_0.1_a3_2": ({"model": {"V1": 10.0, "V2": 10.0, "J": 1.0, "V3": 0.1, "a3": 2.0},
                               "protocol": {"max_strain": 0.32, "rate": 5e-5}},
                              "as soft10_J1_V3_0.1_a3_1 with a3=2 (room before crossing)"),
    "soft10_J1_V3_0.1_a3_3": ({"model": {"V1": 10.0, "V2": 10.0, "J": 1.0, "V3": 0.1, "a3": 3.0},
                               "protocol": {"max_strain": 0.32, "rate": 5e-5}},
                              "as soft10_J1_V3_0.1_a3_1 with a3=3"),
    "soft10_J0.3_V3_0.3_a3_1": ({"model": {"V1": 10.0, "V2": 10.0, "J": 0.3, "V3": 0.3,
                                           "a3": 1.0},
                                 "protocol": {"max_strain": 0.22, "rate": 5e-5}},
                                "V1=V2=10, J=0.3, V3=0.3, a3=1, rate 5e-5: n_c 14"),
    "stiff_J1_V3_10": ({"model": {"V2": 50.0, "V3": 10.0, "J": 1.0},
                        "protocol": {"max_strain": 0.3}},
                       "V1=V2=50, V3=10, J=1"),
    "text_J0.01": ({"model": {"V1": 2.0, "V2": 50.0}, "protocol": {"max_strain": 0.22}},
                   "text pairing V1=2 outer, V2=50 inner"),
    "base_a3_1": ({"model": {"a3": 1.0}, "protocol": {"max_strain": 0.22}},
                  "base with a thick a3 = 1"),
}



def _family(name: str, why: str, max_strain: float = 0.36, rate: float = 5e-5, **model) -> None:
    """Add a variant of the few-wavelength family (V1 = V2 = 10, J = 1, V3 = 0.1, a3 = 2)."""
    values = {"V1": 10.0, "V2": 10.0, "J": 1.0, "V3": 0.1, "a3": 2.0, **model}
    CANDIDATES[name] = ({"model": values, "protocol": {"max_strain": max_strain, "rate": rate}}, why)


_family("fam_J3", "family with J = 3", max_strain=0.4, J=3.0)
_family("fam_J0.3", "family with J = 0.3", J=0.3)
_family("fam_V3_0.3", "family with V3 = 0.3", V3=0.3)
_family("fam_rate2e-4", "family at rate 2e-4", rate=2e-4)
_family("fam_rate2e-5", "family at rate 2e-5", rate=2e-5)
_family("fam_a3_1.5", "family with a3 = 1.5", a3=1.5)
_family("fam_V3", "family with V1 = V2 = 3", V1=3.0, V2=3.0)
_family("fam_V30", "family with V1 = V2 = 30", V1=30.0, V2=30.0)
_family("fam_text", "family with the text pairing V1 = 2, V2 = 10", V1=2.0)
_family("fam_a3_4", "family with a3 = 4", a3=4.0)
_family("fam_rate1e-3", "family at rate 1e-3", rate=1e-3)
_family("fam_J10_V3_0.03", "family with J = 10, V3 = 0.03 (n_c ~ 4)", J=10.0, V3=0.03)
_family("fam_N100", "family at N = 100, R0 = 7.5", N=100, R0=7.5)
_family("fam_V2_50", "family with a stiff inner chain V2 = 50", V2=50.0)
_family("fam_V1_50", "family with a stiff outer chain V1 = 50", V1=50.0)
_family("fam_J10_V3_1", "family with J = 10, V3 = 1 (same V3/J)", J=10.0, V3=1.0, max_strain=0.5)
_family("fam_hot", "family with a real temperature kT = 1e-8 (not round-off)")
CANDIDATES["fam_hot"][0]["noise"] = {"temperature": 1e-8}

#: Default output folder (the analysis scripts' MDWRINKLE_ANALYSIS_OUT convention).
OUTPUT = default_output("finite_rate_explore")

#: Initial amplitude of each mode for the linear-growth prediction: the
#: initial noise (RMS 1e-6 per coordinate) spread over ~N/2 modes at N = 200.
A0 = 1e-7
#: Thresholds of a genuine (extended) second generation.
PR_EXTENDED = 0.3
SPREAD_EXTENDED = 0.5
GAP_MIN = 0.01


def build(changes: dict, overrides: dict | None = None):
    """The system of a candidate: BASE updated by ``changes`` (and ``overrides``)."""
    data = {k: dict(v) for k, v in BASE.items()}
    for extra in (changes, overrides or {}):
        for section, values in extra.items():
            data.setdefault(section, {}).update(values)
    return system_from_dict(data)


def linear_growth_prediction(system, ds: float = 0.0025):
    """``(strain, mode)`` where the linear growth from A0 first passes the onset threshold."""
    model, rate = system.model, system.protocol.rate
    threshold = OnsetCriteria.of(system).threshold
    growth = np.zeros(model.N // 2 + 1)
    for strain in np.arange(ds, system.protocol.max_strain + ds / 2, ds):
        eig = np.nan_to_num(dispersion(model, strain), nan=np.inf)
        growth += np.where(eig < 0, -eig, 0.0) * ds / rate
        growth[:FIRST_SHAPE_MODE] = 0.0
        n = int(np.argmax(growth))
        if A0 * np.exp(growth[n]) > threshold:
            return float(strain), n
    return None, None


def judge(summary: dict, final: dict) -> dict:
    """Localization at each event and the verdict on the second generation."""
    out = {}
    for event in ("first_generation", "second_generation", "breakdown"):
        key = f"{event}_positions"
        if key in final:
            out[event] = localization(final[key])
    second = summary.get("second_generation")
    verdict = "no second generation"
    if second is not None:
        end = (summary["breakdown"] or {}).get("strain", summary["final_strain"])
        gap = end - second["strain"]
        loc = out["second_generation"]
        extended = loc["pr"] >= PR_EXTENDED and loc["spread"] >= SPREAD_EXTENDED
        out["gap"] = gap
        verdict = ("GENUINE" if extended and gap >= GAP_MIN else
                   ("extended but breakdown within %.4f" % gap if extended else "localized (fold)"))
    out["verdict"] = verdict
    return out


def short(event: dict | None) -> str:
    if not event:
        return "-"
    mode = f" n={event['mode']}" if event.get("mode") is not None else ""
    return f"{event['strain']:.4f}{mode}"


def run_candidate(name: str, changes: dict, out: Path, overrides: dict | None = None) -> dict:
    system = build(changes, overrides)
    onset = linear_onset(system.model, max_strain=min(0.99, max(0.3, system.protocol.max_strain)))
    predicted = linear_growth_prediction(system)
    started = time.perf_counter()
    summary = run_shrink(system, out / name, overwrite=True)
    seconds = time.perf_counter() - started
    with np.load(out / name / "final_state.npz") as data:
        final = {k: data[k] for k in data.files}
    verdict = judge(summary, final)
    row = {"name": name, "changes": changes, "overrides": overrides or {},
           "s_c": onset.onset_strain, "n_c": onset.mode, "predicted_first": predicted,
           "status": summary["status"], "first_generation": summary["first_generation"],
           "second_generation": summary["second_generation"], "breakdown": summary["breakdown"],
           "final_strain": summary["final_strain"], "dt": summary["stepper"]["dt"],
           "scheme": summary["stepper"].get("scheme"), "wall_s": seconds,
           "localization": {k: v for k, v in verdict.items() if isinstance(v, dict)},
           "gap": verdict.get("gap"), "verdict": verdict["verdict"]}
    with (out / "explore.jsonl").open("a") as handle:
        handle.write(json.dumps(row, default=float) + "\n")
    loc2 = verdict.get("second_generation", {})
    print(f"{name:28s} s_c={onset.onset_strain if onset.onset_strain is None else round(onset.onset_strain, 4)}"
          f" n_c={onset.mode} pred={predicted} | 1st {short(summary['first_generation'])}"
          f" | 2nd {short(summary['second_generation'])}"
          f" pr={loc2.get('pr', float('nan')):.2f} spread={loc2.get('spread', float('nan')):.2f}"
          f" | brk {short(summary['breakdown'])} | end {summary['final_strain']:.4f}"
          f" | {verdict['verdict']} | {seconds:.0f}s", flush=True)
    return row


def plot(name: str, out: Path) -> Path:
    """Outer radial displacement vs index at each event, and the spectrogram."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = out / name
    summary = RunSummary.read(folder).to_json()
    final = np.load(folder / "final_state.npz")
    spectra = np.load(folder / "spectra.npz")
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    for event in ("first_generation", "second_generation", "breakdown"):
        key = f"{event}_positions"
        if key in final.files:
            left.plot(shape(final[key]), lw=0.8,
                      label=f"{event.replace('_', ' ')} s={summary[event]['strain']:.4f}")
    left.plot(shape(final["positions"]), lw=0.8, color="k", alpha=0.5,
              label=f"last s={float(final['strain']):.4f}")
    left.set(xlabel="particle index i", ylabel="outer radial displacement (n>=2)", title=name)
    left.legend(fontsize=7)
    power = np.log10(np.maximum(spectra["outer"][:, FIRST_SHAPE_MODE:], 1e-30))
    mesh = right.pcolormesh(spectra["mode"][FIRST_SHAPE_MODE:], spectra["strain"], power,
                            shading="nearest", vmin=max(power.min(), power.max() - 14))
    fig.colorbar(mesh, ax=right, label="log10 outer power")
    right.set(xlabel="mode n", ylabel="strain", title="spectrogram (outer chain)")
    fig.tight_layout()
    path = out / f"{name}.png"
    fig.savefig(path, dpi=90)
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--only", nargs="*", help="names of candidates to run")
    parser.add_argument("--tiny", action="store_true", help="one small fast run (CI, < 60 s)")
    parser.add_argument("--quick", action="store_true",
                        help="every candidate with the implicit scheme (protocol.scheme = auto, "
                             "the package default), then one tally line")
    parser.add_argument("--plot", nargs="*", help="only plot these finished runs")
    parser.add_argument("--list", action="store_true", help="list the candidates")
    parser.add_argument("--scheme", choices=("explicit", "implicit", "auto"),
                        help="rerun with this protocol.scheme (run folder NAME_SCHEME)")
    parser.add_argument("--out", type=Path, default=OUTPUT,
                        help="output folder (default: $MDWRINKLE_ANALYSIS_OUT/finite_rate_explore "
                             "or analysis/output/finite_rate_explore)")
    parser.add_argument("--workers", type=int, default=1,
                        help="accepted for the analysis-script tests; runs are always one at a time")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.list:
        for name, (changes, why) in CANDIDATES.items():
            print(f"{name:28s} {why}  {changes}")
        return
    if args.plot is not None:
        for name in args.plot:
            print(plot(name, args.out))
        return
    if args.tiny:
        # N = 60, fast rate, short: exercises prediction, run, judgement and plot
        tiny = {"model": {"N": 60, "R0": 4.5, "V2": 50.0, "J": 0.1},
                "protocol": {"rate": 2e-3, "max_strain": 0.08, "delta": 1e-3, "report_every": 1}}
        run_candidate("tiny", tiny, args.out)
        print(plot("tiny", args.out))
        return
    if args.quick and not args.scheme:
        args.scheme = "auto"
    names = args.only or list(CANDIDATES)
    rows = []
    for name in names:
        if args.scheme:
            rows.append(run_candidate(f"{name}_{args.scheme}", CANDIDATES[name][0], args.out,
                                      {"protocol": {"scheme": args.scheme}}))
        else:
            rows.append(run_candidate(name, CANDIDATES[name][0], args.out))
    print(tally(rows), flush=True)


def tally(rows: list[dict]) -> str:
    """One line: how many runs, with a first generation, a detected second one, a genuine one."""
    first = sum(row["first_generation"] is not None for row in rows)
    second = sum(row["second_generation"] is not None for row in rows)
    genuine = sum(row["verdict"] == "GENUINE" for row in rows)
    return (f"{len(rows)} runs: {first} with a first generation, {second} with a detected second "
            f"generation, {genuine} genuine (extended, pr >= {PR_EXTENDED}, spread >= "
            f"{SPREAD_EXTENDED}, and {GAP_MIN} of strain before the chains cross)")


if __name__ == "__main__":
    main()
