"""The readings of Eq. (sim) the figure scripts compare, and what the paper states for them.

* ``VARIANTS``: the literal model of Fig. 5 and the variants that do give
  finite-mode wrinkles (changes to systems/fig5.toml's ``[model]``), with the
  names a figure gives them;
* the paper's numbers a figure can show (its shrink step, the inset's peak, the
  wavelength's exponent);
* :func:`base_system`: systems/fig5.toml with a variant and the quick modes'
  coarse protocol.
"""

from __future__ import annotations

from analysis.lib.paths import ROOT
from mdwrinkle.config.schema import SystemParameters, load_system

#: The paper's shrink step (section "Second Generation Wrinkling").
PAPER_DELTA = 1e-5

#: Readings of the model (changes to systems/fig5.toml's [model]).
VARIANTS = {
    # Eq. (sim) as written, Fig. 5 constants, equation's V pairing
    "literal": {},
    # the text's V pairing ("V1 and V2 ... of the inner and outer chains")
    "literal_text": {"V1": 2.0, "V2": 50.0},
    # bond-normal bending, Fig. 5 constants: stable (docs/stability.md)
    "bond": {"bending": "bond"},
    # bond-normal bending and both chains stiff (V1 = V2 = 50): finite modes
    # n_c = 77 .. 13 for J = 0.02 .. 4.6 at N = 200 (linear stability)
    "bond_stiff": {"bending": "bond", "V1": 50.0, "V2": 50.0},
    # bond-normal bending, V1 = V2 = 50 and soft rungs V3 = 1: finite modes
    # n_c = 67 .. 6 over all of J = 0.001 .. 10 at strains below 0.23
    "bond_stiff_soft": {"bending": "bond", "V1": 50.0, "V2": 50.0, "V3": 1.0},
}

#: The readings as a figure names them (for a reader of the paper, not of this code).
READING_NAMES = {
    "literal": "Eq. (sim) as written",
    "literal_text": "Eq. (sim), the text's V pairing",
    "bond": "bond-angle bending",
    "bond_stiff": "bond-angle bending, both chains stiff",
    "bond_stiff_soft": "bond-angle bending, both chains stiff, soft rungs",
}

#: What the paper's text gives that a figure can show (section "Second Generation
#: Wrinkling" and the caption of Fig. 5; its figure's data points are not in the text).
#: The first-generation peak of the inset (N = 600, J = 0.5): n "approximately 27".
PAPER_INSET_MODE = 27
#: The simulated wavelength "scales with bending constant as lambda ~ J^(1/2)".
PAPER_WAVELENGTH_EXPONENT = 0.5


def reading_title(variant: str, model) -> str:
    """A two-line figure title naming a reading and its constants."""
    normal = "neighbour normals" if model.bending == "neighbor" else "bond normals"
    return (f"{READING_NAMES.get(variant, variant)} ({normal})\n"
            f"V1, V2, V3 = {model.V1:g}, {model.V2:g}, {model.V3:g}, N = {model.N}")


#: Protocol of the quick modes: coarse delta (documented in REPORT.md).
QUICK_PROTOCOL = {"delta": 5e-4, "platform": "Reference", "report_every": 10,
                  "trajectory_every": 200, "checkpoint_every": 500}


def base_system(variant: str = "literal", *, protocol: dict | None = None,
                model: dict | None = None) -> SystemParameters:
    """systems/fig5.toml with a variant's model changes and a protocol."""
    system = load_system(ROOT / "systems" / "fig5.toml")
    return system.replace(model={**VARIANTS[variant], **(model or {})},
                          protocol={**QUICK_PROTOCOL, **(protocol or {})})
