"""The files of a run folder, written so that a killed process corrupts nothing.

* JSON and ``.npz`` files are written to a temporary name and renamed
  (``os.replace`` is atomic), so a reader sees the old or the new file.
* ``observables.csv`` is appended row by row and flushed; on resume it is cut
  back to the rows recorded in the last checkpoint.
* ``trajectory.dcd`` (mdtraj's DCD writer, float32 Angstrom) is cut back the
  same way on resume; ``topology.pdb`` names two chains, A (outer) and B
  (inner), so ``mdtraj.load("trajectory.dcd", top="topology.pdb")`` reads it.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any, Sequence

import mdtraj
import numpy as np
from mdtraj.formats import DCDTrajectoryFile

from mdwrinkle.geometry import to_xyz

#: Columns of observables.csv and what they mean (the CSV's second header line).
OBSERVABLE_COLUMNS = {
    "step": "shrink step k (a2 = a2_0 (1 - k delta))",
    "strain": "s = 1 - a2/a2_0",
    "a2": "rest length of the inner springs",
    "energy": "total energy F of Eq. (sim), paper's convention",
    "bending": "bending term -J sum n_{i+1}.n_i",
    "outer_springs": "V1 term",
    "inner_springs": "V2 term",
    "rungs": "V3 term",
    "rms_force": "RMS residual force per particle after relaxation",
    "max_force": "largest residual force on a particle",
    "minimizer_calls": "LocalEnergyMinimizer calls this step (1 + restarts)",
    "outer_mode": "dominant shape mode n >= 2 of the outer chain",
    "outer_amplitude": "its amplitude (radial displacement)",
    "outer_wavelength": "2 pi R / n of the outer chain",
    "inner_mode": "dominant shape mode n >= 2 of the inner chain",
    "inner_amplitude": "its amplitude",
    "outer_radius": "mean radius of the outer chain about its centroid",
    "inner_radius": "mean radius of the inner chain about its centroid",
    "defect": "spread (std/mean) of the local wavelength of the outer chain",
}


def write_json(path: Path, data: Any) -> None:
    """Write JSON atomically."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")
    os.replace(tmp, path)


def save_npz(path: Path, **arrays) -> None:
    """``np.savez`` atomically."""
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


class ObservablesFile:
    """``observables.csv``: a header of column names, a comment line of meanings, rows."""

    def __init__(self, path: Path, keep_rows: int | None):
        self.path = path
        if keep_rows is None or not path.exists():
            with path.open("w", newline="") as handle:
                handle.write(",".join(OBSERVABLE_COLUMNS) + "\n")
                handle.write("# " + " | ".join(f"{k}: {v}" for k, v in OBSERVABLE_COLUMNS.items()) + "\n")
            self.rows = 0
        else:
            self._truncate(keep_rows)
        self.handle = path.open("a", newline="")
        self.writer = csv.DictWriter(self.handle, fieldnames=list(OBSERVABLE_COLUMNS))

    def _truncate(self, keep_rows: int) -> None:
        lines = self.path.read_text().splitlines(keepends=True)
        self.path.write_text("".join(lines[: 2 + keep_rows]))
        self.rows = keep_rows

    def append(self, row: dict[str, Any]) -> None:
        self.writer.writerow(row)
        self.handle.flush()
        self.rows += 1

    def close(self) -> None:
        self.handle.close()


def read_observables(path: str | Path) -> dict[str, np.ndarray]:
    """Read ``observables.csv`` back into columns (the comment line is skipped)."""
    text = Path(path).read_text().splitlines()
    body = [text[0]] + [line for line in text[1:] if not line.startswith("#")]
    reader = csv.DictReader(io.StringIO("\n".join(body)))
    rows = list(reader)
    return {k: np.array([float(r[k]) for r in rows]) for k in reader.fieldnames}


def ring_topology(n: int) -> mdtraj.Topology:
    """Two chains of n particles, A (outer, residues OUT) and B (inner, residues INN), bonded in rings."""
    top = mdtraj.Topology()
    for chain_name, res_name in (("A", "OUT"), ("B", "INN")):
        chain = top.add_chain()
        atoms = []
        for i in range(n):
            residue = top.add_residue(res_name, chain, resSeq=i + 1)
            atoms.append(top.add_atom("C", mdtraj.element.carbon, residue))
        for i in range(n):
            top.add_bond(atoms[i], atoms[(i + 1) % n])
    atoms = list(top.atoms)
    for i in range(n):
        top.add_bond(atoms[i], atoms[n + i])
    return top


class Trajectory:
    """DCD frames of the rings (nm in memory, float32 Angstrom in the file), with a PDB topology.

    mdtraj's DCD writer cannot append to a file, and a DCD whose writer was
    killed has a stale header; so the frames are kept in memory (a few
    hundred at most: one every ``trajectory_every`` steps) and the whole file
    is rewritten atomically at each checkpoint and at the end.
    """

    def __init__(self, folder: Path, positions: np.ndarray, keep_frames: int | None):
        self.dcd_path = folder / "trajectory.dcd"
        self.pdb_path = folder / "topology.pdb"
        self.frames: list[np.ndarray] = []
        if keep_frames and self.dcd_path.exists():
            with DCDTrajectoryFile(str(self.dcd_path), "r") as handle:
                xyz = handle.read(n_frames=keep_frames)[0]
            self.frames = [frame[:, :2] / 10.0 for frame in xyz]
        elif not keep_frames:
            n = len(positions) // 2
            mdtraj.Trajectory(to_xyz(positions)[None], ring_topology(n)).save_pdb(str(self.pdb_path))

    def append(self, positions: np.ndarray) -> None:
        self.frames.append(np.array(positions, dtype=np.float32))

    def save(self) -> None:
        """Rewrite ``trajectory.dcd`` with every frame so far (atomic)."""
        if not self.frames:
            return
        tmp = self.dcd_path.with_name(self.dcd_path.name + ".tmp")
        xyz = 10.0 * np.stack([to_xyz(f) for f in self.frames]).astype(np.float32)  # nm -> Angstrom
        with DCDTrajectoryFile(str(tmp), "w") as handle:
            handle.write(xyz)
        os.replace(tmp, self.dcd_path)


def stack(rows: Sequence[np.ndarray]) -> np.ndarray:
    """Stack equal-length rows; an empty list gives an empty 2-D array."""
    return np.array(rows) if rows else np.zeros((0, 0))
