"""Atomic result folders and files.

A result folder is built completely in a temporary sibling
``<DIR>.tmp-<pid>-<random>`` (same parent, hence same file system) and then
renamed into place. Replacing an existing result (``force=True``) swaps the two
folders with one ``renameat2(RENAME_EXCHANGE)`` call where the kernel offers
it, so at every instant ``DIR`` is either the previous complete result or the
new complete one; elsewhere it falls back to two renames, leaving at worst no
``DIR`` (never a partial one) if the process is killed between them.

On an exception, ``KeyboardInterrupt`` or ``SystemExit`` (which is what the
command line turns SIGTERM into) the temporary folder is removed. After a
SIGKILL the temporary folder stays behind; it is removed by the next run that
writes the same ``DIR`` once its owner process is gone.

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
import os
import secrets
import shutil
import signal
import threading
from pathlib import Path
from typing import Callable, Iterable, Iterator

from .errors import OutputError

__all__ = [
    "atomic_folder",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output_target",
    "terminate_as_exception",
]

_TMP_TAG = ".tmp-"
_OLD_TAG = ".old-"


RESULT_MARKERS = ("summary.json", "batch_summary.json")


def _is_replaceable_result(folder: Path) -> bool:
    """An empty folder, or one that a detwave run wrote (it holds a summary)."""
    try:
        next(folder.iterdir())
    except StopIteration:
        return True
    return any((folder / name).is_file() for name in RESULT_MARKERS)


def check_output_target(out_dir: "str | os.PathLike[str]", force: bool = False,
                        protect: "Iterable[str | os.PathLike[str]]" = ()) -> Path:
    """Check, without touching anything, that a result can be written to ``out_dir``.

    Parameters
    ----------
    out_dir : path
        The result folder to be created (or replaced with ``force``).
    force : bool
        Whether an existing ``out_dir`` may be replaced.
    protect : iterable of paths
        Inputs (recording, config, force trace): ``out_dir`` may be neither one
        of them nor a folder holding one, since replacing it would delete them.

    Returns
    -------
    Path
        ``out_dir`` as an absolute path.

    Raises
    ------
    OutputError
        ``out_dir`` exists and ``force`` is false, exists and is not a folder,
        holds an input, or its nearest existing parent is not a writable folder.
    """
    out = Path(os.path.abspath(os.fspath(out_dir)))
    real_out = Path(os.path.realpath(out))
    for item in protect:
        if item is None:
            continue
        inp = Path(os.path.realpath(os.path.abspath(os.fspath(item))))
        if inp == real_out or real_out in inp.parents:
            raise OutputError(out, f"holds the input {os.fspath(item)}; writing the result there would delete "
                                   "the data: choose another --out")
    if out.exists() or out.is_symlink():
        if not force:
            raise OutputError(out, "already exists; use --force to replace it (nothing was changed)")
        if not out.is_dir() or out.is_symlink():
            raise OutputError(out, "exists and is not a folder; it will not be replaced")
        if not _is_replaceable_result(out):
            raise OutputError(out, "exists and is not a detwave result (no summary.json or batch_summary.json); "
                                   "--force only replaces results: choose another --out (nothing was changed)")
    parent = out.parent
    while not parent.exists():
        if parent.parent == parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(out, f"cannot be created: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(out, f"cannot be created: {parent} is not writable")
    return out


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _remove_stale_siblings(out: Path) -> None:
    """Remove temporary folders of earlier runs on ``out`` whose process is gone."""
    try:
        siblings = list(out.parent.iterdir())
    except OSError:
        return
    for path in siblings:
        name = path.name
        for tag in (_TMP_TAG, _OLD_TAG):
            prefix = out.name + tag
            if not name.startswith(prefix):
                continue
            pid_text = name[len(prefix):].split("-", 1)[0]
            if pid_text.isdigit() and not _pid_alive(int(pid_text)) and path.is_dir():
                shutil.rmtree(path, ignore_errors=True)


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
    out = check_output_target(out_dir, force, protect)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(out, f"cannot create its parent folder ({exc.strerror})") from None
    _remove_stale_siblings(out)
    token = f"{os.getpid()}-{secrets.token_hex(4)}"
    tmp = out.with_name(out.name + _TMP_TAG + token)
    try:
        tmp.mkdir()
    except OSError as exc:
        raise OutputError(out, f"cannot write in {out.parent} ({exc.strerror})") from None
    committed = False
    try:
        yield tmp
        _fsync_dir(tmp)
        # re-check: another process may have created out while we worked
        check_output_target(out, force, protect)
        if out.exists():
            if _exchange(tmp, out):
                committed = True  # out is the new result, tmp now holds the old one
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                old = out.with_name(out.name + _OLD_TAG + token)
                os.rename(out, old)
                os.rename(tmp, out)
                committed = True
                shutil.rmtree(old, ignore_errors=True)
        else:
            try:
                os.rename(tmp, out)
            except OSError as exc:
                raise OutputError(out, f"cannot be created ({exc.strerror})") from None
            committed = True
        _fsync_dir(out.parent)
    finally:
        if not committed:
            shutil.rmtree(tmp, ignore_errors=True)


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
        try:
            previous[sig] = signal.signal(sig, _raise)
        except (ValueError, OSError):
            pass
    try:
        yield
    finally:
        for sig, handler in previous.items():
            with contextlib.suppress(ValueError, OSError):
                signal.signal(sig, handler)
