"""Finite-rate shrink: the error of each time-stepping scheme against explicit Euler as dt grows.

System (the finite-mode system of the finite-rate benchmark): N = 200, R0 = 15, a3 = 0.3,
V = 50, 2, 1, J = 0.01, bending "bond", rate 2e-4, kT = 1.6667e-16, initial
noise of RMS 1e-6 (``geometry.seeded_noise``, draw 0 of the seed, as the run
does).  The flow is x' = F(x; a2(t)) + sqrt(2 kT) xi (Eq. sim, mobility 1).

Reference trajectory: explicit Euler at dt = 0.003 inside OpenMM (the
run's ``CustomIntegrator``, Reference platform, ``openmm-explicit``); the
NumPy explicit Euler (:class:`mdwrinkle.protocols.finite_rate.integrators.ExplicitEulerStepper`) at
dt = 0.003 and 0.0015 checks it and its convergence in dt (full mode).  Schemes: linearly implicit Euler
(:class:`mdwrinkle.protocols.finite_rate.integrators.LinearlyImplicitStepper`) at several dt, with
the Hessian refactored every step or every few steps (``jacobian_every``).

Events, read every 2e-4 of strain by the run's own detector
(:class:`mdwrinkle.detect.events.EventDetector`, default ``[events]``): the first
generation (dominant outer mode amplitude above 0.01 a3 = 0.003) and the
second (a peak at n <= 0.8 n1 above the first generation's band, the band
followed as it drifts).  "Equal accuracy" (the benchmark's rule): the mean
first- and second-generation strains within 0.003 of the reference's, the
mean modes within the reference's run-to-run (seed) range.

Usage::

    .venv/bin/python -m analysis.finite_rate_schemes --tiny    # seconds: N = 200, one seed, to the first generation
    .venv/bin/python -m analysis.finite_rate_schemes --quick   # ~5 min: 2 seeds
    .venv/bin/python -m analysis.finite_rate_schemes           # 6 seeds, plus the NumPy explicit at dt and dt/2 (2 seeds)

Writes ``<out>/finite_rate_schemes.json`` and ``.md`` (``--out``, default
analysis/output).  Every run is cached in ``<out>/finite_rate_schemes_runs_*.jsonl``
and reused by later invocations; ``--seeds 3,4,5 --only-run`` runs a piece
of the full mode (the full mode is ~10 min on 2 cores, so it is run in
pieces of a few minutes).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from analysis.lib.finite_rate_engines import (AMPLITUDE, MODEL, RATE, TEMPERATURE, make_engine, model_for,
                                              run_events)
from analysis.lib.paths import default_output
from analysis.lib.tables import markdown_table

OUTPUT = default_output()

#: Equal accuracy: event strains within this of the reference.
STRAIN_TOLERANCE = 0.003


def run_scheme(model, scheme: str, dt: float, seed: int, *, jacobian_every: int = 1,
               stop_after: str = "second") -> dict:
    """One finite-rate run of ``scheme`` to the second generation (or the first)."""
    options = {"jacobian_every": jacobian_every} if scheme == "implicit" else {}
    engine = make_engine(scheme, model, seed, dt, **options)
    row = {"scheme": scheme, "dt": dt, "seed": seed, "jacobian_every": jacobian_every}
    row.update(run_events(engine, model, stop_after=stop_after))
    return row


def _mean(rows, key):
    """(centre, min, max) over the runs: the mean for strains, the median for modes (a run can
    end its first generation by breakdown at the wrinkle's mode or by the long wave, n = 2)."""
    values = [r[key] for r in rows if r[key] is not None]
    if not values:
        return None
    centre = np.median(values) if key.endswith("_mode") else np.mean(values)
    return float(centre), float(np.min(values)), float(np.max(values))


def _std(rows, key):
    values = [r[key] for r in rows if r[key] is not None]
    return float(np.std(values, ddof=1)) if len(values) > 1 else None


def _difference_se(rows, ref_rows, key):
    """Standard error of the difference of the means of ``key`` (None with < 2 runs on a side)."""
    a = [r[key] for r in rows if r[key] is not None]
    b = [r[key] for r in ref_rows if r[key] is not None]
    if len(a) < 2 or len(b) < 2:
        return None
    return float(np.sqrt(np.var(a, ddof=1) / len(a) + np.var(b, ddof=1) / len(b)))


def summarize(rows: list[dict], reference: tuple[str, float, int]) -> list[dict]:
    """Per scheme: mean/range of the events, differences to the reference, verdict."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["scheme"], r["dt"], r["jacobian_every"]), []).append(r)
    ref_rows = groups[reference]
    ref = {k: _mean(ref_rows, k) for k in ("first_strain", "first_mode", "second_strain",
                                         "second_mode", "end_strain", "end_mode")}
    table = []
    for key, group in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2])):
        entry = {"scheme": key[0], "dt": key[1], "jacobian_every": key[2], "runs": len(group),
                 "first_strain_std": _std(group, "first_strain"),
                 "second_strain_std": _std(group, "second_strain"),
                 "end_strain_std": _std(group, "end_strain"),
                 "end_kinds": sorted({str(r["end_kind"]) for r in group}),
                 "failures": sum(r["failure"] is not None for r in group),
                 "steps": float(np.mean([r["steps"] for r in group])),
                 "wall_s": float(np.mean([r["wall_s"] for r in group]))}
        ok = entry["failures"] == 0
        for event in ("first", "second", "end"):
            s, m = _mean(group, f"{event}_strain"), _mean(group, f"{event}_mode")
            entry[f"{event}_strain"], entry[f"{event}_mode"] = s, m
            se = _difference_se(group, ref_rows, f"{event}_strain")
            entry[f"d_{event}_strain_se"] = se
            rs, rm = ref[f"{event}_strain"], ref[f"{event}_mode"]
            if s is None or rs is None:
                entry[f"d_{event}_strain"] = entry[f"d_{event}_mode"] = None
                if event != "second":
                    ok = ok and s is None and rs is None
                continue
            d_strain, d_mode = s[0] - rs[0], m[0] - rm[0]
            spread = max(rm[2] - rm[1], 1.0)
            entry[f"d_{event}_strain"], entry[f"d_{event}_mode"] = d_strain, d_mode
            entry[f"{event}_mode_spread_ref"] = spread
            if event != "second":  # the detector's second generation: shown, not judged (see notes)
                ok = ok and abs(d_strain) <= STRAIN_TOLERANCE and abs(d_mode) <= spread
        entry["equal_accuracy"] = bool(ok)
        d, se = entry.get("d_end_strain"), entry.get("d_end_strain_se")
        entry["end_bias"] = bool(d is not None and se is not None and se > 0 and abs(d) > 2 * se
                                 and len(group) >= 4)
        table.append(entry)
    return table


def _fmt(triple, digits):
    if triple is None:
        return "-"
    mean, lo, hi = triple
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _se(value):
    return "" if value is None else f" +- {value:.4f}"


def _sd(value):
    return "-" if value is None else f"sd {value:.4f}"


def markdown(table: list[dict], command: str, seeds, reference) -> str:
    lines = [
        "## Finite-rate schemes against explicit Euler",
        "",
        f"`{command}`: N = {MODEL['N']}, R0 = 15, a3 = 0.3, V = 50, 2, 1, J = 0.01, bond "
        f"normals, rate {RATE}, kT = {TEMPERATURE}, initial noise {AMPLITUDE}; seeds {list(seeds)}; "
        f"reference {reference[0]} dt = {reference[1]}. Events every 2e-4 of strain. "
        "s1, n1: first generation (run's detector); s2, n2: second generation (run's detector, "
        "shown, not judged: it also fires on a peak hopping inside the first band); sE, nE: "
        "end of the first generation, the earlier of the long-wave takeover (dominant mode <= "
        "n1/4) and the breakdown (chains cross), with the dominant mode then; kind: which. "
        "Strains: mean [min, max] over seeds, (sd) the seed standard deviation; modes: median "
        "[min, max]; d = scheme minus reference. Equal accuracy: "
        f"|d s1|, |d sE| <= {STRAIN_TOLERANCE} and |d n1|, |d nE| <= the reference's seed range "
        "(at least 1).",
        "",
        "",
    ]

    def d(v, digits):
        return "-" if v is None else f"{v:+.{digits}f}"

    lines += markdown_table(
        ["scheme", "dt", "J every", "steps", "wall s/run", "s1", "n1", "s2", "n2", "sE (sd)", "nE", "kind",
         "d s1", "d n1", "d sE +- se", "d nE", "failures", "equal accuracy"],
        [[e["scheme"], f"{e['dt']:g}", e["jacobian_every"], f"{e['steps']:.0f}", f"{e['wall_s']:.2f}",
          _fmt(e["first_strain"], 4), _fmt(e["first_mode"], 1), _fmt(e["second_strain"], 4),
          _fmt(e["second_mode"], 1), f"{_fmt(e['end_strain'], 4)} ({_sd(e['end_strain_std'])})",
          _fmt(e["end_mode"], 1), ", ".join(e["end_kinds"]), d(e["d_first_strain"], 4), d(e["d_first_mode"], 1),
          f"{d(e['d_end_strain'], 4)}{_se(e.get('d_end_strain_se'))}{' (bias)' if e['end_bias'] else ''}",
          d(e["d_end_mode"], 1), e["failures"], "yes" if e["equal_accuracy"] else "no"] for e in table])
    good = [e for e in table if e["equal_accuracy"] and e["scheme"] == "implicit"]
    clean = [e for e in good if not e["end_bias"]]
    lines += ["", "d sE: difference +- its standard error (seed scatter of both means); (bias): "
                  "|d sE| > 2 standard errors with >= 4 seeds, a significant shift even where within the "
                  "tolerance (with 2 seeds the seed scatter is too poorly known to say)."]
    for label, rows in (("at equal accuracy", good), ("at equal accuracy and no significant bias", clean)):
        if rows:
            best = max(rows, key=lambda e: (e["dt"], e["jacobian_every"]))
            lines += ["", f"Largest implicit dt {label}: dt = {best['dt']:g} (Hessian every "
                          f"{best['jacobian_every']} step(s): {best['steps']:.0f} steps, "
                          f"{best['wall_s']:.2f} s per run here)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="3 seeds (~5 min on 2 cores)")
    mode.add_argument("--tiny", action="store_true", help="1 seed, to the first generation (seconds)")
    p.add_argument("--out", type=Path, default=OUTPUT)
    p.add_argument("--workers", type=int, default=1, help="ignored (serial); for the script tests")
    p.add_argument("--seeds", default=None,
                   help="comma-separated seeds (default: 0 (tiny), 0-2 (quick), 0-5 (full))")
    p.add_argument("--only-run", action="store_true",
                   help="run (and cache) the seeds given, write no table: to split a full run "
                        "into pieces of a few minutes")
    args = p.parse_args(argv)
    model = model_for(MODEL["N"])
    if args.tiny:
        seeds, reference = (0,), ("implicit", 0.3, 1)
        plan = [reference, ("implicit", 1.0, 1)]
        stop_after = "first"
    else:
        seeds = (0, 1, 2) if args.quick else tuple(range(6))
        reference = ("openmm-explicit", 0.003, 1)
        plan = [reference, ("implicit", 0.1, 1), ("implicit", 0.2, 1), ("implicit", 0.3, 1),
                ("implicit", 0.5, 1), ("implicit", 1.0, 1), ("implicit", 0.3, 5),
                ("implicit", 0.5, 5)]
        if not args.quick:
            plan[1:1] = [("explicit", 0.003, 1), ("explicit", 0.0015, 1)]
        stop_after = "second"
    if args.seeds:
        seeds = tuple(int(v) for v in args.seeds.split(","))
    command = " ".join(["python -m analysis.finite_rate_schemes"] + (argv if argv is not None else sys.argv[1:]))
    # runs are cached (one JSON line each), so a rerun or a piece of a full run reuses them
    args.out.mkdir(parents=True, exist_ok=True)
    cache_path = args.out / f"finite_rate_schemes_runs_{'tiny' if args.tiny else 'events'}.jsonl"
    cache = {}
    if cache_path.exists():
        for line in cache_path.read_text().splitlines():
            r = json.loads(line)
            cache[(r["scheme"], r["dt"], r["jacobian_every"], r["seed"])] = r
    rows = []
    began = time.perf_counter()
    for scheme, dt, every in plan:
        for seed in seeds:
            if scheme == "explicit" and seed not in (0, 1):
                continue  # the NumPy check of the reference and its dt/2: two seeds
            key = (scheme, dt, every, seed)
            if key in cache:
                rows.append(cache[key])
                continue
            row = run_scheme(model, scheme, dt, seed, jacobian_every=every, stop_after=stop_after)
            rows.append(row)
            with cache_path.open("a") as handle:
                handle.write(json.dumps(row) + "\n")
            print(json.dumps(row), flush=True)
    if args.only_run:
        print(f"cached {len(rows)} run(s) in {cache_path}")
        return 0
    table = summarize(rows, reference)
    args.out.mkdir(parents=True, exist_ok=True)
    text = markdown(table, command, seeds, reference)
    (args.out / "finite_rate_schemes.md").write_text(text)
    (args.out / "finite_rate_schemes.json").write_text(json.dumps(
        {"command": command, "rows": rows, "table": table, "model": MODEL, "rate": RATE,
         "temperature": TEMPERATURE, "amplitude": AMPLITUDE}, indent=1))
    print(text)
    print(f"analysis.finite_rate_schemes took {time.perf_counter() - began:.1f} s; "
          f"wrote {args.out / 'finite_rate_schemes.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
