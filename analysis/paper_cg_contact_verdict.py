"""Is paper_cg's post-collapse state (chains kept apart by the excluded volume) a minimum?

Reads a finished paper_cg run folder (its system and ``final_state.npz``), and at its
final a2:

1. the CG's state: RMS and largest residual force, participation ratio and dominant
   shape mode of the outer chain (:mod:`mdwrinkle.detect.long_wave`), whether the
   chains cross;
2. the CG continued from there with ``--itmax`` iterations (the issue's 1e5) and the
   same ftol rule: iterations used, whether the rule stopped it, the same measures;
3. Newton (the quasi-static protocol's damped Newton, the term's Hessian blocks) to
   RMS force ``--tolerance`` from the CG's state: converged or not, the same measures,
   its distance to the CG's state;
4. the lowest eigenvalues of the Hessian of Eq. (sim) + the terms at each state
   (rigid motions give three near-zero ones);
5. with ``--continue-steps K``: Newton's state carried on in strain, K quasi-static
   steps of ``--continue-delta`` (a2 shrunk by that fraction of a2_0 each, Newton + the
   term from the previous state, as the quasi-static protocol does): whether the lobed
   state is a branch that persists as a2 shrinks, or a transient of the CG.

Usage, from the repository root::

    .venv/bin/python -m analysis.paper_cg_contact_verdict RUN_FOLDER [--itmax 100000] \
        [--continue-steps 5 --continue-delta 1e-3]
    .venv/bin/python -m analysis.paper_cg_contact_verdict --tiny   # seconds: N = 48, a saved contact state

Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from analysis.lib.paths import ROOT
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.detect import long_wave
from mdwrinkle.detect.events import broken
from mdwrinkle.detect.spectra import ChainSpectrum
from mdwrinkle.model.engine import ReferenceEngine
from mdwrinkle.model.hessian import RingHessian
from mdwrinkle.protocols.paper_cg.numerical_recipes import frprmn
from mdwrinkle.protocols.quasistatic.newton import NewtonMinimizer
from mdwrinkle.runner.results import load_run

#: The tests' saved collapse state (tests/test_terms.py::CONTACT_STATE): N = 48, s = 0.09.
TINY_STATE = ROOT / "tests" / "data" / "paper_cg_contact_n48.npy"
TINY_MODEL = {"N": 48, "R0": 4.0, "a3": 0.3, "J": 0.005, "V1": 50.0, "V2": 2.0, "V3": 1.0,
              "bending": "bond", "extra": {"excluded_volume": {}}}


def measures(name: str, model, engine, x: np.ndarray, a2: float, hessian: RingHessian, extra: str = "") -> dict:
    f = engine.forces(x, a2)
    norms = np.linalg.norm(f, axis=1)
    values = np.linalg.eigvalsh(hessian.matrix(x, a2).toarray())
    outer = x[:model.N]
    peak = ChainSpectrum(outer).dominant
    return {"state": name, "rms": float(np.sqrt(np.mean(norms ** 2))), "max": float(norms.max()),
            "energy": engine.energy(x, a2), "lowest": values[:6], "pr": long_wave.participation_ratio(outer),
            "mode": int(peak.mode), "amplitude": float(peak.amplitude),
            "crossing": broken(x) or "none", "note": extra, "positions": x}


#: Newton's iteration limit: a CG state far from its minimum needs a few thousand (1000 is the protocol's).
NEWTON_ITERATIONS = 20000


def verdict(model, x: np.ndarray, a2: float, ftol: float, itmax: int, tolerance: float) -> list[dict]:
    engine, hessian = ReferenceEngine(model), RingHessian(model)
    rows = [measures("paper_cg's state", model, engine, x, a2, hessian)]
    began = time.perf_counter()
    result = frprmn(x, lambda y: engine.energy(y, a2), lambda y: -engine.forces(y, a2), ftol, itmax=itmax)
    rows.append(measures("CG continued", model, engine, result.p, a2, hessian,
                         f"{result.iterations} iterations, {'ftol met' if result.converged else 'at itmax'}, "
                         f"{time.perf_counter() - began:.0f} s, moved {np.max(np.abs(result.p - x)):.2e}"))
    began = time.perf_counter()
    newton = NewtonMinimizer(model, NEWTON_ITERATIONS, engine=engine).minimize(x, a2, tolerance)
    rows.append(measures("Newton + term", model, engine, newton.positions, a2, hessian,
                         f"{newton.iterations} iterations, converged {newton.converged}, "
                         f"{time.perf_counter() - began:.0f} s, from the CG's state "
                         f"{np.max(np.abs(newton.positions - x)):.2e}, from the continued CG "
                         f"{np.max(np.abs(newton.positions - result.p)):.2e}"))
    return rows


def continuation(model, x: np.ndarray, a2: float, steps: int, delta: float, tolerance: float) -> list[dict]:
    """Newton's state carried ``steps`` quasi-static steps of ``delta`` a2_0 further in strain."""
    engine, hessian = ReferenceEngine(model), RingHessian(model)
    minimizer = NewtonMinimizer(model, NEWTON_ITERATIONS, engine=engine)
    rows = []
    for k in range(1, steps + 1):
        a2 -= delta * model.a2_0
        began = time.perf_counter()
        newton = minimizer.minimize(x, a2, tolerance)
        moved = np.max(np.abs(newton.positions - x))
        x = newton.positions
        rows.append(measures(f"continued, s = {1.0 - a2 / model.a2_0:.5f}", model, engine, x, a2, hessian,
                             f"{newton.iterations} iterations, converged {newton.converged}, "
                             f"{time.perf_counter() - began:.0f} s, moved {moved:.2e}"))
    return rows


def table(rows: list[dict]) -> str:
    lines = ["| state | RMS force | max force | energy | lowest Hessian eigenvalues | PR | mode | amplitude "
             "| crossing | note |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lowest = ", ".join(f"{v:.2e}" for v in r["lowest"])
        lines.append(f"| {r['state']} | {r['rms']:.2e} | {r['max']:.2e} | {r['energy']:.10g} | {lowest} | "
                     f"{r['pr']:.3f} | {r['mode']} | {r['amplitude']:.3f} | {r['crossing']} | {r['note']} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", type=Path, help="a finished paper_cg run folder")
    parser.add_argument("--tiny", action="store_true", help="N = 48, the tests' saved contact state")
    parser.add_argument("--itmax", type=int, default=100000)
    parser.add_argument("--tolerance", type=float, default=1e-8, help="Newton's RMS force")
    parser.add_argument("--continue-steps", type=int, default=0,
                        help="carry Newton's state this many quasi-static steps further in strain")
    parser.add_argument("--continue-delta", type=float, default=1e-3,
                        help="the strain of each continued step (a fraction of a2_0)")
    args = parser.parse_args(argv)
    if args.continue_steps < 0:
        parser.error(f"--continue-steps: got {args.continue_steps}; accepted: an integer >= 0")
    if not 0.0 < args.continue_delta < 0.1:
        parser.error(f"--continue-delta: got {args.continue_delta}; accepted: 0 < delta < 0.1")
    if args.tiny:
        model = system_from_dict({"model": TINY_MODEL}).model
        x, a2, ftol, itmax, where = np.load(TINY_STATE), model.a2_at(0.09), 1e-10, min(args.itmax, 300), TINY_STATE
    elif args.folder is None:
        parser.error("a run folder, or --tiny")
    else:
        run = load_run(args.folder)
        system, state = run.system, run.final_state
        model, x, a2 = system.model, np.array(state["positions"]), float(state["a2"])
        ftol, itmax, where = system.protocol.ftol, args.itmax, args.folder
    strain = 1.0 - a2 / model.a2_0
    print(f"{where}: N = {model.N}, J = {model.J:g}, extra = {list(model.extra.names)}, s = {strain:.5f}\n")
    rows = verdict(model, x, a2, ftol, itmax, args.tolerance)
    newton = rows[-1].pop("positions")
    for r in rows:
        r.pop("positions", None)
    more = continuation(model, newton, a2, args.continue_steps, args.continue_delta, args.tolerance)
    for r in more:
        r.pop("positions")
    print(table(rows + more))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
