"""A run folder read back is untrusted input.

``load_run``, the figures and a resume read files that anyone may have
edited, damaged or planted.  Every such read goes through this module:

* :func:`read_json`: at most :data:`MAX_JSON_BYTES`, UTF-8, valid JSON, nested at
  most :data:`MAX_JSON_DEPTH` deep (no ``RecursionError``);
* :func:`read_arrays` / :func:`checked_npz` / :func:`read_array`: ``.npz`` and
  ``.npy`` files at most :data:`MAX_ARRAY_BYTES`, read with ``allow_pickle=False``,
  every array of a plain dtype (numbers, booleans or text: never an object
  array), and the arrays a reader names of the dimensions it expects
  (:data:`RUN_ARRAYS`);
* :func:`check_summary`: the types and ranges of ``summary.json`` (``"strain":
  "abc"`` is refused);
* :func:`check_checkpoint_meta`: the checkpoint's ``meta`` (a ``step`` of -5,
  ``"abc"``, ``null`` or ``1e20`` is refused);
* :func:`rows_checksum`: the SHA-256 of the observables rows a checkpoint keeps,
  so that a resume refuses a kept row that was changed.

Each refusal is one line, a :class:`~mdwrinkle.errors.ParameterError` naming
the file and what was expected (exit 2 on the command line), never a
traceback.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import zipfile
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from mdwrinkle.errors import ParameterError
from mdwrinkle.util.no_follow import open_member
from mdwrinkle.runner.folder import (CHECKPOINT_FILE, FINAL_STATE_FILE, SPECTRA_FILE, SUMMARY_FILE,
                                     TRAJECTORY_STRAIN_FILE)

__all__ = ["MAX_ARRAY_BYTES", "MAX_JSON_BYTES", "MAX_JSON_DEPTH", "RUN_ARRAYS", "check_checkpoint_meta",
           "check_summary", "checked_npz", "read_array", "read_arrays", "read_json", "rows_checksum"]

#: The largest JSON file of a run folder read (summary, parameters): 16 MiB.
MAX_JSON_BYTES = 16 * 2**20
#: The deepest nesting of lists and objects accepted in a JSON file of a run folder.
MAX_JSON_DEPTH = 32
#: The largest ``.npz``/``.npy`` file of a run folder read (checkpoint, spectra, states): 4 GiB.
MAX_ARRAY_BYTES = 4 * 2**30
#: Array kinds accepted: booleans, integers, floats, complex numbers, text.
PLAIN_KINDS = "biufcU"
#: A run's statuses (``summary.json`` and the checkpoint).
STATUSES = ("running", "completed", "breakdown", "failed")

#: What the readers of a run folder expect of its arrays: ``{file: {name: ndim}}``
#: (numeric, finite where they are states).
RUN_ARRAYS: dict[str, dict[str, int]] = {
    SPECTRA_FILE: {"mode": 1, "strain": 1, "step": 1, "outer": 2, "inner": 2},
    FINAL_STATE_FILE: {"positions": 2, "a2": 0, "strain": 0, "step": 0},
    TRAJECTORY_STRAIN_FILE: {"": 1},
}


class MissingArray(ParameterError, KeyError):
    """An array a reader needs is not in the file (a ParameterError, and a KeyError for
    the callers that look for optional arrays)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


def _opened(path: Path):
    """``path`` opened for reading, never through a link (:func:`open_member`)."""
    try:
        return os.fdopen(open_member(path, os.O_RDONLY), "rb")
    except FileNotFoundError:
        raise ParameterError(f"{path}: missing from the run folder") from None
    except OSError as exc:
        raise ParameterError(f"{path}: cannot be read ({exc.strerror or exc})") from None


def _size_checked(path: Path, limit: int, what: str) -> int:
    try:
        size = path.lstat().st_size
    except FileNotFoundError:
        raise ParameterError(f"{path}: missing from the run folder") from None
    except OSError as exc:
        raise ParameterError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if size > limit:
        raise ParameterError(f"{path}: {size} bytes; accepted: a {what} of at most {limit} bytes")
    return size


def json_depth(value: Any) -> int:
    """The nesting depth of a JSON value (0 for a scalar), without recursion."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children = item.values()
        elif isinstance(item, list):
            children = item
        else:
            deepest = max(deepest, depth)
            continue
        deepest = max(deepest, depth + 1)
        stack.extend((child, depth + 1) for child in children)
    return deepest


def _nesting_before_parse(text: str) -> int:
    """The deepest bracket nesting of ``text`` (strings skipped): refused before
    ``json.loads`` recurses into it."""
    depth = deepest = 0
    in_string = escaped = False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def parse_json(text: str, where: str, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """``json.loads`` of untrusted text: nesting, syntax and non-standard numbers checked."""
    if _nesting_before_parse(text) > max_depth:
        raise ParameterError(f"{where}: JSON nested deeper than {max_depth} levels; accepted: "
                             f"at most {max_depth}")

    def refuse_constant(name):
        raise ValueError(f"{name} is not JSON")

    try:
        return json.loads(text, parse_constant=refuse_constant)
    except (ValueError, RecursionError) as exc:
        raise ParameterError(f"{where}: damaged JSON ({exc})") from None


def read_json(path: str | Path, max_bytes: int = MAX_JSON_BYTES, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """A JSON file of a run folder, read within the limits (module docstring)."""
    path = Path(path)
    _size_checked(path, max_bytes, "JSON file")
    try:
        with _opened(path) as handle:
            raw = handle.read(max_bytes + 1)
    except OSError as exc:
        raise ParameterError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if len(raw) > max_bytes:
        raise ParameterError(f"{path}: more than {max_bytes} bytes; accepted: at most {max_bytes}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ParameterError(f"{path}: not UTF-8 text; accepted: a JSON file") from None
    return parse_json(text, str(path), max_depth)


def _check_array(path: Path, name: str, array: np.ndarray, ndim: int | None) -> None:
    label = f"{path}" if name == "" else f"{path}: array {name!r}"
    if array.dtype.kind not in PLAIN_KINDS or array.dtype.hasobject or array.dtype.names:
        raise ParameterError(f"{label}: dtype {array.dtype}; accepted: numbers, booleans or text "
                             "(no object or structured arrays)")
    if ndim is None:
        return
    if array.dtype.kind not in "biuf":
        raise ParameterError(f"{label}: dtype {array.dtype}; accepted: numbers")
    if array.ndim != ndim:
        raise ParameterError(f"{label}: {array.ndim} dimensions (shape {array.shape}); "
                             f"accepted: {ndim}")


def read_arrays(path: str | Path, expected: Mapping[str, int] | None = None,
                max_bytes: int = MAX_ARRAY_BYTES) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file, checked (module docstring); ``expected`` maps the
    names a reader needs to their dimensions (each must be there); defaults to
    :data:`RUN_ARRAYS` of the file's name."""
    path = Path(path)
    expected = RUN_ARRAYS.get(path.name, {}) if expected is None else expected
    _size_checked(path, max_bytes, ".npz file")
    try:
        with _opened(path) as handle:
            if zipfile.is_zipfile(handle):  # what it would unpack to, before unpacking (no zip bomb)
                with zipfile.ZipFile(handle) as archive:
                    unpacked = sum(member.file_size for member in archive.infolist())
                if unpacked > max_bytes:
                    raise ParameterError(f"{path}: unpacks to {unpacked} bytes; accepted: at most "
                                         f"{max_bytes}")
            handle.seek(0)
            data = np.load(handle, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise ValueError("not an .npz archive")
            with data:
                arrays = {k: data[k] for k in data.files}
    except ParameterError:
        raise
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError, TypeError,
            NotImplementedError, RuntimeError) as exc:
        raise ParameterError(f"{path}: damaged ({type(exc).__name__}: {exc}); accepted: an .npz "
                             "of plain arrays (no pickled objects)") from None
    for name, array in arrays.items():
        _check_array(path, name, array, expected.get(name))
    return CheckedArrays(path, arrays)


class CheckedArrays(dict):
    """The arrays of a checked ``.npz`` (a dict), with ``files`` as ``np.load`` gives them;
    a missing array is a one-line ParameterError naming the file (a KeyError too)."""

    def __init__(self, path: Path, arrays: Mapping[str, np.ndarray]):
        super().__init__(arrays)
        self.path = path

    def __missing__(self, name: str):
        raise MissingArray(f"{self.path}: no array {name!r}; it holds {sorted(self)}")

    @property
    def files(self) -> list[str]:
        return list(self)


@contextlib.contextmanager
def checked_npz(path: str | Path, expected: Mapping[str, int] | None = None) -> Iterator[CheckedArrays]:
    """:func:`read_arrays` in the shape of ``with np.load(path) as data:``."""
    yield read_arrays(path, expected)


def read_array(path: str | Path, ndim: int | None = None, max_bytes: int = MAX_ARRAY_BYTES) -> np.ndarray:
    """The array of an ``.npy`` file, checked (``ndim`` defaults to :data:`RUN_ARRAYS`)."""
    path = Path(path)
    ndim = RUN_ARRAYS.get(path.name, {}).get("") if ndim is None else ndim
    _size_checked(path, max_bytes, ".npy file")
    try:
        with _opened(path) as handle:
            array = np.load(handle, allow_pickle=False)
    except (OSError, ValueError, EOFError, TypeError) as exc:
        raise ParameterError(f"{path}: damaged ({type(exc).__name__}: {exc}); accepted: an .npy "
                             "of numbers") from None
    if not isinstance(array, np.ndarray):
        raise ParameterError(f"{path}: not an .npy array; accepted: an .npy of numbers")
    _check_array(path, "", array, ndim)
    return array


# ------------------------------------------------------------ JSON types
def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _finite(value: Any) -> bool:
    return _is_number(value) and math.isfinite(value)


def _refuse(where: str, key: str, value: Any, accepted: str):
    shown = repr(value)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    raise ParameterError(f"{where}: {key} is {shown}; accepted: {accepted}")


def _check_event(where: str, name: str, record: Any) -> None:
    if not isinstance(record, dict):
        _refuse(where, f"events.{name}", record, "an object")
    if not _finite(record.get("strain")):
        _refuse(where, f"events.{name}.strain", record.get("strain"), "a finite number")
    for key in ("step", "mode", "growing_mode", "band_lowest_mode"):
        if record.get(key) is not None and not (_is_int(record[key]) and record[key] >= 0):
            _refuse(where, f"events.{name}.{key}", record[key], "an integer >= 0 or null")
    for key in ("a2", "amplitude", "wavelength", "defect"):
        if record.get(key) is not None and not _is_number(record[key]):
            _refuse(where, f"events.{name}.{key}", record[key], "a number or null")


def check_summary(data: Any, where: str = SUMMARY_FILE) -> dict:
    """Refuse a ``summary.json`` whose values are not of their types and ranges (the
    keys a reader uses: status, steps, strains, events, tables); returns ``data``."""
    if not isinstance(data, dict):
        _refuse(where, "the file", type(data).__name__, "a JSON object")
    if data.get("status") not in STATUSES:
        _refuse(where, "status", data.get("status"), f"one of {list(STATUSES)}")
    for key, test, accepted in (
            ("message", lambda v: isinstance(v, str), "text"),
            ("finished", lambda v: isinstance(v, bool), "true or false"),
            ("steps", lambda v: _is_int(v) and v >= 0, "an integer >= 0"),
            ("final_strain", _finite, "a finite number"),
            ("wall_seconds_this_call", _is_number, "a number")):
        if key in data and not test(data[key]):
            _refuse(where, key, data[key], accepted)
    for key in ("events", "linear_stability", "stepper", "conventions", "parameters", "versions"):
        if key in data and not isinstance(data[key], dict):
            _refuse(where, key, data[key], "an object")
    for key in ("resume_notes", "warnings", "plots"):
        if key in data and not (isinstance(data[key], list) and all(isinstance(v, str) for v in data[key])):
            _refuse(where, key, data[key], "a list of texts")
    for name, record in (data.get("events") or {}).items():
        _check_event(where, name, record)
    for name in ("first_generation", "second_generation", "breakdown"):
        brief = data.get(name)
        if brief is None:
            continue
        if not isinstance(brief, dict):
            _refuse(where, name, brief, "an object or null")
        _check_event(where, name, brief)
    parameters = data.get("parameters") or {}
    for section, table in parameters.items():
        if not isinstance(table, dict):
            _refuse(where, f"parameters.{section}", table, "an object")
    onset = (data.get("linear_stability") or {}).get("onset_strain")
    if onset is not None and not _finite(onset):
        _refuse(where, "linear_stability.onset_strain", onset, "a finite number or null")
    return data


def check_checkpoint_meta(meta: Any, n_steps: int, where: str = CHECKPOINT_FILE) -> dict:
    """Refuse a checkpoint ``meta`` whose values are not of their types and ranges: ``step``
    an integer in ``[0, n_steps]``, ``status`` a run status, ``message`` text,
    ``finished`` a boolean, ``detector`` and ``reporters`` objects, each reporter's
    counts (``rows``, ``frames``, ``last_step``) integers in ``[0, step + 1]``."""
    if not isinstance(meta, dict):
        _refuse(where, "meta", type(meta).__name__, "a JSON object")
    step = meta.get("step")
    if not (_is_int(step) and 0 <= step <= n_steps):
        _refuse(where, "meta.step", step, f"an integer in [0, {n_steps}] (the run's steps)")
    if meta.get("status") not in STATUSES:
        _refuse(where, "meta.status", meta.get("status"), f"one of {list(STATUSES)}")
    if not isinstance(meta.get("message"), str):
        _refuse(where, "meta.message", meta.get("message"), "text")
    if not isinstance(meta.get("finished"), bool):
        _refuse(where, "meta.finished", meta.get("finished"), "true or false")
    detector = meta.get("detector")
    if not (isinstance(detector, dict) and isinstance(detector.get("events"), dict)):
        _refuse(where, "meta.detector", detector, "an object with events")
    for name, record in detector["events"].items():
        _check_event(where, f"detector.{name}", record)
    band = detector.get("band_edge")
    if band is not None and not (_is_int(band) and band >= 0):
        _refuse(where, "meta.detector.band_edge", band, "an integer >= 0 or null")
    reporters = meta.get("reporters")
    if not (isinstance(reporters, dict) and all(isinstance(v, dict) for v in reporters.values())):
        _refuse(where, "meta.reporters", reporters, "an object of objects")
    for name, record in reporters.items():
        for key in ("rows", "frames", "last_step"):
            if key not in record or (key == "last_step" and record[key] is None):
                continue
            value = record[key]
            if not (_is_int(value) and 0 <= value <= step + 1):
                _refuse(where, f"meta.reporters.{name}.{key}", value,
                        f"an integer in [0, {step + 1}] (the step is {step})")
    return meta


# ------------------------------------------------------------ observables rows
def rows_checksum(path: str | Path, rows: int) -> str | None:
    """SHA-256 (hex) of the first ``rows`` complete rows of ``observables.csv`` (header and
    comment lines left out), or None if the file is missing or has fewer rows."""
    try:
        if Path(path).stat().st_size > MAX_ARRAY_BYTES:
            raise ParameterError(f"{path}: more than {MAX_ARRAY_BYTES} bytes; accepted: at most "
                                 f"{MAX_ARRAY_BYTES}")
        lines = Path(path).read_bytes().splitlines(keepends=True)
    except OSError:
        return None
    body = [line for line in lines[1:] if not line.startswith(b"#") and line.endswith(b"\n")]
    if len(body) < rows:
        return None
    digest = hashlib.sha256()
    for line in body[:rows]:
        digest.update(line)
    return digest.hexdigest()


def read_observables_checked(path: str | Path) -> dict[str, np.ndarray]:
    """``observables.csv`` as columns (:func:`mdwrinkle.runner.files.read_observables`), at
    most :data:`MAX_ARRAY_BYTES`, every column of numbers and the columns this version
    writes; anything else one line."""
    from mdwrinkle.runner.files import OBSERVABLE_COLUMNS, read_observables

    path = Path(path)
    _size_checked(path, MAX_ARRAY_BYTES, "CSV file")
    try:
        columns = read_observables(path)
    except (ValueError, KeyError, IndexError, TypeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{path}: damaged ({type(exc).__name__}: {exc}); accepted: the "
                             "observables of a run, numbers in every column") from None
    except OSError as exc:
        raise ParameterError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if list(columns) != list(OBSERVABLE_COLUMNS):
        raise ParameterError(f"{path}: its columns are not this version's; accepted: "
                             f"{list(OBSERVABLE_COLUMNS)}")
    return columns


def read_dcd_frames(path: str | Path) -> np.ndarray:
    """The frames of a DCD file ``(frames, atoms, 3)`` (Angstrom), any reading error one line."""
    from mdwrinkle.runner.files import dcd_file

    path = Path(path)
    _size_checked(path, MAX_ARRAY_BYTES, "DCD file")
    try:
        with dcd_file(path, "r") as handle:
            return handle.read()[0]
    except Exception as exc:  # noqa: BLE001 - mdtraj raises IOError, ValueError, ... on damaged files
        raise ParameterError(f"{path}: unreadable DCD ({type(exc).__name__}: {exc})") from None
