"""Reading recordings: multi-page TIFF/BigTIFF/ImageJ, numbered sequences, PCO ``.pcoraw`` and ``.b16``.

The one entry point is :func:`open_recording`; it returns a lazy
:class:`Recording` that reads frames, or bands of rows, only when asked, decodes
PCO binary timestamps and resolves the physical metadata (with the source of
every value), including what the camera wrote (:mod:`pipeline.io.camera`).
The formats are listed once, in :data:`pipeline.io.formats.FORMATS`. See
``docs/architecture.md`` for the contract.

Errors (all one line, naming the file; see :mod:`pipeline.errors`):

* :class:`~pipeline.errors.RecordingError`: the path does not exist; an empty
  folder; a folder with no ``.tif/.tiff/.pcoraw/.b16`` file, with both TIFF and
  ``.b16`` files, or with files of several recordings; a glob matching
  nothing; a file that is neither TIFF nor ``.b16``; an empty (0-byte) file;
  a truncated or corrupt TIFF (IFD chain or pixel data past the end, fewer
  frames than its ImageJ header announces, a strip that does not decode at
  read time); frames of a sequence that differ in shape or dtype from the
  first file's; RGB / multi-sample / float / bool pixels ("detwave reads
  single-channel integer frames"); a hyperstack with more than one
  non-spatial axis; several image series or pages that differ in shape or
  dtype (the page is named); a compression tifffile does not know (e.g. PCO's
  proprietary one: the message says how to export instead); a ``.b16`` with a
  bad magic, a file-size field above the file's size or below what its pixels
  need, a header length outside [20, file size], a width or height outside
  [1, 65536], or pixels that do not fit; a file that shrinks or disappears
  after opening.

Warnings (:class:`~pipeline.errors.DetwaveWarning`, one line): a ``.b16``
with bytes after its pixels (read); PCO timestamps that go backwards, never
advance, or whose counter jumps further than the clock (not trusted there).
* :class:`~pipeline.errors.ConfigError`: a malformed ``recording.toml``
  (see :mod:`pipeline.config`).
* :class:`~pipeline.errors.MetadataError`: a bit depth (argument or sidecar)
  beyond the pixel container; :meth:`Recording.require` of a quantity nobody gave.
* :class:`~pipeline.errors.ParameterError`: an argument that is not a positive,
  finite, plausible number; a bad row band in :meth:`Recording.rows`.
"""
from __future__ import annotations

import os
from pathlib import Path

from ..config import config_to_si, find_sidecar, load_config
from ..errors import ConfigError, MetadataError, RecordingError
from .b16 import B16Recording, scan_b16
from .formats import FORMATS, Format
from .metadata import Metadata, check_argument
from .recording import Recording
from .sequence import TiffSequence, discover, open_sequence
from .tiffstack import TiffStack, open_tiff_stack
from .timestamps import (
    N_TIMESTAMP_PIXELS,
    Timestamp,
    decode_timestamp,
    decode_timestamps,
    dropped_from_counters,
    find_timestamp_shift,
    frame_interval_from_timestamps,
)

__all__ = [
    "open_recording",
    "Recording",
    "TiffStack",
    "TiffSequence",
    "B16Recording",
    "Metadata",
    "Timestamp",
    "N_TIMESTAMP_PIXELS",
    "decode_timestamp",
    "decode_timestamps",
    "find_timestamp_shift",
    "frame_interval_from_timestamps",
    "dropped_from_counters",
    "scan_b16",
    "FORMATS",
    "Format",
    "RecordingError",
    "MetadataError",
    "ConfigError",
]


def open_recording(
    path: "str | os.PathLike[str]",
    *,
    pixel_size_m: float | None = None,
    frame_interval_s: float | None = None,
    bit_depth: int | None = None,
    sidecar: "bool | str | os.PathLike[str]" = True,
    progress: bool = False,
) -> Recording:
    """Open a recording lazily.

    Parameters
    ----------
    path : str or path-like
        A multi-page TIFF/BigTIFF/ImageJ file; a folder holding exactly one
        such file; a PCO ``.pcoraw`` file (a BigTIFF); a folder, glob pattern
        or first file of a numbered sequence of TIFF files (``name_000001.tif``
        ...); a folder or first file of ``.b16`` files; a single ``.b16`` file.
    pixel_size_m, frame_interval_s, bit_depth : optional
        Override everything else (source ``"argument"``).
    sidecar : bool or path
        True: use the ``recording.toml`` next to the data if there is one
        (:func:`pipeline.config.find_sidecar`); False: ignore it; a path: use that file.
    progress : bool
        Show a progress bar while checking the headers of a long sequence.

    Returns
    -------
    Recording

    Raises
    ------
    RecordingError
        Missing path, empty folder, unknown format, truncated file, frames of
        different shapes or dtypes, RGB or float frames, inconsistent ``.b16`` header.
    ConfigError
        The sidecar ``recording.toml`` is malformed.
    ParameterError
        An argument is not a positive finite plausible number.

    Examples
    --------
    >>> import numpy as np, tifffile, tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> for k in range(3):
    ...     tifffile.imwrite(os.path.join(d, f"run_{k + 1:06d}.tif"), np.full((4, 6), k, np.uint16))
    >>> rec = open_recording(d, pixel_size_m=2e-6)
    >>> rec.format, rec.shape, int(rec[-1][0, 0])
    ('tiff-sequence', (3, 4, 6), 2)
    >>> rec.metadata.pixel_size_m, rec.metadata.sources["pixel_size_m"]
    (2e-06, 'argument')
    """
    for name, value in (("pixel_size_m", pixel_size_m), ("frame_interval_s", frame_interval_s),
                        ("bit_depth", bit_depth)):
        check_argument(name, value)  # before scanning thousands of headers
    found = discover(path)
    sidecar_path: Path | None
    if sidecar is True:
        sidecar_path = find_sidecar(path if found.single or Path(path).is_dir() else found.files[0])
    elif sidecar is False or sidecar is None:
        sidecar_path = None
    else:
        sidecar_path = Path(sidecar)
    sidecar_si = config_to_si(load_config(sidecar_path)) if sidecar_path is not None else {}
    options = {
        "pixel_size_m": pixel_size_m,
        "frame_interval_s": frame_interval_s,
        "bit_depth": bit_depth,
        "sidecar_path": None if sidecar_path is None else str(sidecar_path),
        "sidecar_si": sidecar_si,
    }
    if found.kind == "tiff" and found.single:
        return open_tiff_stack(found.files[0], path=path, options=options)
    return open_sequence(found, path=path, options=options, progress=progress)
