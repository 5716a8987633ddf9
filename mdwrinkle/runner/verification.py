"""``mdwrinkle run --verify``: the run repeated with its numerical setting made finer.

The events of a run depend on its numerical settings (the time step of a
finite rate, the stopping rule of the paper's CG, the shrink step of the
quasi-static loop).  A verification reruns the same system with the setting
that its protocol declares finer (:meth:`mdwrinkle.protocols.protocol.Protocol.refined_options`:
finite_rate dt / 2, an automatic dt halved from the value it took; paper_cg
ftol / 100; quasistatic delta / 2) into the subfolder
:data:`~mdwrinkle.runner.folder.VERIFICATION_FOLDER` of the run folder (a run
folder itself: a second ``--verify`` resumes or reuses it), and reports the
shift of each event's strain, refined minus coarse, as that event's numerical
uncertainty: ``numerical_uncertainty`` (its size) of the event's record and
headline in ``summary.json``, and ``verification`` with the signed shifts.  A
shift above :data:`SHIFT_LIMIT`, or an event that only one of the two runs
sees, is a warning (``summary.json`` ``warnings`` and stderr).

The shift measures the error of the coarser run only if the refined one is
closer to the limit; it is an estimate, not a bound (a non-monotonic
convergence, as that of the breakdown in dt, can show a small shift by
chance).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mdwrinkle.config.schema import SystemParameters, system_from_dict
from mdwrinkle.errors import ParameterError
from mdwrinkle.protocols.registry import get_protocol
from mdwrinkle.runner.files import write_json
from mdwrinkle.runner.folder import SUMMARY_FILE, VERIFICATION_FOLDER, RunFolder
from mdwrinkle.runner.summary import VERIFY_WARNING_PREFIX, RunSummary

__all__ = ["SHIFT_LIMIT", "WARNING_PREFIX", "compare_events", "refined_system", "verify_run"]

#: A shift of an event's strain above this (in strain) is warned about (the
#: project's convergence target, 1e-3 of strain).
SHIFT_LIMIT = 1e-3

#: Relative slack of that comparison: strains are multiples of delta, and a shift of
#: exactly the limit (two looks of 5e-4) must not read as above it by round-off.
SHIFT_SLACK = 1e-9

#: The start of every warning of a verification (a second one replaces them).
WARNING_PREFIX = VERIFY_WARNING_PREFIX

#: The events compared, in order.
EVENT_NAMES = ("first_generation", "second_generation", "breakdown")


def refined_system(system: SystemParameters, stepper: dict[str, Any]) -> tuple[SystemParameters, dict]:
    """``(system refined, {key: value})``: ``system`` with the ``[protocol]`` keys of
    its protocol's :meth:`~mdwrinkle.protocols.protocol.Protocol.refined_options`, from
    the run's ``stepper`` description."""
    kind = system.protocol.kind
    refined = get_protocol(kind).refined_options(system, stepper)
    if not refined:
        raise ParameterError(f"--verify: protocol.kind = {kind!r} declares no refined rerun "
                             "(Protocol.refined_options); accepted: a protocol that declares one")
    return system.replace(protocol=refined), dict(refined)


def compare_events(coarse: RunSummary, fine: RunSummary) -> dict[str, dict[str, Any]]:
    """Each event of either run: its strain in both, the shift (refined minus coarse,
    None unless both saw it) and for the first generation the band centroid in both."""
    compared = {}
    for name in EVENT_NAMES:
        a, b = coarse.event(name), fine.event(name)
        if a is None and b is None:
            continue
        entry = {"strain": None if a is None else a.strain,
                 "refined_strain": None if b is None else b.strain,
                 "shift": None if a is None or b is None else b.strain - a.strain}
        if name == "first_generation":
            entry.update(centroid=None if a is None else a.centroid,
                         refined_centroid=None if b is None else b.centroid)
        compared[name] = entry
    return compared


def shift_warnings(compared: dict[str, dict[str, Any]], words: str, fine: RunSummary) -> list[str]:
    """One line per event that moved by more than :data:`SHIFT_LIMIT` or that one run
    alone saw, and one if the refined run did not finish."""
    lines = []
    for name, entry in compared.items():
        label = name.replace("_", " ")
        if entry["shift"] is None:
            seen, unseen = (("this run", "the refined run") if entry["refined_strain"] is None
                            else ("the refined run", "this run"))
            lines.append(f"{WARNING_PREFIX}the {label} is seen by {seen} only, not by {unseen} "
                         f"({words}): its strain is not converged")
        elif abs(entry["shift"]) > SHIFT_LIMIT * (1.0 + SHIFT_SLACK):
            lines.append(f"{WARNING_PREFIX}the {label} moves by {entry['shift']:+.4g} of strain "
                         f"at {words} (more than {SHIFT_LIMIT:g}): not converged in that setting")
    if not fine.finished:
        lines.append(f"{WARNING_PREFIX}the refined run stopped unfinished ({fine.status}): "
                     "rerun with --verify to resume it")
    return lines


def describe_refined(refined: dict[str, Any]) -> str:
    """``protocol.dt = 0.15, protocol.scheme = implicit``."""
    return ", ".join(f"protocol.{k} = {v:.6g}" if isinstance(v, float) else f"protocol.{k} = {v}"
                     for k, v in refined.items())


def verify_run(folder: str | Path, progress: bool = False, overwrite: bool = False) -> RunSummary:
    """Rerun the finished run in ``folder`` refined (into ``folder/verify``), and write the
    shifts into its ``summary.json``; returns the updated summary.

    The caller holds ``folder``'s lock (``mdwrinkle run`` does); the refined run holds
    its own.  ``overwrite`` starts the refined run afresh.

    Raises
    ------
    ParameterError
        If ``folder`` holds no finished run, or its protocol declares no refinement.
    """
    from mdwrinkle.runner.shrink_run import ShrinkRun  # the run itself: loaded on use

    folder = Path(folder)
    summary = RunSummary.read(folder)
    if not summary.finished:
        raise ParameterError(f"--verify: {folder} holds an unfinished run (status "
                             f"{summary.status}); accepted: a finished run (resume it first)")
    system = system_from_dict(summary.parameters)
    fine_system, refined = refined_system(system, summary.stepper)
    sub = folder / VERIFICATION_FOLDER
    RunFolder(folder).record([VERIFICATION_FOLDER])  # the parent's manifest names it first
    with ShrinkRun(fine_system, sub, overwrite=overwrite, progress=progress) as run:
        if not (run.finished and (sub / SUMMARY_FILE).exists()):
            run.run()
    fine = RunSummary.read(sub)
    compared = compare_events(summary, fine)
    words = describe_refined(refined)
    data = summary.to_json()
    for name, entry in compared.items():
        if name in data["events"]:  # the record and its headline (EventBrief.of reads the same)
            uncertainty = None if entry["shift"] is None else abs(entry["shift"])
            data["events"][name]["numerical_uncertainty"] = uncertainty
            data[name]["numerical_uncertainty"] = uncertainty
    data["warnings"] = [w for w in data["warnings"] if not w.startswith(WARNING_PREFIX)] + \
        shift_warnings(compared, words, fine)
    data["verification"] = {"folder": VERIFICATION_FOLDER, "refined": refined,
                            "limit": SHIFT_LIMIT, "finished": fine.finished, "events": compared}
    verified = RunSummary.from_json(data)
    write_json(folder / SUMMARY_FILE, verified.to_json())
    return verified
