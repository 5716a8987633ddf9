"""``mdwrinkle metrology data.csv``: a strip's Young's modulus from wrinkle wavelengths (Fig. 2).

Reads balloon measurements (:func:`mdwrinkle.theory.metrology.read_csv`), fits
Eq. (lambda) (:func:`mdwrinkle.theory.metrology.fit_metrology`), prints the report
and optionally draws Fig. 2 (:func:`mdwrinkle.plots.metrology.plot_fit`).
``--synthetic N`` first writes N balloons drawn with the paper's numbers.
``--out DIR`` writes the report (``metrology.txt``) and Fig. 2
(``metrology.png``) into DIR, and there the synthetic CSV when no CSV is named.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mdwrinkle.cli.system_options import add_out_option
from mdwrinkle.errors import ParameterError
from mdwrinkle.theory.metrology import (
    OPTIONAL_COLUMNS,
    PAPER,
    REQUIRED_COLUMNS,
    fit_metrology,
    read_csv,
    synthetic_data,
    write_csv,
)

__all__ = ["add_cli", "run_cli"]

#: Files ``--out DIR`` writes: the fit's report and Fig. 2.
OUT_FILES = {"report": "metrology.txt", "figure": "metrology.png"}


def add_cli(subparsers) -> None:
    """Add the ``metrology`` subcommand to the ``mdwrinkle`` command line."""
    parser = subparsers.add_parser(
        "metrology",
        help="fit a strip's Young's modulus from wrinkle wavelengths (Fig. 2)",
        description="Fit E (Fig. 2(b)) and the power-law exponent (Fig. 2(a)) from balloon "
                    "measurements in a CSV file with columns " + ", ".join(REQUIRED_COLUMNS)
                    + " (optional " + ", ".join(OPTIONAL_COLUMNS) + "), SI units.",
    )
    parser.add_argument("csv", type=Path, nargs="?", default=None,
                        help="measurements; with --synthetic, the file to create (default "
                             "balloons_synthetic_<N>_seed<S>.csv)")
    parser.add_argument("--plot", type=Path, metavar="IMAGE",
                        help="draw Fig. 2 (a) and (b) to this file (.png appended if it has no suffix)")
    add_out_option(parser, help="write " + " and ".join(OUT_FILES.values()) + " into this folder "
                   "(created if missing), and there the --synthetic CSV when none is named")
    parser.add_argument("--synthetic", type=int, metavar="N",
                        help="first write N synthetic balloons (paper's numbers) to CSV")
    parser.add_argument("--seed", type=int, metavar="S", help="seed of --synthetic (default 0)")
    parser.add_argument("--width", type=float, default=PAPER.w, metavar="W",
                        help=f"strip width w in m (default {PAPER.w:g})")
    parser.add_argument("--poisson", type=float, default=PAPER.nu, metavar="NU",
                        help=f"Poisson ratio nu (default {PAPER.nu:g})")
    parser.add_argument("--h-min", type=float, default=0.0, metavar="H",
                        help="leave out strips thinner than H metres (default 0)")
    parser.set_defaults(func=run_cli)


def run_cli(args: argparse.Namespace) -> int:
    """Run ``mdwrinkle metrology``; returns the exit status."""
    from mdwrinkle.plots.figure import save
    from mdwrinkle.plots.metrology import plot_fit

    if args.csv is None:
        if args.synthetic is None:
            raise ParameterError("csv: give the measurements file (or --synthetic N to make one)")
        seed = 0 if args.seed is None else args.seed
        args.csv = Path(args.out or ".") / f"balloons_synthetic_{args.synthetic}_seed{seed}.csv"
        args.csv.parent.mkdir(parents=True, exist_ok=True)
    if args.synthetic is not None:
        if args.csv.exists():
            raise ParameterError(f"--synthetic: {args.csv} exists; refusing to overwrite it")
        seed = 0 if args.seed is None else args.seed
        write_csv(synthetic_data(args.synthetic, seed), args.csv)
        print(f"wrote {args.synthetic} synthetic balloons (seed {seed}) to {args.csv}")
    elif args.seed is not None:
        raise ParameterError("--seed is only used with --synthetic")
    data = read_csv(args.csv)
    result = fit_metrology(data, w=args.width, nu=args.poisson, h_min=args.h_min)
    print(result.summary())
    figure = plot_fit(data, result) if args.plot is not None or args.out is not None else None
    if args.plot is not None:
        print(f"wrote {save(figure, args.plot, dpi=150)}")
    if args.out is not None:
        from mdwrinkle.util.atomic_files import atomic_path

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        with atomic_path(out / OUT_FILES["report"]) as tmp:
            tmp.write_text(result.summary() + "\n", encoding="utf-8")
        print(f"wrote {out / OUT_FILES['report']}, {save(figure, out / OUT_FILES['figure'], dpi=150)}")
    return 0
