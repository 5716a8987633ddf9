"""Linear-stability maps of the circular rings of Eq. (sim) for the paper's Fig. 5.

For each reading of the model (bending "neighbor" / "bond"; V1/V2 in the
equation's pairing, 50 outer / 2 inner, or the text's, 2 outer / 50 inner)
this writes to ``analysis/output/``:

* ``dispersion_<case>.png``: lowest eigenvalue of H(n) against n near the
  onset, for the Fig. 5 inset (N = 600, J = 0.5) and Fig. 5 (N = 200, J = 0.5);
* ``jmap_<bending>_<pairing>_<grid>.png``: s_c and n_c against J (N = 200) on
  three J grids: ``fig5`` (0.01 .. 10, the range of Fig. 5), ``low``
  (1e-4 .. 0.1) and ``edge`` (0.005 .. 0.05, where "bond" leaves the zigzag);
  and, not a parameter set of the paper, ``soft_rungs_N200/N600`` (V3 = 1,
  "bond", J 1e-3 .. 1), where the first mode is a finite wrinkle;
* ``stability_table.json`` and ``stability_table.md``: every number quoted
  in docs/stability.md (onsets, power-law fits of n_c and s_c against J, the
  finite-difference step study).

Usage::

    .venv/bin/python -m analysis.stability_maps [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from analysis.lib.tables import markdown_table
from mdwrinkle.theory import stability
from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.plots.stability import plot_dispersion, plot_onset_map

#: Fig. 5 caption: N = 200, a3 = 0.3, R0 = 15, V_j = 50, 2, 30.
FIG5 = ModelParameters(N=200, R0=15.0, a3=0.3, J=0.5, V1=50.0, V2=2.0, V3=30.0)
PAIRINGS = {"equation": dict(V1=50.0, V2=2.0), "text": dict(V1=2.0, V2=50.0)}
BENDINGS = ("neighbor", "bond")
#: Search bounds: the run protocol's (systems/fig5*.toml) and the widest allowed.
MAX_STRAINS = (0.2, 0.99)
FD_STEPS = (1e-4, 1e-5, 1e-6, 1e-7)


def case_models(N: int, J: float):
    """``{(bending, pairing): model}`` for the four readings."""
    return {
        (b, p): replace(FIG5, N=N, J=J, bending=b, **v)
        for b in BENDINGS
        for p, v in PAIRINGS.items()
    }


def prediction_row(prediction: stability.OnsetPrediction) -> dict:
    m = prediction.model
    return {
        "N": m.N, "J": m.J, "V1": m.V1, "V2": m.V2, "bending": m.bending,
        "max_strain": prediction.max_strain, **prediction.as_json(),
        "wavelength": prediction.wavelength, "polarization": prediction.polarization,
    }


def softest_mode(model: ModelParameters, strain: float) -> int:
    """Mode n in 3 .. N/2 - 1 with the lowest eigenvalue (ellipse and zigzag left out)."""
    d = stability.dispersion(model, strain)[3 : model.N // 2]
    return int(np.argmin(d)) + 3


def fits(predictions) -> dict:
    """Power laws n_c ~ J^beta and s_c ~ J^gamma over the J values with an onset."""
    found = [p for p in predictions if p.onset_strain is not None]
    result = {"J_with_onset": [p.model.J for p in found]}
    if len(found) >= 3:
        J = [p.model.J for p in found]
        result["n_c_exponent"] = stability.power_law_exponent(J, [p.mode for p in found])[0]
        result["s_c_exponent"] = stability.power_law_exponent(J, [p.onset_strain for p in found])[0]
    below = [p for p in found if p.mode < p.model.N // 2]  # not pinned at the zigzag
    result["J_below_zigzag"] = [p.model.J for p in below]
    if len(below) >= 3:
        result["n_c_exponent_below_zigzag"] = stability.power_law_exponent(
            [p.model.J for p in below], [p.mode for p in below])[0]
    return result


def threshold_J(model: ModelParameters, max_strain: float, iterations: int) -> float:
    """Largest J with an onset below ``max_strain`` (bisection on log J in 1e-5 .. 10)."""
    low, high = np.log(1e-5), np.log(10.0)

    def unstable(log_J):
        return stability.linear_onset(stability.with_J(model, float(np.exp(log_J))),
                                      max_strain).onset_strain is not None

    if not unstable(low) or unstable(high):
        return float("nan")
    for _ in range(iterations):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if unstable(middle) else (low, middle)
    return float(np.exp(low))


def zigzag_shape(model: ModelParameters) -> dict:
    """Eigenvector of the unstable mode at the onset: amplitudes and relative sign."""
    p = stability.linear_onset(model)
    _, v = stability.lowest_mode(model, p.onset_strain, p.mode)
    v = v / v[0]
    return {"bending": model.bending, "N": model.N, "J": model.J, "mode": p.mode,
            "v_over_outer_radial": [f"{x.real:+.4f}{x.imag:+.4f}j" for x in v]}


def fd_step_study(model: ModelParameters) -> list[dict]:
    """Onset strain from finite-difference blocks against the analytic one, per step."""
    exact = stability.linear_onset(model)
    s = exact.onset_strain
    rows = []
    for step in FD_STEPS:
        def lowest(strain, step=step):
            h = stability.fourier_sum(stability.finite_difference_blocks(model, strain, step),
                                      model.N)
            return float(np.min(np.linalg.eigvalsh(h[2:])))

        blocks_error = np.max(np.abs(stability.finite_difference_blocks(model, s, step)
                                     - stability.coupling_blocks(model, s)))
        onset = brentq(lowest, 0.9 * s, 1.1 * s, xtol=1e-14)
        rows.append({"bending": model.bending, "J": model.J, "step": step,
                     "block_error": float(blocks_error), "onset_error": onset - s})
    return rows


def timings() -> dict:
    result = {}
    for N in (200, 10_000):
        for b in BENDINGS:
            start = time.perf_counter()
            stability.linear_onset(replace(FIG5, N=N, bending=b))
            result[f"linear_onset N={N} {b}"] = time.perf_counter() - start
    return result


def markdown(table: dict) -> str:
    """The report: onsets, fits, finite-difference checks, thresholds, shapes, timings."""
    def fmt(row, key):
        return f"{row[key]:.3f}" if key in row else "-"

    def span(js):
        return f"{min(js):.3g} .. {max(js):.3g} ({len(js)})" if js else "none"

    lines = markdown_table(
        ["case", "N", "J", "bending", "pairing (V1 outer/V2 inner)", "s_c (max 0.2)", "s_c (max 0.99)", "n_c",
         "softest 3<=n<N/2 at s=0.2"],
        [[r["case"], r["N"], f"{r['J']:g}", r["bending"], f"{r['pairing']} ({r['V1']:g}/{r['V2']:g})",
          r["s02"], r["s099"], r["mode"], r["softest"]] for r in table["onsets"]])
    lines += [""] + markdown_table(
        ["bending", "pairing", "N", "V3", "J grid", "J with onset (< 0.99)", "n_c exponent",
         "n_c exponent (n_c < N/2)", "s_c exponent"],
        [[r["bending"], r["pairing"], r["N"], f"{r['V3']:g}", r["grid"], span(r["J_with_onset"]),
          fmt(r, "n_c_exponent"), fmt(r, "n_c_exponent_below_zigzag"), fmt(r, "s_c_exponent")]
         for r in table["fits"]])
    lines += [""] + markdown_table(
        ["bending", "J", "FD step / R0", "max block error", "s_c(FD) - s_c"],
        [[r["bending"], f"{r['J']:g}", f"{r['step']:g}", f"{r['block_error']:.2e}", f"{r['onset_error']:.2e}"]
         for r in table["fd_steps"]])
    lines += [""] + markdown_table(
        ["bending", "pairing", "N", "onset below", "largest J with an onset"],
        [[r["bending"], r["pairing"], r["N"], f"{r['max_strain']:g}", f"{r['J_max']:.4g}"]
         for r in table["thresholds"]])
    lines += [""] + markdown_table(
        ["bending", "N", "J", "n_c", "eigenvector / outer radial (outer r, outer t, inner r, inner t)"],
        [[r["bending"], r["N"], f"{r['J']:g}", r["mode"], ", ".join(r["v_over_outer_radial"])]
         for r in table["shapes"]])
    lines += [""] + markdown_table(["timing", "seconds"], [[k, f"{v:.3f}"] for k, v in table["timings"].items()])
    return "\n".join(lines) + "\n"


def onset_rows(case: str, N: int, J: float) -> list[dict]:
    rows = []
    for (bending, pairing), model in case_models(N, J).items():
        p = {ms: stability.linear_onset(model, ms) for ms in MAX_STRAINS}
        wide = p[MAX_STRAINS[-1]]
        rows.append({
            "case": case, "N": N, "J": J, "bending": bending, "pairing": pairing,
            "V1": model.V1, "V2": model.V2,
            "s02": "none" if p[0.2].onset_strain is None else f"{p[0.2].onset_strain:.10f}",
            "s099": "none" if wide.onset_strain is None else f"{wide.onset_strain:.10f}",
            "mode": wide.mode if wide.mode is not None else "-",
            "softest": softest_mode(model, 0.2),
            "prediction": prediction_row(wide),
        })
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse J grids (a few seconds)")
    parser.add_argument("--out", default=str(Path(__file__).parent / "output"))
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    points = 7 if args.quick else 31
    fig5_J = np.geomspace(0.01, 10.0, points)  # the range of Fig. 5
    low_J = np.geomspace(1e-4, 0.1, points)  # where "bond" has an onset below 0.99
    edge_J = np.geomspace(0.005, 0.05, points)  # where "bond" leaves the zigzag
    soft_J = np.geomspace(1e-3, 1.0, points)  # soft rungs

    table = {"onsets": onset_rows("Fig. 5 inset", 600, 0.5) + onset_rows("Fig. 5", 200, 0.5),
             "fits": [], "maps": {}}
    scans = [(f"{b}/{p}/{label}", model, grid)
             for (b, p), model in case_models(200, 0.5).items()
             for label, grid in (("fig5", fig5_J), ("low", low_J), ("edge", edge_J))]
    # not the paper's parameters: soft rungs (V3 = 1) give finite-n wrinkles
    scans += [(f"bond/equation/soft_rungs_N{N}", replace(FIG5, N=N, V3=1.0, bending="bond"),
               soft_J) for N in (200, 600)]
    for key, model, grid in scans:
        predictions = stability.onset_map(model, grid, MAX_STRAINS[-1])
        table["maps"][key] = [prediction_row(p) for p in predictions]
        bending, pairing, label = key.split("/")
        table["fits"].append({"bending": bending, "pairing": pairing, "N": model.N,
                              "V3": model.V3, "grid": label, **fits(predictions)})
        plot_onset_map(predictions, out / f"jmap_{key.replace('/', '_')}.png")
    for N, tag in ((600, "inset"), (200, "fig5")):
        for (bending, pairing), model in case_models(N, 0.5).items():
            prediction = stability.linear_onset(model)
            plot_dispersion(model, stability.dispersion_strains(prediction),
                            out / f"dispersion_{tag}_{bending}_{pairing}.png")
    table["fd_steps"] = (fd_step_study(replace(FIG5, bending="neighbor"))
                         + fd_step_study(replace(FIG5, J=0.01, bending="bond")))
    table["thresholds"] = [
        {"bending": "bond", "pairing": pairing, "N": N, "max_strain": ms,
         "J_max": threshold_J(model, ms, 12 if args.quick else 30)}
        for N in (200, 600)
        for (bending, pairing), model in case_models(N, 0.5).items() if bending == "bond"
        for ms in MAX_STRAINS
    ]
    table["shapes"] = [zigzag_shape(replace(FIG5, bending="neighbor")),
                       zigzag_shape(replace(FIG5, J=0.03, bending="bond"))]
    table["timings"] = timings()

    (out / "stability_table.json").write_text(json.dumps(table, indent=1, default=str))
    text = markdown(table)
    (out / "stability_table.md").write_text(text)
    print(text)
    print(f"wrote {out}/stability_table.md, stability_table.json and the PNG maps")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
