"""Tiny systems and command-line helpers of the failure scenarios (bad input, damaged or
busy folders, failed writes, signals).

Every scenario ends in a correct result or in one line on stderr with the exit status
README.md documents (0 done, 2 bad input or a folder in use, 1 a run that failed midway,
130 Ctrl-C, 143 SIGTERM), and nothing written before is lost.  Tiny systems (N = 16, a
few dozen steps) keep the tests fast.
"""

import json
from pathlib import Path

from mdwrinkle import cli
from mdwrinkle.protocols.registry import get_protocol

#: A quasi-static run of 10 steps (well under a second).
TINY = {"model": {"N": 16, "R0": 3.0},
        "protocol": {"kind": "quasistatic", "delta": 1e-3, "max_strain": 0.01, "report_every": 2,
                     "trajectory_every": 3, "checkpoint_every": 4}}

#: A finite-rate run of the same size (soft rungs, so that it goes unstable).
FINITE = {"model": {"N": 16, "R0": 3.0, "J": 0.01, "V3": 1.0},
          "protocol": {"kind": "finite_rate", "scheme": "explicit", "delta": 1e-3,
                       "max_strain": 0.01, "rate": 0.01, "report_every": 2, "trajectory_every": 3,
                       "checkpoint_every": 4}}


def system_warnings(system):
    """The warnings of the system's protocol (its contract)."""
    return get_protocol(system.protocol.kind).warnings(system)


def toml(data: dict) -> str:
    """``data`` (tables of keys) as the text of a TOML system file."""
    return "".join(f"[{section}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in values.items())
                   for section, values in data.items())


def merged(base: dict, **tables) -> dict:
    """``base`` with the keys of each of ``tables`` set."""
    return {name: {**base.get(name, {}), **tables.get(name, {})} for name in {*base, *tables}}


def system_file(tmp_path: Path, data: dict, name: str = "system.toml") -> Path:
    """``data`` written as the system file ``tmp_path / name``."""
    path = tmp_path / name
    path.write_text(toml(data))
    return path


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    """``mdwrinkle ARGS`` in this process: its exit status, stdout and stderr."""
    status = cli.main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


def one_line(err: str) -> str:
    """The one line of ``err`` that is no warning (asserts there is exactly one)."""
    lines = [line for line in err.splitlines() if "warning:" not in line]
    assert len(lines) == 1, err
    return lines[0]


def outputs_of(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` by its relative path, with its bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}
