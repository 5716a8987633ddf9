"""Benchmark of the finite-rate shrink: mdwrinkle's engines against LAMMPS ``fix brownian``.

The finite-mode system (R0 = 15 N / 200, a3 = 0.3, V = 50, 2, 1, J = 0.01, bond
normals, rate 2e-4, kT = 1.6667e-16; :mod:`analysis.lib.finite_rate_engines`) on
every engine: the run's explicit OpenMM ``CustomIntegrator`` (Reference, CPU),
LAMMPS ``fix brownian`` (when ``pip install lammps mpich`` is done; skipped with
the reason otherwise) at dt = 0.003, and the linearly implicit stepper at its
automatic dt (:func:`mdwrinkle.protocols.finite_rate.integrators.automatic_time_step`).
Full mode: whole runs at N = 200 from the circle to the end of the first
generation (events and wall time, 4 seeds), and timed windows at N = 200, 2000,
20000 extrapolated to the same strain.  Quick mode: the N = 200 windows only.

Usage, from the repository root::

    .venv/bin/python -m analysis.bench_finite_rate_vs_lammps --quick
    .venv/bin/python -m analysis.bench_finite_rate_vs_lammps

Writes ``<out>/bench_finite_rate_vs_lammps.md`` and ``.json``; ``--out`` defaults
to ``$MDWRINKLE_ANALYSIS_OUT`` or analysis/output.  ``python -m analysis.benchmark``
runs this benchmark with the two others.
"""

from __future__ import annotations

import analysis.lib.single_thread_blas  # noqa: F401  (before NumPy)

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.lib import benchmark_report
from analysis.lib import finite_rate_engines as finite
from analysis.lib.lammps import lammps_available
from analysis.lib.paths import default_output
from analysis.lib.tables import fmt, markdown_table
from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.protocols.finite_rate.integrators import automatic_time_step

#: The report's file name (``<out>/<STEM>.md``, ``.json``) and title.
STEM = "bench_finite_rate_vs_lammps"
TITLE = "Benchmark: the finite-rate shrink against LAMMPS"

#: Time step of the explicit engines (OpenMM, LAMMPS): the finite-mode system's dt, 0.6 of
#: the stability limit 2 / lambda_max = 0.005.
EXPLICIT_DT = 0.003

#: The strain the runs stop at when no second generation came (the finite-mode system: s2 ~ 0.17).
MAX_STRAIN = 0.2

#: Hessian refactored every this many implicit steps (analysis/BENCHMARK.md: same events as 1).
IMPLICIT_JACOBIAN_EVERY = 5

#: Fewest implicit steps in a timed window.
MIN_WINDOW_STEPS = 20


@dataclass(frozen=True)
class Settings:
    """What the finite-rate part measures.

    ``full_runs``: sizes run from the circle to the second generation by
    every engine (events and wall time measured, ``seeds`` each);
    ``window``: strain of the timed window from the start at every size in
    ``sizes`` (cost per step, extrapolated to the second generation).
    """

    sizes: tuple[int, ...]
    full_runs: tuple[int, ...]
    seeds: tuple[int, ...]
    window: dict[int, float]


QUICK = Settings(sizes=(200,), full_runs=(), seeds=(0,), window={200: 0.003})
FULL = Settings(sizes=(200, 2000, 20_000), full_runs=(200,), seeds=(0, 1, 2, 3),
                             window={200: 0.01, 2000: 0.003, 20_000: 0.0003})


def finite_engines(platforms: list[str], lammps: bool) -> list[dict]:
    """The engines of the finite-rate table: OpenMM explicit per CPU-side platform, LAMMPS, implicit."""
    engines = [{"name": f"openmm-{p}", "engine": "openmm-explicit", "options": {"platform": p},
                "explicit": True} for p in platforms]
    if lammps:
        engines.append({"name": "lammps-brownian", "engine": "lammps", "options": {}, "explicit": True})
    engines.append({"name": "implicit", "engine": "implicit",
                    "options": {"jacobian_every": IMPLICIT_JACOBIAN_EVERY}, "explicit": False})
    return engines


def engine_time_step(engine: dict, model: ModelParameters) -> float:
    """EXPLICIT_DT, or the implicit stepper's automatic step (the run's ``dt = 0``)."""
    if engine["explicit"]:
        return EXPLICIT_DT
    return automatic_time_step(model, finite.RATE)


def measure(settings: Settings, platforms: list[str]) -> dict:
    """Wall time per finite-rate run, every engine, full runs and windows (see Settings)."""
    lammps, lammps_note = lammps_available()
    engines = finite_engines(platforms, lammps)
    result = {"lammps": lammps_note if lammps else None, "lammps_skipped": None if lammps else lammps_note,
              "rate": finite.RATE, "temperature": finite.TEMPERATURE, "explicit_dt": EXPLICIT_DT,
              "max_strain": MAX_STRAIN, "runs": [], "windows": []}
    for n in settings.full_runs:
        model = finite.model_for(n)
        for engine in engines:
            dt = engine_time_step(engine, model)
            for seed in settings.seeds:
                began = time.perf_counter()
                stepper = finite.make_engine(engine["engine"], model, seed, dt, **engine["options"])
                setup = time.perf_counter() - began
                row = finite.run_events(stepper, model, max_strain=MAX_STRAIN)
                row.update(engine=engine["name"], n=n, seed=seed, dt=dt, setup_s=setup,
                           total_s=setup + row["wall_s"])
                result["runs"].append(row)
                print(f"finite N={n} {engine['name']:18s} seed {seed}: s1 {row['first_strain']} "
                      f"n1 {row['first_mode']} s2 {row['second_strain']} n2 {row['second_mode']} "
                      f"end {row['end_kind']} sE {row['end_strain']} nE {row['end_mode']} "
                      f"{row['total_s']:.1f} s", flush=True)
    for n in settings.sizes:
        model = finite.model_for(n)
        for engine in engines:
            dt = engine_time_step(engine, model)
            steps = max(MIN_WINDOW_STEPS, round(settings.window[n] / (finite.RATE * dt)))
            began = time.perf_counter()
            stepper = finite.make_engine(engine["engine"], model, 0, dt, **engine["options"])
            setup = time.perf_counter() - began
            stepper.advance(1)  # first step: lazy setup (factorization, OpenMM kernels)
            began = time.perf_counter()
            stepper.advance(steps)
            _ = stepper.positions  # the run looks at the rings after each interval
            seconds = time.perf_counter() - began
            per_step = seconds / steps
            row = {"engine": engine["name"], "n": n, "dt": dt, "steps": steps, "setup_s": setup,
                   "seconds": seconds, "steps_per_s": 1.0 / per_step,
                   "us_per_particle_step": 1e6 * per_step / (2 * n)}
            result["windows"].append(row)
            print(f"finite N={n} {engine['name']:18s} window {steps} steps of dt {dt:.4g}: "
                  f"{row['steps_per_s']:.1f} steps/s", flush=True)
    return result


def finite_second_strain(result: dict) -> float:
    """Strain the first generation ends at, to extrapolate to: the mean ``end_strain`` of the
    whole runs (the earlier of the long-wave takeover and the breakdown), else 0.17 (where the
    finite-mode system's first generation ended when it was chosen)."""
    strains = [r["end_strain"] for r in result["runs"] if r["end_strain"] is not None]
    return float(np.mean(strains)) if strains else 0.17


def markdown_lines(result: dict) -> list[str]:
    """The report's markdown lines (after the header)."""
    s2 = finite_second_strain(result)
    lammps = ("LAMMPS " + result["lammps"]) if result["lammps"] else f"LAMMPS skipped ({result['lammps_skipped']})"
    lines = ["", "## Finite-rate shrink: wall time to the second generation", "",
             f"The finite-mode system (R0 = 15 N / 200, a3 = 0.3, V = 50, 2, 1, J = 0.01, bond "
             f"normals), rate {result['rate']}, kT = {result['temperature']}, initial noise "
             f"{finite.AMPLITUDE}. Explicit engines at dt = {result['explicit_dt']} (OpenMM "
             "`CustomIntegrator` of the run; LAMMPS `fix brownian` gamma_t 1, `bond_style harmonic`, "
             "`angle_style cosine`, `fix adapt` on the inner r0, 1 MPI rank); implicit: "
             f"`LinearlyImplicitStepper`, automatic dt (`automatic_time_step`), run to max strain "
             f"{result['max_strain']}), Hessian every {IMPLICIT_JACOBIAN_EVERY} steps. {lammps}.", ""]
    if result["runs"]:
        lines += ["### Whole runs: events and wall time", "",
                  "Events read every 2e-4 of strain by the run's `EventDetector` (s1, n1: first "
                  "generation; s2, n2: its second generation) and the end of the first generation "
                  "(sE, nE, kind: the earlier of the long-wave takeover, dominant mode <= n1/4, and "
                  "the breakdown, chains crossing; nE the dominant mode then). Wall time: setup plus "
                  "the run to the end (breakdown, or both s2 and the long-wave takeover), event "
                  "checks included (the same work for every engine).", "",
                  ]
        peer = {(r["n"], r["seed"]): r["total_s"] for r in result["runs"] if r["engine"] == "lammps-brownian"}

        def show(value, digits=4):
            return "-" if value is None else (str(value) if isinstance(value, (int, str)) else fmt(value, digits))

        lines += markdown_table(
            ["N", "engine", "seed", "dt", "steps", "s1", "n1", "s2", "n2", "sE", "nE", "kind", "wall s", "x LAMMPS"],
            [[r["n"], r["engine"], r["seed"], f"{r['dt']:.4g}", r["steps"], show(r["first_strain"]),
              show(r["first_mode"]), show(r["second_strain"]), show(r["second_mode"]), show(r["end_strain"]),
              show(r["end_mode"]), show(r["end_kind"]), f"{r['total_s']:.2f}",
              fmt(r["total_s"] / peer[(r["n"], r["seed"])] if (r["n"], r["seed"]) in peer else math.nan)]
             for r in result["runs"]])
    lines += ["", "### Cost per step and time to the second generation", "",
              f"Timed window from the start (first step excluded); time to s = {s2:.4f} (the whole "
              "runs' mean sE, else 0.17) = setup + steps to it x time per step, "
              "extrapolated for N > 200 (the cost of a step does not depend on the state for these "
              "engines).", ""]
    steps = {(w["n"], w["engine"]): s2 / (result["rate"] * w["dt"]) for w in result["windows"]}
    estimates = {key: w["setup_s"] + steps[key] / w["steps_per_s"]
                 for w in result["windows"] for key in [(w["n"], w["engine"])]}
    lines += markdown_table(
        ["N", "engine", "dt", "steps/s", "us per particle-step", "setup s", "steps to s2", "est. s to s2",
         "x LAMMPS"],
        [[w["n"], w["engine"], f"{w['dt']:.4g}", fmt(w["steps_per_s"], 4), fmt(w["us_per_particle_step"]),
          fmt(w["setup_s"]), f"{steps[(w['n'], w['engine'])]:.0f}", fmt(estimates[(w["n"], w["engine"])], 4),
          fmt(estimates[(w["n"], w["engine"])] / estimates.get((w["n"], "lammps-brownian"), math.nan))]
         for w in result["windows"]])
    return lines


def cpu_platforms(platforms: list[str]) -> list[str]:
    """The OpenMM platforms of the explicit engines: the CPU-side ones of ``platforms``."""
    return [p for p in platforms if p in ("Reference", "CPU")]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the N = 200 windows only")
    parser.add_argument("--out", type=Path, default=default_output(),
                        help="output folder (default: $MDWRINKLE_ANALYSIS_OUT or analysis/output)")
    args = parser.parse_args(argv)
    command = f"python -m analysis.{STEM} " + " ".join(sys.argv[1:] if argv is None else argv)
    results = benchmark_report.start(command.strip())
    results["finite_rate"] = measure(QUICK if args.quick else FULL, cpu_platforms(results["platforms"]))
    benchmark_report.write(results, args.out, STEM,
                           benchmark_report.header(results, TITLE) + markdown_lines(results["finite_rate"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
