"""analysis/fig5_paper_cg.py --tiny: its table against the run folders it made."""

import json
from pathlib import Path

import numpy as np
import pytest

from runs import run_script


def table_rows(text: str) -> list[list[str]]:
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("J       N    ftol"))
    rows = []
    for line in lines[start + 1:]:
        if not line or not line[0].isdigit():
            break
        rows.append(line.split())
    return rows


def value(cell: str):
    return None if cell == "-" else float(cell)


def test_fig5_paper_cg_tiny(tmp_path):
    text = run_script("fig5_paper_cg", tmp_path)
    rows = table_rows(text)
    folders = sorted((tmp_path / "sweeps" / "fig5_paper_cg_default_tiny").glob("model.J_*"))
    assert len(rows) == len(folders) == 2
    fired = 0
    for row in rows:
        (folder,) = [f for f in folders if f.name.startswith(f"model.J_{row[0]}_")]
        summary = json.loads((folder / "summary.json").read_text())
        events = summary["events"]
        first = events.get("first_generation")
        assert value(row[6]) == (None if first is None else pytest.approx(first["strain"], abs=5e-5))
        # the amplitude reading, recomputed from spectra.npz (amplitude = 2 sqrt(power))
        with np.load(folder / "spectra.npz") as data:
            amplitude = 2 * np.sqrt(data["outer"][:, 2:]).max(axis=1)
            strains = data["strain"]
        over = np.flatnonzero(amplitude > 0.01 * 0.3)
        assert value(row[8]) == (None if not len(over) else pytest.approx(strains[over[0]], abs=5e-5))
        if first is not None:
            fired += 1
            assert first["detector"] == "prominence"
            end = events.get("second_generation") or events.get("breakdown")
            event = events["second_generation" if "second_generation" in events else "breakdown"]
            before, after = np.array(event["spectrum_before"]), np.array(event["spectrum_after"])
            ratio = after[2:].max() / before[2:].max()
            assert value(row[15]) == pytest.approx(ratio, rel=1e-2)  # printed to 3 digits
            assert value(row[14]) == pytest.approx(end["strain"] - first["strain"], abs=5e-6)
            onset = np.array(first["spectrum_after"])
            assert value(row[19]) == pytest.approx(after[2:].max() / onset[2:].max(), rel=1e-2)
            # the band's power-weighted centroid over its edges, from the record's spectrum
            lo, hi = first["band_lowest_mode"], first["band_highest_mode"]
            modes = np.arange(lo, hi + 1)
            centroid = (modes * onset[lo:hi + 1]).sum() / onset[lo:hi + 1].sum()
            assert value(row[20]) == pytest.approx(centroid, abs=5e-3)  # printed to 2 decimals
    assert fired >= 1  # the tiny sweep must show an onset
    assert (tmp_path / "fig5_paper_cg_inset.png").stat().st_size > 1000
    assert (tmp_path / "fig5_paper_cg.txt").read_text().strip() in text
