"""The first generation as a band: its peak, power-weighted centroid and width,
read from a run folder.

A run of this version records them (``summary.json``: ``first_generation.centroid``,
``width``); an older run folder has the band's edges and the spectrum at the event, from
which the same numbers follow (:func:`mdwrinkle.detect.spectra.band_moments`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mdwrinkle.detect.spectra import Band, band_moments
from mdwrinkle.runner.summary import RunSummary


def first_generation_band(folder: str | Path) -> Band | None:
    """The :class:`~mdwrinkle.detect.spectra.Band` of the first generation of the run in
    ``folder``, or None if it has none."""
    summary = RunSummary.read(folder)
    record = summary.events.get("first_generation")
    if record is None:
        return None
    lo, hi = record.get("band_lowest_mode", record["mode"]), record.get("band_highest_mode", record["mode"])
    if "band_centroid" in record:
        return Band(peak=int(record["mode"]), lowest=int(lo), highest=int(hi),
                    centroid=float(record["band_centroid"]), width=float(record["band_width"]))
    return band_moments(np.asarray(record["spectrum_after"], float), int(lo), int(hi))
