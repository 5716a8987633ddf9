"""Linear-stability scans of the readings of Eq. (sim) behind REPORT.md.

Two scans of :func:`mdwrinkle.theory.stability.linear_onset` (circular state of
the discrete rings, ``max_strain`` 0.99), no simulation:

1. **Inset scan** (N = 600, J = 0.5, R0 = 15, a3 = 0.3, the Fig. 5 inset):
   bending in {neighbor, bond} x V1, V2 in {2, 50} x V3 in
   {0.3, 1, 3, 10, 30}; prints s_c and n_c of each combination.  For
   "neighbor" it also prints the closed form ``a3 V3 (1/V1 + 1/V2) / (4 R0)``
   that s_c follows.
2. **J scans** (N = 200, J = 1e-3 .. 10 geometric) for a few readings;
   prints s_c and n_c per J and fits ``n_c ~ J^beta`` and ``s_c ~ J^gamma``
   over the J values with a finite mode (2 <= n_c < N/2).  Since the outer
   radius barely changes, the wavelength exponent is ``-beta``.

Usage::

    .venv/bin/python -m analysis.stability_scans           # 13 J values per reading (~15 s)
    .venv/bin/python -m analysis.stability_scans --quick   # 7 J values, fewer V3 (~10 s)

Writes analysis/output/stability_scans.txt (the printed tables).
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from analysis.lib import common
from analysis.lib.fits import fit_power
from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.theory.stability import linear_onset

#: Geometry shared by every scan (Fig. 5 caption).
GEOMETRY = {"R0": 15.0, "a3": 0.3}

#: Readings of the J scans: (bending, V1, V2, V3).
J_SCAN_READINGS = (
    ("neighbor", 50.0, 2.0, 30.0),   # "literal" (Fig. 5 as written)
    ("neighbor", 2.0, 50.0, 30.0),   # "literal_text" (the text's V pairing)
    ("neighbor", 50.0, 50.0, 30.0),
    ("bond", 50.0, 2.0, 30.0),       # "bond"
    ("bond", 50.0, 2.0, 1.0),
    ("bond", 2.0, 50.0, 1.0),
    ("bond", 50.0, 50.0, 30.0),      # "bond_stiff"
    ("bond", 50.0, 50.0, 10.0),
    ("bond", 50.0, 50.0, 1.0),       # "bond_stiff_soft"
)


def neighbor_closed_form(V1: float, V2: float, V3: float, R0: float, a3: float) -> float:
    """Onset strain of the zigzag (n = N/2) under "neighbor" bending, empirically.

    Parameters
    ----------
    V1, V2, V3 : float
        Spring constants of the outer chain, inner chain and rungs.
    R0, a3 : float
        Inner radius and rung length at zero strain.

    Returns
    -------
    float
        ``a3 V3 (1/V1 + 1/V2) / (4 R0)``, which the scan reproduces to about
        four digits for every (V1, V2, V3) at N = 600 (the J dependence is
        below that).
    """
    return a3 * V3 * (1.0 / V1 + 1.0 / V2) / (4.0 * R0)


def onset(N: int, J: float, bending: str, V1: float, V2: float, V3: float):
    """:func:`linear_onset` of one reading (``max_strain`` 0.99).

    Returns
    -------
    (s_c, n_c) : tuple
        Both None where the circle stays stable up to s = 0.99.
    """
    model = ModelParameters(N=N, J=J, V1=V1, V2=V2, V3=V3, bending=bending, **GEOMETRY)
    p = linear_onset(model, max_strain=0.99)
    return p.onset_strain, p.mode


def inset_scan(V3_values, out) -> None:
    """Print the N = 600, J = 0.5 scan over bending x V1 x V2 x V3.

    Parameters
    ----------
    V3_values : sequence of float
    out : callable
        Prints one line.
    """
    out("== inset scan: N = 600, J = 0.5 (linear_onset, max_strain 0.99)")
    out(f"{'bending':<9} {'V1':>5} {'V2':>5} {'V3':>5}  {'s_c':>9}  {'n_c':>4}  {'closed form':>11}")
    for bending, V1, V2, V3 in itertools.product(("neighbor", "bond"), (2.0, 50.0), (2.0, 50.0),
                                                 V3_values):
        s, n = onset(600, 0.5, bending, V1, V2, V3)
        closed = (f"{neighbor_closed_form(V1, V2, V3, **GEOMETRY):11.5f}"
                  if bending == "neighbor" else " " * 11)
        s_text = "stable" if s is None else f"{s:.5f}"
        out(f"{bending:<9} {V1:5g} {V2:5g} {V3:5g}  {s_text:>9}  {n!s:>4}  {closed}")


def J_scan(J_values, out) -> None:
    """Print the N = 200 J scans of :data:`J_SCAN_READINGS` with power-law fits.

    Parameters
    ----------
    J_values : sequence of float
    out : callable
        Prints one line.
    """
    N = 200
    out(f"== J scans: N = {N}, J = {J_values[0]:g} .. {J_values[-1]:g} ({len(J_values)} values); "
        f"fits over 2 <= n_c < {N // 2}: n_c ~ J^beta, s_c ~ J^gamma (+- stderr)")
    out("J: " + " ".join(f"{J:.3g}" for J in J_values))
    for bending, V1, V2, V3 in J_SCAN_READINGS:
        res = [(J, *onset(N, J, bending, V1, V2, V3)) for J in J_values]
        finite = [(J, s, n) for J, s, n in res if s is not None and 2 <= n < N // 2]
        head = f"{bending} {V1:g}/{V2:g}/{V3:g}"
        if len(finite) >= 3:
            J, s, n = map(np.array, zip(*finite))
            beta, beta_err, _ = fit_power(J, n)
            gamma, gamma_err, _ = fit_power(J, s)
            fits = (f"beta = {beta:.3f} +- {beta_err:.3f}, gamma = {gamma:.3f} +- {gamma_err:.3f} "
                    f"(J = {J.min():.3g} .. {J.max():.3g}, n_c = {n.max()} .. {n.min()})")
        else:
            fits = f"no power law ({len(finite)} finite-mode J values)"
        out(f"{head:<22} {fits}")
        out("    s_c: " + " ".join("-" if s is None else f"{s:.4f}" for _, s, _ in res))
        out("    n_c: " + " ".join("-" if n is None else str(n) for _, _, n in res))


def main(argv=None) -> int:
    p = common.AnalysisParser(description=__doc__.splitlines()[0], figures=False)
    p.add_argument("--quick", action="store_true", help="7 J values and V3 in {1, 3, 30} (~10 s)")
    args = p.parse_args(argv)
    started = time.perf_counter()
    lines: list[str] = []

    def out(line: str) -> None:
        print(line, flush=True)
        lines.append(line)

    V3_values = (1.0, 3.0, 30.0) if args.quick else (0.3, 1.0, 3.0, 10.0, 30.0)
    J_values = np.geomspace(1e-3, 10, 7 if args.quick else 13)
    inset_scan(V3_values, out)
    J_scan(J_values, out)
    out(f"analysis.stability_scans ({'quick' if args.quick else 'full'} mode) took "
        f"{time.perf_counter() - started:.1f} s")
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    path = common.OUTPUT / "stability_scans.txt"
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
