"""Does Eq. (sim) plus one extra term give the paper's second generation?

Systems: the default reading (``mdwrinkle/systems/default.toml``: bond normals,
V = 50, 2, 1, N = 200, a3 = 0.3, J = 0.01) with

* ``none``: Eq. (sim) alone (its first generation ends in folds through which
  the chains cross, analysis/finite_rate_exploration.md);
* ``excluded_volume``: ``[model.extra.excluded_volume]`` (defaults: WCA,
  sigma = 0.15, window 3): the chains cannot cross;
* ``quartic_rungs``: ``[model.extra.quartic_rungs]`` (V4 = 10);
* ``both``;

each at the finite rates :data:`RATES` (implicit scheme, automatic dt), to
``max_strain`` :data:`MAX_STRAIN`.  Measures (those of
``analysis/finite_rate_explore.py``): the events, and at the second generation
and at the end of the run the participation ratio ``pr`` of the outer chain's
radial shape (2/3 for an extended sinusoid, ~w/N for a fold of width w) and
the ``spread`` of its Hilbert envelope (fraction above half its maximum);
the verdict "GENUINE" needs pr >= 0.3, spread >= 0.5 and no breakdown within
0.01 of strain after the second generation.

Usage::

    python -m analysis.extensions            # 4 systems x 3 rates, N = 200 (a quiet machine: ~1 h)
    python -m analysis.extensions --quick    # 4 systems at the default rate 2e-4 only
    python -m analysis.extensions --tiny     # CI smoke test: N = 48, one rate, seconds

Writes ``OUT/extensions/NAME/`` run folders and ``OUT/extensions/extensions.md``
and ``.json`` (``--out``, default ``$MDWRINKLE_ANALYSIS_OUT`` or analysis/output).
Results: ``analysis/extensions.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from analysis.lib.localization import localization
from analysis.lib.paths import default_output
from analysis.lib.tables import markdown_table
from mdwrinkle.config.schema import default_system
from mdwrinkle.runner.shrink_run import run_shrink

#: ``[model.extra]`` of each system.
EXTRAS = {
    "none": {},
    "excluded_volume": {"excluded_volume": {}},
    "quartic_rungs": {"quartic_rungs": {}},
    "both": {"excluded_volume": {}, "quartic_rungs": {}},
}

#: Finite rates (strain per unit time): the default and five and 25 times faster.
RATES = (2e-4, 1e-3, 5e-3)

#: Past the default system's breakdown by crossing (0.168) by 0.08.
MAX_STRAIN = 0.25

#: The judge of analysis/finite_rate_explore.py.
PR_EXTENDED, SPREAD_EXTENDED, GAP_MIN = 0.3, 0.5, 0.01

#: --tiny: a small finite-mode reading (linear onset 0.065, n = 16).
TINY_MODEL = {"N": 48, "R0": 4.0, "a3": 0.3, "J": 0.005, "V1": 50.0, "V2": 2.0, "V3": 1.0,
              "bending": "bond"}


def system_for(extra: dict, rate: float, tiny: bool):
    base = default_system()
    model = {"extra": extra, **(TINY_MODEL if tiny else {})}
    protocol = {"rate": rate, "max_strain": 0.16 if tiny else MAX_STRAIN, "scheme": "implicit",
                "report_every": 4, "trajectory_every": 8, "checkpoint_every": 10_000,
                **({"delta": 1e-3} if tiny else {})}
    return base.replace(model=model, protocol=protocol)


def measure(summary: dict, folder: Path) -> dict:
    """Events, and pr / spread at the second generation and at the end; the verdict."""
    with np.load(folder / "final_state.npz") as final:
        arrays = {k: final[k] for k in final.files}
    out = {"status": summary["status"], "final_strain": summary["final_strain"],
           "dt_reductions": len(summary["stepper"].get("dt_reductions", [])),
           "end": localization(arrays["positions"])}
    for event in ("first_generation", "second_generation", "breakdown"):
        brief = summary.get(event)
        out[event] = None if brief is None else {"strain": brief["strain"], "mode": brief.get("mode")}
        if brief is not None and f"{event}_positions" in arrays:
            out[event].update(localization(arrays[f"{event}_positions"]))
    second = out["second_generation"]
    verdict = "no second generation"
    if second is not None:
        end = (out["breakdown"] or {}).get("strain", out["final_strain"])
        extended = second.get("pr", 0) >= PR_EXTENDED and second.get("spread", 0) >= SPREAD_EXTENDED
        verdict = ("GENUINE" if extended and end - second["strain"] >= GAP_MIN else
                   "extended, but breakdown follows" if extended else "localized (fold)")
    out["verdict"] = verdict
    return out


def _event(e: dict | None) -> str:
    if e is None:
        return "-"
    loc = f" (pr {e['pr']:.2f}, spread {e['spread']:.2f})" if "pr" in e else ""
    return f"{e['strain']:.4f}, n = {e['mode']}{loc}"


def table(rows: list[dict]) -> str:
    """The systems' events and verdicts, a markdown table."""
    return "\n".join(markdown_table(
        ["extra terms", "rate", "first generation", "second generation", "breakdown", "end (pr / spread)",
         "verdict", "wall"],
        [[r["extra"], f"{r['rate']:g}", _event(r["measures"]["first_generation"]),
          _event(r["measures"]["second_generation"]), _event(r["measures"]["breakdown"]),
          f"{r['measures']['final_strain']:.4f} ({r['measures']['end']['pr']:.2f} / "
          f"{r['measures']['end']['spread']:.2f})", r["measures"]["verdict"], f"{r['seconds']:.0f} s"]
         for r in rows]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the default rate only")
    parser.add_argument("--tiny", action="store_true", help="N = 48, one rate, two systems (seconds)")
    parser.add_argument("--only", nargs="+", choices=list(EXTRAS), help="some systems only")
    parser.add_argument("--workers", type=int, default=1, help="accepted for the analysis scripts' "
                        "common interface; the runs go one at a time")
    parser.add_argument("--out", type=Path,
                        default=default_output())
    args = parser.parse_args(argv)
    out = args.out / "extensions"
    names = args.only or (["none", "excluded_volume"] if args.tiny else list(EXTRAS))
    rates = (1e-3,) if args.tiny else (RATES[:1] if args.quick else RATES)
    rows = []
    for rate in rates:
        for name in names:
            folder = out / f"{name}_rate{rate:g}"
            started = time.perf_counter()
            summary = run_shrink(system_for(EXTRAS[name], rate, args.tiny), folder, overwrite=True)
            rows.append({"extra": name, "rate": rate, "seconds": time.perf_counter() - started,
                         "measures": measure(summary, folder)})
            print(table(rows[-1:]).splitlines()[-1], flush=True)
    text = table(rows)
    out.mkdir(parents=True, exist_ok=True)
    (out / "extensions.md").write_text(text + "\n")
    (out / "extensions.json").write_text(json.dumps(rows, indent=1))
    print(text)
    print(f"wrote {out / 'extensions.md'} and extensions.json (load {os.getloadavg()[0]:.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
