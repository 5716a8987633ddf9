"""The files of a run folder, written so that a killed process corrupts nothing.

* Every whole file (JSON, ``.npz``, ``.npy``, the DCD, the PDB, the figures)
  is written to a temporary name beside it and renamed (:func:`atomic_path`;
  ``os.replace`` is atomic), so a reader sees the old or the new file, and
  the temporary file is removed if the writing fails.  An I/O error (disk
  full, file-size limit, permission) is an ``OSError`` naming the file.
* ``observables.csv`` is appended row by row and flushed (``\n`` line
  endings, a header of names, then one ``#`` line of meanings, so
  ``pandas.read_csv(path, comment="#")`` and
  ``numpy.genfromtxt(path, delimiter=",", names=True)`` read it).  On resume
  it is checked against the checkpoint: rows written after it are cut off
  (and said so); a file with fewer rows, or whose last kept row is not the
  checkpoint's, is refused.
* ``trajectory.dcd`` (mdtraj's DCD writer, float32 Angstrom; that writer takes
  ASCII paths only, so a non-ASCII path is opened first and handed over as
  ``/proc/self/fd/N``, :func:`dcd_file`) is checked and
  cut back the same way on resume; ``topology.pdb`` names two chains, A
  (outer) and B (inner), so ``mdtraj.load("trajectory.dcd",
  top="topology.pdb")`` reads it.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import os
import struct
import sys
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator, Sequence

import numpy as np

from mdwrinkle.util.atomic_files import atomic_path, naming, write_json  # noqa: F401 - write_json re-exported
from mdwrinkle.errors import ParameterError
from mdwrinkle.util.no_follow import open_member
from mdwrinkle.model.geometry import to_xyz
from mdwrinkle.runner.folder import SUMMARY_FILE

if TYPE_CHECKING:  # mdtraj (and the OpenMM it imports) only where a trajectory is written or read
    import mdtraj
    from mdtraj.formats import DCDTrajectoryFile

#: Columns of observables.csv and what they mean (the CSV's second header line).
OBSERVABLE_COLUMNS = {
    "step": "run step k (strain k delta)",
    "strain": "s = 1 - a2/a2_0",
    "a2": "rest length of the inner springs",
    "time": "finite_rate: time since zero strain (s / rate); nan for the other protocols",
    "energy": "total energy F of Eq. (sim), paper's convention",
    "bending": "bending term -J sum n_{i+1}.n_i",
    "outer_springs": "V1 term",
    "inner_springs": "V2 term",
    "rungs": "V3 term",
    "extra_terms": f"sum of the [model.extra] terms (0 without any; {SUMMARY_FILE} conventions "
                   "names them)",
    "rms_force": "RMS force per particle (quasistatic, paper_cg: the residual after relaxation)",
    "max_force": "largest force on a particle",
    "work": f"cost of the step in the protocol's unit ({SUMMARY_FILE} stepper.work_unit)",
    "outer_mode": "dominant shape mode n >= 2 of the outer chain",
    "outer_amplitude": "its amplitude (radial displacement)",
    "outer_wavelength": "2 pi R / n of the outer chain",
    "inner_mode": "dominant shape mode n >= 2 of the inner chain",
    "inner_amplitude": "its amplitude",
    "outer_radius": "mean radius of the outer chain about its centroid",
    "inner_radius": "mean radius of the inner chain about its centroid",
    "defect": "spread (std/mean) of the local wavelength of the outer chain",
}

#: Unit of each column of observables.csv, in the paper's dimensionless units
#: (docs/outputs.md): L length (R0, a3), E energy (J), E/L force, L^2/E time
#: (mobility 1); "-" for numbers without a unit.  In the CSV's ``#`` line after
#: each meaning, in ``mdwrinkle.load_run(folder).observables.attrs["units"]``.
OBSERVABLE_UNITS = {
    "step": "-", "strain": "-", "a2": "L", "time": "L^2/E", "energy": "E", "bending": "E",
    "outer_springs": "E", "inner_springs": "E", "rungs": "E", "extra_terms": "E", "rms_force": "E/L",
    "max_force": "E/L", "work": "-", "outer_mode": "-", "outer_amplitude": "L",
    "outer_wavelength": "L", "inner_mode": "-", "inner_amplitude": "L", "outer_radius": "L",
    "inner_radius": "L", "defect": "-",
}


def meaning_line() -> str:
    """The CSV's second header line: ``# name: meaning [unit] | ...``."""
    return "# " + " | ".join(
        f"{k}: {v}" + (f" [{OBSERVABLE_UNITS[k]}]" if k in OBSERVABLE_UNITS else "")
        for k, v in OBSERVABLE_COLUMNS.items())


#: The date of every member of an ``.npz`` written here (zip's earliest), instead of the
#: time of writing that ``np.savez`` stamps: the file is the same bytes for the same arrays.
NPZ_DATE = (1980, 1, 1, 0, 0, 0)


def save_npz(path: Path, **arrays) -> None:
    """``np.savez`` atomically, byte for byte the same for the same arrays (members
    ``NAME.npy`` in an uncompressed zip dated :data:`NPZ_DATE`; no pickles)."""
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED,
                                                   allowZip64=True) as archive:
        for name, value in arrays.items():
            with archive.open(zipfile.ZipInfo(f"{name}.npy", date_time=NPZ_DATE), "w",
                              force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def save_npy(path: Path, array: np.ndarray) -> None:
    """``np.save`` atomically."""
    with atomic_path(path) as tmp:
        np.save(tmp, array)


@contextlib.contextmanager
def ascii_name(path: Path, mode: str = "r") -> Iterator[str]:
    """A name of ``path`` that mdtraj's DCD code accepts (it encodes paths as ASCII).

    An ASCII path is its own name; any other (``résumé/``) is opened here
    (``mode`` "r", or "w" to create or truncate it) and named
    ``/proc/self/fd/N`` (Linux), which is the same file in ASCII.
    """
    path = Path(path)
    if str(path).isascii():
        yield str(path)
        return
    flags = os.O_RDONLY if mode == "r" else os.O_RDWR | os.O_CREAT | os.O_TRUNC
    fd = os.open(path, flags, 0o644)
    try:
        name = f"/proc/self/fd/{fd}"
        if not os.path.exists(name):
            raise OSError(errno.EINVAL, "mdtraj's DCD code takes ASCII paths only (and this "
                                        "system has no /proc/self/fd)", str(path))
        yield name
    finally:
        os.close(fd)


@contextlib.contextmanager
def _c_stdout_silenced() -> Iterator[None]:
    """File descriptor 1 sent to /dev/null for the block: mdtraj's DCD plugin prints
    two lines from C ("dcdplugin) detected standard 32-bit DCD file ...") on every
    open for reading, which would land in the middle of a command's output."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


@contextlib.contextmanager
def dcd_file(path: Path, mode: str) -> Iterator[DCDTrajectoryFile]:
    """mdtraj's ``DCDTrajectoryFile`` of ``path`` (``mode`` "r" or "w"), for any path
    (:func:`ascii_name`).  A write that fails (mdtraj then raises a TypeError and
    prints its plugin's message) becomes an OSError naming ``path`` with the
    system's reason (disk full, file-size limit).
    """
    from mdtraj.formats import DCDTrajectoryFile

    path = Path(path)
    with ascii_name(path, mode) as name:
        try:
            with (_c_stdout_silenced() if mode == "r" else contextlib.nullcontext()):
                opened = DCDTrajectoryFile(name, mode)
            with opened as handle:
                yield handle
        except OSError as exc:
            raise naming(exc, path) from None
        except (TypeError, ValueError) as exc:
            if mode == "r":
                raise
            code = _write_errno(path)
            raise OSError(code, f"{os.strerror(code)} (mdtraj's DCD writer failed: {exc})",
                          str(path)) from None


def _write_errno(path: Path) -> int:
    """Why a write to ``path`` fails: the errno of appending 64 KiB to it (ENOSPC,
    EFBIG, ...; the file is cut back after), else EIO."""
    try:
        fd = os.open(path, os.O_WRONLY)
    except OSError as exc:
        return exc.errno or errno.EIO
    try:
        size = os.fstat(fd).st_size
        try:
            os.pwrite(fd, bytes(2**16), size)
        except OSError as exc:
            return exc.errno or errno.EIO
        os.ftruncate(fd, size)
    finally:
        os.close(fd)
    return errno.EIO


class ObservablesFile:
    """``observables.csv``: a header of column names, a comment line of meanings, rows."""

    def __init__(self, path: Path, keep_rows: int | None = None):
        self.path = Path(path)
        if keep_rows is None:
            with atomic_path(self.path) as tmp, tmp.open("w", newline="") as handle:
                handle.write(",".join(OBSERVABLE_COLUMNS) + "\n")
                handle.write(meaning_line() + "\n")
            self.rows, self.last_step = 0, None
        # appended in place: never through a link, nor into a file of other names
        self.handle = os.fdopen(open_member(self.path, os.O_WRONLY | os.O_APPEND, own=True),
                                "a", newline="")
        self.writer = csv.writer(self.handle, lineterminator="\n")

    @classmethod
    def resume(cls, path: Path, rows: int, last_step: int | None) -> tuple["ObservablesFile", list[str]]:
        """Reopen after a checkpoint of ``rows`` rows whose last ``step`` was ``last_step``.

        Rows after the checkpoint are cut off (a note says so); a missing file,
        a header that is not this version's, fewer rows or a last row of
        another step are refused (ParameterError: cannot resume).
        """
        path = Path(path)
        advice = "cannot resume; start afresh (overwrite=True)"
        try:
            lines = path.read_bytes().decode().splitlines(keepends=True)
        except FileNotFoundError:
            raise ParameterError(f"{path}: missing, the checkpoint has {rows} rows; {advice}") from None
        except UnicodeDecodeError:
            raise ParameterError(f"{path}: not text; {advice}") from None
        if not lines or lines[0].rstrip("\n") != ",".join(OBSERVABLE_COLUMNS):
            raise ParameterError(f"{path}: its header is not this version's columns; {advice}")
        body = [line for line in lines[1:] if not line.startswith("#")]
        complete = [line for line in body if line.endswith("\n")]
        if len(complete) < rows:
            raise ParameterError(f"{path}: has {len(complete)} complete rows, the checkpoint "
                                 f"{rows}; {advice}")
        if rows and last_step is not None and complete[rows - 1].split(",", 1)[0] != str(last_step):
            raise ParameterError(f"{path}: row {rows} is not step {last_step} of the checkpoint; "
                                 f"{advice}")
        notes = []
        if len(body) > rows:
            notes.append(f"{path.name}: cut {len(body) - rows} row(s) written after the "
                         f"checkpoint (they are recomputed)")
        header = [line for line in lines[:2] if line is lines[0] or line.startswith("#")]
        with atomic_path(path) as tmp:
            tmp.write_bytes("".join(header + complete[:rows]).encode())
        file = cls(path, keep_rows=rows)
        file.rows, file.last_step = rows, last_step
        return file, notes

    def append(self, row: dict[str, Any]) -> None:
        """Write one row (every column of :data:`OBSERVABLE_COLUMNS`, no other) and flush it."""
        if len(row) != len(OBSERVABLE_COLUMNS):
            raise ValueError(f"an observables row has the columns {sorted(OBSERVABLE_COLUMNS)}; "
                             f"got {sorted(row)}")
        try:
            self.writer.writerow([row[column] for column in OBSERVABLE_COLUMNS])
            self.handle.flush()
        except OSError as exc:
            raise naming(exc, self.path) from None
        self.rows += 1
        self.last_step = row["step"]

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
    import mdtraj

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
    """DCD frames of the rings (float32 Angstrom with z = 0, in memory as in the file), with a PDB topology.

    The DCD is written to ``dcd_path``, the topology (two chains: :func:`ring_topology`)
    to ``pdb_path`` (the run folder's names: :mod:`mdwrinkle.runner.folder`).
    mdtraj's DCD writer cannot append to a file, and a DCD whose writer was
    killed has a stale header; so the frames are kept in memory (a few
    hundred at most: one every ``trajectory_every`` steps) and the whole file
    is rewritten atomically at each checkpoint and at the end.
    """

    def __init__(self, dcd_path: Path, pdb_path: Path, positions: np.ndarray | None,
                 keep_frames: int | None):
        self.dcd_path, self.pdb_path = Path(dcd_path), Path(pdb_path)
        self.frames: list[np.ndarray] = []
        if keep_frames is None:
            import mdtraj

            n = len(positions) // 2
            with atomic_path(self.pdb_path) as tmp:
                mdtraj.Trajectory(to_xyz(positions)[None], ring_topology(n)).save_pdb(str(tmp))

    @classmethod
    def resume(cls, dcd_path: Path, pdb_path: Path, frames: int) -> tuple["Trajectory", list[str]]:
        """Reopen after a checkpoint of ``frames`` frames: frames after it are dropped
        (a note says so); a missing, unreadable or shorter DCD, or a missing PDB,
        is refused (ParameterError: cannot resume)."""
        trajectory = cls(dcd_path, pdb_path, None, keep_frames=frames)
        advice = "cannot resume; start afresh (overwrite=True)"
        if not trajectory.pdb_path.exists():
            raise ParameterError(f"{trajectory.pdb_path}: missing; {advice}")
        if frames == 0:
            return trajectory, []
        if not trajectory.dcd_path.exists():
            raise ParameterError(f"{trajectory.dcd_path}: missing, the checkpoint has {frames} "
                                 f"frames; {advice}")
        try:
            with dcd_file(trajectory.dcd_path, "r") as handle:
                xyz = handle.read()[0]
        except Exception as exc:  # mdtraj raises IOError, ValueError, ... on damaged files
            raise ParameterError(f"{trajectory.dcd_path}: unreadable ({exc}); {advice}") from None
        if len(xyz) < frames:
            raise ParameterError(f"{trajectory.dcd_path}: has {len(xyz)} frames, the checkpoint "
                                 f"{frames}; {advice}")
        notes = [] if len(xyz) == frames else [
            f"{trajectory.dcd_path.name}: dropped {len(xyz) - frames} frame(s) written after "
            "the checkpoint"]
        trajectory.frames = [np.array(frame, dtype=np.float32) for frame in xyz[:frames]]
        return trajectory, notes

    def append(self, positions: np.ndarray) -> None:
        frame = np.zeros((len(positions), 3), dtype=np.float32)
        frame[:, :2] = 10.0 * positions  # nm -> Angstrom, as the file holds it
        self.frames.append(frame)

    def save(self) -> None:
        """Rewrite the DCD with every frame so far (atomic)."""
        if not self.frames:
            return
        xyz = np.stack(self.frames)
        with atomic_path(self.dcd_path) as tmp:
            with dcd_file(tmp, "w") as handle:
                handle.write(xyz)
            reproducible_dcd_header(tmp)


#: The second title line of every DCD written here, in place of the writer's "REMARKS
#: Created <date> at <time>" and the uninitialized bytes after it.
DCD_REMARK = b"REMARKS written by mdwrinkle (no date: the same frames give the same bytes)"
#: Where mdtraj's DCD writer (VMD's dcdplugin) puts its title lines: the block
#: ``164, 2, title[80], remark[80], 164`` after the 92 bytes of the first record.
DCD_TITLE_BLOCK = 92


def reproducible_dcd_header(path: Path) -> None:
    """Write :data:`DCD_REMARK` (padded with zeros) over the dated second title line of
    the DCD ``path`` (never through a link), so that the same frames give the same
    file.  A file of another layout than the writer's is left as it is."""
    fd = open_member(path, os.O_RDWR)
    try:
        head = os.pread(fd, DCD_TITLE_BLOCK + 8 + 160 + 4, 0)
        layout = (len(head) == DCD_TITLE_BLOCK + 172 and head[4:8] == b"CORD"
                  and struct.unpack("=i", head[:4]) == (84,)
                  and struct.unpack("=ii", head[DCD_TITLE_BLOCK:DCD_TITLE_BLOCK + 8]) == (164, 2)
                  and struct.unpack("=i", head[-4:]) == (164,))
        if layout:
            os.pwrite(fd, DCD_REMARK.ljust(80, b"\0")[:80], DCD_TITLE_BLOCK + 8 + 80)
    finally:
        os.close(fd)


def stack(rows: Sequence[np.ndarray]) -> np.ndarray:
    """Stack equal-length rows; an empty list gives an empty 2-D array."""
    return np.array(rows) if rows else np.zeros((0, 0))
