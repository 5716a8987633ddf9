"""Benchmark of whole quasi-static runs: mdwrinkle's relaxers against LAMMPS ``minimize`` (CG).

The finite-mode bond-normal system of ``tests/test_run.py::ONSET_SYSTEMS`` at
N = 200, 2000, 20000 (R0 = 15 N / 200), the run's schedule (delta = 5e-4, a
kick every 2 steps) run once by the Newton relaxer; its circle, kick and
post-onset steps are replayed from the same states by the Newton and L-BFGS
relaxers and by LAMMPS ``minimize`` (``min_style cg``, ftol = sqrt(2N) times
the RMS tolerance; plain, and with mdwrinkle's guesses), each result checked
with the reference forces (:mod:`analysis.lib.quasistatic_engines`).  Whole-run
steps/s = steps / sum over categories of (steps x mean replayed time).

Usage, from the repository root::

    .venv/bin/python -m analysis.bench_whole_runs_vs_lammps --quick   # N = 200
    .venv/bin/python -m analysis.bench_whole_runs_vs_lammps           # N = 200, 2000, 20000

Writes ``<out>/bench_whole_runs_vs_lammps.md`` and ``.json``; ``--out`` defaults
to ``$MDWRINKLE_ANALYSIS_OUT`` or analysis/output.  ``python -m analysis.benchmark``
runs this benchmark with the two others.
"""

from __future__ import annotations

import analysis.lib.single_thread_blas  # noqa: F401  (before NumPy)

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.lib import benchmark_report
from analysis.lib import quasistatic_engines as qs_engines
from analysis.lib.lammps import lammps_available
from analysis.lib.paths import default_output
from analysis.lib.tables import fmt, markdown_table
from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.theory.stability import linear_onset

#: The report's file name (``<out>/<STEM>.md``, ``.json``) and title.
STEM = "bench_whole_runs_vs_lammps"
TITLE = "Benchmark: quasi-static whole runs against LAMMPS CG"

#: Categories of a whole run's steps (:mod:`analysis.lib.quasistatic_engines`).
CATEGORIES = ("circle", "kick", "post-onset")

#: Relative energy difference above which a replayed step reached another minimum than the path.
OTHER_MINIMUM = 1e-6


@dataclass(frozen=True)
class Settings:
    """What the whole-run benchmark measures (:mod:`analysis.lib.quasistatic_engines`).

    ``sizes``: N per chain; ``stride``: every how many steps of a category
    (circle, kick) are replayed, by N (post-onset: every ``post_stride``);
    ``past_onset``: sizes whose schedule runs to ``quasistatic_engines.MAX_STRAIN``
    (through the collapse); the others stop 0.001 below their linear onset;
    ``engines``: by N, the engines replayed (LAMMPS only when installed);
    ``max_samples``: at most this many replayed steps per category, by N;
    ``lbfgs_paths``: sizes where the schedule is also run by the L-BFGS
    relaxer (the run's minimizer before the Newton relaxer) and its own post-onset states are
    replayed by the other engines (before/after on the same states).
    """

    sizes: tuple[int, ...]
    stride: dict[int, int]
    post_stride: int
    past_onset: tuple[int, ...]
    engines: dict[int, tuple[str, ...]]
    max_samples: dict[int, int]
    lbfgs_paths: tuple[int, ...] = ()


QUICK = Settings(sizes=(200,), stride={200: 20}, post_stride=1, past_onset=(200,),
                               engines={200: ("newton", "lbfgs", "lammps-cg", "lammps-cg-guess")},
                               max_samples={200: 40})
#: The test's structure check (tests/test_benchmark_quick.py): QUICK's schedule at N = 100
#: (s_c = 0.126: 19 post-onset steps to MAX_STRAIN), three replayed steps of each
#: category (at N = 200 an L-BFGS replay of an early post-onset step costs seconds).
TINY = Settings(sizes=(100,), stride={100: 20}, post_stride=1, past_onset=(100,),
                engines={100: QUICK.engines[200]}, max_samples={100: 3})
FULL = Settings(
    sizes=(200, 2000, 20_000), stride={200: 5, 2000: 20, 20_000: 50}, post_stride=1,
    past_onset=(200,),
    engines={200: ("newton", "lbfgs", "lbfgs-CPU", "lammps-cg", "lammps-cg-guess"),
             2000: ("newton", "lbfgs", "lbfgs-CPU", "lammps-cg", "lammps-cg-guess"),
             20_000: ("newton", "lbfgs", "lammps-cg", "lammps-cg-guess")},
    max_samples={200: 60, 2000: 8, 20_000: 2}, lbfgs_paths=(200,))


def measure(settings: Settings) -> dict:
    """Each size: the schedule run by the Newton relaxer (the path), then sampled steps of each
    category replayed by every engine from the path's states; whole-run time per engine =
    sum over categories of (steps in the category) x (mean replayed time)."""
    lammps, note = lammps_available()
    result = {"lammps": note if lammps else None, "lammps_skipped": None if lammps else note,
              "delta": qs_engines.DELTA, "kick_every": qs_engines.KICK_EVERY,
              "kick_amplitude": qs_engines.KICK_AMPLITUDE, "sizes": []}
    for n in settings.sizes:
        model = qs_engines.model_for(n)
        onset = linear_onset(model, max_strain=0.5).onset_strain
        max_strain = qs_engines.MAX_STRAIN if n in settings.past_onset else onset - 0.001
        began = time.perf_counter()
        path = qs_engines.record_path(model, "newton", max_strain=max_strain)
        wall = time.perf_counter() - began
        starts, seconds = path["starts"], path["seconds"]
        counts = {c: sum(s.category == c for s in starts) for c in CATEGORIES}
        picked = []
        for category in CATEGORIES:
            members = [s for s in starts if s.category == category]
            stride = settings.post_stride if category == "post-onset" else settings.stride[n]
            picked += members[::stride][:settings.max_samples[n]]
        size = {"n": n, "onset": onset, "max_strain": max_strain, "steps": len(starts), "counts": counts,
                "tolerance": qs_engines.tolerance_for(model), "path_wall_s": wall,
                "path_relax_s": float(sum(seconds)), "path_settle_s": path["settle_s"],
                "path_worst_rms": path["worst_rms"], "path_crossed": path["crossed"],
                "path_category_ms": {c: 1e3 * float(np.mean([t for s, t in zip(starts, seconds)
                                                              if s.category == c]))
                                     for c in CATEGORIES if counts[c]},
                "engines": {}}
        energies = {s.step: e for s, e in zip(starts, path["energies"])}
        for engine in settings.engines[n]:
            if engine.startswith("lammps") and not lammps:
                continue
            rows = qs_engines.replay(engine, model, picked)
            for row in rows:
                reference_energy = energies[row["step"]]
                row["other_minimum"] = bool(abs(row["energy"] - reference_energy)
                                            > OTHER_MINIMUM * max(1.0, abs(reference_energy)))
            per = {}
            for category in CATEGORIES:
                mine = [r for r in rows if r["category"] == category]
                if mine:
                    per[category] = {"sampled": len(mine),
                                     "mean_ms": 1e3 * float(np.mean([r["seconds"] for r in mine])),
                                     "max_ms": 1e3 * float(np.max([r["seconds"] for r in mine])),
                                     "worst_rms": float(np.max([r["rms"] for r in mine])),
                                     "other_minimum": int(sum(r["other_minimum"] for r in mine)),
                                     "errors": [r["error"] for r in mine if r["error"]]}
            estimate = sum(counts[c] * per[c]["mean_ms"] / 1e3 for c in per)
            size["engines"][engine] = {"categories": per, "estimated_s": estimate,
                                       "steps_per_s": len(starts) / estimate if estimate else math.nan}
            print(f"whole run N={n} {engine:10s}: " + ", ".join(
                f"{c} {v['mean_ms']:.3g} ms" for c, v in per.items())
                  + f"; whole run {estimate:.3g} s, {len(starts) / estimate:.4g} steps/s", flush=True)
        if n in settings.lbfgs_paths:
            size["lbfgs_path"] = lbfgs_path(model, [e for e in settings.engines[n]
                                                    if e in ("newton", "lammps-cg", "lammps-cg-guess")
                                                    and (lammps or not e.startswith("lammps"))])
        result["sizes"].append(size)
    result["load_average"] = list(os.getloadavg())
    return result


def lbfgs_path(model: ModelParameters, engines: list[str]) -> dict:
    """The schedule run by the L-BFGS relaxer; its post-onset steps (its own states) timed as it ran
    them, and replayed by ``engines`` from the same states."""
    path = qs_engines.record_path(model, "lbfgs")
    post = [(s, t, e) for s, t, e in zip(path["starts"], path["seconds"], path["energies"])
            if s.category == "post-onset"]
    out = {"first_generation": path["first_generation"], "crossed": path["crossed"],
           "worst_rms": path["worst_rms"], "steps": len(post),
           "lbfgs_ms": [1e3 * t for _, t, _ in post], "replays": {}}
    for engine in engines:
        rows = qs_engines.replay(engine, model, [s for s, _, _ in post])
        out["replays"][engine] = {
            "ms": [1e3 * r["seconds"] for r in rows], "worst_rms": float(np.max([r["rms"] for r in rows])),
            "other_minimum": int(sum(abs(r["energy"] - e) > OTHER_MINIMUM * max(1.0, abs(e))
                                     for r, (_, _, e) in zip(rows, post))),
            "lower_energy": int(sum(r["energy"] < e - OTHER_MINIMUM * max(1.0, abs(e))
                                    for r, (_, _, e) in zip(rows, post)))}
        print(f"L-BFGS path N={model.N}, post-onset replayed by {engine}: "
              f"{np.mean(out['replays'][engine]['ms']):.3g} ms/step (L-BFGS {np.mean(out['lbfgs_ms']):.3g})",
              flush=True)
    return out


def best_lammps(size: dict) -> float:
    """Steps per second of the faster LAMMPS loop (with or without mdwrinkle's guesses), NaN if none."""
    rates = [size["engines"][e]["steps_per_s"] for e in ("lammps-cg", "lammps-cg-guess") if e in size["engines"]]
    return max(rates) if rates else math.nan


def markdown_lines(result: dict) -> list[str]:
    """The report's markdown lines (after the header)."""
    lines = ["", "## Quasi-static whole runs against LAMMPS CG", "",
             f"Finite-mode bond-normal system (R0 = 15 N / 200, a3 = 0.3, V = 50, 50, 30, J = 0.1), "
             f"delta = {result['delta']:g}, a kick of RMS {result['kick_amplitude']:g} every "
             f"{result['kick_every']} steps, from the settled noisy circle.  Path: the Newton relaxer "
             "(`QuasiStaticRelaxer(minimizer=\"newton\")`); every engine replays sampled steps of each "
             "category from the path's states (mdwrinkle relaxers with the path's history; LAMMPS "
             "`minimize` (`min_style cg`, ftol = sqrt(2N) tolerance, etol 0) from the state plus the "
             "kick).  Residuals checked with `reference.forces`.  Whole run = sum over categories of "
             "steps x mean replayed time.  "
             + (f"LAMMPS {result['lammps']}." if result["lammps"] else
                f"LAMMPS skipped: {result['lammps_skipped']}."),
             f"Load average at the end of this part: {result['load_average'][0]:.2f}.", "",
             "Whole-run steps per second (estimated from the replayed steps) and, in brackets, the ratio "
             "to the faster LAMMPS loop:", ""]
    engines = list(dict.fromkeys(e for size in result["sizes"] for e in size["engines"]))
    lines += markdown_table(
        ["N", "steps (circle, kick, post-onset)", *engines],
        [[size["n"], ", ".join(str(size["counts"][c]) for c in CATEGORIES),
          *((f"{size['engines'][e]['steps_per_s']:.4g} ({fmt(size['engines'][e]['steps_per_s'] / best_lammps(size))})"
             if e in size["engines"] else "-") for e in engines)] for size in result["sizes"]])
    lines.append("")
    for size in result["sizes"]:
        counts = size["counts"]
        lines += [f"### N = {size['n']}: s_c = {size['onset']:.4f}, {size['steps']} steps to s = "
                  f"{size['max_strain']:.4f} (" + ", ".join(f"{c} {k}" for c, k in counts.items()) + "), "
                  f"tolerance {size['tolerance']:.3g}", "",
                  f"Path (Newton, all steps): relaxation {size['path_relax_s']:.3g} s "
                  f"({size['steps'] / size['path_relax_s']:.4g} steps/s), wall with the event checks "
                  f"{size['path_wall_s']:.3g} s; worst RMS {size['path_worst_rms']:.3g}; mean ms by category "
                  + ", ".join(f"{c} {v:.3g}" for c, v in size["path_category_ms"].items()) + ".", ""]
        peer = best_lammps(size)
        rows = []
        for engine, data in size["engines"].items():
            for i, (category, v) in enumerate(data["categories"].items()):
                whole = ([f"{data['estimated_s']:.3g}", f"{data['steps_per_s']:.4g}",
                          fmt(data["steps_per_s"] / peer)] if i == 0 else ["", "", ""])
                errors = f" ({len(v['errors'])} failed)" if v["errors"] else ""
                rows.append([engine, category, counts[category], f"{v['sampled']}{errors}", f"{v['mean_ms']:.3g}",
                             f"{v['max_ms']:.3g}", f"{v['worst_rms']:.3g}", v["other_minimum"], *whole])
        lines += markdown_table(
            ["engine", "category", "steps in run", "replayed", "mean ms", "max ms", "worst RMS", "other minimum",
             "whole run s (est.)", "steps/s", "x best LAMMPS steps/s"], rows)
        lines.append("")
        lp = size.get("lbfgs_path")
        if lp:
            lines += [f"Post-onset before/after on the same states (N = {size['n']}): the schedule run by the "
                      f"L-BFGS relaxer (first generation {lp['first_generation']}, chains crossed at s = "
                      f"{lp['crossed']}, worst RMS {lp['worst_rms']:.3g}); its {lp['steps']} post-onset steps as "
                      "it ran them, and replayed from its states:", ""]
            rows = [["lbfgs (its own run)", f"{np.mean(lp['lbfgs_ms']):.4g}", f"{np.median(lp['lbfgs_ms']):.4g}",
                     f"{np.max(lp['lbfgs_ms']):.4g}", f"{lp['worst_rms']:.3g}", "-"]]
            rows += [[engine, f"{np.mean(r['ms']):.4g}", f"{np.median(r['ms']):.4g}", f"{np.max(r['ms']):.4g}",
                      f"{r['worst_rms']:.3g}", f"{r['other_minimum']} ({r['lower_energy']})"]
                     for engine, r in lp["replays"].items()]
            lines += markdown_table(
                ["engine", "mean ms/step", "median", "max", "worst RMS", "other minimum (of which lower energy)"], rows)
            lines.append("")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 200 only, sampled steps")
    parser.add_argument("--out", type=Path, default=default_output(),
                        help="output folder (default: $MDWRINKLE_ANALYSIS_OUT or analysis/output)")
    args = parser.parse_args(argv)
    command = f"python -m analysis.{STEM} " + " ".join(sys.argv[1:] if argv is None else argv)
    results = benchmark_report.start(command.strip())
    results["whole_run"] = measure(QUICK if args.quick else FULL)
    benchmark_report.write(results, args.out, STEM,
                           benchmark_report.header(results, TITLE) + markdown_lines(results["whole_run"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
