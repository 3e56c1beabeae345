"""Independent tasks on several forked processes (or threads), results in task order.

Why processes: much of the analysis is numpy calls on arrays of a few hundred
kB with Python between them, which hold the GIL; two threads gained only
10–20 % over one on two cores, two forked processes close to 2×. A forked
child shares the parent's arrays copy-on-write, so nothing is pickled but the
task's index and its result; work that fills big arrays writes them into
:func:`shared_empty` memory instead of returning them.

Processes are used where they are safe: a platform with ``fork`` (Linux), a
process that may have children (a daemonic dask worker may not), and
``DETWAVE_PARALLEL`` not set to ``threads``. Elsewhere the same tasks run on
threads, with the same results. Recordings opened with
:func:`pipeline.io.open_recording` reopen their files in a forked child
(inherited handles share a file offset with the parent).

A forked child asks the kernel (``prctl(PR_SET_PDEATHSIG, SIGKILL)``) to be
killed when its parent dies, and checks that its parent is still the one that
forked it: a parent killed with SIGKILL (or by the OOM killer) takes its workers
with it instead of leaving them blocked on the task queue.

Before numpy is first imported, :func:`limit_threads_for_address_space` looks at
the address-space limit (``ulimit -v``): under a limit, OpenBLAS/OpenMP start
one thread per core, each reserving its buffers, and at 450–600 MB scipy's
import hangs or crashes; so it caps them at one thread, and refuses a limit
below :data:`MIN_ADDRESS_SPACE_BYTES` with a one-line message.

Examples
--------
>>> from pipeline.parallel import parallel_map
>>> parallel_map(lambda i: i * i, 5, workers=2)
[0, 1, 4, 9, 16]
"""
from __future__ import annotations

import concurrent.futures as cf
import ctypes
import ctypes.util
import mmap
import multiprocessing as mp
import os
import pickle
import signal
import sys
from typing import Any, Callable

# numpy is imported where it is used: limit_threads_for_address_space must run before its import

__all__ = ["parallel_map", "processes_available", "shared_empty", "limit_threads_for_address_space",
           "MIN_ADDRESS_SPACE_BYTES", "THREAD_ENV"]

#: the environment variables BLAS/OpenMP read, once, when first loaded
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS",
              "VECLIB_MAXIMUM_THREADS")
_PR_SET_PDEATHSIG = 1
#: the smallest address-space limit (``ulimit -v``) detwave runs under, BLAS capped at one thread:
#: a 200-frame 96 x 384 recording analysed with 2 workers ran at 700 MiB and failed at 650 (the
#: libraries alone map ~600 MiB); larger frames need more
MIN_ADDRESS_SPACE_BYTES = 768 << 20

#: the task function of a forked child (set in the child by the pool's initializer)
_CHILD_TASK: Callable[[int], Any] | None = None
_IN_CHILD = False


def processes_available() -> bool:
    """Whether :func:`parallel_map` can run tasks on forked processes here."""
    if os.environ.get("DETWAVE_PARALLEL", "").strip().lower() in ("threads", "thread", "0", "no"):
        return False
    if not sys.platform.startswith("linux") or "fork" not in mp.get_all_start_methods():
        return False  # macOS: fork is unsafe with system frameworks; Windows has none
    if _IN_CHILD:
        return False  # no pools inside pools: the parent already uses the cores
    return not mp.current_process().daemon


def shared_empty(shape, dtype, shared: bool = True) -> "np.ndarray":  # noqa: F821
    """An uninitialised array that forked children can fill (anonymous shared memory).

    With ``shared=False`` a plain ``np.empty`` (for threads or a single worker).
    The memory is returned to the system when the array (and every view of it)
    is gone.
    """
    import numpy as np

    dtype = np.dtype(dtype)
    n = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if not shared or n == 0:
        return np.empty(shape, dtype)
    buf = mmap.mmap(-1, n)      # MAP_SHARED | MAP_ANONYMOUS: the children's writes are seen here
    return np.frombuffer(buf, dtype=dtype).reshape(shape)


def _die_with_parent(parent_pid: int) -> None:
    """Ask the kernel to SIGKILL this child when its parent dies (Linux), and exit now if it
    already has (the parent may die between the fork and this call)."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - not Linux: no processes are used there
        pass
    if os.getppid() != parent_pid:
        os._exit(1)


def _child_init(task: Callable[[int], Any], setup: Callable[[], None] | None, parent_pid: int) -> None:
    global _CHILD_TASK, _IN_CHILD
    _die_with_parent(parent_pid)
    _CHILD_TASK, _IN_CHILD = task, True
    # Ctrl-C is the parent's to handle (it stops the pool); children would print tracebacks
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # the parent's handlers (pipeline.atomic turns SIGTERM into an exception there) are not
    # the child's: a child that is stopped just ends
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    cv2 = _cv2()
    if cv2 is not None:
        cv2.setNumThreads(1)    # the processes are the parallelism (the parent forked with 1)
    if setup is not None:
        setup()


def _child_run(i: int):
    """Run task ``i`` in a child: (ok, value, DetwaveWarnings raised meanwhile).

    A failed task's exception comes back with its traceback text attached
    (``RemoteTraceback`` as its cause, as concurrent.futures does), so that
    ``--debug`` shows the line that failed in the worker.
    """
    import traceback
    import warnings

    from .errors import DetwaveWarning

    caught: list[str] = []
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always", DetwaveWarning)
        try:
            value, ok = _CHILD_TASK(i), True
        except BaseException as exc:  # returned, not raised: an unpicklable exception breaks the pool
            text = traceback.format_exc()
            try:
                pickle.dumps(exc)
            except Exception:
                exc = RuntimeError(f"{type(exc).__name__}: {exc}")
            value, ok = (exc, text), False    # the cause is set in the parent: it does not pickle
    for w in record:
        if issubclass(w.category, DetwaveWarning):
            caught.append(str(w.message))
        else:  # the others as they would have been shown (matplotlib's, numpy's)
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    return ok, value, caught


class RemoteTraceback(Exception):
    """The traceback text of an exception raised in a worker process."""

    def __init__(self, text: str):
        super().__init__(text)
        self.text = text

    def __str__(self) -> str:
        return f"\n\"\"\"\n{self.text}\"\"\""


def _stop(ex: cf.ProcessPoolExecutor) -> None:
    procs = list((getattr(ex, "_processes", None) or {}).values())    # (None after shutdown)
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.terminate()
        except Exception:  # pragma: no cover - already gone
            pass


def parallel_map(task: Callable[[int], Any], n_tasks: int, workers: int = 2, *,
                 on_done: Callable[[int, Any], None] | None = None,
                 child_setup: Callable[[], None] | None = None,
                 processes: bool | None = None) -> list:
    """``[task(0), ..., task(n_tasks - 1)]`` on ``workers`` processes or threads.

    Parameters
    ----------
    task : callable
        ``task(i)`` for ``i in range(n_tasks)``; any callable (a closure is fine:
        forked children inherit it). Its result must pickle when processes run it.
    n_tasks, workers : int
        Number of tasks and of processes/threads (1: all in this thread).
    on_done : callable, optional
        ``on_done(i, result)``, called in this thread as each task finishes (in
        completion order), e.g. to store a chunk or advance a progress bar.
    child_setup : callable, optional
        Run once in each forked child before its first task (not with threads).
    processes : bool, optional
        Force processes (where :func:`processes_available`) or threads; default:
        processes where available.

    Returns
    -------
    list
        The results in task order.

    Raises
    ------
    Exception
        The first exception a task raised (the other tasks are cancelled).
    pipeline.errors.ResourceError
        A worker process died (SIGKILL, the OOM killer): named, with ``--workers 1`` to try.
    """
    n_tasks, workers = int(n_tasks), max(1, int(workers))
    out: list = [None] * n_tasks
    if workers == 1 or n_tasks <= 1:
        for i in range(n_tasks):
            out[i] = task(i)
            if on_done is not None:
                on_done(i, out[i])
        return out
    use_proc = processes_available() if processes is None else (bool(processes) and processes_available())
    workers = min(workers, n_tasks)
    if not use_proc:
        with cf.ThreadPoolExecutor(max_workers=workers) as ex:
            futs = {ex.submit(task, i): i for i in range(n_tasks)}
            try:
                for fu in cf.as_completed(futs):
                    i = futs[fu]
                    out[i] = fu.result()
                    if on_done is not None:
                        on_done(i, out[i])
            except BaseException:
                for fu in futs:
                    fu.cancel()
                raise
        return out
    # OpenCV's worker threads, once started in this process, must be stopped before the
    # fork: a child inheriting their pool (its locks and condition variables mid-use)
    # hangs when it resizes it. One thread here while the children run; restored after.
    cv2 = _cv2()
    cv_threads = cv2.getNumThreads() if cv2 is not None else None
    if cv2 is not None:
        cv2.setNumThreads(1)
    try:
        ex = cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork"),
                                    initializer=_child_init, initargs=(task, child_setup, os.getpid()))
        caught_by_task: dict[int, list[str]] = {}
        try:
            futs = {ex.submit(_child_run, i): i for i in range(n_tasks)}
            for fu in cf.as_completed(futs):
                i = futs[fu]
                try:
                    ok, value, caught_by_task[i] = fu.result()
                except cf.process.BrokenProcessPool:
                    from .errors import ResourceError

                    raise ResourceError("--workers", "a worker process died (killed by the system, most "
                                        "often for lack of memory); rerun with --workers 1") from None
                if not ok:
                    _rewarn(caught_by_task)
                    exc, text = value
                    raise exc from RemoteTraceback(text)
                out[i] = value
                if on_done is not None:
                    on_done(i, value)
        except BaseException:
            _stop(ex)
            raise
        ex.shutdown(wait=True)
        _rewarn(caught_by_task)
    finally:
        if cv2 is not None:
            cv2.setNumThreads(cv_threads)
    return out


def limit_threads_for_address_space(*, minimum: int | None = None) -> int | None:
    """Cap BLAS/OpenMP at one thread under an address-space limit; refuse one too low.

    Call it before numpy or scipy is first imported (the command line does, first
    thing). Without a limit (``ulimit -v unlimited``) nothing changes.

    Parameters
    ----------
    minimum : int, optional
        Bytes below which the limit is refused; default :data:`MIN_ADDRESS_SPACE_BYTES`.

    Returns
    -------
    int or None
        The soft limit in bytes, or None when there is none.

    Raises
    ------
    pipeline.errors.ResourceError
        The limit is below ``minimum`` (the message gives both and the command to raise it).

    Examples
    --------
    >>> limit_threads_for_address_space() is None or True
    True
    """
    try:
        import resource
    except ImportError:  # pragma: no cover - not POSIX
        return None
    soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    need = MIN_ADDRESS_SPACE_BYTES if minimum is None else int(minimum)
    if soft < need:
        from .errors import ResourceError

        raise ResourceError("ulimit -v", f"the address-space limit is {soft / 2**20:.0f} MiB; detwave needs at "
                            f"least {need / 2**20:.0f} MiB for a small recording, more for large frames (numpy, "
                            f"scipy and OpenCV alone map ~600 MiB): raise it, e.g. 'ulimit -v {need // 1024}'")
    for name in THREAD_ENV:
        # each OpenBLAS/OpenMP thread reserves its own buffers; under a limit they exhaust it
        os.environ.setdefault(name, "1")
    return int(soft)


def _rewarn(caught_by_task: dict[int, list[str]]) -> None:
    """Raise again here the DetwaveWarnings the children recorded, in task order (the job
    collects them; the order does not depend on which worker finished first)."""
    import warnings

    from .errors import DetwaveWarning

    for i in sorted(caught_by_task):
        for text in caught_by_task[i]:
            warnings.warn(text, DetwaveWarning, stacklevel=2)
    caught_by_task.clear()


def _cv2():
    try:
        import cv2
    except ImportError:  # pragma: no cover - cv2 is a dependency
        return None
    return cv2


# --- from masks
__all__ += ["thread_map_tasks"]


def thread_map_tasks(workers: int):
    """A ``map_tasks`` callable for :func:`pipeline.masks.build_mask_model`: tasks on
    ``workers`` threads of this process (all in this thread for 1).

    The mask model's tasks read and smooth whole frames (the reader, numpy and
    OpenCV release the GIL) and are few: threads, not forked processes.

    Examples
    --------
    >>> thread_map_tasks(2)(lambda i: i + 1, 3)
    [1, 2, 3]
    """
    def map_tasks(task, n_tasks, *, on_done=None):
        return parallel_map(task, n_tasks, workers, on_done=on_done, processes=False)
    return map_tasks


# --- from spacetime
__all__ += ["stream_workers"]


def stream_workers(workers: int):
    """``(map_tasks, empty)`` for :func:`pipeline.spacetime.stream_spacetime`.

    Forked processes (where :func:`processes_available`) write their chunks
    straight into the diagrams, so ``empty`` allocates them in shared memory;
    elsewhere threads and plain arrays. While the tasks run, OpenCV uses one
    thread: the workers are the parallelism, and OpenCV's own threads inside each
    worker's filter calls would only oversubscribe the cores (the setting is
    global: restored after).

    Parameters
    ----------
    workers : int
        Processes (or threads); 1 runs everything in this thread.

    Examples
    --------
    >>> map_tasks, empty = stream_workers(1)
    >>> map_tasks(lambda i: i * 2, 3), empty((2, 3), "f4").shape
    ([0, 2, 4], (2, 3))
    """
    workers = max(1, int(workers or 1))
    shared = workers > 1 and processes_available()

    def map_tasks(task, n_tasks, *, on_done=None):
        cv2 = _cv2()
        n_cv = cv2.getNumThreads() if cv2 is not None else None
        if cv2 is not None and workers > 1:
            cv2.setNumThreads(1)
        try:
            return parallel_map(task, n_tasks, workers, on_done=on_done, processes=shared)
        finally:
            if cv2 is not None:
                cv2.setNumThreads(n_cv)

    def empty(shape, dtype):
        return shared_empty(shape, dtype, shared)

    return map_tasks, empty


# --- from measure
__all__ += ["release_memory"]


def release_memory() -> None:
    """Give the heap's freed pages back to the system (glibc ``malloc_trim``; a no-op
    elsewhere): the large temporaries of one stage otherwise stay resident, and the
    next stage's peak adds to them.

    Examples
    --------
    >>> release_memory()
    """
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass  # not glibc (no libc.so.6 or no malloc_trim): nothing to give back, by design

# --- from slip
# The per-wave stage (pipeline.slip) makes thousands of small matrix products (upsampled
# DFTs) and small filters: it runs with OpenBLAS and OpenCV on one thread each.
import contextlib  # noqa: E402  (this section's own imports: the sections merge independently)
import functools  # noqa: E402

__all__ += ["single_threaded", "blas_threads"]


@functools.lru_cache(maxsize=1)
def _openblas_thread_calls():
    """(get, set) of the OpenBLAS thread count of the libraries numpy loaded, or None."""
    import numpy  # noqa: F401  (its OpenBLAS must be mapped before the maps are read)

    try:
        with open("/proc/self/maps") as fh:
            paths = {ln.split()[-1] for ln in fh if "openblas" in ln.lower() and ".so" in ln}
    except OSError:
        return None
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, put in (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
                         ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
                         ("openblas_get_num_threads", "openblas_set_num_threads")):
            if hasattr(lib, get) and hasattr(lib, put):
                return getattr(lib, get), getattr(lib, put)
    return None


def blas_threads() -> int:
    """OpenBLAS's current thread count (0 when numpy does not use OpenBLAS, or it is unknown).

    Examples
    --------
    >>> with single_threaded():
    ...     blas_threads() in (0, 1)
    True
    """
    calls = _openblas_thread_calls()
    if calls is None:
        return 0
    try:
        return int(calls[0]())
    except Exception:       # an unexpected ABI
        return 0


@contextlib.contextmanager
def single_threaded():
    """Run the block with OpenBLAS and OpenCV on one thread each, then restore them.

    The per-wave stage makes thousands of small matrix products (upsampled DFTs)
    and small filters; multi-threaded OpenBLAS makes each product much slower on
    a busy machine (its threads wait for each other and spin), and OpenCV's
    threads cost more CPU than they save on such small images. OpenBLAS is left
    alone where numpy does not use it. Forked workers started inside the block
    inherit the settings.

    Examples
    --------
    >>> import cv2
    >>> n = cv2.getNumThreads()
    >>> with single_threaded():
    ...     cv2.getNumThreads()
    1
    >>> cv2.getNumThreads() == n
    True
    """
    cv2 = _cv2()
    n_cv = cv2.getNumThreads() if cv2 is not None else None
    if cv2 is not None:
        cv2.setNumThreads(1)
    calls = _openblas_thread_calls()
    old = None
    if calls is not None:
        try:
            old = int(calls[0]())
            calls[1](1)
        except Exception:       # an unexpected ABI: leave BLAS alone
            old = None
    try:
        yield
    finally:
        if old is not None:
            calls[1](old)
        if cv2 is not None:
            cv2.setNumThreads(n_cv)

# --- from waves
def process_map(workers: int = 2) -> Callable:
    """A ``map_tasks(fn, items)`` for the science functions that take one (e.g.
    :func:`pipeline.waves.detect_waves`): ``[fn(item) for item in items]`` on up to
    ``workers`` forked processes (threads where :func:`processes_available` is False),
    by :func:`parallel_map`.

    Forked children inherit ``fn`` and ``items`` (nothing is pickled but the results);
    an array a task fills for the caller must be :func:`shared_empty` memory.

    Examples
    --------
    >>> list(process_map(1)(abs, [-1, 2, -3]))
    [1, 2, 3]
    """
    def map_tasks(fn: Callable[[Any], Any], items) -> list:
        items = list(items)
        return parallel_map(lambda i: fn(items[i]), len(items), workers=workers, processes=True)

    return map_tasks

# --- from result (the figures of a result drawn on workers)
class gc_frozen:  # noqa: N801 - used as a context manager, named like one
    """``with gc_frozen():`` leaves the objects alive now out of the garbage collector's passes.

    While a result's figures are drawn, the objects alive (data frames, the measurement,
    modules: ~10^5) would otherwise be walked by every collection; frozen before a fork,
    they also stay shared with the children.

    Examples
    --------
    >>> with gc_frozen():
    ...     pass
    """

    def __enter__(self) -> "gc_frozen":
        import gc

        gc.freeze()
        return self

    def __exit__(self, *exc_info) -> None:
        import gc

        gc.unfreeze()


# --- from batch (each batch task, and each dask worker, caps its own thread pools)
def cap_threads(n_threads: int) -> None:
    """Cap OpenCV's (and, if not yet loaded, BLAS/OpenMP's) thread pools of this process.

    A batch runs ``n_workers`` processes of ``threads_per_worker`` threads each: without
    a cap every one of them would start a pool the size of the machine.

    Examples
    --------
    >>> cap_threads(1)         # doctest: +SKIP
    >>> cv2.getNumThreads()    # doctest: +SKIP
    1
    """
    for name in THREAD_ENV:
        os.environ.setdefault(name, str(n_threads))
    cv2 = _cv2()
    if cv2 is not None:
        cv2.setNumThreads(int(n_threads))
