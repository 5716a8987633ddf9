"""Helpers of the run tests: a system written as a file, a run killed with SIGKILL."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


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
    deadline = time.time() + 120
    while not checkpoint.exists() and time.time() < deadline:
        time.sleep(0.02)
    time.sleep(wait)
    process.send_signal(signal.SIGKILL)
    process.wait()
    with np.load(checkpoint) as data:
        meta = json.loads(str(data["meta"]))
    assert not meta["finished"], "the run finished before it was killed"
    return command[3:]


#: The analysis scripts' folder.
ANALYSIS = Path(__file__).resolve().parent.parent / "analysis"


def run_script(name: str, out: Path, timeout: int = 120) -> str:
    """Run ``analysis/<name> --tiny`` writing into ``out``; returns its stdout (asserts exit 0)."""
    import os

    env = {**os.environ, "MDWRINKLE_ANALYSIS_OUT": str(out)}
    done = subprocess.run([sys.executable, str(ANALYSIS / name), "--tiny", "--workers", "1"],
                          capture_output=True, text=True, env=env, timeout=timeout, cwd=ANALYSIS)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout
