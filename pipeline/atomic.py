"""Atomic result folders and files; only what detwave made is ever replaced or removed.

A result folder is built completely in a temporary sibling
``<DIR>.detwave-tmp-<32 random hex digits>`` (same parent, hence same file
system) and then renamed into place. Replacing an existing result
(``force=True``) swaps the two folders with one ``renameat2(RENAME_EXCHANGE)``
call where the kernel offers it, so at every instant ``DIR`` is either the
previous complete result or the new complete one; elsewhere it falls back to
two renames (the previous result set aside inside the temporary folder),
leaving at worst no ``DIR`` (never a partial one) if the process is killed
between them; the next run then puts the previous result back.

What is ours is known by markers, never by a name pattern alone (the result
marker and the check of an output target are :mod:`pipeline.result_markers`):

* the temporary folder holds ``.detwave-tmp`` (its token, written at creation)
  on which its writer holds an flock for as long as it runs. After a SIGKILL
  the folder stays behind; the next run writing the same ``DIR`` removes it
  once no process holds the lock (this works across PID namespaces, unlike a
  PID check). A folder without the marker, or whose marker does not name its
  token, is never touched, whatever its name (``results.old-2024``...).
* a finished result holds ``.detwave-result``: its id and the SHA-256 of its
  ``summary.json`` (or ``batch_summary.json``). ``force=True`` replaces only an
  empty folder or one whose marker agrees with its summary.

On an exception, ``KeyboardInterrupt`` or ``SystemExit`` (which is what the
command line turns SIGTERM into) the temporary folder is removed.

Examples
--------
>>> import pathlib, tempfile
>>> root = pathlib.Path(tempfile.mkdtemp())
>>> with atomic_folder(root / "result") as tmp:
...     _ = (tmp / "a.txt").write_text("hello")
>>> (root / "result" / "a.txt").read_text()
'hello'
"""
from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import json
import os
import secrets
import shutil
import signal
import threading
import time
from pathlib import Path
from typing import Callable, Iterable, Iterator

from .errors import OutputError, ResourceError
from .result_markers import (RESULT_MARKER, RESULT_MARKERS, check_output_target, read_marker, result_marker_problem,
                             write_result_marker)

__all__ = [
    "atomic_folder",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output_target",
    "remove_abandoned_siblings",
    "result_marker_problem",
    "terminate_as_exception",
    "write_result_marker",
    "RESULT_MARKER",
    "RESULT_MARKERS",
    "TMP_MARKER",
]

#: temporary sibling of a result being built: ``<DIR>.detwave-tmp-<32 hex digits>``
_TMP_TAG = ".detwave-tmp-"
#: inside a temporary folder: who made it (its token), flock-ed while its writer runs
TMP_MARKER = ".detwave-tmp"
#: in the two-rename fallback, the previous result waits here inside the temporary folder
_PREVIOUS = ".detwave-previous"
_MARKER_KIND_TMP = "detwave temporary folder"
#: where flock is not available, a temporary folder is taken for abandoned only after this long
STALE_WITHOUT_LOCK_S = 2 * 24 * 3600.0

# ----------------------------------------------------------------------------- temporary folders
def _try_lock(fd: int) -> bool | None:
    """flock ``fd`` exclusively without waiting: True held, False held by another, None unsupported.

    flock is kept by the open file, not the process id: it works across PID
    namespaces (containers) on one kernel and, on Linux NFS clients, across hosts
    (emulated with NLM byte-range locks); the kernel drops it when its holder dies.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    except OSError as exc:
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            return False
        return None     # ENOLCK, EOPNOTSUPP, EINVAL: this file system has no locks
    return True


class _Vanished(Exception):
    """The new temporary folder was taken for abandoned by a concurrent cleaner: try another."""


def _make_temp_folder(out: Path) -> tuple[Path, int]:
    """Create ``<out>.detwave-tmp-<token>`` with its marker, locked; returns (folder, marker fd).

    A SIGKILL between the mkdir and the marker leaves an empty folder (or one holding only
    the unlocked partial marker), which a cleaner removes; a concurrent cleaner may thus
    remove this one in that instant too, and then another token is tried.
    """
    for _attempt in range(5):
        token = secrets.token_hex(16)
        tmp = out.with_name(out.name + _TMP_TAG + token)
        try:
            tmp.mkdir()
        except OSError as exc:
            if exc.errno == errno.ENAMETOOLONG:
                raise OutputError(out, f"the name is too long for the file system ({len(os.fsencode(out.name))} "
                                       f"bytes; detwave needs {len(os.fsencode(tmp.name))} for its temporary "
                                       "sibling): choose a shorter --out") from None
            raise OutputError(out, f"cannot write in {out.parent} ({exc.strerror})") from None
        try:
            return tmp, _mark_for_removal(tmp, out, fresh=True)
        except (_Vanished, FileNotFoundError):
            shutil.rmtree(tmp, ignore_errors=True)
        except OSError as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            raise OutputError(out, f"cannot write in {out.parent} ({exc.strerror})") from None
        except BaseException:   # SIGTERM (SystemExit) or Ctrl-C right after the mkdir
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    raise OutputError(out, f"cannot create a temporary folder in {out.parent}: it kept disappearing")


def _remove_if_unfinished(folder: Path) -> bool:
    """Remove a temporary folder its writer left before marking it (empty, or only the partial marker)."""
    partial = folder / (TMP_MARKER + ".partial")
    try:
        entries = os.listdir(folder)
    except OSError:
        return False
    if not set(entries) <= {partial.name}:
        return False
    if entries:
        try:
            fd = os.open(partial, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        except OSError:
            return False
        try:
            if not _try_lock(fd):
                return False        # its writer is marking it now
            with contextlib.suppress(OSError):
                os.unlink(partial)
        finally:
            os.close(fd)
    try:
        os.rmdir(folder)            # only ever removes an empty folder
    except OSError:
        return False
    return True


def _is_abandoned(folder: Path, token: str) -> tuple[bool, int | None]:
    """Whether ``folder`` is a temporary folder of ours whose writer is gone: (abandoned, locked fd)."""
    marker_path = folder / TMP_MARKER
    marker = read_marker(marker_path)
    if not marker or marker.get("kind") != _MARKER_KIND_TMP or marker.get("token") != token:
        return False, None          # not made by detwave (or not by this version): never touched
    try:
        fd = os.open(marker_path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return False, None
    locked = _try_lock(fd)
    if locked:
        return True, fd
    if locked is None:  # no locks on this file system: only a marker older than any run
        try:
            age = time.time() - os.fstat(fd).st_mtime
        except OSError:
            age = 0.0
        if age > STALE_WITHOUT_LOCK_S:
            return True, fd
    os.close(fd)
    return False, None


def remove_abandoned_siblings(out_dir: "str | os.PathLike[str]") -> list[Path]:
    """Remove the temporary folders of earlier runs on ``out_dir`` that were killed; returns them.

    Only a folder named ``<out>.detwave-tmp-<32 hex digits>`` that holds the
    ``.detwave-tmp`` marker written at its creation (with the same token) and
    whose lock no running process holds is removed; any other folder, whatever
    its name, is never touched. A previous result that a killed two-rename
    replacement had set aside in it is put back first if ``out_dir`` is missing.
    """
    out = Path(os.path.abspath(os.fspath(out_dir)))
    prefix = out.name + _TMP_TAG
    removed: list[Path] = []
    try:
        siblings = [p for p in out.parent.iterdir() if p.name.startswith(prefix)]
    except OSError:
        return removed
    for path in siblings:
        token = path.name[len(prefix):]
        if len(token) != 32 or any(c not in "0123456789abcdef" for c in token):
            continue
        if path.is_symlink() or not path.is_dir():
            continue
        if _remove_if_unfinished(path):
            removed.append(path)
            continue
        abandoned, fd = _is_abandoned(path, token)
        if not abandoned:
            continue
        try:
            previous = path / _PREVIOUS
            if previous.is_dir() and not previous.is_symlink() and not (out.exists() or out.is_symlink()):
                with contextlib.suppress(OSError):
                    os.rename(previous, out)
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
        finally:
            os.close(fd)
    return removed


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2). Returns False if unsupported."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    renameat2.restype = ctypes.c_int
    rc = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), os.fspath(a))


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_folder(out_dir: "str | os.PathLike[str]", force: bool = False,
                  protect: "Iterable[str | os.PathLike[str]]" = ()) -> Iterator[Path]:
    """Build a folder in a temporary sibling and rename it into place on success.

    Parameters
    ----------
    out_dir : path
        Final location of the folder. Missing parent folders are created.
    force : bool
        Replace an existing ``out_dir`` (only once the new one is complete).
    protect : iterable of paths
        Inputs that ``out_dir`` must not hold (see :func:`check_output_target`).

    Yields
    ------
    Path
        The temporary folder to write into.

    Raises
    ------
    OutputError
        As :func:`check_output_target`, or when the folder cannot be created.
    """
    protect = list(protect)
    out = Path(os.path.abspath(os.fspath(out_dir)))
    if out.parent.is_dir():
        remove_abandoned_siblings(out)      # before the check: it may put back a set-aside result
    out = check_output_target(out_dir, force, protect)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(out, f"cannot create its parent folder ({exc.strerror})") from None
    tmp: Path | None = None
    lock_fd: int | None = None
    committed = False
    try:
        # SIGTERM/SIGHUP/SIGINT wait while the folder is made and named here: a signal between
        # the mkdir and this frame knowing the folder would leave it behind (a held one acts,
        # as an exception inside this try, as soon as the folder is known)
        with _signals_deferred():
            tmp, lock_fd = _make_temp_folder(out)
        try:
            yield tmp
        except OSError as exc:
            if exc.errno not in (errno.ENOSPC, getattr(errno, "EDQUOT", -1)):
                raise
            raise _disk_full(exc, tmp, out) from None
        write_result_marker(tmp)
        _fsync_dir(tmp)
        # re-check: another process may have created out while we worked
        check_output_target(out, force, protect)
        if out.exists():
            committed = _replace(tmp, out)
        else:
            try:
                os.rename(tmp, out)
            except OSError as exc:
                raise OutputError(out, f"cannot be created ({exc.strerror})") from None
            committed = True
        with contextlib.suppress(OSError):
            os.unlink(out / TMP_MARKER)
        _fsync_dir(out.parent)
    finally:
        if tmp is not None and not committed:
            shutil.rmtree(tmp, ignore_errors=True)
        if lock_fd is not None:
            _release(lock_fd)


_STOP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP", "SIGINT") if hasattr(signal, n))


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGTERM/SIGHUP/SIGINT until the block ends, then act on the first as before.

    Python runs signal handlers in the main thread whatever thread the kernel chose,
    so a signal mask would not do; the handlers are swapped instead (main thread only).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous: dict[int, Callable] = {}
    for sig in _STOP_SIGNALS:
        with contextlib.suppress(ValueError, OSError):
            previous[sig] = signal.signal(sig, lambda signum, frame: pending.append(signum))
    try:
        yield
    finally:
        for sig, handler in previous.items():
            with contextlib.suppress(ValueError, OSError):
                signal.signal(sig, handler)
        if pending:
            handler = previous.get(pending[0])
            if callable(handler):
                handler(pending[0], None)       # raises SystemExit / KeyboardInterrupt here
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), pending[0])


def _disk_full(exc: OSError, tmp: Path, out: Path) -> ResourceError:
    """Which file filled the disk, how much of the result was written, how much is free."""
    written = 0
    for dirpath, _dirs, files in os.walk(tmp):
        for name in files:
            with contextlib.suppress(OSError):
                written += os.lstat(os.path.join(dirpath, name)).st_size
    try:
        free = f"{shutil.disk_usage(out.parent).free / 2**20:.1f} MiB"
    except OSError:
        free = "?"
    what = "no space left on the device" if exc.errno == errno.ENOSPC else "disk quota exceeded"
    where = exc.filename if exc.filename is not None else out
    return ResourceError(where, f"{what} while writing it: the result needs more than the "
                                f"{written / 2**20:.1f} MiB written so far and {free} are free in "
                                f"{out.parent}; nothing was replaced (the partial result is removed)")


def _replace(tmp: Path, out: Path) -> bool:
    """Put the complete ``tmp`` in place of the result ``out``; the previous one is removed."""
    if _exchange(tmp, out):
        # out is the new result; tmp now holds the previous one, unmarked: mark it (locked) so
        # that a run killed while removing it leaves a folder the next run may remove
        fd = None
        with contextlib.suppress(OSError):
            fd = _mark_for_removal(tmp, out)
        shutil.rmtree(tmp, ignore_errors=True)
        if fd is not None:
            _release(fd)
        return True
    # two renames: the previous result waits inside the (marked) temporary folder, so a kill
    # between them leaves no partial DIR and the next run puts the previous result back
    os.rename(out, tmp / _PREVIOUS)
    os.rename(tmp, out)
    shutil.rmtree(out / _PREVIOUS, ignore_errors=True)
    return True


#: the lock files this process holds open (closed in forked children: see _close_locks_in_child)
_LOCK_FDS: set[int] = set()


def _close_locks_in_child() -> None:
    # a forked child (a figure or measurement worker) shares the parent's open lock files; were it
    # to keep them, a SIGKILLed run's folder would look alive for as long as its workers linger.
    # Closing the child's copy does not release the parent's flock (only the last close does).
    for fd in list(_LOCK_FDS):
        with contextlib.suppress(OSError):
            os.close(fd)
    _LOCK_FDS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_locks_in_child)


def _release(fd: int) -> None:
    _LOCK_FDS.discard(fd)
    os.close(fd)


def _mark_for_removal(folder: Path, out: Path, *, fresh: bool = False) -> int:
    token = folder.name[len(out.name + _TMP_TAG):]
    partial = folder / (TMP_MARKER + ".partial")
    fd = os.open(partial, os.O_RDWR | os.O_CREAT | (os.O_EXCL if fresh else os.O_TRUNC), 0o644)
    _LOCK_FDS.add(fd)
    locked = _try_lock(fd)
    try:
        if fresh and locked is False:   # a cleaner holds it and is removing the folder
            raise _Vanished()
        info = {"kind": _MARKER_KIND_TMP, "token": token, "target": out.name, "locked": bool(locked),
                "created_unix": time.time()}
        os.write(fd, (json.dumps(info, ensure_ascii=True) + "\n").encode("ascii"))
        os.replace(partial, folder / TMP_MARKER)
    except BaseException:
        _release(fd)
        raise
    return fd


def atomic_write_bytes(path: "str | os.PathLike[str]", data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}{_TMP_TAG}{os.getpid()}-{secrets.token_hex(4)}")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: "str | os.PathLike[str]", text: str) -> None:
    """Write UTF-8 ``text`` (LF line ends) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


@contextlib.contextmanager
def terminate_as_exception() -> Iterator[None]:
    """Turn SIGTERM (and SIGHUP) into ``SystemExit`` while the block runs.

    Python's default for SIGTERM kills the process without running ``finally``
    blocks; raising instead lets :func:`atomic_folder` remove its temporary
    folder. Only the main thread can install handlers; elsewhere this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum, frame):  # noqa: ARG001
        raise SystemExit(128 + signum)

    previous: dict[int, Callable] = {}
    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is None:
            continue
        # outside the main thread (ValueError) or where the platform refuses (OSError) the
        # default handling stays: the atomic folder is still cleaned up by its own context
        with contextlib.suppress(ValueError, OSError):
            previous[sig] = signal.signal(sig, _raise)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            with contextlib.suppress(ValueError, OSError):
                signal.signal(sig, handler)
