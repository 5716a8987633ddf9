"""The frame of a benchmark's report: what every benchmark of analysis/ records and writes.

A benchmark measures into a dict; :func:`start` gives it the command, the machine
(:func:`analysis.lib.machine.machine`), the OpenMM platforms usable here and why
the others are not; :func:`header` is the report's first lines, :func:`write`
puts ``<out>/<stem>.md`` and ``<out>/<stem>.json`` down.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from analysis.lib.machine import machine
from analysis.lib.openmm_platforms import usable_platforms


def start(command: str) -> dict:
    """The results of a benchmark before it measures: command, machine, platforms, start time."""
    platforms, skipped = usable_platforms()
    return {"command": command, "machine": machine(), "platforms": platforms,
            "skipped_platforms": skipped, "started": time.perf_counter()}


def header(results: dict, title: str) -> list[str]:
    """The report's title, command, machine and platforms (markdown lines)."""
    m = results["machine"]
    return [
        f"# {title}", "",
        f"Command: `{results['command']}`  ",
        f"Machine: {m['nproc']} CPUs ({m['cpu']}), load average at start {m['load_average'][0]:.2f} "
        f"(shared), Python {m['python']}, OpenMM {m['openmm']}, NumPy {m['numpy']}, SciPy {m['scipy']}, "
        f"BLAS threads {m['blas_threads']}  ",
        f"OpenMM platforms benchmarked: {', '.join(results['platforms'])}; skipped: "
        + (", ".join(f"{k} ({v})" for k, v in results["skipped_platforms"].items()) or "none") + "  "]


def footer(results: dict) -> list[str]:
    """The load average at the end and the total time (markdown lines)."""
    return ["", f"Load average at the end: {results['load_average_end'][0]:.2f}.  "
            f"Total {results['seconds']:.0f} s.", ""]


def write(results: dict, out: Path, stem: str, lines: list[str]) -> Path:
    """Finish ``results`` (end load, total seconds), write ``out/<stem>.md`` (``lines`` plus the
    footer) and ``out/<stem>.json``; returns the markdown's path."""
    results["load_average_end"] = list(os.getloadavg())
    results["seconds"] = time.perf_counter() - results.pop("started")
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{stem}.md"
    path.write_text("\n".join(lines + footer(results)))
    (out / f"{stem}.json").write_text(json.dumps(results, indent=1))
    print(f"wrote {path} and {stem}.json ({results['seconds']:.0f} s)")
    return path
