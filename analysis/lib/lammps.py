"""LAMMPS for the analysis scripts: loading it, asking whether it is usable, and the data
file of the rings of Eq. (sim).

LAMMPS is optional (``pip install lammps mpich``); :func:`lammps_available` says
why it is not usable, so that a script can skip its LAMMPS rows with the reason.
"""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path

import numpy as np

from mdwrinkle.config.schema import ModelParameters


def load_lammps():
    """``lammps.lammps`` or an error; preloads the venv's MPICH (``pip install mpich``)."""
    for lib in (Path(sys.prefix) / "lib" / "libmpi.so.12", Path(sys.prefix) / "lib" / "libmpi.so"):
        if lib.exists():
            ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
            break
    from lammps import lammps

    return lammps


def lammps_available() -> tuple[bool, str]:
    """``(True, version)`` or ``(False, why not)``."""
    try:
        lmp = load_lammps()(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    except Exception as error:  # ImportError, OSError (no libmpi), LAMMPS errors
        return False, f"{type(error).__name__}: {str(error).splitlines()[0][:100]}"
    try:
        missing = [f"{kind} {style}" for kind, style in (("fix", "brownian"), ("fix", "adapt"),
                                                         ("angle", "cosine"), ("bond", "harmonic"))
                   if not lmp.has_style(kind, style)]
        version = lmp.version()
    finally:
        lmp.close()
    return (False, "missing " + ", ".join(missing)) if missing else (True, str(version))


def write_data_file(model: ModelParameters, positions: np.ndarray, path: Path) -> None:
    """A LAMMPS data file of the two rings of Eq. (sim) at ``positions`` ((2N, 2), outer
    chain first): atom types 1 (outer), 2 (inner); bond types 1 (outer chain, V1), 2 (inner
    chain, V2), 3 (rungs, V3); one angle type (bending J) along the outer chain."""
    n = model.N
    half = float(np.max(np.abs(positions))) * 1.5 + 5.0
    lines = ["rings of Eq. (sim)", "", f"{2 * n} atoms", "1 atom types", f"{3 * n} bonds",
             "3 bond types", f"{n} angles", "1 angle types", "",
             f"{-half} {half} xlo xhi", f"{-half} {half} ylo yhi", "-0.5 0.5 zlo zhi", "",
             "Masses", "", "1 1.0", "", "Atoms # angle", ""]
    lines += [f"{i + 1} {1 if i < n else 2} 1 {float(x)!r} {float(y)!r} 0.0" for i, (x, y) in enumerate(positions)]
    lines += ["", "Bonds", ""]
    bonds = ([(1, i, (i + 1) % n) for i in range(n)] + [(2, n + i, n + (i + 1) % n) for i in range(n)]
             + [(3, i, n + i) for i in range(n)])
    lines += [f"{k + 1} {t} {a + 1} {b + 1}" for k, (t, a, b) in enumerate(bonds)]
    lines += ["", "Angles", ""]
    lines += [f"{i + 1} 1 {i + 1} {(i + 1) % n + 1} {(i + 2) % n + 1}" for i in range(n)]
    path.write_text("\n".join(lines) + "\n")
