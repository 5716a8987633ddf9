"""python -m analysis.platforms --tiny: its tables against the runs it made, and
the GPU benchmark skipping cleanly where OpenMM has no GPU platform with a device."""

import json

import openmm

from runs import ROOT, run_module, run_script
from helpers.tolerances import PLATFORM_EVENT_STRAIN

PROTOCOLS = {"quasistatic newton", "quasistatic lbfgs", "finite_rate implicit", "finite_rate explicit",
             "paper_cg"}


def test_platforms_tiny(tmp_path):
    text = run_script("platforms", tmp_path)
    results = json.loads((tmp_path / "platforms.json").read_text())
    assert "| N | OpenMM Reference | OpenMM CPU | NumPy reference |" in text
    labels = {"OpenMM Reference", "OpenMM CPU", "NumPy reference"}
    (forces,) = results["forces"].values()
    assert set(forces) >= labels and all(row["ms"] > 0 for row in forces.values())
    assert set(results["steps"]) == PROTOCOLS
    for protocol, by_n in results["steps"].items():
        (row,) = by_n.values()
        assert "error" not in row["OpenMM Reference"], (protocol, row)
        assert row["OpenMM Reference"]["ms"] > 0 and row["OpenMM Reference"]["steps"] == 2
    # the events table is the runs' summary.json, and Reference and CPU agree on them
    (protocol, row), = results["agreement"].items()
    events = {}
    for platform in ("Reference", "CPU"):
        folder = tmp_path / "platforms_runs" / "agreement" / f"{protocol.replace(' ', '_')}_{platform}"
        summary = json.loads((folder / "summary.json").read_text())
        first = summary["events"]["first_generation"]
        assert first is not None, f"{platform}: no first generation in the tiny run"
        assert row["runs"][platform]["first_generation"]["strain"] == first["strain"]
        events[platform] = first
    assert abs(events["Reference"]["strain"] - events["CPU"]["strain"]) <= PLATFORM_EVENT_STRAIN
    assert events["Reference"]["growing_mode"] == events["CPU"]["growing_mode"]
    assert row["verdict"].startswith("agree")


def has_gpu_platform() -> bool:
    names = {openmm.Platform.getPlatform(i).getName() for i in range(openmm.Platform.getNumPlatforms())}
    return bool(names & {"CUDA", "OpenCL"})


def test_gpu_benchmark_skips_without_a_gpu(tmp_path):
    if has_gpu_platform():
        import pytest
        pytest.skip("a GPU platform is installed here: the GPU benchmark would run, not skip")
    done = run_module("platforms", "--gpu", "--tiny", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    assert "GPU benchmark skipped" in done.stdout
    assert not (tmp_path / "platforms_gpu.md").exists()


def test_whole_runs_per_tree_tiny(tmp_path):
    """--trees: a tree's whole run (a subprocess with PYTHONPATH=DIR) is the run of the same
    system file in this process, events included; a kind the tree is limited away from is '-'."""
    import tomllib

    from analysis import platforms
    from mdwrinkle.config.schema import system_from_dict
    from mdwrinkle.runner.shrink_run import run_shrink

    done = run_module("platforms", "--tiny", "--no-tables", "--no-agreement", "--protocols",
                      "finite_rate implicit", "paper_cg", "--trees", f"here={ROOT}@finite_rate",
                      "--out", str(tmp_path))
    assert done.returncode == 0, done.stdout + done.stderr
    trees = json.loads((tmp_path / "platforms.json").read_text())["trees"]
    assert trees["paper_cg"]["here"] == {"error": "not run in this tree"}
    timed = trees["finite_rate implicit"]["here"]
    assert timed["wall_s"] > 0
    system = system_from_dict(tomllib.loads(platforms.whole_run_toml("finite_rate implicit", 24)))
    summary = run_shrink(system, tmp_path / "direct")
    first = summary["first_generation"]
    assert timed["first_generation"] == (None if first is None else first["strain"])
    assert timed["steps"] == summary["steps"] > 0
    assert "| finite_rate implicit | " in (tmp_path / "platforms.md").read_text()
