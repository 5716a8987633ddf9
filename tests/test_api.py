"""The Python API: lazy top-level names, library errors in library words, and the example
script (the user's reporters: tests/test_reporters.py; load_run: tests/test_results.py)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

import mdwrinkle
from helpers.sample_runs import SMALL, small_system
from mdwrinkle.errors import ParameterError
from helpers.timeouts import SAFETY_NET_S

ROOT = Path(__file__).resolve().parent.parent


def test_import_is_light_and_lists_the_api():
    code = ("import sys, mdwrinkle; heavy = ('numpy', 'openmm', 'pandas', 'mdtraj', 'matplotlib',"
            " 'scipy'); print(sorted({m.split('.')[0] for m in sys.modules} & set(heavy)))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=SAFETY_NET_S)
    assert done.returncode == 0 and done.stdout.strip() == "[]", done.stdout + done.stderr
    names = set(dir(mdwrinkle))
    for name in ("load_system", "default_system", "ShrinkRun", "load_run", "RunResult",
                 "Reporter", "RunState", "ParameterError"):
        assert name in names and getattr(mdwrinkle, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        mdwrinkle.nothing  # noqa: B018


def test_library_errors_use_library_words(tmp_path):
    """No command-line option in what the library raises (the CLI names its options)."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(ParameterError) as info:
        mdwrinkle.ShrinkRun(small_system(), blocker)
    assert "--" not in str(info.value) and str(blocker) in str(info.value)
    from mdwrinkle import sweep

    with pytest.raises(ParameterError) as info:
        sweep.run_sweep(small_system(), [{"model.J": 0.01}], blocker, workers=0)
    assert "--" not in str(info.value) and "workers" in str(info.value)
    from mdwrinkle.cli import in_cli_words

    assert in_cli_words("refused; start afresh (overwrite=True)") == "refused; start afresh (--overwrite)"


def test_quickstart_example_runs(tmp_path):
    out = tmp_path / "quickstart"
    sets = [arg for key, value in SMALL.items() if key != "protocol.checkpoint_every"
            for arg in ("--set", f"{key}={value}")]
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "quickstart.py"), "--out",
                           str(out), *sets, "--set", "model.J=0.01"],
                          capture_output=True, text=True, timeout=SAFETY_NET_S)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = [line for line in done.stdout.splitlines() if line.startswith("  step ")]
    assert len(lines) >= 5 and f"reports made by our reporter: {len(lines)}" in done.stdout
    assert (out / "quickstart.png").stat().st_size > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["first_generation"] is not None
    assert f"first generation EventBrief(strain={summary['first_generation']['strain']}" in \
        done.stdout
