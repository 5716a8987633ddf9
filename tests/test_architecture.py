"""The package's structure keeps its promises (docs/architecture.md)."""

import ast
from pathlib import Path

import numpy as np
import pytest

from mdwrinkle import parameters, protocol, steppers
from mdwrinkle.parameters import system_from_dict
from mdwrinkle.run import run_shrink
from mdwrinkle.summary import RunSummary

ROOT = Path(__file__).resolve().parent.parent


def test_protocol_kinds_are_the_registry():
    assert parameters.PROTOCOL_KINDS == tuple(protocol.STEPPERS)
    for kind in protocol.STEPPERS:
        assert callable(steppers.stepper_class(kind))


def test_a_protocol_is_a_stepper_module_plus_one_registry_line(tmp_path, monkeypatch):
    """A stepper written only against the interface gets events, outputs, checkpoints,
    resume and the summary from the run machinery unchanged."""
    import toy_stepper

    monkeypatch.setitem(protocol.STEPPERS, "quasistatic", "toy_stepper:PrescribedWrinkleStepper")
    system = system_from_dict({"model": {"N": 40, "R0": 5.0},
                               "protocol": {"delta": 1e-3, "max_strain": 0.02, "report_every": 3,
                                            "trajectory_every": 4, "checkpoint_every": 5,
                                            "platform": "Reference"}})
    threshold = system.events.onset_fraction * system.model.a3
    expected = next(k for k in range(1, 21) if toy_stepper.amplitude(k * 1e-3) > threshold)
    run_shrink(system, tmp_path / "split", max_steps=9)
    summary = RunSummary.from_json(run_shrink(system, tmp_path / "split"))
    whole = RunSummary.from_json(run_shrink(system, tmp_path / "whole"))
    assert summary.first_generation.mode == toy_stepper.MODE
    assert summary.events["first_generation"]["step"] == expected
    assert summary.stepper["kind"] == "prescribed" and summary.status == "completed"
    assert summary.events == whole.events
    assert (tmp_path / "split" / "observables.csv").read_bytes() == \
        (tmp_path / "whole" / "observables.csv").read_bytes()
    with np.load(tmp_path / "split" / "spectra.npz") as spectra:
        assert sorted(spectra["step"]) == sorted({0, 3, 6, 9, 12, 15, 18, expected})


def _private_uses(path: Path) -> list[str]:
    """Names starting with ``_`` that ``path`` takes from the mdwrinkle package."""
    tree = ast.parse(path.read_text())
    modules, found = set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("mdwrinkle"):
            for alias in node.names:
                if alias.name.startswith("_"):
                    found.append(f"{node.module}.{alias.name}")
                else:
                    modules.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("mdwrinkle"):
                    modules.add((alias.asname or alias.name).split(".")[0])
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            base = node.value
            while isinstance(base, ast.Attribute):
                base = base.value
            if isinstance(base, ast.Name) and base.id in modules:
                found.append(f"{base.id}...{node.attr}")
    return found


@pytest.mark.parametrize("path", sorted((ROOT / "analysis").glob("*.py")), ids=lambda p: p.name)
def test_analysis_uses_only_public_names(path):
    assert _private_uses(path) == []


def test_the_private_name_check_can_fail(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from mdwrinkle.sweep import _cell\nfrom mdwrinkle import reference\n"
                   "reference._rungs(1, 2, 3, 4, 5)\n")
    assert len(_private_uses(bad)) == 2
