"""PCO ``.b16`` files: one frame per file behind a small binary header.

Header layout (little-endian int32):

====== =============================================
offset content
====== =============================================
0      magic ``b"PCO-"``
4      file size in bytes
8      header length = offset of the first pixel
12     width (pixels per row)
16     height (rows)
====== =============================================

The pixels follow as little-endian ``uint16`` rows. :func:`scan_b16` checks
every field against the file itself before anything is read. The PCO camera
manuals (file-format appendix) define the rest: byte 20 is -1 when an extended
header follows (colour mode, black/white LUT min, max, lin/log at 24-39, then
colour LUT settings), and a variable ASCII comment may follow; the header
length counts header and comment. Those are read by
:func:`pipeline.io.camera.b16_camera_metadata`, for information only.

Trailing bytes after the pixels (some writers pad files to a block size) are
accepted with a :class:`~pipeline.errors.DetwaveWarning` when the header's
width, height and header length fit the file; a file shorter than its header
or its pixels is refused.
"""
from __future__ import annotations

import os
import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DetwaveWarning, RecordingError
from .camera import b16_camera_metadata
from .formats import B16_MAGIC
from .recording import Recording

__all__ = ["B16_MAGIC", "B16Info", "scan_b16", "is_b16", "trailing_warning", "B16Recording"]

_MIN_HEADER = 20
_MAX_SIDE = 1 << 16  # no camera has a side longer than 65536 pixels
B16_DTYPE = np.dtype("<u2")


@dataclass(frozen=True)
class B16Info:
    """The checked header of one ``.b16`` file."""

    path: Path
    width: int
    height: int
    header_length: int
    file_size: int
    camera: dict = field(default_factory=dict)
    trailing_bytes: int = 0


def is_b16(path: "str | os.PathLike[str]") -> bool:
    """Whether the file starts with the ``PCO-`` magic."""
    try:
        with open(path, "rb") as fh:
            return fh.read(4) == B16_MAGIC
    except OSError:
        return False


def scan_b16(path: "str | os.PathLike[str]", *, camera: bool = True, warn: bool = True) -> B16Info:
    """Read and check the header of one ``.b16`` file.

    ``camera=False`` skips the header's comment and LUT fields (only the first
    file of a sequence needs them); ``warn=False`` leaves the warning about
    trailing bytes to the caller (a sequence warns once).

    Raises
    ------
    RecordingError
        Bad magic, a file-size field larger than the file (truncated), a header
        length before the end of the header fields or past the end of the file,
        a zero or huge width/height, or pixels that do not fit.

    Warns
    -----
    DetwaveWarning
        The file holds bytes after its pixels (``trailing_bytes``).
    """
    p = Path(path)
    try:
        size = os.path.getsize(p)
        with open(p, "rb") as fh:
            head = fh.read(_MIN_HEADER)
    except OSError as exc:
        raise RecordingError(p, f"cannot be read: {exc.strerror or exc}") from None
    if size == 0:
        raise RecordingError(p, "is an empty file (0 bytes)")
    if head[:4] != B16_MAGIC:
        raise RecordingError(p, f"is not a PCO .b16 file (starts with {head[:4]!r}, not b'PCO-')")
    if len(head) < _MIN_HEADER:
        raise RecordingError(p, f"is truncated: {size} bytes, shorter than the {_MIN_HEADER}-byte .b16 header")
    file_size, header_len, width, height = struct.unpack("<4i", head[4:20])
    if file_size > size:
        raise RecordingError(p, f"is truncated: its header says {file_size} bytes, the file has {size}")
    if header_len < _MIN_HEADER or header_len > size:
        raise RecordingError(p, f"has an inconsistent header: header length {header_len} is not within "
                             f"[{_MIN_HEADER}, file size {size}]")
    for name, v in (("width", width), ("height", height)):
        if not 1 <= v <= _MAX_SIDE:
            raise RecordingError(p, f"has an inconsistent header: {name} {v} is not within [1, {_MAX_SIDE}]")
    need = header_len + width * height * B16_DTYPE.itemsize
    if need > size:
        raise RecordingError(p, f"is truncated: {width}x{height} pixels after a {header_len}-byte header need "
                             f"{need} bytes, the file has {size}")
    if file_size < need:
        raise RecordingError(p, f"is inconsistent: its header says {file_size} bytes, but {width}x{height} "
                             f"pixels after a {header_len}-byte header need {need}")
    trailing = size - need
    if trailing and warn:
        warnings.warn(trailing_warning(p, trailing, 1), DetwaveWarning, stacklevel=2)
    cam: dict = {}
    if camera:
        try:
            with open(p, "rb") as fh:
                cam = b16_camera_metadata(fh.read(min(header_len, 1 << 16)))
        except OSError as exc:
            raise RecordingError(p, f"cannot be read: {exc.strerror or exc}") from None
    return B16Info(p, width, height, header_len, size, cam, trailing)


def trailing_warning(p: Path, trailing: int, n_files: int) -> str:
    """The one-line warning for ``.b16`` files padded after their pixels."""
    where = f"{p}" if n_files == 1 else f"{p} and {n_files - 1} other .b16 file(s)"
    return (f"{where}: {trailing} bytes after the pixels (padding?) are ignored; the header's width, height "
            "and header length fit the file: check that the frames look right")


class B16Recording(Recording):
    """One or several ``.b16`` files (one frame each), memory-mapped."""

    format = "b16"
