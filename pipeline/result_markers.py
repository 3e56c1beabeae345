"""The marker of a finished result, and whether a folder may be written or replaced.

A finished result holds ``.detwave-result``: its id and the SHA-256 of its
``summary.json`` (or ``batch_summary.json``). ``--force`` replaces only an empty
folder or one whose marker agrees with its summary (:func:`result_marker_problem`);
:func:`check_output_target` says, before a long analysis and without touching
anything, whether a result can be written to a folder. The folder itself is
written by :mod:`pipeline.atomic`.

Examples
--------
>>> import pathlib, tempfile
>>> root = pathlib.Path(tempfile.mkdtemp())
>>> _ = (root / "summary.json").write_text("{}")
>>> result_marker_problem(root)[:27]
'is not a detwave result: it'
>>> _ = write_result_marker(root)
>>> result_marker_problem(root) is None
True
"""
from __future__ import annotations

import hashlib
import json
import os
import secrets
import stat
from pathlib import Path
from typing import Iterable

from .errors import OutputError, escape_for_message

__all__ = ["RESULT_MARKER", "RESULT_MARKERS", "read_marker", "write_result_marker", "result_marker_problem",
           "check_output_target"]

#: inside a finished result: its id and the hashes of its summary files
RESULT_MARKER = ".detwave-result"
_MARKER_KIND_RESULT = "detwave result"
#: the summary files a result marker may name
RESULT_MARKERS = ("summary.json", "batch_summary.json")
_MARKER_MAX_BYTES = 64 * 1024


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_marker(path: Path) -> dict | None:
    """A marker file's JSON (a regular file, not a link, small), or None."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        data = os.read(fd, _MARKER_MAX_BYTES + 1)
    except OSError:
        return None
    finally:
        os.close(fd)
    if len(data) > _MARKER_MAX_BYTES:
        return None
    try:
        value = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def write_result_marker(folder: "str | os.PathLike[str]", result_id: str | None = None) -> str:
    """Mark ``folder`` as a finished detwave result; returns its id.

    The marker ``.detwave-result`` holds the id and the SHA-256 of the summary
    files present (``summary.json``, ``batch_summary.json``): a later ``--force``
    replaces the folder only while they agree (:func:`result_marker_problem`).
    """
    folder = Path(folder)
    result_id = result_id or secrets.token_hex(16)
    files = {name: _sha256(folder / name) for name in RESULT_MARKERS if (folder / name).is_file()}
    text = json.dumps({"kind": _MARKER_KIND_RESULT, "id": result_id, "files": files}, indent=1) + "\n"
    (folder / RESULT_MARKER).write_text(text, encoding="utf-8")
    return result_id


def _names_found(folder: Path, limit: int = 4) -> str:
    try:
        names = sorted(p.name + ("/" if p.is_dir() else "") for p in folder.iterdir())
    except OSError:
        return "?"
    shown = ", ".join(escape_for_message(n, limit=40) for n in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def result_marker_problem(folder: "str | os.PathLike[str]") -> str | None:
    """Why ``folder`` may not be replaced by ``--force`` (None: an empty folder or a detwave result).

    A detwave result holds a ``.detwave-result`` marker naming the SHA-256 of its
    summary file(s), which must still agree. A folder that merely holds a file
    called ``summary.json`` is not a result.
    """
    folder = Path(folder)
    try:
        first = next(folder.iterdir(), None)
    except OSError as exc:
        return f"cannot be listed ({exc.strerror})"
    if first is None:
        return None
    marker = read_marker(folder / RESULT_MARKER)
    found = _names_found(folder)
    if marker is None or marker.get("kind") != _MARKER_KIND_RESULT or not isinstance(marker.get("files"), dict):
        return (f"is not a detwave result: it holds {found} but no valid {RESULT_MARKER} marker "
                "(results written before detwave had this marker have none: remove such a folder yourself)")
    files = marker["files"]
    if not files:
        return f"is not a detwave result: its {RESULT_MARKER} names no summary file (it holds {found})"
    for name, digest in files.items():
        if name not in RESULT_MARKERS:
            return f"is not a detwave result: its {RESULT_MARKER} names {escape_for_message(str(name))}"
        path = folder / name
        if path.is_symlink() or not path.is_file():
            return f"is not a detwave result: {name} named by its {RESULT_MARKER} is missing (it holds {found})"
        if _sha256(path) != digest:
            return (f"has a {RESULT_MARKER} marker but {name} was changed after detwave wrote it; "
                    "it is not replaced (remove it yourself if it is no longer needed)")
    return None


def check_output_target(out_dir: "str | os.PathLike[str]", force: bool = False,
                        protect: "Iterable[str | os.PathLike[str]]" = ()) -> Path:
    """Check, without touching anything, that a result can be written to ``out_dir``.

    Parameters
    ----------
    out_dir : path
        The result folder to be created (or replaced with ``force``).
    force : bool
        Whether an existing ``out_dir`` may be replaced: only an empty folder or
        a detwave result (see :func:`result_marker_problem`).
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
        is not a detwave result, holds an input, or its nearest existing parent
        is not a writable folder.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> check_output_target(root / "new") == root / "new"
    True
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
        problem = result_marker_problem(out)
        if problem is not None:
            raise OutputError(out, f"{problem}; --force only replaces detwave results: choose another --out "
                                   "(nothing was changed)")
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
