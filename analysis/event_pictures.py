"""Pictures of the rings at each event of chosen runs (mdwrinkle.plots.plot_run).

Runs (cached sweeps of analysis.fig5, run here if missing): the literal model at
J = 1 (zigzag first generation, then breakdown) and the finite-mode variant
"bond_stiff_soft" at J = 0.1 and J = 1 (subcritical jump to a collapsed
shape).  For each, plot_run draws plots/rings.png (rings at every recorded
event, deviations magnified), spectra.png and observables.png in the run
folder; rings.png is copied to OUTPUT/events_<name>.png (``--out``, default
analysis/output/) and, with ``--update-figures``, to analysis/figures/ if it is
at most 200 kB.

    .venv/bin/python -m analysis.event_pictures --quick
"""

from __future__ import annotations

import shutil

from analysis.lib import common, fig5_sweeps, plotting, readings
from mdwrinkle.plots import plot_run

CHOSEN = {"literal": [1.0], "bond_stiff_soft": [0.1, 1.0]}


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("analysis.event_pictures", args)
    estimate = 0.0
    for variant, J_values, protocol, model in fig5_sweeps.setups(args):
        wanted = [J for J in J_values if args.tiny or J in CHOSEN.get(variant, [])]
        base = readings.base_system(variant, protocol=protocol, model=model)
        rows = common.run(fig5_sweeps.sweep_name(variant, protocol, common.mode_name(args)), base,
                          [{"model.J": J} for J in J_values if J in wanted], args)
        estimate += common.estimate_full(rows, len(wanted), readings.PAPER_DELTA, args.workers)
        for row in rows:
            paths = plot_run(row["folder"])
            rings = next(p for p in paths if p.name == "rings.png")
            name = f"events_{variant}_J{row['point']['model.J']:g}.png"
            common.OUTPUT.mkdir(parents=True, exist_ok=True)
            shutil.copy(rings, common.OUTPUT / name)
            print(f"wrote {common.OUTPUT / name} (from {rings})")
            if args.update_figures and rings.stat().st_size < 200_000:
                plotting.FIGURES.mkdir(parents=True, exist_ok=True)
                shutil.copy(rings, plotting.FIGURES / name)
                print(f"updated {plotting.FIGURES / name}")
    clock.done(estimate, " (delta = 1e-5, upper bound)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
