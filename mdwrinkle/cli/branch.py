"""``mdwrinkle branch [SYSTEM.toml]``: the wrinkled branch from the first bifurcation.

Continues the equilibria of Eq. (sim) from the onset (:mod:`mdwrinkle.theory.branch`),
prints the weakly nonlinear expansion, the stable range and the events (secondary
bifurcations, folds, branch switches, and the end: contact or crossing of the
chains, :mod:`mdwrinkle.detect.contact`), and writes ``branch.csv``, ``branch.json`` and the
bifurcation diagram ``branch.png`` into ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from mdwrinkle.cli.system_options import add_system_arguments, system_from_args

__all__ = ["add_cli", "branch_main"]


def branch_main(args: argparse.Namespace) -> int:
    """Run ``mdwrinkle branch``; returns the exit status."""
    from mdwrinkle.plots.branch import plot_branch
    from mdwrinkle.theory.bifurcation import landau_expansion
    from mdwrinkle.theory.branch import continue_branch
    from mdwrinkle.util.atomic_files import write_json
    from mdwrinkle.util.blas_threads import one_blas_thread

    system, _ = system_from_args(args)
    model = system.model
    with one_blas_thread():  # the onset's dense eigenproblems: BLAS threads only spin
        expansion = landau_expansion(model, system.protocol.max_strain)
    print(f"onset s_c = {expansion.onset_strain:.9g}, n_c = {expansion.mode}: {expansion.kind} "
          f"(C4 = {expansion.quartic:.6g} +- {expansion.quartic_uncertainty:.2g})")
    branch = continue_branch(model, expansion, max_strain=args.to_strain,
                             max_amplitude=args.max_amplitude, points=args.points)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = branch.table()
    with open(out / "branch.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    write_json(out / "branch.json", {"expansion": expansion.as_json(), "events": list(branch.events),
                                     "stopped": branch.stopped,
                                     "stable_range": branch.stable_range()})
    plot_branch(branch, out / "branch.png")
    stable = branch.stable_range()
    print(f"{len(branch.points)} points, stopped: {branch.stopped}")
    print("stable: " + ("none" if stable is None else
                        f"s - s_c = {stable[0] - expansion.onset_strain:.3e} .. "
                        f"{stable[1] - expansion.onset_strain:.3e}"))
    for event in branch.events:
        print("  " + ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}"
                               for k, v in event.items()))
    print(f"wrote {out / 'branch.csv'}, {out / 'branch.json'}, {out / 'branch.png'}")
    return 0


def add_cli(subparsers) -> None:
    """Add ``mdwrinkle branch``."""
    parser = subparsers.add_parser(
        "branch", help="continue the wrinkled branch from the first bifurcation",
        description="Pseudo-arclength continuation of the equilibria of Eq. (sim) from the "
                    "linear onset: the bifurcation diagram (amplitude, energy, lowest Hessian "
                    "eigenvalue against strain), its stable range and its secondary "
                    "bifurcations, folds and crossing.")
    add_system_arguments(parser)
    parser.add_argument("--out", default="branch", help="folder of branch.csv, branch.json, "
                                                        "branch.png (default: branch)")
    parser.add_argument("--points", type=int, default=400,
                        help="most branch points (default 400; the branch ends earlier at "
                             "contact or crossing)")
    parser.add_argument("--to-strain", dest="to_strain", type=float, default=None,
                        help="stop past this strain")
    parser.add_argument("--max-amplitude", dest="max_amplitude", type=float, default=None,
                        help="stop at this amplitude of mode n_c (default: none)")
    parser.set_defaults(func=branch_main)
