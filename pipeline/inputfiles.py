"""Reading the small text files a user names (``recording.toml``, a shear-force CSV), with limits.

A file named in a configuration may be anything the file system holds: a FIFO
(blocks forever), ``/dev/zero`` (never ends), ``/proc/self/environ`` (a
"regular" file of size 0 holding the environment). Only regular files outside
the kernel's pseudo file systems are read, and at most ``max_bytes`` of them:
anything else is refused with a :class:`pipeline.errors.ConfigError` naming the
file and never quoting its content.

Examples
--------
>>> import pathlib, tempfile
>>> p = pathlib.Path(tempfile.mkdtemp()) / "a.csv"
>>> _ = p.write_text("0,1\\n")
>>> read_regular_file(p, max_bytes=100, what="shear-force CSV")
b'0,1\\n'
"""
from __future__ import annotations

import errno
import os
import stat

from .errors import ConfigError

__all__ = ["read_regular_file", "PSEUDO_FILE_SYSTEMS", "input_root"]

#: folders of the kernel's pseudo files: never data, often secrets (the environment)
PSEUDO_FILE_SYSTEMS = ("/proc", "/sys", "/dev")


def _mib(n: int) -> str:
    return f"{n / 2**20:.3g} MiB" if n >= 2**20 else f"{n} bytes"


def read_regular_file(path: "str | os.PathLike[str]", *, max_bytes: int, what: str,
                      error: type = ConfigError) -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them.

    Parameters
    ----------
    path : path
        The file.
    max_bytes : int
        Larger files are refused (the limit is stated in docs/errors.md).
    what : str
        What the file should be, for the messages ("TOML file", "shear-force CSV").
    error : type
        The :class:`~pipeline.errors.DetwaveError` subclass to raise.

    Raises
    ------
    error
        Missing, a folder, a FIFO/device/socket, a file under /proc, /sys or
        /dev, larger than ``max_bytes``, or unreadable.
    """
    name = os.fspath(path)
    real = os.path.realpath(name)
    if any(real == root or real.startswith(root + os.sep) for root in PSEUDO_FILE_SYSTEMS) \
            and not real.startswith("/dev/shm/"):     # /dev/shm is an ordinary RAM disk
        raise error(name, f"is a kernel pseudo-file ({real}), not a {what}; detwave does not read "
                          f"{', '.join(PSEUDO_FILE_SYSTEMS)}")
    try:
        # O_NONBLOCK: opening a FIFO without a writer would otherwise wait forever
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise error(name, f"{what} not found") from None
    except IsADirectoryError:
        raise error(name, f"is a folder, not a {what}") from None
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise error(name, "the name is too long for the file system") from None
        raise error(name, f"cannot be read ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise error(name, f"is a folder, not a {what}")
        if not stat.S_ISREG(st.st_mode):
            kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode) else
                    "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else
                    "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
            raise error(name, f"is {kind}, not a {what}; detwave reads regular files only")
        if st.st_size > max_bytes:
            raise error(name, f"is {_mib(st.st_size)}, more than the {_mib(max_bytes)} a {what} "
                              "may have")
        chunks, total = [], 0
        while total <= max_bytes:
            block = os.read(fd, min(1 << 20, max_bytes + 1 - total))
            if not block:
                break
            chunks.append(block)
            total += len(block)
    except OSError as exc:
        raise error(name, f"cannot be read ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if total > max_bytes:   # grew while read
        raise error(name, f"is more than the {_mib(max_bytes)} a {what} may have")
    return b"".join(chunks)


def input_root(path: str) -> str:
    """The recording's path without a glob pattern (its folder, for ``folder/*.tif``)."""
    if any(ch in os.path.basename(path) for ch in "*?["):
        return os.path.dirname(path) or "."
    return path
