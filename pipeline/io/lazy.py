"""A :class:`~pipeline.io.recording.Recording` seen as a 3-D array, for dask.

:meth:`Recording.to_dask` wraps a :class:`FrameArray` in
:func:`dask.array.from_array`: dask's getter indexes it chunk by chunk, and each
index reads only the selected frames, and only the rows covering the row
selection, through :meth:`Recording.rows` (the reader every format shares).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ParameterError

__all__ = ["FrameArray", "to_dask"]


class FrameArray:
    """``shape``, ``dtype``, ``ndim`` and ``__getitem__`` over a recording's frames.

    ``__getitem__`` takes what numpy basic indexing and dask's getter pass: per
    axis an int, a slice or a 1-D index list (frames, rows, columns).

    Examples
    --------
    >>> import numpy as np, tifffile, tempfile, os
    >>> from pipeline.io import open_recording
    >>> f = os.path.join(tempfile.mkdtemp(), "stack.tif")
    >>> tifffile.imwrite(f, np.arange(6 * 8 * 5, dtype=np.uint16).reshape(6, 8, 5))
    >>> rec = open_recording(f)
    >>> a = FrameArray(rec)
    >>> before = rec.bytes_read
    >>> a[4, 2:4].shape, rec.bytes_read - before     # one frame, 2 rows x 5 pixels x 2 bytes
    ((2, 5), 20)
    """

    ndim = 3

    def __init__(self, rec: Any):
        self.rec = rec
        self.shape = tuple(rec.shape)
        self.dtype = rec.dtype

    def __getitem__(self, key: Any) -> np.ndarray:
        key = key if isinstance(key, tuple) else (key,)
        if len(key) > 3 or any(k is Ellipsis or k is None for k in key):
            raise IndexError(f"index the frames as [frames, rows, columns], not {key!r}")
        fk, rk, ck = key + (slice(None),) * (3 - len(key))
        n, h, w = self.shape
        single = isinstance(fk, (int, np.integer))
        n_sel = 1 if single else len(np.arange(n)[fk])
        if isinstance(rk, slice) and (rk.step or 1) == 1:
            r0, r1, _ = rk.indices(h)
            post: Any = slice(None)
        else:       # a row, a strided slice or a list: read the rows covering it, then pick
            rows = np.arange(h)[rk]
            r0, r1 = (int(rows.min()), int(rows.max()) + 1) if rows.size else (0, 0)
            post = rows - r0
        if r1 > r0 and n_sel:
            block = self.rec.rows(r0, r1, fk)
        else:
            block = np.empty((n_sel, max(r1 - r0, 0), w), self.dtype)
        out = block[:, post][..., ck]
        return out[0] if single else out


def to_dask(rec, *, frames_per_chunk: int = 1):
    """The frames as a lazy dask array, ``(n, h, w)``, read through the recording ``rec``.

    Nothing is read until a chunk is computed; a chunk reads only its own
    frames (and, when dask fuses a slice into the read, only the rows asked
    for), with the same reader as ``rec[i]``, so every format gives the same
    pixels. napari shows one frame at a time, hence one frame per chunk by default.

    Parameters
    ----------
    frames_per_chunk : int
        Frames per chunk (the last chunk may be shorter).

    Returns
    -------
    dask.array.Array
        ``dtype`` and ``shape`` of the recording.

    Raises
    ------
    ModuleNotFoundError
        dask is not installed (``pip install 'detwave[dask]'``).

    Examples
    --------
    >>> import numpy as np, tifffile, tempfile, os
    >>> from pipeline.io import open_recording
    >>> f = os.path.join(tempfile.mkdtemp(), "stack.tif")
    >>> tifffile.imwrite(f, np.arange(6 * 8 * 5, dtype=np.uint16).reshape(6, 8, 5))
    >>> rec = open_recording(f)
    >>> lazy = to_dask(rec, frames_per_chunk=2)
    >>> lazy.chunks[0], rec.pages_touched
    ((2, 2, 2), 0)
    >>> part = lazy[2:4].compute()            # one chunk: frames 2 and 3 only
    >>> rec.pages_touched, bool((part == rec[2:4]).all())
    (2, True)
    """
    if not isinstance(frames_per_chunk, (int, np.integer)) or frames_per_chunk < 1:
        raise ParameterError("frames_per_chunk", f"must be a positive integer, not {frames_per_chunk!r}")
    try:
        import dask.array as da
    except ModuleNotFoundError as exc:
        raise ModuleNotFoundError("Recording.to_dask needs dask: pip install 'detwave[dask]'",
                                  name=exc.name) from None
        # name=False: a random graph name; the default would tokenize (hash) the source object
    return da.from_array(FrameArray(rec), chunks=(int(frames_per_chunk), *rec.shape[1:]),
                         name=False, lock=False, asarray=True, meta=np.empty((0, 0, 0), rec.dtype))
