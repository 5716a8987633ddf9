"""Quickstart: the Python API of mdwrinkle in one script (docs/api.md).

Shrinks the default system (finite rate, N = 200; about 10 s) with one key
changed, reports along the way with a reporter of your own (OpenMM's
``describeNextReport``/``report`` shape), then reads the run folder back
for analysis: events, observables as a pandas DataFrame, spectra, and the
trajectory as an mdtraj Trajectory whose time is the strain::

    python examples/quickstart.py [--out runs/quickstart] [--set KEY=VALUE ...]

``--set`` changes any key of the system (``model.J=0.02``, ``model.N=48``,
...), as on the command line; tests/test_api.py runs this script on a small
system that way.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import mdwrinkle  # noqa: E402
from mdwrinkle.config.overrides import parse_override  # noqa: E402


class EnergyPrinter:
    """Prints the strain and the energy of Eq. (sim) every ``every`` steps."""

    def __init__(self, every: int):
        self.every = every
        self.reports = 0

    def describeNextReport(self, run):  # noqa: N802 - OpenMM's name
        # steps until the next report; positions, velocities, forces, energy wanted?
        return (self.every - run.currentStep % self.every, True, False, False, True)

    def report(self, run, state):
        self.reports += 1
        print(f"  step {state.step:5d}  strain {state.strain:.4f}  energy {state.energy:+.6f}"
              f"  events so far: {', '.join(state.events) or 'none'}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="runs/quickstart", help="run folder")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="change one key of the system (repeatable)")
    args = parser.parse_args(argv)
    out = Path(args.out)

    # 1. a system: the packaged default with one key changed (and any --set)
    system = mdwrinkle.default_system().replace(model={"J": 0.02})
    system = mdwrinkle.apply_overrides(system, [parse_override(text) for text in args.set])
    onset = mdwrinkle.linear_onset(system.model, system.protocol.max_strain)
    print(f"linear stability: s_c = {onset.onset_strain}, n_c = {onset.mode}")

    # 2. the run object, a reporter of our own, the run
    run = mdwrinkle.ShrinkRun(system, out, overwrite=True)
    printer = EnergyPrinter(every=max(1, run.n_steps // 10))
    run.reporters.append(printer)
    run.run()
    for warning in run.summary.warnings:
        print(f"warning: {warning}")
    print(f"status {run.summary.status}; first generation {run.first_generation}; "
          f"breakdown {run.breakdown}")

    # 3. the folder read back
    result = mdwrinkle.load_run(out)
    obs = result.observables
    print(obs[["strain", "energy", "outer_mode", "outer_amplitude"]].tail())
    print(f"trajectory: {result.trajectory.n_frames} frames, strain "
          f"{result.trajectory.time[0]:.4f} .. {result.trajectory.time[-1]:.4f}")
    spectra = result.spectra
    print(f"spectra: {spectra['outer'].shape[0]} rows x {len(spectra['mode'])} modes")

    # 4. a figure of our own
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.semilogy(obs["strain"], obs["outer_amplitude"], label="dominant mode, outer chain")
    if onset.onset_strain is not None:
        ax.axvline(onset.onset_strain, color="grey", ls="--", label="s_c (linear stability)")
    if result.first_generation is not None:
        ax.axvline(result.first_generation.strain, color="tab:red", ls=":",
                   label="first generation")
    ax.set_xlabel("strain s = 1 - a2/a2_0")
    ax.set_ylabel("amplitude (length, units of Eq. sim)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "quickstart.png", dpi=100)
    print(f"figure: {out / 'quickstart.png'}; reports made by our reporter: {printer.reports}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
