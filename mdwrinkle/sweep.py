"""Parameter sweeps: many shrink runs, one table.

A sweep is a base system plus a list of *points*, each a mapping of dotted
keys (``"model.J"``, ``"protocol.delta"``, ``"model.bending"`` ...) to values.
Each point is run with :func:`mdwrinkle.runner.shrink_run.run_shrink` into its own
subfolder of the sweep folder, named after its values (``model.J_0.01`` ...),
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
(:class:`mdwrinkle.runner.shrink_run.ShrinkRun`); a folder holding a run of other
parameters is an error of that point (status ``failed``, message in the
table), not of the sweep.

One writer per point.  A point being run holds an exclusive lock on
``<point>/sweep_point.lock`` (:func:`point_lock`, ``fcntl.flock``: the kernel
releases it when its holder dies, however it dies), and the file names the
holder's PID and host.  A second sweep that finds the lock held does not touch
the point: its row has status ``locked`` and names the holder.

Signals.  Each local worker process (:func:`local_pool`) ignores Ctrl-C (the
whole foreground group gets it; the parent handles it).  On Ctrl-C or SIGTERM
the parent forwards SIGTERM to its workers (:func:`stop_pool`): each running
point writes its checkpoint within about a second (as a single ``mdwrinkle
run`` does), its row says ``interrupted``, no new point starts, and a rerun of
the sweep resumes every point; a worker that has not ended after
:data:`STOP_GRACE_S` is killed, and a second signal kills them at once.

Overlapping sweeps.  A point that another sweep was running (``locked``) is
looked at again before the final table is written: if that sweep has finished
it meanwhile, its row is the finished run (``reused``), not ``locked``.

No orphan workers.  Each local worker process dies with its parent:
on Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)``, elsewhere too a watchdog thread
that polls ``os.getppid()`` (:func:`worker_initializer`).  So a sweep killed
with SIGKILL leaves no process behind, and a restart finds no live writer.

Every point is validated (:meth:`SystemParameters.replace`) before any run
starts: a bad key or value raises :class:`~mdwrinkle.errors.ParameterError`
naming the key.

This module computes; the command ``mdwrinkle sweep SYSTEM.toml --set
model.J=0.01,0.1,1 --out DIR`` is :mod:`mdwrinkle.cli.sweep`.
"""

from __future__ import annotations

import csv
import ctypes
import itertools
import json
import math
import os
import signal
import sys
import tempfile
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from mdwrinkle.util.atomic_files import atomic_path, write_json
from mdwrinkle.config.overrides import apply_overrides, format_value, parse_value, point_name
from mdwrinkle.errors import FolderLocked, Interrupted, MdwrinkleError, ParameterError, RunFailure
from mdwrinkle.util import stop_flag
from mdwrinkle.util.folder_lock import folder_lock, lock_holder as folder_lock_holder
from mdwrinkle.runner.folder import SUMMARY_FILE
from mdwrinkle.runner.summary import RunSummary
from mdwrinkle.config.schema import SECTIONS, SystemParameters, system_from_dict

#: Columns of sweep.csv after the swept keys.
COLUMNS = (
    "first_strain", "first_mode", "first_growing_mode", "first_amplitude", "first_wavelength",
    "first_defect", "second_strain", "second_mode", "second_growing_mode", "first_generation_life",
    "breakdown_strain",
    "status", "finished", "steps", "final_strain", "linear_onset_strain", "linear_mode",
    "wall_seconds", "reused", "folder", "message",
)

#: File a point's wall time is kept in (summary.json only holds the last call's).
POINT_FILE = "sweep_point.json"

#: Lock file of a point being run (see :func:`point_lock`).
LOCK_FILE = "sweep_point.lock"

#: Status of a point that another live process is running.
LOCKED = "locked"

#: Seconds between two looks of a worker's watchdog at its parent.
WATCHDOG_INTERVAL = 0.25

#: Status of a point whose worker was stopped by a signal (its checkpoint written).
INTERRUPTED = "interrupted"

#: Seconds the parent waits for its workers to checkpoint after forwarding a signal.
STOP_GRACE_S = 30.0

#: Whether this process is a sweep's worker (:func:`worker_initializer`), and whether a
#: signal has asked it to stop (then it starts no further point).
_WORKER = {"in_worker": False, "stopping": False}

#: ``PR_SET_PDEATHSIG`` of ``<linux/prctl.h>``.
PR_SET_PDEATHSIG = 1


# ------------------------------------------------------------------ points
def grid(assignments: Mapping[str, Sequence[Any]] | Sequence[tuple[str, Sequence[Any]]]) -> list[dict]:
    """The cartesian product of ``{key: [values]}``: a list of points (first key slowest)."""
    items = list(assignments.items()) if isinstance(assignments, Mapping) else list(assignments)
    keys = [k for k, _ in items]
    if len(set(keys)) != len(keys):
        duplicate = next(k for k in keys if keys.count(k) > 1)
        raise ParameterError(f"{duplicate}: given twice; accepted: each key once, with all its values")
    return [dict(zip(keys, combo)) for combo in itertools.product(*[list(v) for _, v in items])]


def point_system(base: SystemParameters, point: Mapping[str, Any]) -> SystemParameters:
    """``base`` with the point's dotted keys set; validated (ParameterError names the key)."""
    return apply_overrides(base, point)


# ------------------------------------------------------------------ one point
def finished_summary(folder: str | Path, system: SystemParameters) -> dict | None:
    """The summary of a finished run of ``system`` in ``folder``, or None."""
    try:
        summary = RunSummary.read(folder)
    except MdwrinkleError:
        return None
    if summary.finished is True and summary.parameters == system.to_dict():
        return summary.to_json()
    return None


def summary_row(summary: dict | RunSummary) -> dict[str, Any]:
    """The table columns of one run's summary (a :class:`~mdwrinkle.runner.summary.RunSummary`
    or its JSON)."""
    if not isinstance(summary, RunSummary):
        summary = RunSummary.from_json(summary)
    first, second, down = summary.first_generation, summary.second_generation, summary.breakdown
    first_full = summary.events.get("first_generation") or {}
    prediction = summary.linear_stability or {}

    def of(brief, name):
        return None if brief is None else getattr(brief, name)

    return {
        "first_strain": of(first, "strain"), "first_mode": of(first, "mode"),
        "first_growing_mode": of(first, "growing_mode"),
        "first_amplitude": first_full.get("amplitude"),
        "first_wavelength": first_full.get("wavelength"),
        "first_defect": first_full.get("defect"),
        "second_strain": of(second, "strain"), "second_mode": of(second, "mode"),
        "second_growing_mode": of(second, "growing_mode"),
        "first_generation_life": summary.first_generation_life,
        "breakdown_strain": of(down, "strain"),
        "status": summary.status, "finished": summary.finished,
        "steps": summary.steps, "final_strain": summary.final_strain,
        "linear_onset_strain": prediction.get("onset_strain"),
        "linear_mode": prediction.get("mode"),
        "message": summary.message or "",
    }


#: A point that another live process is running (:func:`point_lock`).
PointLocked = FolderLocked


def lock_holder(folder: str | Path) -> dict:
    """What a point's lock file says about its holder (``pid``, ``host``, ``since``), or {}."""
    return folder_lock_holder(folder, LOCK_FILE)


def point_lock(folder: str | Path):
    """Hold the exclusive lock ``folder/sweep_point.lock`` of a point while the block runs
    (:func:`mdwrinkle.util.folder_lock.folder_lock`: removed when the block ends).

    Raises
    ------
    PointLocked
        If another process holds the lock; the message names its PID.
    """
    return folder_lock(folder, LOCK_FILE,
                       advice="not run here: rerun the sweep when that process has ended")


def run_point(system_dict: dict, folder: str, options: dict | None = None) -> dict[str, Any]:
    """Run (or reuse) one point; returns its table row.  Top level, so it pickles.

    Never raises for a failure of the run itself: the row then has status
    ``failed`` and the message; a point that another process is running
    (:func:`point_lock`) has status ``locked`` and is not touched.
    """
    system = system_from_dict(system_dict)
    folder_path = Path(folder)
    if _WORKER["stopping"]:  # a signal came: start nothing more
        return _interrupted_row(folder_path, "stopped by a signal before it started")
    try:
        return _run_point(system, folder_path, options)
    except Interrupted as exc:
        if not _WORKER["in_worker"]:
            raise  # a serial sweep: the command stops (one line, 130/143)
        _WORKER["stopping"] = True
        return _interrupted_row(folder_path, str(exc))


def _row_of_folder(folder_path: Path) -> dict[str, Any]:
    """A row of every column, filled from the point's ``summary.json`` where it has a
    readable one (a point stopped or failed midway)."""
    row = {c: None for c in COLUMNS}
    if (folder_path / SUMMARY_FILE).exists():
        try:
            row.update(summary_row(RunSummary.read(folder_path)))
        except MdwrinkleError:
            pass
    return row


def _interrupted_row(folder_path: Path, message: str) -> dict[str, Any]:
    row = _row_of_folder(folder_path)
    row.update(status=INTERRUPTED, finished=False, message=message, reused=False,
               folder=str(folder_path))
    return row


def _run_point(system: SystemParameters, folder_path: Path, options: dict | None) -> dict[str, Any]:
    done = finished_summary(folder_path, system)
    if done is not None:
        previous = _read_point_file(folder_path)
        return {**summary_row(done), "wall_seconds": previous.get("wall_seconds"),
                "reused": True, "folder": str(folder_path)}
    try:
        with point_lock(folder_path):
            return _run_locked(system, folder_path, options)
    except PointLocked as exc:
        return {**{c: None for c in COLUMNS}, "status": LOCKED, "finished": False,
                "message": str(exc), "reused": False, "folder": str(folder_path)}


def _run_locked(system: SystemParameters, folder_path: Path, options: dict | None) -> dict:
    """Run one point whose lock this process holds; returns its row."""
    from mdwrinkle.runner.shrink_run import run_shrink

    done = finished_summary(folder_path, system)  # finished while we waited for the lock
    if done is not None:
        previous = _read_point_file(folder_path)
        return {**summary_row(done), "wall_seconds": previous.get("wall_seconds"),
                "reused": True, "folder": str(folder_path)}
    started = time.perf_counter()
    try:
        summary = run_shrink(system, folder_path, **(options or {}))
        row = summary_row(summary)
    except Exception as exc:  # a failed point must not kill the sweep
        row = _row_of_folder(folder_path)
        row.update(status="failed", finished=False, message=f"{type(exc).__name__}: {exc}")
    seconds = time.perf_counter() - started
    previous = _read_point_file(folder_path).get("wall_seconds") or 0.0
    total = previous + seconds  # a resumed point adds to its earlier calls
    folder_path.mkdir(parents=True, exist_ok=True)
    write_json(folder_path / POINT_FILE, {"wall_seconds": total})
    return {**row, "wall_seconds": total, "reused": False, "folder": str(folder_path)}


def _read_point_file(folder: Path) -> dict:
    from mdwrinkle.runner.untrusted import read_json

    try:
        data = read_json(folder / POINT_FILE, max_bytes=2**16)  # bounded: untrusted input
    except MdwrinkleError:
        return {}
    seconds = data.get("wall_seconds") if isinstance(data, dict) else None
    ok = isinstance(seconds, (int, float)) and not isinstance(seconds, bool) and math.isfinite(seconds)
    return {"wall_seconds": seconds} if ok else {}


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
    with atomic_path(path) as tmp, tmp.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["point", *keys, *COLUMNS])
        for index, row in enumerate(rows):
            if row is None:
                continue
            writer.writerow([index, *[_cell(row["point"][k]) for k in keys],
                             *[_cell(row.get(c)) for c in COLUMNS]])
    return path


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """Read ``sweep.csv`` back, numbers as numbers and empty cells as None."""
    with Path(path).open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    return [{k: (None if v == "" else parse_value(v)) for k, v in row.items()} for row in rows]


def check_before_work(system: SystemParameters) -> None:
    """What a run of ``system`` refuses before its first step and validation cannot see:
    an OpenMM platform that is not installed; for a finite rate, an explicit step above
    its stability limit or a run of too many time steps
    (:func:`mdwrinkle.protocols.finite_rate.explicit_stepper.requested_time_step`)."""
    from mdwrinkle.model.openmm_system import get_platform

    from mdwrinkle.protocols.registry import get_protocol

    from mdwrinkle.runner.checks import check_before_run

    get_platform(system.protocol.platform)
    check_before_run(system)
    get_protocol(system.protocol.kind).check_before_work(system)


def prepare(base: SystemParameters, points: Iterable[Mapping[str, Any]]):
    """Validate every point; returns [(point, system)].  Raises before any work.

    Each point's system is checked as a run would check it before its first
    step (:func:`check_before_work`: the platform, a finite rate's time step),
    so that a bad point stops the sweep before any point has started.
    """
    prepared = []
    names: dict[str, int] = {}
    for index, point in enumerate(points):
        point = dict(point)
        try:
            system = point_system(base, point)
            check_before_work(system)
        except ParameterError as exc:
            raise ParameterError(f"point {index} ({point_name(point)}): {exc}") from None
        name = point_name(point)
        if name in names:
            raise ParameterError(f"points {names[name]} and {index} are the same ({name})")
        names[name] = index
        prepared.append((point, system))
    return prepared


def worker_initializer(parent_pid: int) -> None:
    """Initializer of every local worker process: never outlive ``parent_pid``.

    * Ctrl-C (SIGINT, sent to the whole foreground process group) is ignored:
      the parent catches it and kills its workers, so there is one message.
    * On Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)``: the kernel kills the
      worker when its parent dies, even by SIGKILL.
    * Everywhere, a daemon thread checks ``os.getppid()`` every
      :data:`WATCHDOG_INTERVAL` s and exits the process once the parent is
      gone (re-parenting changes it).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_terminated)
    _WORKER["in_worker"] = True
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            pass
    if os.getppid() != parent_pid:  # the parent died before we got here
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True,
                     name="mdwrinkle-parent-watchdog").start()


def _worker_terminated(signum, frame) -> None:
    """A worker's SIGTERM outside a run's loop (that loop has its own handler): no new
    point starts, and a run being built stops at its first step."""
    _WORKER["stopping"] = True
    stop_flag.request_stop()


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(WATCHDOG_INTERVAL)
        if os.getppid() != parent_pid:
            os._exit(1)


def local_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned processes that die with this one (:func:`worker_initializer`)."""
    import multiprocessing

    context = multiprocessing.get_context("spawn")  # OpenMM and fork do not mix well
    return ProcessPoolExecutor(max_workers=workers, mp_context=context,
                               initializer=worker_initializer, initargs=(os.getpid(),))


def kill_pool(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now: cancel what has not started and kill the worker processes."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.kill()
    for process in processes:
        process.join(timeout=5)


def stop_pool(pool: ProcessPoolExecutor, futures: Mapping[Any, int],
              record: Callable[[int, dict], None], grace: float = STOP_GRACE_S) -> None:
    """After a signal: cancel what has not started, forward SIGTERM to every worker, record
    the rows of the points they were running (each checkpoints, status ``interrupted``) and
    kill a worker that has not ended after ``grace`` seconds; a second signal kills at once."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    try:
        for process in processes:
            if process.is_alive():
                try:
                    os.kill(process.pid, signal.SIGTERM)
                except (ProcessLookupError, PermissionError):
                    pass
        deadline = time.monotonic() + grace
        for future, index in futures.items():
            if future.cancelled():
                continue
            try:
                row = future.result(timeout=max(0.0, deadline - time.monotonic()))
            except Exception:  # noqa: BLE001 - a worker killed or hung: its checkpoint stands
                continue
            record(index, row)
    finally:
        kill_pool(pool)


def check_out_folder(out: str | Path) -> Path:
    """The sweep folder, created if missing; ParameterError if it is a file or not writable."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"{out}: is a file; accepted: a sweep folder (new, or a sweep's)")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise ParameterError(
            f"{out}: cannot write there ({exc.strerror or exc}); accepted: a writable folder"
        ) from None
    return out


def _dask_client(scheduler):
    """A distributed.Client for an address (or the Client given); and whether we own it."""
    if not isinstance(scheduler, str):
        return scheduler, False
    try:
        from distributed import Client
    except ImportError:
        raise MdwrinkleError(
            "a Dask scheduler needs Dask distributed: pip install 'dask[distributed]'"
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
        raise ParameterError(f"workers: got {workers}; accepted: an integer >= 1")
    out = check_out_folder(out)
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
            pool = local_pool(count)
            try:
                futures = {pool.submit(run_point, *jobs[i], options): i for i in pending}
                for future in as_completed(futures):
                    record(futures[future], future.result())
            except BrokenProcessPool:
                kill_pool(pool)
                raise RunFailure(
                    "a worker process of the sweep died (killed, or out of memory); finished "
                    f"points are kept in {out}: rerun the sweep to go on"
                ) from None
            except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the workers checkpoint, then stop
                stop_pool(pool, futures, record)
                _write_final(out, base, keys, rows, prepared)
                raise
            except BaseException:  # an error: no worker may go on
                kill_pool(pool)
                raise
            pool.shutdown(wait=True)

    _write_final(out, base, keys, rows, prepared)
    return [row for row in rows if row is not None]


def _write_final(out: Path, base: SystemParameters, keys: list[str], rows: list[dict | None],
                 prepared: list) -> None:
    """``sweep.json`` and ``sweep.csv`` at the end of a sweep; a point found ``locked`` that
    the other sweep has finished meanwhile is its finished run (``reused``)."""
    for index, row in enumerate(rows):
        if row is not None and row.get("status") == LOCKED:
            done = finished_summary(row["folder"], prepared[index][1])
            if done is not None:
                previous = _read_point_file(Path(row["folder"]))
                rows[index] = {**row, **summary_row(done), "wall_seconds": previous.get("wall_seconds"),
                               "reused": True}
    with atomic_path(out / "sweep.json") as tmp:
        tmp.write_text(json.dumps({"base": base.to_dict(), "keys": keys, "rows": rows}, indent=1,
                                  default=str))
    write_table(out / "sweep.csv", keys, rows)
