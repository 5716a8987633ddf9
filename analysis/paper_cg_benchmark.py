"""Benchmark of the paper's protocol (paper_cg): whole runs, and per step against LAMMPS CG.

1. Whole runs, as a user starts them: ``mdwrinkle run systems/paper_cg.toml
   --quiet`` (plots included) in a subprocess, N = 200 (and N = 600 with
   R0 = 45, the same bond length, in the full mode): wall and CPU seconds,
   steps, milliseconds per step, CG iterations of the recorded steps, steps
   at ITMAX, the events.  The protocol's targets: N = 200 to s = 0.2 in 60 s,
   N = 600 in 5 minutes, on 2 cores.
2. Per step, the same shrink steps from the same settled start: mdwrinkle's
   ``PaperCGStepper`` (Numerical Recipes' frprmn + linmin) against the peer a
   user would pick, LAMMPS ``minimize`` with ``min_style cg`` and an energy
   tolerance, whose rule is NR's (``|E_k - E_k-1| < etol (|E_k| + |E_k-1| + 1e-8) / 2``).
   Its energy convention differs: ``angle_style cosine`` is ``J (1 + cos theta)``
   = ``J - J n_i+1 . n_i``, so LAMMPS's E is the paper's F plus N J, near zero
   on the circle (|E| ~ 1e-3 against |F| ~ N J = 4 here).  The same relative
   etol is then a ~10^3 times tighter absolute rule.  Two LAMMPS rows:
   ``etol = ftol`` (what the number means to a user) and the etol with the
   paper's absolute slack, ``ftol |F| / |E|``.  Iterations per step, seconds per
   step, the paper-convention energy reached and the distance to mdwrinkle's
   state.  Skipped with the reason when LAMMPS is not installed
   (``pip install lammps mpich``).

Usage, from the repository root::

    .venv/bin/python -m analysis.paper_cg_benchmark --quick   # N = 200 run + 300 steps
    .venv/bin/python -m analysis.paper_cg_benchmark           # + N = 600 run, 2000 steps

Writes ``<out>/paper_cg_benchmark.md`` and ``.json``; record ``uptime`` with it.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from analysis.lib.lammps import lammps_available
from analysis.lib.paths import ROOT, default_output
from analysis.lib.quasistatic_engines import LammpsCG
from analysis.lib.tables import markdown_table
from mdwrinkle.model import reference
from mdwrinkle.model.geometry import initial_positions, seeded_noise
from mdwrinkle.config.schema import load_system
from mdwrinkle.protocols import make_stepper

SYSTEM = ROOT / "systems" / "paper_cg.toml"


def whole_run(sets: list[str], folder: Path) -> dict:
    """``mdwrinkle run systems/paper_cg.toml --quiet`` with ``--set`` options, timed."""
    command = [sys.executable, "-m", "mdwrinkle.cli", "run", str(SYSTEM), "--out", str(folder),
               "--overwrite", "--quiet", *[a for s in sets for a in ("--set", s)]]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load = os.getloadavg()[0]
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    summary = json.loads((folder / "summary.json").read_text())
    with open(folder / "observables.csv") as handle:
        rows = [line.split(",") for line in handle if not line.startswith("#")]
    work = [int(r[rows[0].index("work")]) for r in rows[1:]]
    events = {k: {"strain": v["strain"], "mode": v.get("mode")} for k, v in summary["events"].items()}
    return {"command": " ".join(command[1:]), "exit": done.returncode, "wall_s": wall,
            "cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "load_1min": load, "run_wall_s": summary["wall_seconds_this_call"], "steps": summary["steps"],
            "final_strain": summary["final_strain"], "status": summary["status"],
            "ms_per_step": 1e3 * summary["wall_seconds_this_call"] / max(summary["steps"], 1),
            "recorded_steps_mean_iterations": float(np.mean(work)) if work else None,
            "steps_at_itmax": summary["stepper"].get("steps_at_itmax"),
            "most_iterations": summary["stepper"].get("most_iterations_in_a_step"), "events": events}


class LammpsEnergyCG(LammpsCG):
    """LAMMPS ``minimize etol 0 ...`` (energy rule only) on the rings."""

    def step(self, start: np.ndarray, a2: float, etol: float) -> tuple[np.ndarray, int]:
        """Set a2, minimize from ``start``; ``(positions, iterations)`` (LAMMPS advances the
        timestep counter by the iterations of a minimization)."""
        self.lmp.command(f"bond_coeff 2 {self.model.V2!r} {float(a2)!r}")
        self.set_positions(start)
        before = self.lmp.extract_global("ntimestep")
        self.lmp.command(f"minimize {etol!r} 0.0 1000000 10000000")
        return self.positions(), int(self.lmp.extract_global("ntimestep") - before)


def per_step(steps: int) -> list[dict]:
    """mdwrinkle's paper_cg and LAMMPS CG over the same ``steps`` shrink steps."""
    system = load_system(SYSTEM)
    m, p = system.model, system.protocol
    start = initial_positions(m) + seeded_noise(2 * m.N, system.noise.amplitude, system.noise.seed, draw=0)
    stepper = make_stepper(system, start)
    stepper.settle()
    settled = stepper.positions
    rows = []
    x, work, started = settled, 0, time.perf_counter()
    for k in range(1, steps + 1):
        work += stepper.advance(k * p.delta).work
    seconds = time.perf_counter() - started
    ours = stepper.positions
    f_paper = reference.energy(ours, m, m.a2_at(steps * p.delta))
    rows.append({"engine": "mdwrinkle paper_cg (frprmn + linmin)", "rule": f"ftol {p.ftol:g} on F",
                 "ms_per_step": 1e3 * seconds / steps, "iterations_per_step": work / steps,
                 "energy": f_paper, "distance": 0.0})
    available, why = lammps_available()
    if not available:
        rows.append({"engine": "LAMMPS minimize cg", "skipped": why})
        return rows
    e_lammps = f_paper + m.N * m.J  # angle_style cosine: J (1 + cos theta) = J - J n.n
    for label, etol in (("etol = ftol", p.ftol), ("etol = ftol abs(F) / abs(E)", p.ftol * abs(f_paper) / abs(e_lammps))):
        lmp = LammpsEnergyCG(m, settled, tolerance=0.0)
        try:
            x, work, started = settled, 0, time.perf_counter()
            for k in range(1, steps + 1):
                x, its = lmp.step(x, m.a2_at(k * p.delta), etol)
                work += its
            seconds = time.perf_counter() - started
        finally:
            lmp.close()
        rows.append({"engine": "LAMMPS minimize cg", "rule": f"{label} = {etol:.3g} on E = F + N J",
                     "ms_per_step": 1e3 * seconds / steps, "iterations_per_step": work / steps,
                     "energy": reference.energy(x, m, m.a2_at(steps * p.delta)),
                     "distance": float(np.max(np.abs(x - ours)))})
    return rows


def markdown(results: dict) -> str:
    lines = [f"# paper_cg benchmark (`{results['command']}`)", "",
             f"load average (1 min) at the start: {results['load_1min']:.2f} on {os.cpu_count()} cores", "",
             "## Whole runs (`mdwrinkle run systems/paper_cg.toml --quiet`, plots included)", "",
             ]
    lines += markdown_table(
        ["N", "wall s", "CPU s", "run s", "steps", "final s", "status", "ms/step", "its/step (recorded)",
         "steps at ITMAX", "max its", "events"],
        [[n, f"{r['wall_s']:.1f}", f"{r['cpu_s']:.1f}", f"{r['run_wall_s']:.1f}", r['steps'],
          f"{r['final_strain']:.5f}", r['status'], f"{r['ms_per_step']:.2f}",
          f"{r['recorded_steps_mean_iterations']:.2f}", r['steps_at_itmax'], r['most_iterations'],
          ", ".join(f"{k} {v['strain']:.5f}" + (f" n={v['mode']}" if v.get("mode") else "")
                    for k, v in r["events"].items())]
         for n, r in results["whole_runs"].items()])
    lines += ["", f"## Per step: {results['steps']} steps of delta = 1e-5 from the settled start", ""]
    lines += markdown_table(
        ["engine", "rule", "ms/step", "iterations/step", "F reached (paper)", "max distance to mdwrinkle"],
        [[r["engine"], f"skipped: {r['skipped']}", "", "", "", ""] if "skipped" in r else
         [r["engine"], r["rule"], f"{r['ms_per_step']:.3f}", f"{r['iterations_per_step']:.2f}",
          f"{r['energy']:.12g}", f"{r['distance']:.2e}"] for r in results["per_step"]])
    return "\n".join(lines) + "\n"


def run(quick: bool, out: Path, command: str) -> dict:
    results = {"command": command, "load_1min": os.getloadavg()[0], "whole_runs": {},
               "steps": 300 if quick else 2000}
    with tempfile.TemporaryDirectory() as folder:
        results["whole_runs"][200] = whole_run([], Path(folder) / "n200")
        if not quick:
            results["whole_runs"][600] = whole_run(["model.N=600", "model.R0=45.0"], Path(folder) / "n600")
    results["per_step"] = per_step(results["steps"])
    out.mkdir(parents=True, exist_ok=True)
    text = markdown(results)
    (out / "paper_cg_benchmark.md").write_text(text)
    (out / "paper_cg_benchmark.json").write_text(json.dumps(results, indent=1))
    print(text)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the N = 200 run and 300 steps")
    parser.add_argument("--out", type=Path, default=default_output(),
                        help="output folder (default: $MDWRINKLE_ANALYSIS_OUT or analysis/output)")
    args = parser.parse_args(argv)
    command = "python -m analysis.paper_cg_benchmark " + " ".join(sys.argv[1:] if argv is None else argv)
    run(args.quick, args.out, command.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
