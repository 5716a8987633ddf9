"""``mdwrinkle run [SYSTEM.toml] [--out DIR]``: a shrink run (any protocol) as a command."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from mdwrinkle.cli.system_options import add_system_arguments, folder_name, system_from_args
from mdwrinkle.errors import ParameterError, RunFailure, describe_os_error
from mdwrinkle.runner.summary import VERIFY_WARNING_PREFIX, EventBrief, RunSummary, record_plots


def format_strain(event: EventBrief) -> str:
    """``strain 0.16850 ± 0.00025 (between looks) ± 0.0012 (verify)``: the event's strain, half the
    strain between its rule's looks and, once verified, the shift of the refined rerun."""
    res, num = event.look_resolution, event.numerical_uncertainty
    decimals = 5 if not res else max(5, math.ceil(-math.log10(res)) + 1)
    text = f"strain {event.strain:.{decimals}f}"
    if res is not None:
        text += f" ± {res:.2g} (between looks)"
    if num is not None:
        text += f" ± {num:.2g} (verify)"
    return text


def format_band(event: EventBrief) -> str:
    """``band centroid n = 79.3, width 4.1`` of a first generation, where recorded."""
    if event.centroid is None:
        return ""
    return f", band centroid n = {event.centroid:.1f}, width {event.width:.1f}"


def format_verification(summary: RunSummary) -> list[str]:
    """The refined rerun's settings and each event's shift (``mdwrinkle run --verify``)."""
    from mdwrinkle.runner.verification import describe_refined

    check = summary.verification
    if not check:
        return []
    lines = [f"verification:      rerun at {describe_refined(check['refined'])} in "
             f"{check['folder']}/" + ("" if check["finished"] else " (unfinished)")]
    for name, entry in check["events"].items():
        moved = ("seen in one run only" if entry["shift"] is None
                 else f"shift {entry['shift']:+.2g}")
        strains = " -> ".join("none" if s is None else f"{s:.6g}"
                              for s in (entry["strain"], entry["refined_strain"]))
        lines.append(f"  {name.replace('_', ' ') + ':':<17} {strains} ({moved})")
    return lines


def format_summary(summary: RunSummary) -> str:
    """The short end-of-run summary: events with their uncertainties, modes, and the
    linear-stability prediction."""
    lines = [f"status: {summary.status} after {summary.steps} steps "
             f"(strain {summary.final_strain:.5f})"]
    if summary.message:
        lines.append(f"  {summary.message}")
    for name in ("first_generation", "second_generation"):
        event = summary.event(name)
        text = "not seen" if event is None else (
            f"{format_strain(event)}, mode n = {event.mode}{format_band(event)}"
            + (f", amplitude {event.amplitude:.3g}" if event.amplitude is not None else ""))
        if event is not None and event.growing_mode != event.mode:
            text += f" (mode that grew first: n = {event.growing_mode})"
        lines.append(f"{name.replace('_', ' ') + ':':<19} {text}")
    if summary.first_generation_life is not None:
        lines.append(f"first generation life: {summary.first_generation_life:.5f} of strain (to the "
                     "second generation or the breakdown)")
    breakdown = summary.breakdown
    text = "not seen" if breakdown is None else format_strain(breakdown)
    lines.append(f"{'breakdown:':<19} {text}")
    lines += format_verification(summary)
    prediction = summary.linear_stability
    if prediction is not None:
        if prediction["onset_strain"] is None:
            lines.append("linear stability:  the circular state stays stable up to max_strain")
        else:
            lines.append(f"linear stability:  onset at strain {prediction['onset_strain']:.5f}, "
                         f"mode n = {prediction['mode']}")
    conventions = summary.conventions
    lines.append(f"conventions: protocol = {conventions['protocol']}, bending = "
                 f"{conventions['bending']}, V pairing = equation's, symmetry breaking = "
                 f"{conventions['symmetry_breaking']}")
    for note in summary.resume_notes:
        lines.append(f"resumed: {note}")
    return "\n".join(lines)


def engine_words(engine) -> str:
    """Where the run's energies and forces are computed, for its header line."""
    if engine.name == "openmm":
        return f"engine = OpenMM, platform = {engine.platform}"
    return "engine = NumPy reference"


def describe_step(run) -> str:
    """The header's step, in the protocol's words
    (:meth:`mdwrinkle.protocols.protocol.Protocol.describe_step`)."""
    from mdwrinkle.protocols.registry import get_protocol

    return get_protocol(run.system.protocol.kind).describe_step(run.system, run.stepper.describe())


def draw_plots(out: Path, gif: bool) -> None:
    """Draw the run's figures and note them in summary.json; an I/O error there is a
    failure of the work (exit 1)."""
    from mdwrinkle.plots import plot_run

    try:
        record_plots(out, plot_run(out, gif=gif))
    except OSError as exc:
        raise RunFailure(f"plots: {describe_os_error(exc)}") from exc


def run_main(args: argparse.Namespace) -> int:
    """Run (or resume) the shrink, then draw: ``summary.json`` and ``final_state.npz`` are
    written by the run before any figure, and the plotting libraries are imported only
    after it."""
    from mdwrinkle.runner.shrink_run import ShrinkRun
    from mdwrinkle.runner.folder import (CHECKPOINT_FILE, FINAL_STATE_FILE, OBSERVABLES_FILE, PLOTS,
                                         SPECTRA_FILE, SUMMARY_FILE, TRAJECTORY_FILE, RunFolder)

    system, name = system_from_args(args)
    out = Path(args.out) if args.out else Path("runs") / folder_name(args)
    if args.resume and not (out / CHECKPOINT_FILE).exists():
        raise ParameterError(f"--resume: {out} holds no checkpoint to resume from")
    with RunFolder(out).lock() as lock:  # one run per folder: a second is refused, naming this one
        run = ShrinkRun(system, out, overwrite=args.overwrite, progress=not args.quiet, lock=lock)
        if run.finished and (out / SUMMARY_FILE).exists():  # the same system, run to its end
            summary = RunSummary.read(out)
            print(f"mdwrinkle run: {out} already complete ({summary.status} after "
                  f"{summary.steps} steps); --overwrite to run it again")
            if args.verify:
                summary = verify(out, summary, args)
            print(format_summary(summary))
            if args.verify:
                print_warnings([w for w in summary.warnings if w.startswith(VERIFY_WARNING_PREFIX)])
            return 0
        p = system.protocol
        print(f"mdwrinkle run: {name} -> {out} ({p.kind}, N = {system.model.N}, J = "
              f"{system.model.J}, bending = {system.model.bending}, {describe_step(run)}, "
              f"{engine_words(run.stepper.engine)})")
        print_warnings(run.warnings)
        started = time.perf_counter()
        try:
            run.run()
        finally:
            if not args.no_plots:
                draw_plots(out, gif=not args.no_gif)
        summary = RunSummary.read(out)
        if args.verify:
            summary = verify(out, summary, args)
    print(format_summary(summary))
    print_warnings(summary.warnings[len(run.warnings):])
    print(f"wall time {time.perf_counter() - started:.1f} s")
    names = [SUMMARY_FILE, OBSERVABLES_FILE, SPECTRA_FILE, TRAJECTORY_FILE, FINAL_STATE_FILE]
    print(f"outputs in {out}/ ({', '.join(names + ([PLOTS + '/'] if summary.plots else []))})")
    return 0


def verify(out: Path, summary: RunSummary, args: argparse.Namespace) -> RunSummary:
    """``--verify``: the refined rerun into ``out/verify`` (:mod:`mdwrinkle.runner.verification`),
    its warnings printed; the updated summary."""
    from mdwrinkle.config.schema import system_from_dict
    from mdwrinkle.runner.folder import VERIFICATION_FOLDER
    from mdwrinkle.runner.verification import describe_refined, refined_system, verify_run

    _, refined = refined_system(system_from_dict(summary.parameters), summary.stepper)
    print(f"mdwrinkle run: --verify: the same run at {describe_refined(refined)} -> "
          f"{out / VERIFICATION_FOLDER}", flush=True)
    return verify_run(out, progress=not args.quiet, overwrite=args.overwrite)


def print_warnings(warnings: list[str]) -> None:
    """Each warning as one line on stderr."""
    for warning in warnings:
        print(f"mdwrinkle run: warning: {warning}", file=sys.stderr, flush=True)


def add_cli(subparsers) -> None:
    from mdwrinkle.protocols.registry import protocol_kinds
    from mdwrinkle.runner.folder import PLOTS

    parser = subparsers.add_parser(
        "run", help="shrink the inner chain (any protocol) and record the wrinkling",
        description="Shrink of the inner chain (section 'Second Generation Wrinkling') under "
                    f"the system's protocol.kind: {', '.join(protocol_kinds())}. "
                    "Rerunning into the same --out folder resumes from its last checkpoint.",
    )
    add_system_arguments(parser)
    parser.add_argument("--out", help="run folder (default: runs/<system name>, then the --set "
                                      "keys: runs/default__model.J_0.05)")
    parser.add_argument("--resume", action="store_true",
                        help="require a checkpoint in --out and continue from it")
    parser.add_argument("--overwrite", action="store_true", help="start afresh in --out")
    parser.add_argument("--no-plots", action="store_true", help=f"do not draw {PLOTS}/")
    parser.add_argument("--no-gif", action="store_true",
                        help=f"draw {PLOTS}/ without the animation rings.gif (the other figures "
                             "are kept)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--verify", action="store_true",
                        help="then rerun with the protocol's numerical setting made finer "
                             "(finite_rate dt/2, paper_cg ftol/100, quasistatic delta/2) into "
                             "OUT/verify; each event's shift is its numerical uncertainty, "
                             "a shift over 1e-3 is warned about"),
    parser.set_defaults(func=run_main)
