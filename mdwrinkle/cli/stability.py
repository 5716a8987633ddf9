"""``mdwrinkle stability [SYSTEM.toml] [--out DIR]``: the linear prediction of the onset (Eq. sim).

Prints the onset strain ``s_c`` and mode ``n_c`` of the circular state
(:func:`mdwrinkle.theory.stability.linear_onset`), searched up to the system's
``protocol.max_strain`` (or ``--max-strain``, as ``mdwrinkle run`` takes it);
optionally for a list of bending constants, with figures
(:mod:`mdwrinkle.plots.stability`), and with ``--nonlinear`` the weakly
nonlinear expansion of the bifurcation (:mod:`mdwrinkle.theory.bifurcation`:
its Landau coefficient, sub- or supercritical, the branch's amplitude).
``--out DIR`` also writes ``stability.json`` (what ``--json`` prints),
``dispersion.png`` and, with ``--J-values``, ``onset_map.png`` into DIR.

Bounded time: the system passes the size limit of
:func:`mdwrinkle.config.limits.check_memory` before any work, and the scan costs
``N`` times about 75 mode-spectrum evaluations.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from mdwrinkle.errors import ParameterError
from mdwrinkle.cli.system_options import add_out_option, add_system_arguments, system_from_args
from mdwrinkle.config.schema import SystemParameters
from mdwrinkle.theory.stability import OnsetPrediction, dispersion_strains, linear_onset, onset_map

__all__ = ["add_cli", "describe", "describe_nonlinear", "parse_J_values", "run_cli"]

#: Files ``--out DIR`` writes: the prediction, the dispersion figure, the onsets against J.
OUT_FILES = {"json": "stability.json", "dispersion": "dispersion.png", "onset_map": "onset_map.png"}


def parse_J_values(words: str | list[str]) -> tuple[float, ...]:
    """The ``--J-values`` words (space- or comma-separated numbers) as floats; ParameterError
    names the bad entry."""
    words = [words] if isinstance(words, str) else words
    values = []
    for item in (part for word in words for part in word.split(",") if part.strip()):
        try:
            value = float(item)
        except ValueError:
            raise ParameterError(f"--J-values: {item.strip()!r} is not a number; "
                                 "accepted: numbers >= 0, space-separated") from None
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


def describe_nonlinear(prediction: OnsetPrediction) -> str:
    """Lines of the weakly nonlinear expansion at the onset of ``prediction``
    (:func:`mdwrinkle.theory.bifurcation.landau_expansion`)."""
    from mdwrinkle.theory.bifurcation import landau_expansion

    if prediction.onset_strain is None or prediction.mode < 2:
        return "  nonlinear: no wrinkle onset to expand"
    e = landau_expansion(prediction.model, onset=(prediction.onset_strain, prediction.mode))
    lines = [f"  nonlinear: {e.kind} (Landau coefficient C4 = {e.quartic:.6g} +- "
             f"{e.quartic_uncertainty:.2g}, of which the slaved modes 0 and 2 n_c "
             f"{e.slaved_quartic:.6g}; E - E_circle = q'(s_c) (s - s_c) a^2 + C4 a^4 with "
             f"q'(s_c) = {e.quadratic_slope:.6g})"]
    if e.amplitude_prefactor is not None:
        lines.append(f"  branch: a(s) = {e.amplitude_prefactor:.6g} sqrt(s - s_c)")
    elif e.kind == "subcritical":
        lines.append("  branch: none past s_c (it bends back below s_c): the rings leave the "
                     "circle by a jump")
    lines.append(f"  convention: {e.convention}")
    return "\n".join(lines)


def _nonlinear_json(prediction: OnsetPrediction) -> dict | None:
    from mdwrinkle.theory.bifurcation import landau_expansion

    if prediction.onset_strain is None or prediction.mode < 2:
        return None
    return landau_expansion(prediction.model,
                            onset=(prediction.onset_strain, prediction.mode)).as_json()


def _system(args: argparse.Namespace) -> SystemParameters:
    return system_from_args(args)[0]


def run_cli(args: argparse.Namespace) -> int:
    """Run ``mdwrinkle stability``; returns the exit status."""
    from mdwrinkle.plots.stability import plot_dispersion, plot_onset_map

    J_values = parse_J_values(args.J_values) if args.J_values else ()
    system = _system(args)
    model, max_strain = system.model, system.protocol.max_strain
    prediction = linear_onset(model, max_strain)
    scan = onset_map(model, J_values, max_strain) if J_values else ()

    def row(p, **extra):
        data = dict(**extra, **p.as_json())
        if args.nonlinear:
            data["nonlinear"] = _nonlinear_json(p)
        return data

    result = [row(p, J=p.model.J) for p in scan] if scan else row(prediction)
    if args.json:
        print(json.dumps(result))
    else:
        print(describe(prediction))
        if args.nonlinear:
            print(describe_nonlinear(prediction))
        for p in scan:
            print("  " + describe(p))
            if args.nonlinear:
                print("  " + describe_nonlinear(p).replace("\n", "\n  "))
    written = []
    if args.plot:
        figure = Path(args.plot)
        figure = figure if figure.suffix else figure.with_suffix(".png")
        written.append(figure)
        plot_dispersion(model, dispersion_strains(prediction), figure)
        if scan:
            written.append(figure.with_name(f"{figure.stem}_J{figure.suffix}"))
            plot_onset_map(scan, written[-1])
    if args.out is not None:
        from mdwrinkle.util.atomic_files import write_json

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / OUT_FILES["json"], result)
        written.append(out / OUT_FILES["json"])
        written.append(out / OUT_FILES["dispersion"])
        plot_dispersion(model, dispersion_strains(prediction), written[-1])
        if scan:
            written.append(out / OUT_FILES["onset_map"])
            plot_onset_map(scan, written[-1])
    if written:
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
    parser.add_argument("--json", action="store_true",
                        help='print {"onset_strain": float|null, "mode": int|null}; with '
                        "--J-values a list of such objects, each with its J")
    add_out_option(parser, help="also write " + ", ".join(OUT_FILES.values()) + " (the last "
                   "with --J-values) into this folder (created if missing)")
    parser.add_argument("--plot", metavar="FILE", default=None,
                        help="write the dispersion figure to FILE (.png appended without a "
                        "suffix; with --J-values also the onsets against J to FILE_J.png); "
                        "missing folders are created")
    parser.add_argument("--J-values", dest="J_values", nargs="+", metavar="J", default=None,
                        help="also predict the onset for each of these bending constants "
                        "(space-separated)")
    parser.add_argument("--nonlinear", action="store_true",
                        help="also the weakly nonlinear expansion at the onset: the Landau "
                        "coefficient C4 of the energy along the critical mode (the other modes "
                        "relaxed), sub- or supercritical, and the branch a(s) = A sqrt(s - s_c)")
    parser.set_defaults(func=run_cli)
