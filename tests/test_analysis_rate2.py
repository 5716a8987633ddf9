"""The finite-rate figure scripts of the inset, the defects and paper_cg in their --tiny mode.

analysis/inset_rate.py, defects_vs_rate.py and paper_cg_rate.py: each runs
in a temporary output folder (--out) on an N = 60 system,
and what it prints is checked against an independent computation from the
run folders it left (spectra.npz, final_state.npz, observables.csv) or from
the theory modules.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np
import pytest

from mdwrinkle import sweep
from mdwrinkle.model.geometry import split_chains
from mdwrinkle.config.schema import load_system
from mdwrinkle.detect.spectra import defect_measure
from mdwrinkle.theory.stability import linear_onset
from runs import run_script

ANALYSIS = Path(__file__).resolve().parent.parent / "analysis"
PNG = b"\x89PNG\r\n\x1a\n"


def rows_of(out: Path, name: str) -> list[dict]:
    return sweep.read_table(out / "sweeps" / name / "sweep.csv")


def png_ok(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG, path
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert width > 300 and height > 200, path


def outer_power(folder) -> tuple[np.ndarray, np.ndarray]:
    """Strains and outer-chain powers of a run, recomputed from nothing but spectra.npz."""
    with np.load(Path(folder) / "spectra.npz") as data:
        return data["strain"], data["outer"]


def test_inset_rate_tiny(tmp_path):
    """Peaks are the argmax of the saved spectra; ratios are their quotients; s_c is linear_onset's."""
    text = run_script("inset_rate", tmp_path)
    (row,) = rows_of(tmp_path, "inset_rate_tiny")
    system = load_system(ANALYSIS.parent / "systems" / "fig5_inset_finite_mode.toml").replace(
        model={"N": 60, "R0": 1.5, "J": 0.05})
    prediction = linear_onset(system.model, 0.3)
    assert f"linear_onset: s_c = {prediction.onset_strain}, n_c = {prediction.mode}" in text
    # the tiny system must wrinkle, or the test checks nothing
    assert row["first_strain"] is not None and row["first_strain"] > prediction.onset_strain
    strains, outer = outer_power(row["folder"])
    found = re.findall(r"^0\.001: (.+?) at s = ([0-9.]+): peak n = (\d+), power (\S+)$", text, re.M)
    labels = [f[0] for f in found]
    assert labels[:2] == ["before first gen.", "at first gen."] and labels[-1].startswith("last state")
    powers = {}
    for label, strain, peak, power in found:
        (i,) = np.flatnonzero(np.isclose(strains, float(strain), atol=5e-6))  # printed to 1e-5
        expected = 2 + int(np.argmax(outer[i, 2:]))
        assert int(peak) == expected
        assert float(power) == pytest.approx(outer[i, expected], rel=5e-3)  # printed to 3 digits
        powers[label] = outer[i, expected]
    before, at = (float(f[1]) for f in found[:2])
    assert before < row["first_strain"] <= at + 1e-12
    for label in ("at first gen.", labels[-1]):
        (ratio,) = re.findall(rf"^0\.001: ratio peak {re.escape(label)} / before first gen\. = (\S+) ",
                              text, re.M)
        assert float(ratio) == pytest.approx(powers[label] / powers["before first gen."], rel=5e-3)
    png_ok(tmp_path / "inset_rate.png")


def test_defects_vs_rate_tiny(tmp_path):
    """Per-run defects from the saved rings, band widths from the saved spectra, means over seeds."""
    text = run_script("defects_vs_rate", tmp_path)
    rows = rows_of(tmp_path, "rate_defects_tiny")
    assert [r["protocol.rate"] for r in rows] == [3e-4, 3e-3]
    table = (tmp_path / "defects_vs_rate.txt").read_text().splitlines()
    assert table[1].split() == ["rate", "seed", "first_strain", "mode", "defect", "band", "breakdown"]
    assert any(r["first_strain"] is not None for r in rows)  # something to check
    for line, row in zip(table[2:2 + len(rows)], rows):
        rate, seed, strain, mode, defect, band, _ = line.split()
        assert float(rate) == row["protocol.rate"] and int(seed) == row["noise.seed"]
        if row["first_strain"] is None:
            assert strain == defect == "None"
            continue
        assert float(strain) == pytest.approx(row["first_strain"], abs=5e-5)  # printed to 1e-4
        assert int(mode) == row["first_mode"]
        with np.load(Path(row["folder"]) / "final_state.npz") as state:
            ring = split_chains(state["first_generation_positions"])[0]
        assert float(defect) == pytest.approx(defect_measure(ring), abs=5e-4)  # printed to 1e-3
        # band width, independently: power-weighted std of n where P >= 1 % of the peak
        strains, outer = outer_power(row["folder"])
        p = outer[int(np.argmin(np.abs(strains - row["first_strain"]))), 2:]
        n = np.arange(2, 2 + len(p))
        keep = p >= 0.01 * p.max()
        mean = np.average(n[keep], weights=p[keep])
        width = math.sqrt(np.average((n[keep] - mean) ** 2, weights=p[keep])) / n[np.argmax(p)]
        assert float(band) == pytest.approx(width, abs=5e-4)
    means = [line for line in table if re.match(r"^\S+\s+\d+\s+\S+\+-", line)]
    assert len(means) == 2
    for line, row in zip(means, rows):  # one seed per rate: the mean is the run's value
        if row["first_strain"] is not None:
            assert float(line.split()[2].split("+-")[0]) == pytest.approx(row["first_strain"], rel=1e-3)
    png_ok(tmp_path / "defects_vs_rate.png")


def growth_from_files(folder, s_c: float, growth: float):
    """The growth onset recomputed from spectra.npz (first row past s_c over growth x circle level)."""
    strains, outer = outer_power(folder)
    top = outer[:, 2:].max(axis=1)
    level = np.median(top[(strains > 0) & (strains < s_c)])
    hits = np.flatnonzero((strains >= s_c) & (top > growth * level))
    return (None, None) if not len(hits) else (strains[hits[0]], 2 + int(np.argmax(outer[hits[0], 2:])))


def test_paper_cg_rate_tiny(tmp_path):
    """Onsets from the spectra, CG work from observables.csv, equivalent rate brackets."""
    text = run_script("paper_cg_rate", tmp_path)
    base = load_system(ANALYSIS.parent / "mdwrinkle" / "systems" / "default.toml").replace(
        model={"N": 60, "R0": 4.5})
    s_c = linear_onset(base.model, 0.2).onset_strain
    assert f"linear s_c = {s_c:.4f}" in text
    (cg,) = rows_of(tmp_path, "paper_cg_tiny")
    fr = rows_of(tmp_path, "paper_cg_finite_rate_tiny")
    lines = text.splitlines()
    start = lines.index(next(l for l in lines if l.startswith("ftol      delta     grow_strain")))
    cols = lines[start + 1].split()
    (growth,) = re.findall(r"growth onset: power > (\S+) x circle level", text)
    grow, mode = growth_from_files(cg["folder"], s_c, float(growth))
    assert grow is not None  # the tiny paper_cg run must show a growing pattern
    assert float(cols[2]) == pytest.approx(grow, abs=5e-5) and int(cols[3]) == mode
    with open(Path(cg["folder"]) / "observables.csv") as handle:
        data = list(csv.DictReader(l for l in handle if not l.startswith("#")))
    strain = np.array([float(d["strain"]) for d in data])
    work = np.array([float(d["work"]) for d in data])
    assert float(cols[7]) == pytest.approx(np.median(work[(strain > 0) & (strain < s_c)]), abs=0.5)
    assert float(cols[9]) == work.max()
    # the finite-rate rows and the equivalent rate: between the two rates whose onsets bracket it
    fr_grow = [growth_from_files(r["folder"], s_c, float(growth))[0] for r in fr]
    (eq,) = re.findall(r"from the growth strain (\S+), from the mode", text)
    if eq != "None":
        r1, r2 = fr[0]["protocol.rate"], fr[1]["protocol.rate"]
        g1, g2 = fr_grow
        assert min(g1, g2) <= grow <= max(g1, g2)
        expected = 10 ** (math.log10(r1) + (grow - g1) * (math.log10(r2) - math.log10(r1)) / (g2 - g1))
        assert float(eq) == pytest.approx(expected, rel=5e-3)  # printed to 3 digits
    else:
        assert any(g is None for g in fr_grow) or not (min(fr_grow) <= grow <= max(fr_grow))
    # circle cost: iterations per step, recomputed for one entry with the reference CG
    from mdwrinkle.model import reference
    from mdwrinkle.model.geometry import ring, seeded_noise
    from mdwrinkle.theory.stability import circular_equilibrium
    m = base.model
    r1, r2 = circular_equilibrium(m, 0.05)
    x = np.vstack((ring(r1, m.N), ring(r2, m.N))) + seeded_noise(2 * m.N, base.noise.amplitude,
                                                                 base.noise.seed, draw=0)
    x = reference.conjugate_gradient(x, m, m.a2_at(0.05), ftol=1e-8).positions
    total = 0
    for k in range(1, 21):
        result = reference.conjugate_gradient(x, m, m.a2_at(0.05 + k * 2e-3), ftol=1e-8)
        x, total = result.positions, total + result.iterations
    ((printed, _),) = re.findall(r"^1e-08\s+0\.002\s+(\S+)\s+(\S+)$", text, re.M)
    assert float(printed) == pytest.approx(total / 20, abs=0.005)
    png_ok(tmp_path / "paper_cg_rate.png")
