"""The events of a system against its numerical settings: the studies of analysis/convergence.py.

A :class:`Study` is one system and one protocol, and a few settings of its numerical
knobs (finite_rate: the time step and the scheme; quasistatic: ``delta`` and the
tolerance; paper_cg: ``ftol`` and ``itmax``): the first is what the package does by
default, the last the reference (the most refined).  Each setting runs once per seed
(:func:`run_study`, a cached sweep through :func:`analysis.lib.common.run`); the table
gives each event's strain (the mean over the seeds, and their spread), and the verdict
the shift of the default from the reference against :data:`TARGET`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from analysis.lib import common
from analysis.lib.tables import markdown_table
from mdwrinkle.config.schema import SystemParameters

#: The events compared: sweep column and name.
EVENTS = (("first_strain", "first generation"), ("second_strain", "second generation"),
          ("breakdown_strain", "breakdown"))

#: What "converged" means here: every event within this of strain of the reference.
TARGET = 1e-3


@dataclass(frozen=True)
class Study:
    """One system, one protocol, its settings (label -> dotted overrides) and seeds.

    ``settings[0]`` is the package's default setting, ``settings[-1]`` the reference.
    """

    name: str
    base: SystemParameters
    knobs: str
    settings: tuple[tuple[str, dict], ...]
    seeds: tuple[int, ...] = (0,)


@dataclass(frozen=True)
class Outcome:
    """The events of each setting of a study: ``strains[label][column]`` (one per seed, None
    where the event was not seen) and the wall seconds of each setting (summed over seeds)."""

    study: Study
    strains: dict[str, dict[str, list]]
    modes: dict[str, list]
    seconds: dict[str, float]


def run_study(study: Study, args) -> Outcome:
    """Run every setting of ``study`` at every seed (a sweep cached under
    ``<out>/sweeps/convergence_<name>``)."""
    points, labels = [], []
    keys = list(dict.fromkeys(key for _, overrides in study.settings for key in overrides))
    tables = study.base.to_dict()
    for label, overrides in study.settings:
        for seed in study.seeds:
            # every point names every swept key (the base's value where the setting keeps it)
            named = {key: overrides.get(key, tables[key.rpartition(".")[0]][key.rpartition(".")[2]])
                     for key in keys}
            points.append({**named, "noise.seed": seed})
            labels.append(label)
    slug = re.sub(r"[^A-Za-z0-9]+", "_", study.name).strip("_")
    rows = common.run(f"convergence_{slug}", study.base, points, args)
    strains = {label: {column: [] for column, _ in EVENTS} for label, _ in study.settings}
    modes = {label: [] for label, _ in study.settings}
    seconds = {label: 0.0 for label, _ in study.settings}
    for label, row in zip(labels, rows):
        for column, _ in EVENTS:
            strains[label][column].append(row.get(column))
        modes[label].append(row.get("first_mode"))
        seconds[label] += float(row.get("wall_seconds") or 0.0)
    return Outcome(study, strains, modes, seconds)


def mean_and_spread(values: list) -> tuple[float | None, float | None, int]:
    """Mean and sample standard deviation of the seen values (None if none or one), and
    how many were not seen."""
    seen = [float(v) for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    missing = len(values) - len(seen)
    if not seen:
        return None, None, missing
    spread = float(np.std(seen, ddof=1)) if len(seen) > 1 else None
    return float(np.mean(seen)), spread, missing


def cell(values: list) -> str:
    """``0.13450`` (one seed), ``0.13450 ± 0.00020`` (mean ± spread of the seeds), ``none``."""
    mean, spread, missing = mean_and_spread(values)
    if mean is None:
        return "none"
    text = f"{mean:.5f}" if spread is None else f"{mean:.5f} ± {spread:.5f}"
    return text + (f" ({missing} none)" if missing else "")


def shifts(outcome: Outcome) -> dict[str, tuple[float | None, float | None]]:
    """Per event: the default's mean minus the reference's, and the standard error of that
    difference from the seeds' spread (None with one seed, or where an event is missing)."""
    default, reference = outcome.study.settings[0][0], outcome.study.settings[-1][0]
    out = {}
    for column, name in EVENTS:
        a, sa, ma = mean_and_spread(outcome.strains[default][column])
        b, sb, mb = mean_and_spread(outcome.strains[reference][column])
        if a is None or b is None or ma or mb:
            out[name] = (None, None)
            continue
        n = len(outcome.study.seeds)
        error = None if sa is None or sb is None else math.sqrt((sa ** 2 + sb ** 2) / n)
        out[name] = (a - b, error)
    return out


def verdict(outcome: Outcome) -> str:
    """One line: each event's shift from the reference and whether it is within :data:`TARGET`."""
    parts = []
    both_missing = []
    default, reference = outcome.study.settings[0][0], outcome.study.settings[-1][0]
    for name, (shift, error) in shifts(outcome).items():
        column = next(c for c, n in EVENTS if n == name)
        if shift is None:
            seen = [mean_and_spread(outcome.strains[label][column])[0] is not None
                    for label in (default, reference)]
            if not any(seen):
                both_missing.append(name)
            else:
                parts.append(f"{name}: seen in {'the default' if seen[0] else 'the reference'} only")
            continue
        within = abs(shift) <= TARGET * (1 + 1e-9)  # strains are multiples of delta: no round-off verdict
        spread = "" if error is None else f" ± {error:.5f}"
        parts.append(f"{name} {shift:+.5f}{spread} ({'within' if within else 'beyond'} {TARGET:g})")
    if both_missing:
        parts.append(f"{' and '.join(both_missing)}: in neither")
    return "; ".join(parts)


def table(outcomes: list[Outcome]) -> list[str]:
    """The markdown table of every study, then one verdict line per study."""
    body = []
    for outcome in outcomes:
        study = outcome.study
        for index, (label, _) in enumerate(study.settings):
            role = " (default)" if index == 0 else " (reference)" if index == len(study.settings) - 1 else ""
            modes = [m for m in outcome.modes[label] if m is not None]
            body.append([study.name, study.base.protocol.kind, label + role, len(study.seeds),
                         *[cell(outcome.strains[label][column]) for column, _ in EVENTS],
                         ", ".join(str(int(m)) for m in modes) or "-",
                         f"{outcome.seconds[label] / len(study.seeds):.1f}"])
    lines = markdown_table(["system", "protocol", "setting", "seeds", *[name for _, name in EVENTS],
                            "n1 (each seed)", "wall s per run"], body)
    lines += ["", "Shift of the default setting from the reference (mean over the seeds; ± the "
              "standard error of the difference from the seeds' spread):", ""]
    lines += [f"* **{o.study.name}** ({o.study.knobs}): {verdict(o)}" for o in outcomes]
    return lines
