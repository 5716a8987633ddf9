"""Sub- or supercritical: the first bifurcation of Eq. (sim) mapped over its constants.

For each reading of the model and each value of one constant, the weakly
nonlinear expansion at the linear onset (:func:`mdwrinkle.theory.bifurcation.landau_expansion`):
the onset ``s_c``, ``n_c``, the Landau coefficient ``C4`` (with its slaved-mode
part and its finite-difference uncertainty), the kind, and on the supercritical
side the prefactor ``A`` of the branch ``a(s) = A sqrt(s - s_c)``.  The readings:

* ``finite_mode``: the default system's rings (V = 50, 2, 1, bond normals), J
  from 0.001 to 10;
* ``fig5_neighbor`` / ``fig5_bond``: the Fig. 5 constants (V = 50, 2, 30), J
  from 0.001 to 10, both bending readings;
* ``rungs``: the default system with V3 from 0.1 to 30 (V2/V3);
* ``outer_springs``: the default system with V1 from 5 to 1000 (V1/V2);
* ``thickness``: the default system with a3 from 0.1 to 3 (a3/R0);
* ``quartic_rungs``: the default system with the stiffening rung
  ``[model.extra.quartic_rungs] V4`` from 1e2 to 1e6;
* ``inset_finite_mode``: systems/fig5_inset_finite_mode.toml (N = 600, J = 0.5).

With ``--branches``, every supercritical point's wrinkled branch is continued
(:func:`mdwrinkle.theory.branch.continue_branch`, :data:`BRANCH_POINTS` points)
and its stable range and first secondary bifurcation (its strain and the mode
that goes unstable: a long wave when it is below ``n_c``) join the row.

Writes ``bifurcation_map.md``, ``bifurcation_map.json`` and
``bifurcation_map.png`` (``C4`` relative to the bare quartic term against the
varied constant, by kind) into ``--out``.

Usage::

    .venv/bin/python -m analysis.bifurcation_map [--quick | --tiny] [--branches] [--out DIR]
"""

from __future__ import annotations

import json
import time

import numpy as np

from analysis.lib import common
from analysis.lib.paths import ROOT
from analysis.lib.plotting import pyplot, save
from analysis.lib.tables import fmt_spec, markdown_table
from mdwrinkle.config.schema import default_system, load_system
from mdwrinkle.errors import ParameterError
from mdwrinkle.theory.bifurcation import landau_expansion
from mdwrinkle.theory.branch import continue_branch

#: Branch points of ``--branches`` (the default system's branch meets its secondary
#: bifurcation after about 40).
BRANCH_POINTS = 80

#: J of the J readings, by mode.
J_VALUES = {"full": np.geomspace(1e-3, 10.0, 13), "quick": np.geomspace(1e-3, 10.0, 7),
            "tiny": np.array([0.01, 1.0])}
#: The other readings: (name, key, values, fixed model keys).
SCANS = [
    ("rungs", "V3", [0.1, 0.3, 1.0, 3.0, 10.0, 30.0], {}),
    ("outer_springs", "V1", [5.0, 20.0, 50.0, 200.0, 1000.0], {}),
    ("thickness", "a3", [0.1, 0.3, 1.0, 3.0], {}),
    ("quartic_rungs", "V4", [1e2, 1e3, 1e4, 1e5, 1e6], {}),
]
FIG5 = {"V1": 50.0, "V2": 2.0, "V3": 30.0}
#: tiny: small rings, so that the tests take seconds
TINY_MODEL = {"N": 48, "R0": 5.0}


def model_of(base, changes: dict):
    """The default system's model with ``changes`` (``V4`` goes to the quartic rungs)."""
    changes = dict(changes)
    extra = {}
    if "V4" in changes:
        extra = {"quartic_rungs": {"V4": changes.pop("V4")}}
    return base.replace(model={**changes, "extra": extra}).model


def expand(reading: str, key: str, value: float, model, branches: bool = False) -> dict:
    row = {"reading": reading, "key": key, "value": float(value), "N": model.N}
    started = time.perf_counter()
    try:
        e = landau_expansion(model, 0.99)
    except ParameterError as exc:
        return {**row, "kind": "no onset" if "stable" in str(exc) else "not a wrinkle",
                "note": str(exc)}
    row = {**row, "onset_strain": e.onset_strain, "mode": e.mode, "quartic": e.quartic,
           "bare_quartic": e.quartic - e.slaved_quartic, "slaved_quartic": e.slaved_quartic,
           "quartic_uncertainty": e.quartic_uncertainty, "kind": e.kind,
           "amplitude_prefactor": e.amplitude_prefactor}
    if branches and e.kind == "supercritical":
        row.update(secondary(model, e))
    return {**row, "seconds": time.perf_counter() - started}


def secondary(model, expansion) -> dict:
    """The stable range of the branch and its first secondary bifurcation."""
    try:
        branch = continue_branch(model, expansion, points=BRANCH_POINTS)
    except (ArithmeticError, ParameterError) as exc:
        return {"stable_to": None, "secondary_strain": None, "secondary_mode": None,
                "secondary_amplitude": None, "branch_note": str(exc)}
    stable = branch.stable_range()
    first = next((ev for ev in branch.events if ev["event"] == "secondary bifurcation"
                  and ev["change"] > 0), None)
    return {"stable_to": None if stable is None else stable[1] - expansion.onset_strain,
            "secondary_strain": None if first is None else first["strain"] - expansion.onset_strain,
            "secondary_mode": None if first is None else first["mode"],
            "secondary_amplitude": None if first is None else first["amplitude"]}


def rows_for(mode: str, branches: bool = False) -> list[dict]:
    base = default_system()
    fixed = TINY_MODEL if mode == "tiny" else {}
    rows = []
    for reading, changes in (("finite_mode", {}), ("fig5_neighbor", {**FIG5, "bending": "neighbor"}),
                             ("fig5_bond", {**FIG5, "bending": "bond"})):
        for J in J_VALUES[mode]:
            rows.append(expand(reading, "J", J, model_of(base, {**fixed, **changes, "J": float(J)}),
                               branches))
            print(format_row(rows[-1]), flush=True)
    for reading, key, values, changes in SCANS:
        for value in (values[:2] if mode == "tiny" else values):
            rows.append(expand(reading, key, value, model_of(base, {**fixed, **changes, key: value}),
                               branches))
            print(format_row(rows[-1]), flush=True)
    if mode != "tiny":
        inset = load_system(ROOT / "systems" / "fig5_inset_finite_mode.toml").model
        rows.append(expand("inset_finite_mode", "J", inset.J, inset, branches))
        print(format_row(rows[-1]), flush=True)
    return rows


def format_row(row: dict) -> str:
    if "quartic" not in row:
        return f"{row['reading']:<18} {row['key']} = {row['value']:<8g} {row['kind']}"
    prefactor = fmt_spec(row["amplitude_prefactor"], ".3g")
    text = (f"{row['reading']:<18} {row['key']} = {row['value']:<8g} s_c = {row['onset_strain']:.5g} "
            f"n_c = {row['mode']:<4d} C4 = {row['quartic']:.4g} +- {row['quartic_uncertainty']:.1g} "
            f"(bare {row['bare_quartic']:.4g}) {row['kind']}, A = {prefactor}")
    if "stable_to" in row:
        text += ("; branch: " + row["branch_note"] if "branch_note" in row else
                 f"; stable to s_c + {fmt_spec(row['stable_to'], '.3g')}, then n = "
                 f"{row['secondary_mode']} at s_c + {fmt_spec(row['secondary_strain'], '.3g')}")
    return text


def table(rows: list[dict]) -> list[str]:
    header = ["reading", "key", "value", "N", "s_c", "n_c", "C4", "+-", "bare E4/24", "kind", "A",
              "stable to s - s_c", "secondary: s - s_c", "its mode"]
    body = []
    for r in rows:
        if "quartic" not in r:
            body.append([r["reading"], r["key"], f"{r['value']:g}", r["N"], "-", "-", "-", "-", "-",
                         r["kind"], "-", "-", "-", "-"])
            continue
        body.append([r["reading"], r["key"], f"{r['value']:g}", r["N"], f"{r['onset_strain']:.5g}",
                     r["mode"], f"{r['quartic']:.4g}", f"{r['quartic_uncertainty']:.1g}",
                     f"{r['bare_quartic']:.4g}", r["kind"], fmt_spec(r["amplitude_prefactor"], ".3g"),
                     fmt_spec(r.get("stable_to"), ".3g"), fmt_spec(r.get("secondary_strain"), ".3g"),
                     "-" if r.get("secondary_mode") is None else r["secondary_mode"]])
    return markdown_table(header, body)


def figure(rows: list[dict], args):
    plt = pyplot()
    readings = list(dict.fromkeys(r["reading"] for r in rows if r["reading"] != "inset_finite_mode"))
    fig, axes = plt.subplots(2, (len(readings) + 1) // 2, figsize=(13, 6.5), squeeze=False)
    colours = {"supercritical": "C0", "subcritical": "C3", "undecided": "C7", "transcritical": "C2"}
    for ax, reading in zip(axes.flat, readings):
        mine = [r for r in rows if r["reading"] == reading and "quartic" in r]
        for r in mine:
            ax.plot(r["value"], r["quartic"] / abs(r["bare_quartic"]), "o",
                    color=colours[r["kind"]])
        for r in rows:
            if r["reading"] == reading and "quartic" not in r:
                ax.plot(r["value"], 0.0, "x", color="k")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xscale("log")
        ax.set_yscale("symlog", linthresh=1e-4)
        ax.set_title(reading, fontsize=9)
        ax.set_xlabel(mine[0]["key"] if mine else "")
        ax.tick_params(labelsize=8)
    for ax in list(axes.flat)[len(readings):]:
        ax.axis("off")
    axes[0][0].set_ylabel("C4 / |E4/24|  (> 0 supercritical)")
    handles = [plt.Line2D([], [], marker="o", ls="", color=c, label=k) for k, c in colours.items()]
    handles.append(plt.Line2D([], [], marker="x", ls="", color="k", label="no onset below s = 0.99"))
    fig.legend(handles=handles, loc="lower right", fontsize=8)
    fig.suptitle("The first bifurcation of Eq. (sim): Landau coefficient relative to its bare part",
                 fontsize=10)
    fig.tight_layout()
    return save(fig, "bifurcation_map.png", args)


def main(argv=None) -> int:
    parser = common.parser(__doc__.splitlines()[0])
    parser.add_argument("--branches", action="store_true",
                        help="also continue each supercritical branch to its first secondary "
                             "bifurcation")
    args = parser.parse_args(argv)
    mode = common.mode_name(args)
    rows = rows_for(mode, args.branches)
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    (common.OUTPUT / "bifurcation_map.json").write_text(json.dumps(rows, indent=1))
    lines = [f"# The first bifurcation of Eq. (sim), mode {mode}", "",
             "C4 > 0: supercritical (a(s) = A sqrt(s - s_c)); C4 < 0: subcritical. "
             "Amplitude: the outer chain's radial cos(n_c phi) displacement.", "", *table(rows)]
    (common.OUTPUT / "bifurcation_map.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {common.OUTPUT / 'bifurcation_map.md'}, {common.OUTPUT / 'bifurcation_map.json'}")
    figure(rows, args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
