"""Parameter sweeps: many shrink runs, one table.

A sweep is a base system plus a list of *points*, each a mapping of dotted
keys (``"model.J"``, ``"protocol.delta"``, ``"model.bending"`` ...) to values.
Each point is run with :func:`mdwrinkle.protocol.run_shrink` into its own
subfolder of the sweep folder, named after its values (``model.J=0.01`` ...),
and the results are gathered into ``sweep.csv`` (one row per point, see
:data:`COLUMNS`) and ``sweep.json``.

Where the runs execute:

* locally (default): a :class:`concurrent.futures.ProcessPoolExecutor` with
  ``max_workers`` processes (default ``os.cpu_count()``); ``workers=1`` runs
  the points one after the other in this process;
* on a cluster: ``scheduler="tcp://host:8786"`` (or a ``distributed.Client``)
  sends every point to a Dask distributed scheduler (``client.map``).  Dask
  is imported only then; every worker needs mdwrinkle installed and the sweep
  folder on a shared file system.

Restart.  A point whose folder holds a ``summary.json`` with
``finished = true`` and the same parameters is *not* run again (its files are
not touched); an unfinished point resumes from its checkpoint
(:class:`mdwrinkle.protocol.ShrinkRun`); a folder holding a run of other
parameters is an error of that point (status ``failed``, message in the
table), not of the sweep.

Every point is validated (:meth:`SystemParameters.replace`) before any run
starts: a bad key or value raises :class:`~mdwrinkle.errors.ParameterError`
naming the key.

Command line::

    mdwrinkle sweep SYSTEM.toml --set model.J=0.01,0.1,1 [--set protocol.delta=1e-4,5e-4]
                    --out DIR [--workers K] [--scheduler ADDRESS]

(the cartesian product of the ``--set`` lists).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import os
import re
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from mdwrinkle.errors import MdwrinkleError, ParameterError
from mdwrinkle.parameters import SECTIONS, SystemParameters, load_system, system_from_dict

#: Columns of sweep.csv after the swept keys.
COLUMNS = (
    "first_strain", "first_mode", "first_growing_mode", "first_amplitude", "first_wavelength",
    "first_defect", "second_strain", "second_mode", "second_growing_mode", "breakdown_strain",
    "status", "finished", "steps", "final_strain", "linear_onset_strain", "linear_mode",
    "wall_seconds", "reused", "folder", "message",
)

#: File a point's wall time is kept in (summary.json only holds the last call's).
POINT_FILE = "sweep_point.json"


# ------------------------------------------------------------------ points
def parse_value(text: str) -> Any:
    """A command-line value: int, float, true/false, or else the string itself."""
    text = text.strip()
    lowered = text.lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_assignment(text: str) -> tuple[str, list[Any]]:
    """``"model.J=0.01,0.1"`` -> ``("model.J", [0.01, 0.1])``."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not values.strip():
        raise ParameterError(f"--set {text!r}: expected KEY=VALUE[,VALUE...], e.g. model.J=0.01,0.1")
    check_key(key)
    parsed = [parse_value(v) for v in values.split(",") if v.strip()]
    if not parsed:
        raise ParameterError(f"--set {text!r}: no values")
    return key, parsed


def check_key(key: str) -> tuple[str, str]:
    """Split a dotted key into (table, name); ParameterError if it is not of that form."""
    section, dot, name = key.partition(".")
    if not dot or not name or "." in name:
        raise ParameterError(
            f"{key}: expected a dotted key TABLE.NAME with TABLE one of {', '.join(SECTIONS)} "
            "(e.g. model.J, protocol.delta)"
        )
    if section not in SECTIONS:
        raise ParameterError(f"{key}: unknown table {section!r}; accepted: {', '.join(SECTIONS)}")
    return section, name


def grid(assignments: Mapping[str, Sequence[Any]] | Sequence[tuple[str, Sequence[Any]]]) -> list[dict]:
    """The cartesian product of ``{key: [values]}``: a list of points (first key slowest)."""
    items = list(assignments.items()) if isinstance(assignments, Mapping) else list(assignments)
    keys = [k for k, _ in items]
    if len(set(keys)) != len(keys):
        duplicate = next(k for k in keys if keys.count(k) > 1)
        raise ParameterError(f"{duplicate}: given twice; put all its values in one --set")
    return [dict(zip(keys, combo)) for combo in itertools.product(*[list(v) for _, v in items])]


def point_system(base: SystemParameters, point: Mapping[str, Any]) -> SystemParameters:
    """``base`` with the point's dotted keys set; validated (ParameterError names the key)."""
    changes: dict[str, dict[str, Any]] = {}
    for key, value in point.items():
        section, name = check_key(key)
        changes.setdefault(section, {})[name] = value
    return base.replace(**changes)


def _format(value: Any) -> str:
    if isinstance(value, float):
        return repr(value) if not value.is_integer() else f"{value:g}"
    return str(value)


def point_name(point: Mapping[str, Any]) -> str:
    """Folder name of a point: ``model.J=0.01__protocol.delta=0.0005`` (file-system safe)."""
    if not point:
        return "base"
    name = "__".join(f"{k}={_format(v)}" for k, v in point.items())
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", name)


# ------------------------------------------------------------------ one point
def finished_summary(folder: str | Path, system: SystemParameters) -> dict | None:
    """The summary of a finished run of ``system`` in ``folder``, or None."""
    path = Path(folder) / "summary.json"
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if summary.get("finished") is True and summary.get("parameters") == system.to_dict():
        return summary
    return None


def _event(summary: dict, name: str) -> dict:
    return summary.get(name) or {}


def summary_row(summary: dict) -> dict[str, Any]:
    """The table columns of one run's summary."""
    first, second = _event(summary, "first_generation"), _event(summary, "second_generation")
    first_full = (summary.get("events") or {}).get("first_generation") or {}
    prediction = summary.get("linear_stability") or {}
    return {
        "first_strain": first.get("strain"), "first_mode": first.get("mode"),
        "first_growing_mode": first.get("growing_mode"),
        "first_amplitude": first_full.get("amplitude"),
        "first_wavelength": first_full.get("wavelength"),
        "first_defect": first_full.get("defect"),
        "second_strain": second.get("strain"), "second_mode": second.get("mode"),
        "second_growing_mode": second.get("growing_mode"),
        "breakdown_strain": _event(summary, "breakdown").get("strain"),
        "status": summary.get("status"), "finished": summary.get("finished"),
        "steps": summary.get("steps"), "final_strain": summary.get("final_strain"),
        "linear_onset_strain": prediction.get("onset_strain"),
        "linear_mode": prediction.get("mode"),
        "message": summary.get("message") or "",
    }


def run_point(system_dict: dict, folder: str, options: dict | None = None) -> dict[str, Any]:
    """Run (or reuse) one point; returns its table row.  Top level, so it pickles.

    Never raises for a failure of the run itself: the row then has status
    ``failed`` and the message.
    """
    from mdwrinkle.protocol import run_shrink

    system = system_from_dict(system_dict)
    folder_path = Path(folder)
    done = finished_summary(folder_path, system)
    if done is not None:
        previous = _read_point_file(folder_path)
        return {**summary_row(done), "wall_seconds": previous.get("wall_seconds"),
                "reused": True, "folder": str(folder_path)}
    started = time.perf_counter()
    try:
        summary = run_shrink(system, folder_path, **(options or {}))
        row = summary_row(summary)
    except Exception as exc:  # a failed point must not kill the sweep
        summary_path = folder_path / "summary.json"
        row = {c: None for c in COLUMNS}
        if summary_path.exists():
            try:
                row.update(summary_row(json.loads(summary_path.read_text())))
            except ValueError:
                pass
        row.update(status="failed", finished=False, message=f"{type(exc).__name__}: {exc}")
    seconds = time.perf_counter() - started
    previous = _read_point_file(folder_path).get("wall_seconds") or 0.0
    total = previous + seconds  # a resumed point adds to its earlier calls
    folder_path.mkdir(parents=True, exist_ok=True)
    (folder_path / POINT_FILE).write_text(json.dumps({"wall_seconds": total}))
    return {**row, "wall_seconds": total, "reused": False, "folder": str(folder_path)}


def _read_point_file(folder: Path) -> dict:
    try:
        return json.loads((folder / POINT_FILE).read_text())
    except (OSError, ValueError):
        return {}


# ------------------------------------------------------------------ the sweep
def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return value


def write_table(path: str | Path, keys: Sequence[str], rows: Sequence[dict]) -> Path:
    """Write ``sweep.csv``: the swept keys, then :data:`COLUMNS`."""
    path = Path(path)
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["point", *keys, *COLUMNS])
        for index, row in enumerate(rows):
            if row is None:
                continue
            writer.writerow([index, *[_cell(row["point"][k]) for k in keys],
                             *[_cell(row.get(c)) for c in COLUMNS]])
    tmp.replace(path)
    return path


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """Read ``sweep.csv`` back, numbers as numbers and empty cells as None."""
    with Path(path).open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    return [{k: (None if v == "" else parse_value(v)) for k, v in row.items()} for row in rows]


def prepare(base: SystemParameters, points: Iterable[Mapping[str, Any]]):
    """Validate every point; returns [(point, system)].  Raises before any work."""
    prepared = []
    names: dict[str, int] = {}
    for index, point in enumerate(points):
        point = dict(point)
        try:
            system = point_system(base, point)
        except ParameterError as exc:
            raise ParameterError(f"point {index} ({point_name(point)}): {exc}") from None
        name = point_name(point)
        if name in names:
            raise ParameterError(f"points {names[name]} and {index} are the same ({name})")
        names[name] = index
        prepared.append((point, system))
    return prepared


def _dask_client(scheduler):
    """A distributed.Client for an address (or the Client given); and whether we own it."""
    if not isinstance(scheduler, str):
        return scheduler, False
    try:
        from distributed import Client
    except ImportError:
        raise MdwrinkleError(
            "--scheduler needs Dask distributed: pip install 'dask[distributed]'"
        ) from None
    try:
        return Client(scheduler, timeout="20s"), True
    except (OSError, TimeoutError) as exc:
        raise MdwrinkleError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None


def run_sweep(
    base: SystemParameters,
    points: Iterable[Mapping[str, Any]],
    out: str | Path,
    workers: int | None = None,
    scheduler: Any = None,
    on_result: Callable[[int, dict], None] | None = None,
    run_options: dict | None = None,
) -> list[dict[str, Any]]:
    """Run every point of a sweep into ``out/<point name>/``; returns the rows.

    Parameters
    ----------
    base : SystemParameters
        The system every point modifies.
    points : iterable of mappings
        Dotted keys -> values, e.g. ``[{"model.J": 0.1}, {"model.J": 1.0}]``.
    out : path
        Sweep folder; gets ``sweep.csv`` (rewritten after every finished
        point), ``sweep.json`` and one subfolder per point.
    workers : int, optional
        Local processes (default ``os.cpu_count()``); 1 = serial, in this process.
    scheduler : str or distributed.Client, optional
        Dask scheduler address (or client): run the points there instead.
    on_result : callable(index, row), optional
        Called as each point finishes (e.g. to print progress).
    run_options : dict, optional
        Extra keyword arguments of run_shrink (e.g. ``{"max_steps": 100}``).

    Each row holds ``point`` (the dict), the columns of :data:`COLUMNS`
    and ``index``.
    """
    prepared = prepare(base, points)
    if workers is not None and workers < 1:
        raise ParameterError(f"--workers: got {workers}; accepted: an integer >= 1")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for point, _ in prepared for k in point))
    jobs = [(system.to_dict(), str(out / point_name(point))) for point, system in prepared]
    rows: list[dict | None] = [None] * len(jobs)
    options = dict(run_options or {})

    def record(index: int, row: dict) -> None:
        rows[index] = {**row, "point": prepared[index][0], "index": index}
        write_table(out / "sweep.csv", keys, rows)
        if on_result is not None:
            on_result(index, rows[index])

    # finished points are gathered here, without sending them anywhere
    pending = []
    for index, (system_dict, folder) in enumerate(jobs):
        if finished_summary(folder, prepared[index][1]) is not None:
            record(index, run_point(system_dict, folder, options))
        else:
            pending.append(index)

    if pending and scheduler is not None:
        client, owned = _dask_client(scheduler)
        try:
            from distributed import as_completed as dask_completed

            futures = client.map(run_point, [jobs[i][0] for i in pending],
                                 [jobs[i][1] for i in pending], [options] * len(pending),
                                 pure=False)
            index_of = {f.key: i for f, i in zip(futures, pending)}
            for future in dask_completed(futures):
                record(index_of[future.key], future.result())
        finally:
            if owned:
                client.close()
    elif pending:
        count = min(workers or os.cpu_count() or 1, len(pending))
        if count == 1:
            for index in pending:
                record(index, run_point(*jobs[index], options))
        else:
            import multiprocessing

            context = multiprocessing.get_context("spawn")  # OpenMM and fork do not mix well
            with ProcessPoolExecutor(max_workers=count, mp_context=context) as pool:
                futures = {pool.submit(run_point, *jobs[i], options): i for i in pending}
                for future in as_completed(futures):
                    record(futures[future], future.result())

    (out / "sweep.json").write_text(json.dumps(
        {"base": base.to_dict(), "keys": keys, "rows": rows}, indent=1, default=str))
    write_table(out / "sweep.csv", keys, rows)
    return [row for row in rows if row is not None]


# ------------------------------------------------------------------ command line
def _format_row(row: dict) -> str:
    point = ", ".join(f"{k} = {_format(v)}" for k, v in row["point"].items()) or "base"

    def num(value, fmt):
        return "-" if value is None else format(value, fmt)

    text = (f"[{row['index']}] {point}: {row['status']}; first {num(row['first_strain'], '.5f')}"
            f" n = {num(row['first_mode'], 'd')} (growing {num(row['first_growing_mode'], 'd')}),"
            f" second {num(row['second_strain'], '.5f')} n = {num(row['second_mode'], 'd')},"
            f" breakdown {num(row['breakdown_strain'], '.5f')}; linear"
            f" {num(row['linear_onset_strain'], '.5f')} n = {num(row['linear_mode'], 'd')};"
            f" {num(row['wall_seconds'], '.1f')} s{' (reused)' if row['reused'] else ''}")
    if row.get("message"):
        text += f"\n    {row['message']}"
    return text


def sweep_main(args: argparse.Namespace) -> int:
    base = load_system(args.system)
    if not args.set:
        raise ParameterError("give at least one --set KEY=VALUES (e.g. --set model.J=0.01,0.1,1)")
    points = grid([parse_assignment(text) for text in args.set])
    prepare(base, points)  # validate everything before anything runs
    where = (f"Dask scheduler {args.scheduler}" if args.scheduler
             else f"{min(args.workers or os.cpu_count() or 1, len(points))} local worker(s)")
    print(f"mdwrinkle sweep: {len(points)} point(s) of {args.system} -> {args.out} ({where})",
          flush=True)
    started = time.perf_counter()
    rows = run_sweep(base, points, args.out, workers=args.workers, scheduler=args.scheduler,
                     on_result=lambda i, row: print(_format_row(row), flush=True))
    failed = sum(row["status"] == "failed" for row in rows)
    print(f"table: {Path(args.out) / 'sweep.csv'} ({len(rows)} rows, {failed} failed, "
          f"{time.perf_counter() - started:.1f} s)")
    return 1 if failed else 0


def add_cli(subparsers) -> None:
    parser = subparsers.add_parser(
        "sweep", help="run a system over a grid of parameter values and tabulate the events",
        description="Run SYSTEM.toml for every combination of the --set lists (cartesian "
                    "product), each point into its own subfolder of --out, and gather first/"
                    "second generation, breakdown and the linear-stability prediction into "
                    "OUT/sweep.csv. Rerunning skips finished points.",
    )
    parser.add_argument("system", help="base system file (TOML)")
    parser.add_argument("--set", action="append", metavar="KEY=V1[,V2...]",
                        help="a dotted key and its values, e.g. model.J=0.01,0.1,1 (repeatable)")
    parser.add_argument("--out", required=True, help="sweep folder")
    parser.add_argument("--workers", type=int,
                        help="local worker processes (default: the number of cores)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="Dask distributed scheduler address (e.g. tcp://host:8786) to run on")
    parser.set_defaults(func=sweep_main)
