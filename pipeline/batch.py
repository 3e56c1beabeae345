"""Analyse many recordings on a dask.distributed cluster, one task per recording.

A lab has hundreds of recordings; each is analysed independently by
:func:`pipeline.analyze`, so the natural unit of parallel work is one whole
recording. :func:`run_batch` submits one task per recording to a
`dask.distributed <https://distributed.dask.org>`_ cluster — a loopback-only
``LocalCluster`` on this machine by default, or any running cluster (Slurm via
dask-jobqueue, Kubernetes via dask-kubernetes, ``dask scheduler`` by hand)
when its address is given — and collects, on the client:

* ``DIR/<name>/``: each recording's result folder, written atomically by the
  worker through :meth:`pipeline.result.Result.save`;
* ``DIR/all_waves.csv``: every wave of every recording, with a ``recording``
  column first;
* ``DIR/batch_summary.json``: per recording its status, error (one line and
  exception type), number of waves and timings; totals; provenance;
* ``DIR/index.html``: one page of every recording (:mod:`pipeline.batch_index`).

Workers open recordings **by path** (open file handles cannot be pickled), so
on a multi-machine cluster the recordings and ``DIR`` must be on a file system
that every worker sees under the same path. Each task caps OpenCV's thread
pool (and BLAS/OpenMP pools through the environment) so that
``n_workers * threads_per_worker`` is the number of cores used. A recording
that fails is reported in the summary and does not stop the others.
"""
from __future__ import annotations

import datetime as _dt
from importlib import metadata as _metadata
import json
import logging
import os
import socket
import sys
import time
import traceback
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import pandas as pd

from .atomic import atomic_write_text
from .jsonable import to_jsonable
from .provenance import text_paths_visible
from .errors import ConfigError, DetwaveError, OutputError, ParameterError
from .parallel import THREAD_ENV, cap_threads
from .parameters import SPECS, check_parameter

__all__ = ["run_batch", "recording_names", "spreadsheet_safe", "SUMMARY_NAME", "WAVES_NAME"]

SUMMARY_NAME = "batch_summary.json"
WAVES_NAME = "all_waves.csv"

# analyze() options a batch controls itself; a caller cannot pass them through.
_RESERVED = ("workers", "progress", "path", "out_dir", "force")
# analyze() options that are not analysis parameters
_RUN_OPTIONS = ("config", "source_label", "argv")

# Columns of the per-recording table returned by run_batch (and of the summary).
_ROW_COLUMNS = ["recording", "path", "status", "error_type", "error", "n_waves",
                "out_dir", "analyze_s", "save_s", "task_s", "worker"]


# ---------------------------------------------------------------------------
# What runs on a worker
# ---------------------------------------------------------------------------

class ThreadCapPlugin:
    """dask worker plugin capping OpenCV/BLAS threads on every worker it reaches.

    Registered by :func:`run_batch` on the cluster (also on workers that join
    later). It derives from ``distributed.WorkerPlugin`` at registration time
    so that importing this module does not import dask.
    """

    name = "detwave-thread-cap"

    def __init__(self, n_threads: int = 1):
        self.n_threads = int(n_threads)

    def setup(self, worker=None) -> None:  # noqa: D401 - dask's plugin API
        cap_threads(self.n_threads)

    def teardown(self, worker=None) -> None:
        pass


def _worker_plugin(n_threads: int):
    from distributed import WorkerPlugin

    class _Plugin(ThreadCapPlugin, WorkerPlugin):
        pass

    # A class defined inside a function pickles by value with cloudpickle, so a
    # remote worker needs only detwave installed, not this exact closure.
    return _Plugin(n_threads)


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, DetwaveError):
        text = exc.one_line()
    else:
        text = " ".join(str(exc).split()) or repr(exc)
    return text if len(text) <= 500 else text[:497] + "..."


def analyze_one(path: str, out_dir: str, *, force: bool, n_threads: int,
                analyze_kwargs: Mapping[str, Any]) -> dict:
    """Analyse one recording and save its result folder; the body of one batch task.

    Never raises for a problem with the recording: any exception becomes a
    ``status="failed"`` record with its one-line message and type, so that one
    bad file cannot stop a batch.

    Parameters
    ----------
    path : str
        Recording path, as the worker sees it.
    out_dir : str
        The result folder to write (``DIR/<name>``).
    force : bool
        Replace an existing result folder.
    n_threads : int
        Threads the analysis may use (and cap for OpenCV/BLAS).
    analyze_kwargs : mapping
        Passed to :func:`pipeline.analyze` (SI units).

    Returns
    -------
    dict
        ``status`` ("ok" or "failed"), ``error``, ``error_type``, ``traceback``
        (unexpected errors only), ``n_waves``, ``waves`` (DataFrame),
        ``analyze_s``, ``save_s``, ``task_s``, ``worker``, ``started_at``.
    """
    t0 = time.perf_counter()
    started = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    record: dict[str, Any] = {
        "status": "failed", "error": None, "error_type": None, "traceback": None,
        "n_waves": None, "waves": None, "analyze_s": None, "save_s": None,
        "task_s": None, "out_dir": None, "started_at": started,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }
    try:
        cap_threads(n_threads)
        from .analysis import analyze

        result = analyze(path, workers=n_threads, progress=False, **dict(analyze_kwargs))
        t1 = time.perf_counter()
        record["analyze_s"] = t1 - t0
        result.save(out_dir, force=force)
        record["save_s"] = time.perf_counter() - t1
        waves = result.waves.reset_index(drop=True)
        record.update(status="ok", waves=waves, n_waves=int(len(waves)), out_dir=out_dir)
    except Exception as exc:  # one bad recording must not stop the batch
        record["error"] = _one_line(exc)
        record["error_type"] = type(exc).__name__
        if not isinstance(exc, DetwaveError):  # a bug, not bad input: keep the trace
            record["traceback"] = "".join(traceback.format_exception(exc)[-6:])
    record["task_s"] = time.perf_counter() - t0
    return record


# ---------------------------------------------------------------------------
# The client side
# ---------------------------------------------------------------------------

def recording_names(paths: Sequence[str | os.PathLike]) -> list[str]:
    """Folder names for the recordings' results: unique, in input order.

    The name is the file name without its last extension (``run3.tif`` ->
    ``run3``; ``x.ome.tif`` -> ``x.ome``) or the folder name of a numbered
    sequence (given as the folder or as a glob pattern). Two recordings with the
    same name get ``-2``, ``-3``... in the order given.

    The names of the batch's own files (``all_waves.csv``, ``batch_summary.json``)
    are taken: a recording ``all_waves.csv.tif`` gets ``all_waves.csv-2``.

    Examples
    --------
    >>> recording_names(["a/run.tif", "b/run.tif", "seq_dir", "c.b16", "d/day3/img_*.tif"])
    ['run', 'run-2', 'seq_dir', 'c', 'day3']
    >>> recording_names(["all_waves.csv.tif", "batch_summary.json.tif"])
    ['all_waves.csv-2', 'batch_summary.json-2']
    """
    names: list[str] = []
    seen: dict[str, int] = {}
    # the batch's own files are never a recording's folder (all_waves.csv.tif -> all_waves.csv-2)
    reserved = {WAVES_NAME, SUMMARY_NAME}
    for p in paths:
        base = _base_name(p)
        count = seen.get(base, 0) + 1
        seen[base] = count
        name = base if count == 1 and base not in reserved else f"{base}-{count + (base in reserved)}"
        while name in names or name in reserved:  # e.g. a recording literally named 'run-2'
            count += 1
            seen[base] = count
            name = f"{base}-{count}"
        names.append(name)
    return names


def _base_name(p: "str | os.PathLike") -> str:
    """A recording's name before de-duplication: file stem, folder name, or a glob's folder."""
    path = Path(os.fspath(p))
    base = path.name if path.is_dir() or not path.suffix else path.stem
    if any(c in base for c in "*?["):  # a glob of a numbered sequence: its folder
        base = path.parent.name
    return "recording" if base in ("", ".", "..") else base


def shear_force_for(pattern: str, path: "str | os.PathLike") -> str:
    """The shear-force file of one recording from a ``--shear-force`` pattern.

    ``{stem}`` is the recording's name (file name without its last extension, or
    the folder name of a sequence), ``{folder}`` the folder holding it (the
    recording itself when it is a folder). A relative result starts at ``{folder}``.

    Raises
    ------
    ParameterError
        The pattern has a placeholder other than ``{stem}`` and ``{folder}``.

    Examples
    --------
    >>> shear_force_for("{stem}_force.csv", "/data/day3/run7.tif")
    '/data/day3/run7_force.csv'
    >>> shear_force_for("/forces/{stem}.csv", "/data/day3/run7.tif")
    '/forces/run7.csv'
    """
    p = Path(os.path.abspath(os.fspath(path)))
    folder = p if p.is_dir() else p.parent
    try:
        name = pattern.format(stem=_base_name(p), folder=os.fspath(folder))
    except (KeyError, IndexError, ValueError) as exc:
        raise ParameterError("--shear-force", f"the pattern {pattern!r} may hold only {{stem}} and {{folder}} "
                             f"({type(exc).__name__}: {exc})") from None
    return os.path.normpath(os.path.join(folder, name))


#: what makes a spreadsheet read a text cell as a formula (OWASP's list for CSV injection)
_FORMULA_PREFIXES = ("=", "+", "-", "@", "\t", "\r")


def spreadsheet_safe(text: str) -> str:
    """A text cell a spreadsheet shows as text: a leading ``= + - @``, tab or CR gets a ``'``.

    File names become the ``recording`` column of ``all_waves.csv``; a name such
    as ``=HYPERLINK(...)`` would otherwise run as a formula when the table is
    opened in Excel or LibreOffice.

    Examples
    --------
    >>> print(spreadsheet_safe('=HYPERLINK("http://x")'), spreadsheet_safe("run3"))
    '=HYPERLINK("http://x") run3
    """
    return "'" + text if text.startswith(_FORMULA_PREFIXES) else text


def _check_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int,)) or value < 1:
        raise ParameterError(name, f"must be a whole number >= 1, got {value!r}.")
    return int(value)


def _check_analyze_kwargs(kwargs: Mapping[str, Any]) -> dict:
    """Reject, before anything starts, options every task would fail on alike."""
    kwargs = dict(kwargs)
    for key in _RESERVED:
        if key in kwargs:
            raise ParameterError(key, "is set by the batch itself "
                                      "(use threads_per_worker / progress / force).")
    for key, value in kwargs.items():
        if key in SPECS:
            check_parameter(key, value)
        elif key not in _RUN_OPTIONS:
            raise ParameterError(key, "is not an option of pipeline.analyze.")
    config = kwargs.get("config")
    if config is not None and not isinstance(config, Mapping):
        from .config import load_config

        load_config(config)       # a bad file is one usage error, not one failure per recording
        kwargs["config"] = os.path.abspath(os.fspath(config))    # a worker's cwd is not ours
    kwargs.setdefault("argv", list(sys.argv))     # each result's provenance names the batch command
    return kwargs


def _versions() -> dict:
    from .provenance import software_versions

    out = dict(software_versions())
    for dist in ("dask", "distributed"):
        try:
            out[dist] = _metadata.version(dist)
        except _metadata.PackageNotFoundError:  # pragma: no cover
            out[dist] = None
    return out


def _connect(scheduler, n_workers: int, threads_per_worker: int):
    """(client, cluster, owned): a dask Client, the LocalCluster we started (or
    None), and whether the client is ours to close."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ConfigError("scheduler", "dask.distributed is not installed: "
                          "pip install 'detwave[dask]'.") from exc
    if scheduler is None:
        env = {name: str(threads_per_worker) for name in THREAD_ENV}
        # Loopback only, no dashboard: nothing listens beyond this machine. The scheduler's
        # HTTP server (health checks) still starts: on a free port, not dask's default 8787,
        # which another cluster on this machine may hold (dask would warn about taking another)
        try:
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=threads_per_worker,
                                   processes=True, host="127.0.0.1", dashboard_address=None,
                                   scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}, env=env)
        except Exception as exc:
            raise ConfigError("scheduler", "cannot start a local dask cluster "
                              f"({_one_line(exc)}); a script calling run_batch needs an "
                              "'if __name__ == \"__main__\":' guard.") from exc
        return Client(cluster), cluster, True
    if hasattr(scheduler, "scheduler_info") and hasattr(scheduler, "submit"):
        return scheduler, None, False  # the caller's Client: theirs to close
    address = os.fspath(scheduler) if isinstance(scheduler, os.PathLike) else scheduler
    if not isinstance(address, str):  # e.g. a cluster object (SLURMCluster, LocalCluster)
        try:
            return Client(address), None, True
        except Exception as exc:
            raise ConfigError("scheduler", f"cannot connect to {address!r}: {_one_line(exc)}") from exc
    try:
        if address.endswith(".json") and os.path.isfile(address):  # dask --scheduler-file
            client = Client(scheduler_file=address, timeout="20s")
        else:
            client = Client(address, timeout="20s")
    except Exception as exc:
        raise ConfigError(address, f"cannot connect to the dask scheduler: {_one_line(exc)}") from exc
    return client, None, True


def _disconnect(client, cluster, owned: bool) -> None:
    """Close what :func:`_connect` opened (a caller's Client stays open)."""
    if owned:
        client.close()
    if cluster is not None:
        # on a loaded machine a worker of our own LocalCluster may take longer than the nanny's
        # 4 s to exit, and is then killed: harmless once every task has returned, so dask's
        # warning about it ("Worker process still alive after 4.0 seconds, killing") is not shown
        nanny = logging.getLogger("distributed.nanny")
        level = nanny.level
        nanny.setLevel(logging.ERROR)
        try:
            cluster.close()
        finally:
            nanny.setLevel(level)


def run_batch(paths: Iterable[str | os.PathLike], out_dir: str | os.PathLike, *,
              scheduler=None, n_workers: int = 2, threads_per_worker: int = 1,
              force: bool = False, progress: bool = True, shear_force_pattern: str | None = None,
              **analyze_kwargs) -> pd.DataFrame:
    """Analyse every recording as one dask task and write combined outputs.

    Parameters
    ----------
    paths : iterable of path-like
        Recordings (multi-page TIFF/BigTIFF, numbered-sequence folders, .b16),
        each opened by path on a worker. A path given twice is analysed once.
    out_dir : path-like
        Output folder ``DIR``; gets ``DIR/<name>/`` per successful recording
        (names from :func:`recording_names`), ``DIR/all_waves.csv`` and
        ``DIR/batch_summary.json``.
    scheduler : str, path-like, distributed.Client, cluster or None
        None starts a loopback-only ``LocalCluster`` of ``n_workers`` processes (closed at
        the end); a scheduler address (``tcp://host:8786``) or scheduler-file (``*.json``);
        a Client or cluster object (e.g. ``dask_jobqueue.SLURMCluster``), used as is.
    n_workers : int
        Worker processes of the LocalCluster (ignored with ``scheduler``).
    threads_per_worker : int
        Threads of each LocalCluster worker, and threads each analysis may use
        (OpenCV/BLAS are capped to it).
    force : bool
        Replace existing ``DIR/<name>/`` folders and combined files.
    progress : bool
        Show a progress bar (stderr) as recordings finish.
    shear_force_pattern : str, optional
        Each recording's shear-force file (:func:`shear_force_for`: ``{stem}``,
        ``{folder}``); a recording whose file is missing fails alone.
    **analyze_kwargs
        Options of :func:`pipeline.analyze` applied to every recording, in SI
        units (``pixel_size_m``, ``frame_interval_s``, ``v0_m_s``, ...), and
        ``config`` (a ``recording.toml`` for every recording, checked here once).

    Returns
    -------
    pandas.DataFrame
        One row per recording, in input order: ``recording``, ``path``,
        ``status`` ("ok"/"failed"), ``error_type``, ``error``, ``n_waves``,
        ``out_dir``, ``analyze_s``, ``save_s``, ``task_s``, ``worker``.

    Raises
    ------
    OutputError
        ``DIR`` is a file, or results already exist there and not ``force``.
    ParameterError, ConfigError
        A bad option or ``config`` (nothing has been started then); the scheduler cannot be reached.

    Examples
    --------
    >>> table = run_batch(["rec1.tif", "rec2.tif"], "results",
    ...                   pixel_size_m=5e-6, progress=False)   # doctest: +SKIP
    >>> table[["recording", "status", "n_waves"]]               # doctest: +SKIP
    """
    t_start = time.perf_counter()
    started_at = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    n_workers = _check_int("n_workers", n_workers)
    threads_per_worker = _check_int("threads_per_worker", threads_per_worker)
    analyze_kwargs = _check_analyze_kwargs(analyze_kwargs)
    unique = _unique_paths(paths)
    names = recording_names(unique)
    per_recording = [dict(analyze_kwargs) if shear_force_pattern is None else
                     {**analyze_kwargs, "shear_force": shear_force_for(shear_force_pattern, path)} for path in unique]
    out = _prepare_out(out_dir, names, force)
    client, cluster, owned = _connect(scheduler, n_workers, threads_per_worker)
    try:
        address = client.scheduler.address
        records, n_cluster_workers = _run_tasks(client, unique, names, out, per_recording, force=force,
                                                threads_per_worker=threads_per_worker, progress=progress)
    finally:
        _disconnect(client, cluster, owned)
    table, all_waves = _tables(unique, names, records)
    provenance = {
        "started_at": started_at, "finished_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "host": socket.gethostname(), "argv": list(sys.argv),
        "scheduler": "LocalCluster" if cluster is not None else str(address), "scheduler_address": str(address),
        "n_workers": n_cluster_workers, "threads_per_worker": threads_per_worker, "force": bool(force),
        "analyze_kwargs": analyze_kwargs, "shear_force_pattern": shear_force_pattern, "versions": _versions()}
    summary = _batch_summary(table, records, wall_s=time.perf_counter() - t_start, provenance=provenance)
    _write_combined(out, table, all_waves, summary)
    return table


def _write_combined(out: Path, table: pd.DataFrame, all_waves: pd.DataFrame, summary: dict) -> None:
    """DIR/all_waves.csv, DIR/batch_summary.json and DIR/index.html, each atomically."""
    from .batch_index import write_index

    # same number format as each recording's own waves.csv
    atomic_write_text(out / WAVES_NAME, all_waves.to_csv(index=False, float_format="%.9g", lineterminator="\n"))
    atomic_write_text(out / SUMMARY_NAME, json.dumps(to_jsonable(summary), indent=2, allow_nan=False) + "\n")
    write_index(table, out)     # pipeline.batch_index


def _unique_paths(paths: Iterable[str | os.PathLike]) -> list[str]:
    """Absolute paths (a worker's working directory is not the client's), each once, in order."""
    unique: list[str] = []
    for p in paths:
        ap = os.path.abspath(os.fspath(p))
        if ap not in unique:
            unique.append(ap)
    if not unique:
        raise ParameterError("paths", "no recordings given.")
    return unique


def _prepare_out(out_dir: str | os.PathLike, names: Sequence[str], force: bool) -> Path:
    """``DIR``, created; nothing of a former batch is replaced without ``force``."""
    out = Path(os.path.abspath(os.fspath(out_dir)))
    if out.exists() and not out.is_dir():
        raise OutputError(out, "exists and is not a folder.")
    if not force:
        taken = [out / n for n in names if (out / n).exists()]
        taken += [out / f for f in (WAVES_NAME, SUMMARY_NAME) if (out / f).exists()]
        if taken:
            more = f" (and {len(taken) - 1} more)" if len(taken) > 1 else ""
            raise OutputError(taken[0], f"already exists{more}; use --force to replace.")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(out, f"cannot create the output folder: {exc.strerror}.") from exc
    return out


def _run_tasks(client, unique: Sequence[str], names: Sequence[str], out: Path,
               per_recording: Sequence[Mapping[str, Any]], *, force: bool, threads_per_worker: int,
               progress: bool) -> tuple[dict[int, dict], int]:
    """One task per recording; their records by input index, and the cluster's worker count."""
    from distributed import as_completed
    from tqdm.auto import tqdm

    try:
        client.register_plugin(_worker_plugin(threads_per_worker), name=ThreadCapPlugin.name)
    except Exception:  # an old or restricted scheduler: each task caps anyway
        pass
    futures = {}
    for i, (path, name) in enumerate(zip(unique, names)):
        fut = client.submit(analyze_one, path, str(out / name), force=force, n_threads=threads_per_worker,
                            analyze_kwargs=per_recording[i],
                            key=f"detwave-{i}-{name}-{os.getpid()}-{time.time_ns()}", pure=False, retries=0)
        futures[fut] = i
    n_cluster_workers = len(client.scheduler_info().get("workers", {}))
    records: dict[int, dict] = {}
    with tqdm(total=len(futures), desc="recordings", unit="rec", file=sys.stderr, disable=not progress) as bar:
        for fut in as_completed(list(futures)):
            i = futures[fut]
            try:
                records[i] = fut.result()
            except Exception as exc:  # the worker died (OOM, killed), lost task...
                records[i] = {"status": "failed", "error": _one_line(exc), "error_type": type(exc).__name__,
                              "n_waves": None, "waves": None, "traceback": None}
            bar.update(1)
            if records[i]["status"] != "ok":
                bar.write(f"detwave batch: {names[i]}: failed: {records[i]['error']}", file=sys.stderr)
    return records, n_cluster_workers


def _tables(unique: Sequence[str], names: Sequence[str], records: Mapping[int, dict]
            ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The per-recording table (input order) and all_waves (a ``recording`` column first)."""
    rows, waves_tables, columns_hint = [], [], None
    for i, (path, name) in enumerate(zip(unique, names)):
        rec = records[i]
        rows.append({"recording": name, "path": path, **{k: rec.get(k) for k in _ROW_COLUMNS[2:]}})
        waves = rec.get("waves")
        if isinstance(waves, pd.DataFrame):
            columns_hint = columns_hint or list(waves.columns)
            if len(waves):
                w = waves.drop(columns="recording") if "recording" in waves.columns else waves.copy()
                w.insert(0, "recording", spreadsheet_safe(text_paths_visible(name)))
                waves_tables.append(w)
    table = pd.DataFrame(rows, columns=_ROW_COLUMNS)
    table["n_waves"] = table["n_waves"].astype("Int64")
    if waves_tables:
        return table, pd.concat(waves_tables, ignore_index=True)
    return table, pd.DataFrame(columns=["recording"] + [c for c in (columns_hint or []) if c != "recording"])


def _batch_summary(table: pd.DataFrame, records: Mapping[int, dict], *, wall_s: float, provenance: dict) -> dict:
    """batch_summary.json: per recording its row, traceback and start; totals; provenance."""
    n_ok = int((table["status"] == "ok").sum())
    return {
        "recordings": [{**{k: row[k] for k in _ROW_COLUMNS}, "traceback": records[i].get("traceback"),
                        "started_at": records[i].get("started_at")}
                       for i, row in enumerate(table.to_dict("records"))],
        "totals": {
            "n_recordings": len(table), "n_ok": n_ok, "n_failed": len(table) - n_ok,
            "n_waves": int(sum(r.get("n_waves") or 0 for r in records.values())),
            "wall_s": wall_s, "task_s_sum": float(sum(r.get("task_s") or 0.0 for r in records.values())),
        },
        "provenance": provenance,
    }
