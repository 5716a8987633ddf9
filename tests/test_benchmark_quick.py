"""python -m analysis.benchmark --tiny end to end (no timing assertions): it runs, writes its
tables, skips absent accelerators (and an absent LAMMPS) cleanly, and every method met the
stated convergence.  ``--tiny`` fills every table of ``--quick`` at smaller sizes (each
part's ``TINY`` settings): seconds, not a minute."""

import json

from analysis import bench_steps_vs_scipy, bench_whole_runs_vs_lammps
from runs import run_module


def test_tiny_benchmark_writes_its_tables(tmp_path):
    done = run_module("benchmark", "--tiny", "--out", str(tmp_path))
    assert done.returncode == 0, done.stdout + done.stderr
    results = json.loads((tmp_path / "benchmark.json").read_text())
    text = (tmp_path / "benchmark.md").read_text()
    for heading in ("## Consecutive shrink steps", "## Relaxing one kick", "## Where the OpenMM loop's time goes",
                    "## Memory", "## Finite-rate shrink: wall time to the second generation"):
        assert heading in text
    assert results["machine"]["nproc"] >= 1 and "--tiny" in results["command"]
    names = {case["method"] for case in results["cases"]}
    assert {"openmm-Reference", "openmm-CPU", "scipy-lbfgs", "scipy-cg", "reference-cg"} <= names
    for gpu in ("CUDA", "OpenCL"):
        assert gpu in results["platforms"] or gpu in results["skipped_platforms"]
    assert {case["n"] for case in results["cases"]} == set(bench_steps_vs_scipy.TINY.sizes)
    tolerance = results["tolerance"]
    for case in results["cases"]:
        assert not case["error"], case
        assert case["worst_rms"] <= tolerance * (1 + 1e-9), case  # checked with the reference forces
        assert len(case["ms_per_step"]) == results["repeats"]
    assert len(results["memory"]["samples"]) >= 2
    # finite rate: the OpenMM explicit engines and the implicit stepper, LAMMPS or why not
    finite = results["finite_rate"]
    engines = {w["engine"] for w in finite["windows"]}
    assert {"openmm-Reference", "openmm-CPU", "implicit"} <= engines
    assert ("lammps-brownian" in engines) == (finite["lammps"] is not None)
    assert (finite["lammps"] is None) == bool(finite["lammps_skipped"])
    for window in finite["windows"]:
        assert window["steps"] >= 20 and window["steps_per_s"] > 0, window
    # quasi-static whole runs: circle, kick and post-onset steps, every engine at the tolerance
    assert "## Quasi-static whole runs against LAMMPS CG" in text
    whole = results["whole_run"]
    assert (whole["lammps"] is None) == bool(whole["lammps_skipped"])
    (size,) = whole["sizes"]
    assert [size["n"]] == list(bench_whole_runs_vs_lammps.TINY.sizes) and all(size["counts"][c] > 0 for c in ("circle", "kick", "post-onset"))
    expected = {"newton", "lbfgs"} | ({"lammps-cg", "lammps-cg-guess"} if whole["lammps"] else set())
    assert set(size["engines"]) == expected
    for engine, data in size["engines"].items():
        assert set(data["categories"]) == {"circle", "kick", "post-onset"}, engine
        for category, row in data["categories"].items():
            assert not row["errors"], (engine, category, row)
            assert row["worst_rms"] <= size["tolerance"] * (1 + 1e-9), (engine, category, row)
        assert data["steps_per_s"] > 0
