"""End-to-end runs of the figure scripts of analysis/ in their --tiny mode.

--tiny uses an N = 24 system (seconds per script); outputs go to a temporary
folder through MDWRINKLE_ANALYSIS_OUT, and nothing is copied to
analysis/figures/.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ANALYSIS = Path(__file__).resolve().parent.parent / "analysis"


def run_script(name: str, out: Path) -> str:
    env = {**os.environ, "MDWRINKLE_ANALYSIS_OUT": str(out)}
    done = subprocess.run([sys.executable, str(ANALYSIS / name), "--tiny", "--workers", "1"],
                          capture_output=True, text=True, env=env, timeout=120, cwd=ANALYSIS)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def test_fig5_and_wavelength_tiny(tmp_path):
    text = run_script("fig5.py", tmp_path)
    assert "took" in text and "estimated full mode" in text
    assert (tmp_path / "fig5.png").stat().st_size > 1000
    table = (tmp_path / "fig5_table.csv").read_text().splitlines()
    assert len(table) == 3 and table[0].startswith("variant,J,first_strain")
    # the second script reuses the first one's sweep
    text = run_script("wavelength_vs_J.py", tmp_path)
    assert "(reused)" in text and (tmp_path / "wavelength_vs_J.png").exists()
    assert (tmp_path / "wavelength_fits.txt").exists()


@pytest.mark.parametrize("script, outputs", [
    ("defects_vs_delta.py", ["defects_vs_delta.png", "defects_rings.png", "defects_table.txt"]),
    ("fig5_inset.py", ["fig5_inset.png"]),
    ("event_pictures.py", ["events_literal_J0.1.png"]),
])
def test_other_scripts_tiny(tmp_path, script, outputs):
    text = run_script(script, tmp_path)
    assert "took" in text
    for name in outputs:
        assert (tmp_path / name).exists(), name
