"""The project's speed goals (analysis/BENCHMARK.md), each measured as a whole process, in one command.

Every timing is the wall clock of a fresh ``python`` process, start-up and
imports included (what a user waits for), run one after the other:

1. **Finite rate** (the goals' case: bond normals, V = 50, 2, 1, J = 0.02,
   N = 200, rate 2e-4, to s = 0.26 or the breakdown): ``mdwrinkle run`` at the
   finite-rate default delta (``the protocol's default_delta``, dt automatic)
   against LAMMPS ``fix brownian`` at dt = 0.003
   (:class:`analysis.lib.finite_rate_engines.LammpsBrownian` and its event loop
   ``run_events``, the run's own event detector every 2e-4 of strain).
   Goal: at most 0.5x.  Also the same run looked at more often (delta =
   2.5e-4, 1e-4; ``--fine-looks`` adds 1e-5): its events must stay within
   5e-4 of strain and its time within 2x (the time step is apart from delta).
2. **Quasi-static**, 1000 steps of delta = 1e-5 from the circle
   (:data:`analysis.lib.quasistatic_engines.MODEL`: bond normals, N = 200, V = 50, 50, 30,
   J = 0.1; a kick every 1e-3 of strain): ``mdwrinkle run`` against a LAMMPS
   ``minimize`` (``min_style cg``) loop over the same steps and kicks to the
   same RMS tolerance (:class:`analysis.lib.quasistatic_engines.LammpsCG`).  Goal: at most 0.5x.
3. **The default run with its plots**: ``mdwrinkle run`` of the packaged
   default system in a fresh ``git clone`` of this checkout's HEAD (no
   compiled bytecode of the package yet).  Goal: at most 10 s.
4. **Start-up**: ``mdwrinkle --version`` as a whole process (goal: at most
   0.5 s), and from the start of a process to the end of the default run's
   first step (``ShrinkRun.run(on_step=...)``; target: at most 1 s); the
   median of :data:`STARTUP_REPEATS` processes each.

Usage (LAMMPS: ``pip install lammps mpich``; without it the LAMMPS columns say why)::

    python -m analysis.goals [--out DIR] [--fine-looks]     # ~3 min on 2 idle cores
    python -m analysis.goals --tiny                          # seconds: the tests' check of the script

Writes ``<out>/goals.md`` and ``goals.json`` (default ``$MDWRINKLE_ANALYSIS_OUT/goals`` or
analysis/output/goals).
The machine's load average at the start and the end is recorded: on a shared
machine the numbers are upper bounds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from analysis.lib import quasistatic_engines as qs
from analysis.lib.paths import ROOT, default_output
from analysis.lib.tables import markdown_table
from analysis.lib.timing import timed_process

OUTPUT = default_output("goals")

#: The goals' finite-rate case.
FINITE_MODEL = {"N": 200, "R0": 15.0, "a3": 0.3, "J": 0.02, "V1": 50.0, "V2": 2.0, "V3": 1.0,
                "bending": "bond"}
FINITE_RATE = 2e-4
FINITE_MAX_STRAIN = 0.26
LAMMPS_DT = 0.003
#: Looks of the finer runs of goal 1.
FINER_DELTAS = (2.5e-4, 1e-4)

#: The quasi-static goal: steps of delta from the circle.
QS_STEPS, QS_DELTA = 1000, 1e-5

#: Processes timed for each start-up figure (the median is reported).
STARTUP_REPEATS = 5

#: --tiny: a few seconds each (the script's own test).
TINY = {"finite_max_strain": 0.004, "qs_steps": 20}


def toml(tables: dict) -> str:
    """A system file's text."""
    return "".join(f"[{name}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in values.items())
                   for name, values in tables.items())


def mdwrinkle_run(system_file: Path, out: Path, *extra: str, root: Path = ROOT) -> dict:
    """``python -m mdwrinkle.cli run`` as a whole process; its wall time and summary."""
    command = [sys.executable, "-m", "mdwrinkle.cli", "run", "--out", str(out), "--overwrite",
               "--quiet", *extra]
    if system_file is not None:
        command.insert(4, str(system_file))
    wall, _ = timed_process(command, cwd=root, env={"PYTHONPATH": str(root)})
    summary = json.loads((out / "summary.json").read_text())
    return {"wall_s": wall, "summary": summary}


def event_strains(summary: dict) -> dict:
    """First generation (strain, mode) and breakdown strain of a summary."""
    first, breakdown = summary.get("first_generation"), summary.get("breakdown")
    return {"first_strain": first and first["strain"], "first_mode": first and first["mode"],
            "breakdown_strain": breakdown and breakdown["strain"]}


LAMMPS_FINITE = """
import json, sys
from analysis.lib import finite_rate_engines as finite
from analysis.lib.lammps import lammps_available
from mdwrinkle.config.schema import ModelParameters
ok, why = lammps_available()
if not ok:
    print(json.dumps({{"skipped": why}})); sys.exit(0)
model = ModelParameters(**{model!r})
engine = finite.LammpsBrownian(model, finite.start(model, 0), rate={rate!r}, dt={dt!r},
                               temperature=finite.TEMPERATURE, seed=0)
row = finite.run_events(engine, model, stop_after="second", max_strain={max_strain!r})
print(json.dumps({{"first_strain": row["first_strain"], "first_mode": row["first_mode"],
                  "breakdown_strain": row["breakdown_strain"], "steps": row["steps"]}}))
"""

LAMMPS_QUASISTATIC = """
import json, sys
from analysis.lib import quasistatic_engines as qs
from analysis.lib.lammps import lammps_available
from mdwrinkle.model.geometry import initial_positions, seeded_noise
from mdwrinkle.config.schema import ModelParameters, system_from_dict
from mdwrinkle.protocols.quasistatic.stepper import automatic_tolerance
ok, why = lammps_available()
if not ok:
    print(json.dumps({{"skipped": why}})); sys.exit(0)
system = system_from_dict({system!r})
model, noise, p = system.model, system.noise, system.protocol
tolerance = automatic_tolerance(system)
x = initial_positions(model) + seeded_noise(2 * model.N, noise.amplitude, noise.seed, draw=0)
cg = qs.LammpsCG(model, x, tolerance)
x, worst, calls = *cg.relax(x, model.a2_0)[:2], 0
kick_every = max(1, round(noise.kick_interval / p.delta))
for step in range(1, {steps} + 1):
    start = x + seeded_noise(2 * model.N, noise.kick_amplitude, noise.seed, draw=step) \\
        if step % kick_every == 0 else x
    x, rms, n = cg.relax(start, model.a2_at(step * p.delta))
    worst, calls = max(worst, rms), calls + n
print(json.dumps({{"worst_rms": worst, "tolerance": tolerance, "minimize_calls": calls}}))
"""


def lammps_process(script: str) -> dict:
    """A LAMMPS loop as a whole process from the repository root (it imports analysis.lib):
    its wall time and what it printed."""
    lib = Path(sys.prefix) / "lib"
    env = {"PYTHONPATH": str(ROOT), "LD_LIBRARY_PATH": f"{lib}:{os.environ.get('LD_LIBRARY_PATH', '')}"}
    wall, out = timed_process([sys.executable, "-c", script], cwd=ROOT, env=env)
    result = json.loads(out.strip().splitlines()[-1])
    return result if "skipped" in result else {**result, "wall_s": wall}


def finite_goal(work: Path, max_strain: float, fine_looks: bool, finer=FINER_DELTAS) -> dict:
    """Goal 1: the finite-rate case, mdwrinkle at several deltas, LAMMPS fix brownian."""
    from mdwrinkle.protocols.registry import get_protocol

    rows = []
    for delta in (None, *finer, *((1e-5,) if fine_looks else ())):
        protocol = {"kind": "finite_rate", "rate": FINITE_RATE, "dt": 0.0,
                    "max_strain": max_strain, "report_every": 100, "trajectory_every": 1000,
                    "checkpoint_every": 2000, **({} if delta is None else {"delta": delta})}
        path = work / f"finite_{delta}.toml"
        path.write_text(toml({"model": FINITE_MODEL, "protocol": protocol}))
        result = mdwrinkle_run(path, work / f"finite_{delta}", "--no-plots")
        stepper = result["summary"]["stepper"]
        rows.append({"delta": get_protocol("finite_rate").default_delta if delta is None else delta,
                     "default": delta is None, "wall_s": result["wall_s"], "dt": stepper["dt"],
                     **event_strains(result["summary"])})
    script = LAMMPS_FINITE.format(model=FINITE_MODEL, rate=FINITE_RATE,
                                  dt=LAMMPS_DT, max_strain=max_strain)
    return {"mdwrinkle": rows, "lammps": lammps_process(script)}


def quasistatic_goal(work: Path, steps: int) -> dict:
    """Goal 2: 1000 quasi-static steps from the circle, mdwrinkle run against LAMMPS CG."""
    tables = {"model": qs.MODEL,
              "protocol": {"kind": "quasistatic", "delta": QS_DELTA, "max_strain": steps * QS_DELTA,
                           "report_every": 100, "trajectory_every": 1000, "checkpoint_every": 2000},
              "noise": {"symmetry_breaking": "kick"}}
    path = work / "quasistatic.toml"
    path.write_text(toml(tables))
    result = mdwrinkle_run(path, work / "quasistatic", "--no-plots")
    from mdwrinkle.config.schema import load_system

    system = load_system(path).to_dict()
    lammps = lammps_process(LAMMPS_QUASISTATIC.format(system=system, steps=steps))
    return {"steps": result["summary"]["steps"], "mdwrinkle_s": result["wall_s"], "lammps": lammps}


def default_run_goal(work: Path, max_strain: float | None) -> dict:
    """Goal 3: the default ``mdwrinkle run`` with its plots in a fresh clone of HEAD."""
    clone = work / "clone"
    subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True)
    commit = subprocess.run(["git", "-C", str(clone), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True, check=True).stdout.strip()
    extra = () if max_strain is None else ("--max-strain", str(max_strain))
    result = mdwrinkle_run(None, clone / "runs" / "default", *extra, root=clone)
    plots = sorted(p.name for p in (clone / "runs" / "default" / "plots").iterdir())
    return {"wall_s": result["wall_s"], "commit": commit, "plots": plots,
            **event_strains(result["summary"])}


FIRST_STEP = """
import sys, time
from mdwrinkle.config.schema import default_system
from mdwrinkle.runner.shrink_run import ShrinkRun
run = ShrinkRun(default_system(), sys.argv[1], overwrite=True)
run.run(max_steps=1, on_step=lambda step: print(time.time()))
"""


def startup_goal(work: Path, repeats: int) -> dict:
    """Goal 4: ``mdwrinkle --version``, and process start to the end of the first step."""
    env = {"PYTHONPATH": str(ROOT)}
    version = sorted(timed_process([sys.executable, "-m", "mdwrinkle.cli", "--version"], ROOT, env)[0]
                     for _ in range(repeats))
    first = []
    for k in range(repeats):
        began = time.time()
        _, out = timed_process([sys.executable, "-c", FIRST_STEP, str(work / f"first_{k}")], ROOT, env)
        first.append(float(out.strip().splitlines()[-1]) - began)
    return {"version_s": version[len(version) // 2], "first_step_s": sorted(first)[len(first) // 2],
            "repeats": repeats}


def strain(value) -> str:
    return "-" if value is None else f"{value:.4g}"


def ratio(mine: float, theirs: dict) -> str:
    return f"{mine / theirs['wall_s']:.2f}x" if "wall_s" in theirs else "n/a"


def markdown(results: dict) -> str:
    fin, qs, run = results["finite"], results["quasistatic"], results["default_run"]
    start = results["startup"]
    default = next(r for r in fin["mdwrinkle"] if r["default"])
    lam = fin["lammps"]
    lam_s = f"{lam['wall_s']:.1f} s" if "wall_s" in lam else f"skipped: {lam['skipped']}"
    qlam = qs["lammps"]
    qlam_s = f"{qlam['wall_s']:.1f} s" if "wall_s" in qlam else f"skipped: {qlam['skipped']}"
    lines = [
        "# The goals, whole processes",
        "",
        f"Command: `{results['command']}`  ",
        f"Load average at the start {results['load_start']}, at the end {results['load_end']} "
        f"(2 cores; shared: upper bounds). {results['total_s']:.0f} s in all.",
        "",
    ]
    lines += markdown_table(["goal", "mdwrinkle", "LAMMPS", "ratio", "target"], [
        [f"finite rate, default delta {default['delta']:g} (dt {default['dt']:.3g})",
         f"{default['wall_s']:.1f} s", f"fix brownian dt {LAMMPS_DT}: {lam_s}",
         ratio(default['wall_s'], lam), "<= 0.5x"],
        [f"quasi-static, {qs['steps']} steps of {QS_DELTA:g} from the circle", f"{qs['mdwrinkle_s']:.1f} s",
         f"CG: {qlam_s}", ratio(qs['mdwrinkle_s'], qlam), "<= 0.5x"],
        [f"default `mdwrinkle run` with plots, fresh clone ({run['commit']})", f"{run['wall_s']:.1f} s",
         "", "", "<= 10 s"],
        [f"`mdwrinkle --version` (median of {start['repeats']})", f"{start['version_s']:.2f} s", "", "",
         "<= 0.5 s"],
        [f"process start to the default run's first step (median of {start['repeats']})",
         f"{start['first_step_s']:.2f} s", "", "", "<= 1 s"]])
    lines += ["", "Finite rate, events by delta (the time step is apart from delta: the same trajectory, "
              "looked at more often):", ""]
    rows = [[f"{r['delta']:g}{' (default)' if r['default'] else ''}", f"{r['dt']:.4g}", f"{r['wall_s']:.1f}",
             f"{r['wall_s'] / default['wall_s']:.2f}", f"{strain(r['first_strain'])} (n = {r['first_mode']})",
             strain(r['breakdown_strain'])] for r in fin["mdwrinkle"]]
    if "wall_s" in lam:
        rows.append(["LAMMPS, checks every 2e-4", LAMMPS_DT, f"{lam['wall_s']:.1f}", "",
                     f"{strain(lam['first_strain'])} (n = {lam['first_mode']})", strain(lam['breakdown_strain'])])
    lines += markdown_table(["delta", "dt", "wall s", "x default", "first generation", "breakdown"], rows)
    if "wall_s" in qlam:
        lines += ["", f"Quasi-static LAMMPS loop: worst RMS {qlam['worst_rms']:.3g} against the "
                      f"tolerance {qlam['tolerance']:.3g}, {qlam['minimize_calls']} minimize calls."]
    lines += ["", f"Default run: plots {', '.join(run['plots'])}; first generation "
                  f"{strain(run['first_strain'])} (n = {run['first_mode']}), breakdown "
                  f"{strain(run['breakdown_strain'])}."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUTPUT, help="output folder (default analysis/output/goals)")
    parser.add_argument("--tiny", action="store_true", help="seconds: short runs (the script's test)")
    parser.add_argument("--fine-looks", action="store_true", help="also the finite-rate run at delta = 1e-5")
    parser.add_argument("--workers", type=int, default=1, help="ignored (one process at a time)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    results = {"command": "python -m analysis.goals " + " ".join(argv if argv is not None else sys.argv[1:]),
               "load_start": round(os.getloadavg()[0], 2)}
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        if args.tiny:
            results["finite"] = finite_goal(work, TINY["finite_max_strain"], False, FINER_DELTAS[:1])
        else:
            results["finite"] = finite_goal(work, FINITE_MAX_STRAIN, args.fine_looks)
        results["quasistatic"] = quasistatic_goal(work, TINY["qs_steps"] if args.tiny else QS_STEPS)
        results["default_run"] = default_run_goal(work, 0.01 if args.tiny else None)
        results["startup"] = startup_goal(work, 1 if args.tiny else STARTUP_REPEATS)
    results["load_end"] = round(os.getloadavg()[0], 2)
    results["total_s"] = time.perf_counter() - started
    (args.out / "goals.json").write_text(json.dumps(results, indent=1))
    text = markdown(results)
    (args.out / "goals.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
