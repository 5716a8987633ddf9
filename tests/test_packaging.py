"""A non-editable install carries the default system.

The wheel is built from a copy of the package source (so that no build
folder lands in the work tree), installed into a temporary target folder,
and imported there by a Python without site-packages (``-S``), so neither the
editable install nor the source tree can answer.  The default system it
resolves must be the packaged file, with the packaged file's values.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from helpers.timeouts import SAFETY_NET_S
from mdwrinkle.config.schema import DEFAULT_SYSTEM, load_system

ROOT = Path(__file__).resolve().parent.parent

PROBE = """
import json
import mdwrinkle, mdwrinkle.config.schema as p
print(json.dumps({"package": mdwrinkle.__file__, "default": str(p.DEFAULT_SYSTEM),
                  "system": p.default_system().to_dict()}))
"""


def test_wheel_install_reads_the_packaged_default_system(tmp_path):
    source = tmp_path / "src"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    shutil.copytree(ROOT / "mdwrinkle", source / "mdwrinkle",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    wheels, target = tmp_path / "wheels", tmp_path / "site"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    built = subprocess.run(pip + ["wheel", "--no-deps", "--no-build-isolation", "-w", str(wheels),
                                  str(source)], capture_output=True, text=True, timeout=SAFETY_NET_S)
    assert built.returncode == 0, built.stdout + built.stderr
    (wheel,) = wheels.glob("mdwrinkle-*.whl")
    installed = subprocess.run(pip + ["install", "--no-deps", "--no-index", "--target", str(target),
                                      str(wheel)], capture_output=True, text=True, timeout=SAFETY_NET_S)
    assert installed.returncode == 0, installed.stdout + installed.stderr
    # every subpackage made it (a hand-kept package list would miss new ones)
    for module in ("cli/__init__.py", "cli/stability.py", "plots/__init__.py",
                   "plots/stability.py", "protocols/paper_cg/__init__.py", "systems/default.toml",
                   "runner/summary.schema.json"):
        assert (target / "mdwrinkle" / module).is_file(), module
    # the install alone on the path: PYTHONPATH (which -S keeps), no site-packages, cwd elsewhere
    probe = subprocess.run([sys.executable, "-S", "-c", PROBE], capture_output=True, text=True,
                           timeout=SAFETY_NET_S, cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(target)})
    assert probe.returncode == 0, probe.stderr
    found = json.loads(probe.stdout)
    assert Path(found["package"]).is_relative_to(target)
    packaged = Path(found["default"])
    assert packaged.is_relative_to(target) and packaged.read_bytes() == DEFAULT_SYSTEM.read_bytes()
    assert found["system"] == load_system(DEFAULT_SYSTEM).to_dict()
    assert DEFAULT_SYSTEM == ROOT / "mdwrinkle" / "systems" / "default.toml"
