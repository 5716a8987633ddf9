"""``mdwrinkle stability [SYSTEM.toml]``: the linear prediction of the onset (Eq. sim).

Prints the onset strain ``s_c`` and mode ``n_c`` of the circular state
(:func:`mdwrinkle.theory.stability.linear_onset`), searched up to the system's
``protocol.max_strain`` (or ``--max-strain``, as ``mdwrinkle run`` takes it);
optionally for a list of bending constants and with figures
(:mod:`mdwrinkle.plots.stability`).

Bounded time: the system passes the size limit of
:func:`mdwrinkle.config.limits.check_memory` before any work, and the scan costs
``N`` times about 75 mode-spectrum evaluations (about 2.3 s each at
``N = 10^6`` on one core).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from mdwrinkle.errors import ParameterError
from mdwrinkle.cli.system_options import add_system_arguments, system_from_args
from mdwrinkle.config.schema import SystemParameters
from mdwrinkle.theory.stability import OnsetPrediction, dispersion_strains, linear_onset, onset_map

__all__ = ["add_cli", "describe", "parse_J_values", "run_cli"]


def parse_J_values(text: str) -> tuple[float, ...]:
    """``"0.1,0.2,..."`` as floats; ParameterError names the bad entry."""
    values = []
    for item in text.split(","):
        try:
            value = float(item)
        except ValueError:
            raise ParameterError(f"--J-values: {item.strip()!r} is not a number; "
                                 "accepted: comma-separated numbers >= 0") from None
        if not (math.isfinite(value) and value >= 0):
            raise ParameterError(f"--J-values: got {value!r}; accepted: finite numbers >= 0")
        values.append(value)
    return tuple(values)


def describe(prediction: OnsetPrediction) -> str:
    """One line: ``s_c``, ``n_c`` and the wavelength, or that the ring stays circular."""
    m = prediction.model
    head = f"N={m.N} J={m.J:g} V1={m.V1:g} V2={m.V2:g} V3={m.V3:g} bending={m.bending}"
    if prediction.onset_strain is None:
        return f"{head}: circular state stable up to s = {prediction.max_strain:g}"
    return (f"{head}: onset strain s_c = {prediction.onset_strain:.9g}, mode n_c = "
            f"{prediction.mode}, wavelength 2 pi R1/n_c = {prediction.wavelength:.6g}")


def _system(args: argparse.Namespace) -> SystemParameters:
    return system_from_args(args, **{"protocol.max_strain": args.max_strain})[0]


def run_cli(args: argparse.Namespace) -> int:
    """Run ``mdwrinkle stability``; returns the exit status."""
    from mdwrinkle.plots.stability import plot_dispersion, plot_onset_map

    J_values = parse_J_values(args.J_values) if args.J_values else ()
    system = _system(args)
    model, max_strain = system.model, system.protocol.max_strain
    prediction = linear_onset(model, max_strain)
    scan = onset_map(model, J_values, max_strain) if J_values else ()
    if args.json:
        rows = [dict(J=p.model.J, **p.as_json()) for p in scan]
        print(json.dumps(rows if scan else prediction.as_json()))
    else:
        print(describe(prediction))
        for p in scan:
            print("  " + describe(p))
    if args.plot:
        written = [f"{args.plot}_dispersion.png"]
        plot_dispersion(model, dispersion_strains(prediction), written[0])
        if scan:
            written.append(f"{args.plot}_J.png")
            plot_onset_map(scan, written[1])
        print("wrote " + ", ".join(map(str, written)), file=sys.stderr if args.json else sys.stdout)
    return 0


def add_cli(subparsers) -> None:
    """Add ``mdwrinkle stability``: the linear prediction of the onset (Eq. sim)."""
    parser = subparsers.add_parser(
        "stability",
        help="linear stability of the circular state: onset strain s_c and mode n_c",
        description="Exact linear stability of the circular equilibrium of Eq. (sim): "
        "the strain s_c at which it first becomes unstable and the mode n_c that goes "
        "first, searched up to the system's protocol.max_strain.",
    )
    add_system_arguments(parser)
    parser.add_argument("--max-strain", type=float, default=None,
                        help="override protocol.max_strain (as for mdwrinkle run)")
    parser.add_argument("--json", action="store_true",
                        help='print {"onset_strain": float|null, "mode": int|null}; with '
                        "--J-values a list of such objects, each with its J")
    parser.add_argument("--plot", metavar="PREFIX", default=None,
                        help="write PREFIX_dispersion.png (and PREFIX_J.png with --J-values); "
                        "missing folders are created")
    parser.add_argument("--J-values", dest="J_values", metavar="J1,J2,...", default=None,
                        help="also predict the onset for each of these bending constants")
    parser.set_defaults(func=run_cli)
