"""Convergence by default: the events at the package's default numerical settings
against more refined ones, on the default system and three systems of REPORT.

* **finite_rate** (the default system, ``mdwrinkle run``): the automatic implicit step
  (:func:`mdwrinkle.protocols.finite_rate.integrators.automatic_time_step`,
  ``dt sigma_h = 0.2`` at the horizon ``2 s_c``), then dt / 2, dt / 4, and the reference:
  explicit Euler at its own automatic step ``1 / lambda_max`` (about 100 times smaller),
  each at several noise seeds.  Each dt draws its own noise (one draw per step), so the
  runs at two steps are two realizations of the same physics: the table gives the mean
  and the spread over the seeds, and the shift of the default from the reference with the
  standard error of that difference.
* **quasistatic** (``systems/quasistatic_literal.toml``, the Fig. 5 reading of Eq. (sim)
  at J = 0.5; ``systems/fig5_text_pairing.toml``, the text's V pairing, at REPORT's quick
  delta 5e-4): delta, delta / 2, the tolerance / 100, and both.
* **paper_cg** (``systems/paper_cg.toml`` at delta 1e-3, REPORT's coarse paper_cg
  runs): ftol 1e-10 (the file's), ftol 1e-12, itmax 1000, and both.

The target: every event (first generation, second generation, breakdown) within 1e-3 of
strain of the reference.

Usage::

    .venv/bin/python -m analysis.convergence --tiny     # seconds: N = 24-48 systems, for the tests
    .venv/bin/python -m analysis.convergence --quick    # minutes: 3 seeds of the default system
    .venv/bin/python -m analysis.convergence            # 6 seeds, finer delta for quasistatic and paper_cg

Writes ``<out>/convergence.md`` (the table of analysis/REPORT.md "Convergence") and keeps
every run under ``<out>/sweeps/convergence_*`` (reused by a rerun).
"""

from __future__ import annotations

import dataclasses

import mdwrinkle
from analysis.lib import common
from analysis.lib.convergence import Study, run_study, table
from analysis.lib.paths import ROOT
from mdwrinkle.config.overrides import apply_overrides
from mdwrinkle.config.schema import load_system
from mdwrinkle.protocols.finite_rate.integrators import automatic_time_step

#: Outputs of every run of the study: few rows and frames, one checkpoint (none is read).
QUIET = {"protocol.report_every": 1000, "protocol.trajectory_every": 1000,
         "protocol.checkpoint_every": 100_000}


def finite_rate_study(name, base, seeds) -> Study:
    dt = automatic_time_step(base.model, base.protocol.rate)
    return Study(name, base, "dt, scheme", (
        (f"implicit, automatic dt = {dt:.4g}", {}),
        (f"implicit, dt = {dt / 2:.4g}", {"protocol.dt": dt / 2}),
        (f"implicit, dt = {dt / 4:.4g}", {"protocol.dt": dt / 4}),
        ("explicit, automatic dt = 1 / lambda_max", {"protocol.scheme": "explicit"}),
    ), seeds)


def quasistatic_study(name, base) -> Study:
    delta = base.protocol.delta
    finer = {"protocol.tolerance_factor": base.protocol.options.tolerance_factor / 100}
    return Study(name, base, "delta, tolerance", (
        (f"delta = {delta:g}, automatic tolerance", {}),
        (f"delta = {delta / 2:g}", {"protocol.delta": delta / 2}),
        ("tolerance / 100", finer),
        (f"delta = {delta / 2:g}, tolerance / 100", {"protocol.delta": delta / 2, **finer}),
    ))


def paper_cg_study(name, base) -> Study:
    ftol, itmax = base.protocol.options.ftol, base.protocol.options.itmax
    return Study(name, base, "ftol, itmax", (
        (f"ftol = {ftol:g}, itmax = {itmax}", {}),
        (f"ftol = {ftol / 100:g}", {"protocol.ftol": ftol / 100}),
        (f"itmax = {5 * itmax}", {"protocol.itmax": 5 * itmax}),
        (f"ftol = {ftol / 100:g}, itmax = {5 * itmax}", {"protocol.ftol": ftol / 100,
                                                        "protocol.itmax": 5 * itmax}),
    ))


def system(path_or_default, **overrides):
    base = mdwrinkle.default_system() if path_or_default is None else load_system(ROOT / path_or_default)
    return apply_overrides(base, {**QUIET, **overrides})


def studies(mode: str) -> list[Study]:
    if mode == "tiny":  # the default setting and the reference only
        small = {"model.N": 48, "model.R0": 6.0}
        return [dataclasses.replace(study, settings=(study.settings[0], study.settings[-1])) for study in [
            finite_rate_study("small finite rate (N = 48)", system(
                None, **small, **{"protocol.rate": 1e-3, "protocol.delta": 1e-3,
                                  "protocol.max_strain": 0.15}), (0,)),
            quasistatic_study("small quasistatic (N = 24)", system(
                None, **{"model.N": 24, "model.R0": 3.0, "model.J": 0.01, "model.bending": "neighbor",
                         "protocol.kind": "quasistatic", "protocol.delta": 1e-3,
                         "protocol.max_strain": 0.03})),
            paper_cg_study("small paper_cg (N = 48)", system(
                None, **{"model.N": 48, "model.R0": 4.0, "model.J": 0.005, "protocol.kind": "paper_cg",
                         "protocol.delta": 2e-3, "protocol.ftol": 1e-8, "protocol.max_strain": 0.09,
                         "noise.symmetry_breaking": "kick"})),
        ]]
    full = mode == "full"
    return [
        finite_rate_study("default", system(None), tuple(range(6 if full else 3))),
        quasistatic_study("quasistatic_literal.toml", system("systems/quasistatic_literal.toml")),
        quasistatic_study("fig5_text_pairing.toml", system("systems/fig5_text_pairing.toml", **{
            "protocol.delta": 2.5e-4 if full else 5e-4})),
        paper_cg_study("paper_cg.toml", system("systems/paper_cg.toml", **{
            "protocol.delta": 5e-4 if full else 1e-3})),
    ]


def main(argv=None) -> int:
    args = common.parser(__doc__.splitlines()[0]).parse_args(argv)
    clock = common.Clock("convergence", args)
    mode = common.mode_name(args)
    outcomes = [run_study(study, args) for study in studies(mode)]
    lines = [f"Convergence ({mode} mode: `python -m analysis.convergence"
             f"{'' if mode == 'full' else ' --' + mode}`)", "", *table(outcomes), ""]
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    (common.OUTPUT / "convergence.md").write_text("\n".join(lines))
    print("\n".join(lines))
    clock.done(None)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
