"""Helpers of the run tests: a system written as a file, a run killed with SIGKILL."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from helpers.timeouts import SAFETY_NET_S  # noqa: E402  (the one time limit of the tests)


def write_system(system, path: Path) -> Path:
    """``system`` as a TOML system file at ``path``."""
    path.write_text("".join(
        f"[{section}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in values.items())
        for section, values in system.to_dict().items()))
    return path


def kill_after_first_checkpoint(system, folder: Path, tmp_path: Path, wait: float = 0.2) -> list[str]:
    """Start ``mdwrinkle run`` on ``system`` into ``folder`` in a subprocess, SIGKILL it
    ``wait`` s after its first checkpoint; returns the command's arguments (after
    ``mdwrinkle``) and asserts the run had not finished."""
    path = write_system(system, tmp_path / "system.toml")
    command = [sys.executable, "-m", "mdwrinkle.cli", "run", str(path), "--out", str(folder),
               "--quiet", "--no-plots"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    checkpoint = folder / "checkpoint.npz"
    deadline = time.time() + SAFETY_NET_S
    while not checkpoint.exists() and time.time() < deadline:
        time.sleep(0.02)
    time.sleep(wait)
    process.send_signal(signal.SIGKILL)
    process.wait()
    with np.load(checkpoint) as data:
        meta = json.loads(str(data["meta"]))
    assert not meta["finished"], "the run finished before it was killed"
    return command[3:]


#: The repository root: the analysis scripts run from it, ``python -m analysis.NAME``.
ROOT = Path(__file__).resolve().parent.parent
#: The analysis scripts' folder (the package ``analysis``).
ANALYSIS = ROOT / "analysis"


def committed_files() -> dict[str, tuple[int, int]]:
    """Size and modification time of every file git tracks under analysis/ (or, outside a
    git checkout, every file of analysis/figures/): what a script must not rewrite."""
    try:
        listed = subprocess.run(["git", "ls-files", "analysis"], cwd=ANALYSIS.parent, capture_output=True,
                                text=True, timeout=30, check=True).stdout.split()
        paths = [ANALYSIS.parent / name for name in listed]
    except (OSError, subprocess.SubprocessError):
        paths = sorted((ANALYSIS / "figures").glob("*"))
    return {str(p): (p.stat().st_size, p.stat().st_mtime_ns) for p in paths if p.is_file()}


def run_module(name: str, *args: str) -> subprocess.CompletedProcess:
    """``python -m analysis.<name> ARGS`` from the repository root; its completed process."""
    return subprocess.run([sys.executable, "-m", f"analysis.{name}", *args], capture_output=True, text=True,
                          timeout=SAFETY_NET_S, cwd=ROOT)


def run_script(name: str, out: Path) -> str:
    """Run ``python -m analysis.<name> --tiny --workers 1 --out <out>`` from the repository
    root; returns its stdout.

    Asserts exit 0, and that the script rewrote no committed file (its
    figures go to ``out``; analysis/figures/ only with ``--update-figures``).
    """
    before = committed_files()
    done = run_module(name, "--tiny", "--workers", "1", "--out", str(out))
    assert done.returncode == 0, done.stdout + done.stderr
    assert committed_files() == before, f"{name} --tiny rewrote committed files"
    return done.stdout
