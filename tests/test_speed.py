"""analysis/goals.py --tiny: the speed goals' script, every goal measured end to end (the
goals themselves and their timings: analysis/BENCHMARK.md)."""

import json

from runs import run_script


def test_goals_script_measures_every_goal(tmp_path):
    """python -m analysis.goals --tiny: every goal's whole process runs and is tabulated."""
    text = run_script("goals", tmp_path)
    results = json.loads((tmp_path / "goals.json").read_text())
    assert {"finite", "quasistatic", "default_run"} <= set(results)
    assert [r["delta"] for r in results["finite"]["mdwrinkle"]][0] == 5e-4
    assert "rings.gif" in results["default_run"]["plots"]
    assert "| finite rate, default delta" in text and "fresh clone" in text
