"""End-to-end runs of the figure scripts of analysis/ in their --tiny mode.

--tiny uses an N = 24 system (seconds per script); outputs go to a temporary
folder (--out), and no committed file is rewritten (tests/runs.py checks).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from mdwrinkle import sweep
from mdwrinkle.model.geometry import split_chains
from mdwrinkle.detect.spectra import defect_measure
from runs import run_script


def test_fig5_and_wavelength_tiny(tmp_path):
    text = run_script("fig5", tmp_path)
    assert "took" in text and "estimated full mode" in text
    assert (tmp_path / "fig5.png").stat().st_size > 1000
    table = (tmp_path / "fig5_table.csv").read_text().splitlines()
    assert len(table) == 3 and table[0].startswith("variant,J,first_strain")
    # the second script reuses the first one's sweep
    text = run_script("wavelength_vs_J", tmp_path)
    assert "(reused)" in text and (tmp_path / "wavelength_vs_J.png").exists()
    assert (tmp_path / "wavelength_fits.txt").exists()


def test_committed_figures_are_rewritten_only_with_update_figures(tmp_path, monkeypatch, capsys):
    """--out sets the output folder; analysis/figures/ (here a temporary stand-in) is
    written only with --update-figures, which --tiny refuses."""
    from matplotlib.figure import Figure

    from analysis.lib import common, plotting

    monkeypatch.setattr(common, "OUTPUT", common.OUTPUT)  # parse_args sets it; restored after
    monkeypatch.setattr(plotting, "FIGURES", tmp_path / "figures")
    out = tmp_path / "out"
    args = common.parser("test").parse_args(["--quick", "--out", str(out)])
    assert common.OUTPUT == out
    plotting.save(Figure(), "plain.png", args)
    assert (out / "plain.png").is_file() and not (tmp_path / "figures").exists()
    args = common.parser("test").parse_args(["--quick", "--out", str(out), "--update-figures"])
    plotting.save(Figure(), "updated.png", args)
    assert (out / "updated.png").is_file() and (tmp_path / "figures" / "updated.png").is_file()
    with pytest.raises(SystemExit):
        common.parser("test").parse_args(["--tiny", "--update-figures"])
    assert "--update-figures" in capsys.readouterr().err


PNG = b"\x89PNG\r\n\x1a\n"


def png_size(path: Path) -> tuple[int, int]:
    """Width and height of a PNG (from its IHDR chunk); asserts the signature."""
    data = path.read_bytes()
    assert data[:8] == PNG, path
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def sweep_rows(out: Path, name: str) -> list[dict]:
    """The rows of the cached sweep ``name`` of a script (OUTPUT/sweeps/<name>/sweep.csv)."""
    return sweep.read_table(out / "sweeps" / name / "sweep.csv")


def same_number(text: str, value) -> bool:
    """``text`` (as the script printed it) is ``value`` at the precision printed."""
    if value is None:
        return text == "None"
    digits = len(text.split(".")[1].split("e")[0]) if "." in text else 0
    return math.isclose(float(text), value, rel_tol=0, abs_tol=0.51 * 10.0 ** -digits) or \
        float(f"{value:.3g}") == float(text)


def test_defects_vs_delta_tiny(tmp_path):
    """The table is the sweep's rows, and its defects are recomputed from the saved rings."""
    text = run_script("defects_vs_delta", tmp_path)
    assert "took" in text
    rows = sweep_rows(tmp_path, "delta_literal_J0.1_tiny")
    assert [r["protocol.delta"] for r in rows] == [1e-3, 5e-3]
    table = (tmp_path / "defects_table.txt").read_text().splitlines()
    assert table[1].split() == ["delta", "first_strain", "mode", "growing", "eigenvalue", "defect",
                                "amplitude", "breakdown"]
    assert f"linear s_c = {rows[0]['linear_onset_strain']}" in table[0]
    lines = table[2:]
    assert len(lines) == len(rows)
    for line, row in zip(lines, rows):
        delta, strain, mode, growing, _, defect, amplitude, breakdown = line.split()
        assert float(delta) == row["protocol.delta"]
        assert row["first_strain"] is not None and same_number(strain, row["first_strain"])
        assert int(mode) == row["first_mode"] and int(growing) == row["first_growing_mode"]
        assert same_number(amplitude, row["first_amplitude"])
        assert same_number(breakdown, row["breakdown_strain"])
        # the defect, independently: mdwrinkle.detect.spectra on the rings saved at the event
        with np.load(Path(row["folder"]) / "final_state.npz") as state:
            outer = split_chains(state["first_generation_positions"])[0]
        assert float(defect) == pytest.approx(defect_measure(outer), abs=5e-4)  # printed to 1e-3
    for name in ("defects_vs_delta.png", "defects_rings.png"):
        width, height = png_size(tmp_path / name)
        assert width > 300 and height > 200, name


def test_fig5_inset_tiny(tmp_path):
    """Each printed peak is the argmax of the saved spectrum at the printed strain."""
    text = run_script("fig5_inset", tmp_path)
    (row,) = sweep_rows(tmp_path, "inset_literal_tiny")
    with np.load(Path(row["folder"]) / "spectra.npz") as data:
        strains, outer, modes = data["strain"], data["outer"], data["mode"]
    found = re.findall(r"^literal \(tiny\): (.+?) at s = ([0-9.]+): peak n = (\d+), power (\S+)$",
                       text, flags=re.M)
    labels = [label for label, *_ in found]
    assert labels[:2] == ["before first gen.", "at first gen."] and labels[-1].startswith("last state")
    for label, strain, peak, power in found:
        (i,) = np.flatnonzero(np.isclose(strains, float(strain), atol=5e-6))
        expected = 2 + int(np.argmax(outer[i, 2:]))
        assert int(peak) == modes[expected] == expected
        assert float(power) == pytest.approx(outer[i, expected], rel=5e-3)  # printed to 3 digits
    before, at = (float(s) for _, s, _, _ in found[:2])
    assert before < row["first_strain"] <= at + 1e-12
    assert png_size(tmp_path / "fig5_inset.png")[0] > 300


def test_event_pictures_tiny(tmp_path):
    """Each copied picture is, byte for byte, its run folder's plots/rings.png."""
    text = run_script("event_pictures", tmp_path)
    copies = re.findall(r"^wrote (\S+) \(from (\S+)\)$", text, flags=re.M)
    names = {Path(copy).name for copy, _ in copies}
    assert "events_literal_J0.1.png" in names
    rows = sweep_rows(tmp_path, "J_literal_tiny")
    folders = {str(Path(r["folder"]) / "plots" / "rings.png") for r in rows}
    for copy, source in copies:
        assert source in folders
        assert Path(copy).read_bytes() == Path(source).read_bytes()
        width, height = png_size(Path(copy))
        assert width > 200 and height > 200


def test_extensions_tiny_runs_with_and_without_the_excluded_volume(tmp_path):
    """analysis/extensions.py --tiny: Eq. (sim) and Eq. (sim) + excluded volume, judged."""
    text = run_script("extensions", tmp_path)
    rows = [line for line in text.splitlines() if line.startswith("| none") or line.startswith("| excluded_volume")]
    assert len(rows) == 4  # each printed as it finishes, then the table
    summary = json.loads((tmp_path / "extensions" / "excluded_volume_rate0.001" / "summary.json").read_text())
    assert summary["conventions"]["extra_terms"] == "excluded_volume"
