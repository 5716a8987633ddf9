"""analysis/convergence.py --tiny: its table against the run folders it made."""

import json
import re

import pytest

from runs import run_script


def test_convergence_tiny(tmp_path):
    text = run_script("convergence", tmp_path)
    table = (tmp_path / "convergence.md").read_text().strip()
    assert table.startswith("Convergence (tiny mode") and table in text
    rows = [line.split(" | ") for line in text.splitlines() if line.startswith("| small")]
    assert [row[2].rpartition(" (")[2] for row in rows] == ["default)", "reference)"] * 3
    summaries = {}
    for folder in sorted((tmp_path / "sweeps").glob("convergence_*")):
        runs = [json.loads((point / "summary.json").read_text())
                for point in sorted(folder.iterdir()) if (point / "summary.json").is_file()]
        assert len(runs) == 2, folder
        summaries[folder.name] = runs
    assert len(summaries) == 3
    # every cell of the table is the strain of the event its run folder holds
    for row in rows:
        name = "convergence_" + re.sub(r"[^A-Za-z0-9]+", "_", row[0].strip("| ")).strip("_")
        cells = [None if c == "none" else float(c) for c in row[4:7]]
        matches = [s for s in summaries[name]
                   if [None if s[k] is None else pytest.approx(s[k]["strain"], abs=5e-6)
                       for k in ("first_generation", "second_generation", "breakdown")] == cells]
        assert matches, row
    # the automatic dt the table names is the step the default finite-rate run took
    finite = summaries["convergence_small_finite_rate_N_48"]
    implicit = [s for s in finite if s["stepper"]["scheme"] == "implicit"]
    assert len(implicit) == 1 and implicit[0]["stepper"]["dt_requested"] == "automatic"
    assert f"automatic dt = {implicit[0]['stepper']['dt']:.4g} (default)" in text
    # one verdict line per study, each shift the default's strain minus the reference's
    verdicts = [line for line in text.splitlines() if line.startswith("* **small")]
    assert len(verdicts) == 3
    quasi = summaries["convergence_small_quasistatic_N_24"]
    by_delta = sorted(quasi, key=lambda s: -s["parameters"]["protocol"]["delta"])
    shift = by_delta[0]["first_generation"]["strain"] - by_delta[1]["first_generation"]["strain"]
    assert f"first generation {shift:+.5f}" in next(v for v in verdicts if "quasistatic" in v)
