"""Where the analysis scripts read and write.

Every script writes into its output folder only: ``--out DIR``, default
``$MDWRINKLE_ANALYSIS_OUT`` or ``analysis/output/`` (ignored by git).  The
committed figures in ``analysis/figures/`` (those REPORT.md shows) are
rewritten only with ``--update-figures``.
"""

from __future__ import annotations

import os
from pathlib import Path

#: The repository root (the scripts run from it: ``python -m analysis.NAME``).
ROOT = Path(__file__).resolve().parent.parent.parent
#: The folder of the analysis scripts.
ANALYSIS = ROOT / "analysis"
#: The committed figures (shown by REPORT.md): written only with ``--update-figures``.
FIGURES = ANALYSIS / "figures"


def default_output(*parts: str) -> Path:
    """``$MDWRINKLE_ANALYSIS_OUT`` or ``analysis/output/``, then ``parts``."""
    return Path(os.environ.get("MDWRINKLE_ANALYSIS_OUT", ANALYSIS / "output")).joinpath(*parts)
