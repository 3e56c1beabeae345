"""A frame range and a region of a recording, read lazily like the recording itself.

``RecordingView(rec, frames=slice(100, 2000), crop=Crop(x0, x1, y0, y1))``
behaves as a :class:`pipeline.io.Recording` of those frames and pixels: the
analysis runs on it unchanged and reads only the frames (and the rows) it asks
for. Frame times stay those of the recording (a wave keeps its time), and
``frame_offset`` says how to number the frames as the recording does.

Examples
--------
>>> import numpy as np
>>> from pipeline.measure import ArrayRecording
>>> rec = ArrayRecording(np.arange(10 * 6 * 8, dtype=np.uint16).reshape(10, 6, 8), 1e-6, 1e-3)
>>> view = RecordingView(rec, frames=slice(2, 7), crop=Crop(x0=1, x1=5, y0=2, y1=6))
>>> view.shape, view.frame_offset
((5, 4, 4), 2)
>>> bool((view[0] == rec[2][2:6, 1:5]).all())
True
>>> view.metadata.frame_times_s.tolist()
[0.002, 0.003, 0.004, 0.005, 0.006]
"""
from __future__ import annotations

import dataclasses
from typing import Any, Iterator

import numpy as np

from ..errors import ParameterError

__all__ = ["Crop", "RecordingView"]


@dataclasses.dataclass(frozen=True)
class Crop:
    """A rectangle of the frame in pixels: columns ``x0:x1``, rows ``y0:y1`` (one past the end)."""

    x0: int
    x1: int
    y0: int
    y1: int

    def check(self, height: int, width: int, where: str = "crop") -> "Crop":
        """This crop, or a :class:`ParameterError` if it leaves a frame of ``height × width``."""
        if not (0 <= self.x0 < self.x1 <= width and 0 <= self.y0 < self.y1 <= height):
            raise ParameterError(where, f"x {self.x0}:{self.x1}, y {self.y0}:{self.y1} does not fit in "
                                 f"the {width} × {height} px frames (need 0 <= x0 < x1 <= {width}, "
                                 f"0 <= y0 < y1 <= {height})")
        return self


def _frame_selection(frames: slice | None, n_frames: int) -> range:
    if frames is None:
        return range(n_frames)
    if not isinstance(frames, slice) or frames.step not in (None, 1):
        raise ParameterError("frames", f"must be a START:STOP range of consecutive frames, not {frames!r}")
    chosen = range(n_frames)[frames]
    if len(chosen) < 2:
        raise ParameterError("frames", f"{frames.start}:{frames.stop} selects {len(chosen)} of the "
                             f"{n_frames} frames; at least 2 are needed")
    return chosen


class RecordingView:
    """Frames ``frames`` and pixels ``crop`` of a recording, with the recording's interface.

    Parameters
    ----------
    rec : Recording
        What :func:`pipeline.io.open_recording` returned (or any object with
        ``shape``, ``rows``, ``metadata`` and ``valid_mask``).
    frames : slice, optional
        A range of consecutive frames, ``slice(start, stop)`` (Python rules:
        negative counts from the end, ``stop`` may be None).
    crop : Crop, optional
        The region kept, in the recording's pixels.

    Attributes
    ----------
    frame_offset : int
        Index in the recording of the view's frame 0.
    selection : dict
        ``{"frames": [start, stop], "crop": {...} or None}``, for provenance.
    """

    def __init__(self, rec: Any, *, frames: slice | None = None, crop: Crop | None = None):
        n, h, w = (int(s) for s in rec.shape)
        self._rec = rec
        self._range = _frame_selection(frames, n)
        self._crop = (crop or Crop(0, w, 0, h)).check(h, w)
        self.frame_offset = self._range.start
        self.path = getattr(rec, "path", None)
        self.files = getattr(rec, "files", [])
        self.format = getattr(rec, "format", "unknown")
        self.dtype = np.dtype(getattr(rec, "dtype", rec[0].dtype))
        self.selection = {"frames": [self._range.start, self._range.stop],
                          "crop": None if crop is None else dataclasses.asdict(crop)}
        self._metadata = None

    # -------------------------------------------------------------- shape and reading
    def __len__(self) -> int:
        return len(self._range)

    @property
    def shape(self) -> tuple[int, int, int]:
        c = self._crop
        return (len(self._range), c.y1 - c.y0, c.x1 - c.x0)

    def _recording_frames(self, frames: Any) -> np.ndarray:
        own = np.arange(len(self))
        picked = own if frames is None else own[frames]
        return np.atleast_1d(picked) + self.frame_offset

    def rows(self, r0: int, r1: int, frames: Any = None) -> np.ndarray:
        """Rows ``r0:r1`` of the view (of every or the selected frames), as ``Recording.rows``."""
        c = self._crop
        if not 0 <= int(r0) < int(r1) <= c.y1 - c.y0:
            raise ParameterError("rows", f"need 0 <= r0 < r1 <= {c.y1 - c.y0}, got r0={r0}, r1={r1}")
        band = self._rec.rows(c.y0 + int(r0), c.y0 + int(r1), frames=self._recording_frames(frames))
        return np.ascontiguousarray(band[..., c.x0:c.x1])

    def __getitem__(self, key: Any) -> np.ndarray:
        if isinstance(key, (int, np.integer)):
            return self.rows(0, self.shape[1], frames=[int(key)])[0]
        return self.rows(0, self.shape[1], frames=key)

    def __iter__(self) -> Iterator[np.ndarray]:
        for i in range(len(self)):
            yield self[i]

    def iter_chunks(self, n: int, *, frames: Any = None, progress: bool = False) -> Iterator[tuple[int, np.ndarray]]:
        """``(first_index, frames)`` chunks of at most ``n`` frames of the view, in order."""
        idx = np.arange(len(self)) if frames is None else np.atleast_1d(np.arange(len(self))[frames])
        for s in range(0, len(idx), int(n)):
            yield s, self.rows(0, self.shape[1], frames=idx[s:s + int(n)])

    def read_all(self) -> np.ndarray:
        """Every frame of the view in memory."""
        return self.rows(0, self.shape[1])

    # -------------------------------------------------------------- metadata and provenance
    @property
    def valid_mask(self) -> np.ndarray:
        c = self._crop
        return np.asarray(self._rec.valid_mask)[c.y0:c.y1, c.x0:c.x1]

    @property
    def has_timestamps(self) -> bool:
        return bool(getattr(self._rec, "has_timestamps", False))

    @property
    def metadata(self):
        if self._metadata is None:
            self._metadata = self._view_metadata(self._rec.metadata)
        return self._metadata

    def _view_metadata(self, md):
        start, stop = self._range.start, self._range.stop
        changes = {}
        for name in ("frame_times_s", "frame_counters"):
            values = getattr(md, name, None)
            if values is not None:
                changes[name] = np.asarray(values)[start:stop]
        changes["dropped_frames"] = [(int(i) - start, int(k)) for i, k in getattr(md, "dropped_frames", [])
                                     if start <= int(i) < stop - 1]
        changes["bad_timestamps"] = [int(i) - start for i in getattr(md, "bad_timestamps", [])
                                     if start <= int(i) < stop]
        if dataclasses.is_dataclass(md):
            fields = {f.name for f in dataclasses.fields(md)}
            return dataclasses.replace(md, **{k: v for k, v in changes.items() if k in fields})
        raise TypeError(f"{type(md).__name__} metadata is not a dataclass: cannot select frames of it")

    def require(self, name: str) -> Any:
        value = getattr(self.metadata, name)
        return value if value is not None else self._rec.require(name)

    def identity(self) -> dict:
        """The recording's identity plus what this view selects."""
        out = dict(self._rec.identity())
        out["selection"] = self.selection
        return out

    def close(self) -> None:
        close = getattr(self._rec, "close", None)
        if close is not None:
            close()

    def __enter__(self) -> "RecordingView":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"RecordingView({self._rec!r}, frames={self.selection['frames']}, crop={self.selection['crop']})"
