"""The lazy :class:`Recording`: frames on disk, read only when and where asked.

Every format (multi-page TIFF, numbered sequence, ``.b16``) is reduced at open
time to a *frame table*: for frame ``i``, the file it lives in and either the
byte offset of its uncompressed, contiguous pixels or the TIFF page to decode
strip by strip. All reading, slicing, row bands, timestamps and metadata
resolution live here, once.

Uncompressed pixels are read with positioned reads (``os.preadv``) of exactly
the bytes of the requested rows, after telling the kernel which ranges are
coming (``posix_fadvise(WILLNEED)``) so it fetches them in parallel. We
measured this against a read-only ``numpy.memmap`` of the same byte ranges
(``scripts/bench_io.py``): on a cold cache the memory map was 5-20x slower
in our runs, because every page fault waits for its own read-around; on a warm
cache the two are within a factor 1.5; the results are identical.
"""
from __future__ import annotations

import contextlib
import os
import threading
import warnings
import weakref
from collections import OrderedDict
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from ..errors import DetwaveWarning, MetadataError, ParameterError, RecordingError
from . import timestamps as _ts
from .metadata import HOW_TO_SUPPLY, Metadata, bit_depth_from_max, check_argument
from .tifflog import quiet_tifffile

__all__ = ["Recording", "SINGLE_CHANNEL_ONLY"]

SINGLE_CHANNEL_ONLY = "detwave reads single-channel integer frames"
TIMESTAMP_PROBE_FRAMES = 3  # frames tried when looking for a PCO timestamp

_MAX_FDS = 32

#: every open Recording, so that a forked child reopens their files (see _forget_inherited_handles)
_LIVE: "weakref.WeakSet[Recording]" = weakref.WeakSet()


def _after_fork_in_child() -> None:
    for rec in list(_LIVE):
        rec._forget_inherited_handles()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)
_PREFETCH_BYTES = 64 << 20  # announce at most this much ahead to the kernel
_HAS_PREADV = hasattr(os, "preadv")
_HAS_FADVISE = hasattr(os, "posix_fadvise")
_MAX_TIFFS = 4


def check_frame_dtype(where: "str | os.PathLike[str]", dtype: np.dtype, what: str = "frames") -> np.dtype:
    """Refuse anything but integer pixels (float, bool, complex...)."""
    dt = np.dtype(dtype)
    if dt.kind not in "ui" or dt.itemsize > 4:
        raise RecordingError(where, f"{what} are {dt.name}; {SINGLE_CHANNEL_ONLY}")
    return dt


class Recording:
    """A recording opened lazily; use :func:`pipeline.io.open_recording` to get one.

    Attributes
    ----------
    path : Path
        What was opened (file, folder or glob pattern).
    files : list of Path
        The files holding the frames, in frame order.
    format : str
        ``"tiff-stack"``, ``"tiff-sequence"`` or ``"b16"``.
    shape : tuple
        ``(n_frames, height, width)``.
    dtype : numpy.dtype
        Pixel type (native byte order) of the returned arrays.
    bytes_read : int
        Pixel bytes read from disk so far (decoded strips count whole).
    pages_touched : int
        Frame reads so far (one per frame per call of a read method).
    numbering_gaps : list of (after_index, n_missing)
        Missing numbers in a file sequence's names.

    Notes
    -----
    A Recording pickles by its frame table and reopens its files lazily, so it
    can be sent to dask workers. Files are opened read-only; nothing is ever
    written next to the data.
    """

    format = "unknown"

    def __init__(
        self,
        path: "str | os.PathLike[str]",
        files: Sequence["str | os.PathLike[str]"],
        *,
        shape: tuple[int, int],
        raw_dtype: np.dtype,
        file_index: np.ndarray,
        offsets: np.ndarray,
        pages: np.ndarray | None = None,
        frame_numbers: np.ndarray | None = None,
        tag_metadata: dict | None = None,
        options: dict | None = None,
        strips: dict | None = None,
        camera: dict | None = None,
    ):
        self.path = Path(path)
        self.files = [Path(f) for f in files]
        self._h, self._w = int(shape[0]), int(shape[1])
        self._raw_dtype = np.dtype(raw_dtype)
        self.dtype = self._raw_dtype.newbyteorder("=")
        self._file_index = np.asarray(file_index, dtype=np.int32)
        self._offsets = np.asarray(offsets, dtype=np.int64)
        n = len(self._file_index)
        self._pages = np.zeros(n, np.int32) if pages is None else np.asarray(pages, dtype=np.int32)
        self._frame_numbers = None if frame_numbers is None else np.asarray(frame_numbers, dtype=np.int64)
        self._tag_metadata = dict(tag_metadata or {})
        self._strips = dict(strips or {})
        self._camera = dict(camera or {})
        opts = dict(options or {})
        self._args = {k: check_argument(k, opts.get(k)) for k in ("pixel_size_m", "frame_interval_s", "bit_depth")}
        self._sidecar_path = opts.get("sidecar_path")
        self._sidecar_si = dict(opts.get("sidecar_si") or {})
        self._frame_bytes = self._h * self._w * self._raw_dtype.itemsize
        self._native = self._raw_dtype == self.dtype
        bits = self.dtype.itemsize * 8
        for origin, bd in (("argument", self._args["bit_depth"]), ("recording.toml", self._sidecar_si.get("bit_depth"))):
            if bd is not None and bd > bits:
                raise MetadataError(self.path, f"bit depth {bd} (from the {origin}) exceeds the {bits}-bit "
                                    f"{self.dtype.name} pixels of the data")
        self.numbering_gaps: list[tuple[int, int]] = []
        if self._frame_numbers is not None and n > 1:
            d = np.diff(self._frame_numbers)
            self.numbering_gaps = [(int(i), int(d[i] - 1)) for i in np.flatnonzero(d > 1)]
        self._init_runtime()
        self.bytes_read = 0
        self.pages_touched = 0
        self._metadata: Metadata | None = None
        self._ts_shift: int | None = None
        if n == 0:
            raise RecordingError(self.path, "holds no frames")
        self._detect_timestamps()

    # ------------------------------------------------------------------ runtime state
    def _init_runtime(self) -> None:
        self._lock = threading.RLock()
        self._fds: OrderedDict[int, int] = OrderedDict()
        self._tiffs: OrderedDict[int, Any] = OrderedDict()
        _LIVE.add(self)

    def _forget_inherited_handles(self) -> None:
        """In a forked child: drop the parent's handles (a TIFF handle's file offset is
        shared with the parent, so seek + read would race with it) and reopen on demand."""
        for fd in self._fds.values():
            try:
                os.close(fd)    # the child's copy only
            except OSError:  # pragma: no cover - already closed: nothing left to release
                pass
        self._init_runtime()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for key in ("_lock", "_fds", "_tiffs"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._init_runtime()

    def close(self) -> None:
        """Release file handles (reading again reopens them)."""
        with self._lock:
            for tif in self._tiffs.values():
                try:
                    tif.close()
                except Exception:  # pragma: no cover - closing must not fail
                    pass
            self._tiffs.clear()
            for fd in self._fds.values():
                try:
                    os.close(fd)
                except OSError:  # pragma: no cover
                    pass
            self._fds.clear()

    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    def __repr__(self) -> str:
        n, h, w = self.shape
        return f"<{type(self).__name__} {self.format} '{self.path}' {n}x{h}x{w} {self.dtype.name}>"

    # ------------------------------------------------------------------ shape
    def __len__(self) -> int:
        return len(self._file_index)

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(n_frames, height, width)``."""
        return (len(self), self._h, self._w)

    @property
    def valid_mask(self) -> np.ndarray:
        """(h, w) bool: False on the PCO timestamp pixels, True elsewhere."""
        return _ts.timestamp_mask((self._h, self._w), self._ts_shift is not None)

    # ------------------------------------------------------------------ low-level reading
    def _where(self, i: int) -> Path:
        return self.files[int(self._file_index[i])]

    def _fd(self, fi: int) -> int:
        with self._lock:
            fd = self._fds.get(fi)
            if fd is not None:
                self._fds.move_to_end(fi)
                return fd
            f = self.files[fi]
            try:
                fd = os.open(f, os.O_RDONLY | getattr(os, "O_BINARY", 0))
            except FileNotFoundError:
                raise RecordingError(f, "file disappeared after the recording was opened") from None
            except OSError as exc:
                raise RecordingError(f, f"cannot be opened: {exc.strerror or exc}") from None
            self._fds[fi] = fd
            if len(self._fds) > _MAX_FDS:
                os.close(self._fds.popitem(last=False)[1])
            return fd

    def _band_range(self, i: int, r0: int, r1: int) -> tuple[int, int]:
        row_bytes = self._w * self._raw_dtype.itemsize
        start = int(self._offsets[i]) + r0 * row_bytes
        return start, (r1 - r0) * row_bytes

    def _prefetch(self, idx: np.ndarray, r0: int, r1: int) -> None:
        """Tell the kernel which byte ranges will be read, so it reads them concurrently."""
        if not _HAS_FADVISE or len(idx) < 2 or len(self.files) > _MAX_FDS:
            return  # (a long sequence reads one small range per file: nothing to overlap)
        for i in idx:
            if self._offsets[i] < 0:
                continue
            start, nbytes = self._band_range(int(i), r0, r1)
            try:
                os.posix_fadvise(self._fd(int(self._file_index[i])), start, nbytes, os.POSIX_FADV_WILLNEED)
            except OSError:  # a hint only
                return

    def _tiff(self, fi: int):
        import tifffile

        with self._lock:
            tif = self._tiffs.get(fi)
            if tif is not None:
                self._tiffs.move_to_end(fi)
                return tif
            f = self.files[fi]
            try:
                tif = tifffile.TiffFile(f)
            except FileNotFoundError:
                raise RecordingError(f, "file disappeared after the recording was opened") from None
            except Exception as exc:
                raise RecordingError(f, f"cannot be reopened as TIFF: {exc}") from None
            self._tiffs[fi] = tif
            if len(self._tiffs) > _MAX_TIFFS:
                self._tiffs.popitem(last=False)[1].close()
            return tif

    def _count(self, nbytes: int, frames: int) -> None:
        with self._lock:
            self.bytes_read += int(nbytes)
            self.pages_touched += int(frames)

    def _read_raw_into(self, i: int, r0: int, r1: int, out: np.ndarray) -> None:
        """Read rows r0:r1 of raw frame i into ``out`` (C-contiguous, (r1 - r0, w), native dtype)."""
        fi = int(self._file_index[i])
        start, nbytes = self._band_range(i, r0, r1)
        buf = out if self._native else np.empty(out.shape, dtype=self._raw_dtype)
        mv = memoryview(buf).cast("B")
        # With more files than cached descriptors another thread may evict (close) this
        # descriptor mid-read, so multi-file recordings read under the lock; one file never evicts.
        guard = self._lock if (len(self.files) > _MAX_FDS or not _HAS_PREADV) else contextlib.nullcontext()
        try:
            with guard:
                fd = self._fd(fi)
                if _HAS_PREADV:
                    got = os.preadv(fd, [mv], start)
                else:  # Windows: no positioned reads; seek + read under the lock
                    os.lseek(fd, start, os.SEEK_SET)
                    data = os.read(fd, nbytes)
                    got = len(data)
                    mv[:got] = data
        except OSError as exc:
            raise RecordingError(self.files[fi], f"cannot read frame {i}: {exc.strerror or exc}") from None
        if got < nbytes:
            raise RecordingError(self.files[fi], f"is truncated: frame {i} needs bytes up to {start + nbytes}, "
                                 f"the file ends at {start + got}")
        if not self._native:
            out[...] = buf
        self._count(nbytes, 1)

    def _read_raw(self, i: int, r0: int, r1: int) -> np.ndarray:
        out = np.empty((r1 - r0, self._w), dtype=self.dtype)
        self._read_raw_into(i, r0, r1, out)
        return out

    def _read_decoded(self, i: int, r0: int, r1: int) -> np.ndarray:
        fi = int(self._file_index[i])
        f = self.files[fi]

        def failed(exc: Exception) -> RecordingError:
            return RecordingError(f, f"cannot read frame {i} (page {int(self._pages[i])}): "
                                  f"{type(exc).__name__}: {exc}; the file is truncated or corrupt")

        # the file handle is shared: fetch the compressed strips under the lock, decode outside it
        # (zlib & co. release the GIL, so threads decode in parallel)
        chunks: list[tuple[int, bytes]] = []
        with self._lock, quiet_tifffile():
            tif = self._tiff(fi)
            try:
                table = self._strips.get(i)
                if table is not None:  # laid out like the file's first page (checked on open)
                    key, (soffs, scnts), page = tif.pages.first, table, None
                else:
                    page = tif.pages[int(self._pages[i])]
                    key, soffs, scnts = page.keyframe, page.dataoffsets, page.databytecounts
                if page is not None and (key.is_tiled or len(soffs) <= 1):
                    whole = np.asarray(page.asarray()).reshape(self._h, self._w)
                    self._count(self._frame_bytes, 1)
                    return whole[r0:r1].astype(self.dtype, copy=True)
                rps = min(int(key.rowsperstrip) if key.rowsperstrip else self._h, self._h)
                fh = tif.filehandle
                for k in range(r0 // rps, (r1 - 1) // rps + 1):
                    off, cnt = int(soffs[k]), int(scnts[k])
                    fh.seek(off)
                    data = fh.read(cnt)
                    if len(data) < cnt:
                        raise EOFError(f"strip {k} ends beyond the end of the file")
                    chunks.append((k, data))
            except RecordingError:
                raise
            except Exception as exc:
                raise failed(exc) from None
        try:
            arr = np.empty((r1 - r0, self._w), dtype=self._raw_dtype)
            nbytes = 0
            for k, data in chunks:
                seg = key.decode(data, k)[0]
                if seg is None:
                    raise EOFError(f"strip {k} is empty")
                seg = np.asarray(seg).reshape(-1, self._w)
                s0 = k * rps
                s1 = min(s0 + rps, self._h)
                if seg.shape[0] < s1 - s0:
                    raise EOFError(f"strip {k} decodes to {seg.shape[0]} rows, not {s1 - s0}")
                a, b = max(s0, r0), min(s1, r1)
                arr[a - r0 : b - r0] = seg[a - s0 : b - s0]
                nbytes += (s1 - s0) * self._w * self._raw_dtype.itemsize
        except Exception as exc:
            raise failed(exc) from None
        self._count(nbytes, 1)
        return arr.astype(self.dtype, copy=True)

    def _read_band(self, i: int, r0: int, r1: int) -> np.ndarray:
        if self._offsets[i] >= 0:
            return self._read_raw(i, r0, r1)
        return self._read_decoded(i, r0, r1)

    # ------------------------------------------------------------------ public reading
    def _frame_indices(self, frames: Any) -> np.ndarray:
        n = len(self)
        if frames is None:
            return np.arange(n)
        if isinstance(frames, slice):
            return np.arange(n)[frames]
        if isinstance(frames, (int, np.integer)):
            frames = [frames]
        idx = np.asarray(frames)
        if idx.dtype == bool:
            if idx.shape != (n,):
                raise IndexError(f"boolean frame selection must have length {n}")
            return np.flatnonzero(idx)
        if idx.size == 0:
            return idx.astype(np.intp).ravel()
        if not np.issubdtype(idx.dtype, np.integer):
            raise IndexError("frame indices must be integers")
        idx = idx.astype(np.intp).ravel()
        if np.any(idx >= n) or np.any(idx < -n):
            raise IndexError(f"frame index out of range for a recording of {n} frames")
        return np.where(idx < 0, idx + n, idx)

    def __getitem__(self, key: Any) -> np.ndarray:
        """``rec[i] -> (h, w)``; ``rec[i:j:k]`` or ``rec[[i, j]] -> (m, h, w)``."""
        if isinstance(key, tuple):
            raise IndexError("index a Recording by frame only; use rec.rows(r0, r1, frames) for rows")
        if isinstance(key, (int, np.integer)):
            i = int(key)
            n = len(self)
            if not -n <= i < n:
                raise IndexError(f"frame {i} out of range for a recording of {n} frames")
            return self._read_band(i % n, 0, self._h)
        return self.rows(0, self._h, key)

    def __iter__(self) -> Iterator[np.ndarray]:
        for i in range(len(self)):
            yield self[i]

    def rows(self, r0: int, r1: int, frames: Any = None) -> np.ndarray:
        """A band of rows ``r0:r1`` of every (or the selected) frame.

        Only those rows are read: the exact byte ranges for uncompressed
        data, only the covering strips for compressed TIFFs.

        Parameters
        ----------
        r0, r1 : int
            First and one-past-last row, ``0 <= r0 < r1 <= height``.
        frames : None, int, slice or sequence of int
            Which frames (default all).

        Returns
        -------
        ndarray, shape (n_selected, r1 - r0, width)

        Examples
        --------
        >>> import numpy as np, tifffile, tempfile, os
        >>> from pipeline.io import open_recording
        >>> f = os.path.join(tempfile.mkdtemp(), "stack.tif")
        >>> tifffile.imwrite(f, np.arange(6 * 8 * 5, dtype=np.uint16).reshape(6, 8, 5))
        >>> rec = open_recording(f)
        >>> before = rec.bytes_read
        >>> band = rec.rows(2, 4)
        >>> band.shape, rec.bytes_read - before  # 6 frames x 2 rows x 5 pixels x 2 bytes
        ((6, 2, 5), 120)
        """
        r0, r1 = self._check_rows(r0, r1)
        idx = self._frame_indices(frames)
        out = np.empty((len(idx), r1 - r0, self._w), dtype=self.dtype)
        if len(idx) == 0:
            return out
        # announce the next block of byte ranges to the kernel, then read them one by one
        block = max(1, _PREFETCH_BYTES // max(1, (r1 - r0) * self._w * self._raw_dtype.itemsize))
        for s0 in range(0, len(idx), block):
            sel = idx[s0 : s0 + block]
            self._prefetch(sel, r0, r1)
            for k, i in enumerate(sel, start=s0):
                if self._offsets[i] >= 0:
                    self._read_raw_into(int(i), r0, r1, out[k])
                else:
                    out[k] = self._read_decoded(int(i), r0, r1)
        return out

    def _check_rows(self, r0: Any, r1: Any) -> tuple[int, int]:
        if not isinstance(r0, (int, np.integer)) or not isinstance(r1, (int, np.integer)):
            raise ParameterError("rows", f"r0 and r1 must be integers, not {r0!r}, {r1!r}")
        r0, r1 = int(r0), int(r1)
        if not 0 <= r0 < r1 <= self._h:
            raise ParameterError("rows", f"need 0 <= r0 < r1 <= {self._h}, got r0={r0}, r1={r1}")
        return r0, r1

    def iter_chunks(self, n: int, *, frames: Any = None, progress: bool = False) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(first_index, frames)`` chunks of at most ``n`` frames in order.

        With ``frames`` (a slice or index list) only those frames are read;
        ``first_index`` is then the position of the chunk in that selection.
        """
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise ParameterError("n", f"chunk size must be a positive integer, not {n!r}")
        idx = self._frame_indices(frames)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(idx), unit="frame", desc=self.path.name, leave=False)
        try:
            for s in range(0, len(idx), int(n)):
                sel = idx[s : s + int(n)]
                yield s, self.rows(0, self._h, sel)
                if bar is not None:
                    bar.update(len(sel))
        finally:
            if bar is not None:
                bar.close()

    def read_all(self) -> np.ndarray:
        """Every frame in memory, ``(n, h, w)``: only when you really want it."""
        return self.rows(0, self._h)

    def to_dask(self, *, frames_per_chunk: int = 1):
        """The frames as a lazy dask array, ``(n, h, w)``: :func:`pipeline.io.lazy.to_dask`."""
        from .lazy import to_dask

        return to_dask(self, frames_per_chunk=frames_per_chunk)

    # ------------------------------------------------------------------ timestamps and metadata
    def _detect_timestamps(self) -> None:
        if self._w < _ts.N_TIMESTAMP_PIXELS:
            return
        hint = self._args.get("bit_depth") or self._sidecar_si.get("bit_depth")
        # a damaged stamp in frame 0 alone must not hide the timestamps of the rest
        for index in range(min(len(self), TIMESTAMP_PROBE_FRAMES)):
            pixels = self._read_band(index, 0, 1)[0, : _ts.N_TIMESTAMP_PIXELS]
            self._ts_shift = _ts.find_timestamp_shift(pixels, hint)
            if self._ts_shift is not None:
                return

    @property
    def has_timestamps(self) -> bool:
        """Whether the recording carries PCO binary timestamps (one of its first frames decodes)."""
        return self._ts_shift is not None

    def timestamp_pixels(self) -> np.ndarray:
        """The first 14 pixels of every frame, ``(n, 14)``: reads only the first row of each frame."""
        band = self.rows(0, 1)
        return band[:, 0, : _ts.N_TIMESTAMP_PIXELS]

    @property
    def metadata(self) -> Metadata:
        """The resolved :class:`Metadata` (computed on first access, then cached)."""
        if self._metadata is None:
            self._metadata = self._resolve_metadata()
        return self._metadata

    def _resolve_metadata(self) -> Metadata:
        md = Metadata(has_timestamps=self.has_timestamps, timestamp_shift=self._ts_shift,
                      sidecar_path=None if self._sidecar_path is None else str(self._sidecar_path),
                      sidecar=dict(self._sidecar_si), camera=dict(self._camera))
        src: dict[str, str | None] = {}
        counters = times = None
        if self.has_timestamps:
            counters, times = self._trusted_stamps(md)
        for name in ("pixel_size_m", "frame_interval_s", "bit_depth"):
            value, source = self._args.get(name), "argument"
            if value is None:
                value, source = self._sidecar_si.get(name), "sidecar"
            if value is None and name == "frame_interval_s" and counters is not None:
                value, source = _ts.frame_interval_from_timestamps(counters, times), "timestamp"
            if value is None and name != "bit_depth":
                value, source = self._tag_metadata.get(name), "tiff-tag"
            if value is None and name == "frame_interval_s":
                value, source = self._camera.get("frame_interval_s"), "camera"
            if value is None and name == "bit_depth":
                value, source = self._infer_bit_depth()
            setattr(md, name, value)
            src[name] = source if value is not None else None
        n = len(self)
        filled = None
        if counters is not None:
            filled = _ts.fill_undecoded_times(times, md.frame_interval_s)
        if filled is not None and np.all(np.isfinite(filled)):
            md.frame_times_s = filled - filled[0]
            src["frame_times_s"] = "timestamp"
            md.dropped_frames = _ts.dropped_from_counters(counters)
            src["dropped_frames"] = "timestamp"
        else:
            if md.frame_interval_s is not None:
                numbers = (self._frame_numbers - self._frame_numbers[0]) if self._frame_numbers is not None \
                    else np.arange(n)
                md.frame_times_s = numbers.astype(float) * md.frame_interval_s
                src["frame_times_s"] = src["frame_interval_s"]
            else:
                src["frame_times_s"] = None
            md.dropped_frames = list(self.numbering_gaps)
            src["dropped_frames"] = "numbering" if (self._frame_numbers is not None or self.numbering_gaps) else None
        md.sources = src
        return md

    def _trusted_stamps(self, md: Metadata) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Decode the stamps; keep those that increase together (a warning names the others).

        Returns the counters (-1 where not trusted) and times (NaN there), or
        (None, None) when fewer than two stamps can be trusted: the frame times
        then come from the frame interval, as without timestamps.
        """
        counters, times, bad = _ts.decode_timestamps(self.timestamp_pixels(), self._ts_shift)
        md.frame_counters = counters
        good = np.flatnonzero(counters >= 0)
        if len(good):
            first_px = self._read_band(int(good[0]), 0, 1)[0, : _ts.N_TIMESTAMP_PIXELS]
            ts0 = _ts.decode_timestamp(first_px, self._ts_shift)
            md.start_time = ts0.time if ts0 else None
        counters, times, untrusted, messages = _ts.trusted_stamps(counters, times)
        md.bad_timestamps = sorted(set(bad) | set(untrusted))
        for message in messages:
            warnings.warn(f"{self.path}: {message}", DetwaveWarning, stacklevel=4)
        return (None, None) if counters is None else (counters, times)

    def _infer_bit_depth(self) -> tuple[int | None, str]:
        bits = self.dtype.itemsize * 8
        if bits == 8:
            return 8, "dtype"
        n = len(self)
        sample = np.unique(np.linspace(0, n - 1, min(n, 5)).round().astype(int))
        mask = self.valid_mask
        top = 0
        for i in sample:
            frame = self._read_band(int(i), 0, self._h)
            top = max(top, int(frame[mask].max()) if mask.any() else 0)
        return bit_depth_from_max(top, bits), "data"

    def require(self, name: str) -> Any:
        """The value of a metadata quantity, or a :class:`MetadataError` saying how to give it.

        Examples
        --------
        >>> # rec.require("pixel_size_m") -> 2.5e-06, or raises
        >>> # MetadataError: <path>: the pixel size is unknown: give --pixel-size-um or ...
        """
        value = getattr(self.metadata, name)
        if value is None:
            flag, key, what = HOW_TO_SUPPLY.get(name, (None, None, name))
            if flag:
                hint = f": give {flag} on the command line or '{key} = ...' in recording.toml"
            elif key:
                hint = f": give '{key} = ...' in recording.toml"
            else:
                hint = ""
            raise MetadataError(self.path, f"the {what} is unknown{hint}")
        return value

    # ------------------------------------------------------------------ provenance
    def identity(self) -> dict:
        """Provenance of the input.

        Returns
        -------
        dict
            ``path, format, n_frames, shape, dtype, n_files, size_bytes`` (sum over
            files), ``mtime`` (latest), ``sha256`` (of the first MiB of the first
            file) and ``sha256_bytes`` (how many bytes were hashed).
        """
        from .identity import input_identity

        return input_identity(self.path, self.format, self.files, len(self), self.shape, self.dtype)
