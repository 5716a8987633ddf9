"""analysis/bifurcation_map.py: each row of its table is the weakly nonlinear expansion of
that reading, recomputed here through the package."""

import json

import pytest

from mdwrinkle.config.schema import default_system
from mdwrinkle.theory.bifurcation import landau_expansion
from runs import run_script


def test_bifurcation_map_tiny_rows_are_the_expansion(tmp_path):
    text = run_script("bifurcation_map", tmp_path)
    assert "wrote" in text and (tmp_path / "bifurcation_map.png").stat().st_size > 1000
    rows = json.loads((tmp_path / "bifurcation_map.json").read_text())
    assert {r["reading"] for r in rows} >= {"finite_mode", "fig5_bond", "rungs", "quartic_rungs"}
    expanded = [r for r in rows if "quartic" in r]
    assert expanded and all(r["kind"] in ("supercritical", "subcritical") for r in expanded)
    row = next(r for r in expanded if r["reading"] == "quartic_rungs")
    model = default_system().replace(model={"N": row["N"], "R0": 5.0, "extra": {
        "quartic_rungs": {"V4": row["value"]}}}).model
    again = landau_expansion(model, 0.99)
    assert row["quartic"] == pytest.approx(again.quartic, rel=1e-9)
    assert row["onset_strain"] == pytest.approx(again.onset_strain, rel=1e-12)
    table = (tmp_path / "bifurcation_map.md").read_text()
    assert table.count("\n|") >= len(rows) + 1
