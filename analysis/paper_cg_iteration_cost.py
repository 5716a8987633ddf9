"""paper_cg's cost per CG iteration at N = 200: Eq. (sim) alone, with the excluded volume,
both engines, against LAMMPS ``min_style cg`` at the same absolute stopping rule.

The same shrink steps (``--steps``, delta of systems/paper_cg.toml) from the same settled
start, each configuration ``--repeats`` times in alternation, timed in CPU seconds of the
process (``time.process_time``: this machine is shared, and a wall clock under a load of
10 on 2 cores reads 3-5x the quiet cost; everything here is single-threaded, LAMMPS on one
rank in the same process); the fastest of the repeats is reported, the median beside it.  With ``--contact
STATE`` (an ``.npz`` with ``positions`` and ``strain``, e.g. a run's checkpoint, or
``.npy`` positions with ``--contact-strain``) the steps start there instead: the chains
in contact, where the excluded volume's terms are evaluated.  LAMMPS (``pip install
lammps mpich``) runs Eq. (sim) alone (it has no particle-segment WCA), with NR's rule
at the paper's absolute slack: ``etol = ftol |F| / |E|`` (analysis/paper_cg_benchmark.py).

Usage, from the repository root::

    .venv/bin/python -m analysis.paper_cg_iteration_cost --quick
    .venv/bin/python -m analysis.paper_cg_iteration_cost --contact runs/x/checkpoint.npz

Prints a Markdown table.

The CPU time of a shared machine moves with its load; a count of instructions does not.
``--count-steps K --contact STATE`` runs just K shrink steps of the NumPy engine with the
excluded volume (``--alone``: Eq. (sim) alone); under valgrind, the difference of the counts at K = 1 and K = 0 (the
set-up alone) is one step's instructions, the same on every run::

    valgrind --tool=callgrind --callgrind-out-file=/dev/null .venv/bin/python -m analysis.paper_cg_iteration_cost --count-steps 1 --contact STATE
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from analysis.lib.lammps import lammps_available
from analysis.lib.paths import ROOT
from mdwrinkle.config.schema import load_system
from mdwrinkle.model import reference
from mdwrinkle.model.geometry import initial_positions, seeded_noise
from mdwrinkle.protocols import make_stepper

SYSTEM = ROOT / "systems" / "paper_cg.toml"
EXCLUDED_VOLUME = {"excluded_volume": {}}


def configurations(J: float):
    base = load_system(SYSTEM).replace(model={"J": J})
    for extra in ({}, EXCLUDED_VOLUME):
        for engine in ("openmm", "reference"):
            yield (f"{engine}, {'+ excluded volume' if extra else 'Eq. (sim) alone'}",
                   base.replace(model={"extra": extra}, protocol={"engine": engine}))


def start_of(system, contact: tuple[np.ndarray, float] | None):
    if contact is not None:
        return contact
    m = system.model
    start = initial_positions(m) + seeded_noise(2 * m.N, system.noise.amplitude, system.noise.seed, draw=0)
    stepper = make_stepper(system, start)
    stepper.settle()
    return stepper.positions, 0.0


def time_steps(system, start: np.ndarray, strain: float, steps: int) -> tuple[float, int]:
    """Seconds and CG iterations of ``steps`` shrink steps from ``start`` at ``strain``."""
    stepper = make_stepper(system, start)
    stepper.place(start, strain)
    delta, work = system.protocol.delta, 0
    began = time.process_time()
    for k in range(1, steps + 1):
        work += stepper.advance(strain + k * delta).work
    return time.process_time() - began, work


def time_lammps(system, start: np.ndarray, strain: float, steps: int) -> tuple[float, int] | None:
    if not lammps_available()[0]:
        return None
    from analysis.paper_cg_benchmark import LammpsEnergyCG

    m, p = system.model, system.protocol
    f_paper = reference.energy(start, m, m.a2_at(strain))
    etol = p.ftol * abs(f_paper) / abs(f_paper + m.N * m.J)
    lmp = LammpsEnergyCG(m, start, tolerance=0.0)
    try:
        x, work, began = start, 0, time.process_time()
        for k in range(1, steps + 1):
            x, its = lmp.step(x, m.a2_at(strain + k * p.delta), etol)
            work += its
        return time.process_time() - began, work
    finally:
        lmp.close()


def load_contact(path: Path | None, strain: float | None):
    if path is None:
        return None
    if path.suffix == ".npy":
        return np.load(path), float(strain)
    with np.load(path) as data:
        return np.array(data["positions"]), float(data["strain"]) if strain is None else float(strain)


def count_steps(J: float, contact: tuple[np.ndarray, float] | None, steps: int,
                configuration: str = "reference, + excluded volume") -> int:
    """``steps`` shrink steps of the NumPy engine's ``configuration`` from ``contact`` (0: only
    the set-up); prints their CG iterations."""
    if contact is None:
        raise SystemExit("--count-steps needs --contact STATE")
    system = dict(configurations(J))[configuration]
    stepper = make_stepper(system, contact[0])
    stepper.place(*contact)
    work = sum(stepper.advance(contact[1] + k * system.protocol.delta).work for k in range(1, steps + 1))
    print(f"CG iterations: {work}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100 steps, 2 repeats")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--J", type=float, default=0.005)
    parser.add_argument("--contact", type=Path, help="start state (.npz positions + strain, or .npy)")
    parser.add_argument("--contact-strain", type=float)
    parser.add_argument("--no-lammps", action="store_true")
    parser.add_argument("--count-steps", type=int, metavar="K",
                        help="only K shrink steps of the NumPy engine + excluded volume from --contact "
                             "(to be counted by valgrind --tool=callgrind; module docstring)")
    parser.add_argument("--alone", action="store_true", help="with --count-steps: Eq. (sim) alone")
    args = parser.parse_args(argv)
    if args.count_steps is not None:
        return count_steps(args.J, load_contact(args.contact, args.contact_strain), args.count_steps,
                           "reference, Eq. (sim) alone" if args.alone else "reference, + excluded volume")
    steps, repeats = (100, 2) if args.quick else (args.steps, args.repeats)
    contact = load_contact(args.contact, args.contact_strain)
    configs = list(configurations(args.J))
    starts = {name: start_of(system, contact) for name, system in configs}
    times: dict[str, list[float]] = {name: [] for name, _ in configs}
    iterations: dict[str, int] = {}
    if not args.no_lammps:
        times["LAMMPS min_style cg, Eq. (sim) alone"] = []
    for _ in range(repeats):
        for name, system in configs:
            seconds, work = time_steps(system, *starts[name], steps)
            times[name].append(1e3 * seconds / work)
            iterations[name] = work
        if not args.no_lammps:
            name, (system, start) = "LAMMPS min_style cg, Eq. (sim) alone", (configs[0][1], starts[configs[0][0]])
            timed = time_lammps(system, *start, steps)
            if timed is None:
                times.pop(name)
            else:
                times[name].append(1e3 * timed[0] / timed[1])
                iterations[name] = timed[1]
    where = f"from {args.contact} (s = {contact[1]:.5f})" if contact else "from the settled circle"
    print(f"paper_cg per CG iteration, N = 200, J = {args.J:g}, {steps} steps of delta "
          f"{configs[0][1].protocol.delta:g} {where}, {repeats} repeats\n")
    print("| configuration | CPU ms per iteration (fastest) | median | iterations per step |")
    print("|---|---|---|---|")
    for name, values in times.items():
        print(f"| {name} | {min(values):.3f} | {statistics.median(values):.3f} | "
              f"{iterations[name] / steps:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
