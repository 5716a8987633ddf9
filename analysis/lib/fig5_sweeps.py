"""The sweeps of Fig. 5 (onset strains against J), shared by the scripts that read them.

``python -m analysis.fig5`` runs them; ``analysis.event_pictures`` and
``analysis.wavelength_vs_J`` read the same cached sweeps (or run them if missing):
:func:`setups` says which variants and J values a mode has, :func:`sweep_name`
where each is cached (under ``<out>/sweeps/``).
"""

from __future__ import annotations

import numpy as np

from analysis.lib import readings


#: The model of the tiny mode (the tests): 24 particles per chain.
TINY_MODEL = {"N": 24, "R0": 3.0, "V3": 1.0}


def setups(args):
    """The sweeps of Fig. 5 in the mode of ``args``: [(variant, J values, protocol, model overrides)]."""
    if args.tiny:
        return [("literal", [0.1, 1.0], {"delta": 1e-3, "max_strain": 0.025}, TINY_MODEL)]
    if args.quick:
        return [("literal", [0.01, 0.1, 1.0, 10.0], {"delta": 5e-4, "max_strain": 0.2}, {}),
                ("bond_stiff_soft", [0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0],
                 {"delta": 5e-4, "max_strain": 0.3}, {})]
    J = [float(j) for j in np.geomspace(0.01, 10, 13)]
    return [("literal", J, {"delta": readings.PAPER_DELTA, "max_strain": 0.2}, {}),
            ("bond_stiff_soft", J, {"delta": readings.PAPER_DELTA, "max_strain": 0.3}, {})]


def sweep_name(variant: str, protocol: dict, mode: str) -> str:
    """The cached sweep of a variant's J values in a mode (``protocol``: unused, the same per mode)."""
    return f"J_{variant}_{mode}"
