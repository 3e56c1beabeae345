"""A bounded cache of the channel rows of single frames, flicker-corrected on the way out.

The per-wave stage reads back only the frames around each wave, and only the
channel rows its windows can reach; the frames are kept as stored (uint16 for a
camera) and each crop or mean is divided by the frame's flicker gain only on
the pixels asked for.
"""
from __future__ import annotations

from collections import OrderedDict

import numpy as np

from ..masks import MaskModel, smooth
from ..spacetime import read_rows

__all__ = ["FrameCache"]


class FrameCache:
    """Channel rows ``r0:r1`` of single frames, read through ``rec.rows`` on demand.

    The last ``max_frames`` frames are kept as stored (uint16 for a camera: half
    the memory of float32); :meth:`crop` and :meth:`mean` hand out
    flicker-corrected float32 sub-images ``raw / gain`` of only the rows and
    columns asked for. The per-frame flicker gains are those of the streaming
    pass when given (``gains``, one per frame of the recording), otherwise
    computed here once per frame with :meth:`MaskModel.gain`.

    Parameters
    ----------
    rec : Recording-like
        Read through ``rec.rows(r0, r1, frames)``.
    mm : MaskModel or None
        For the gains when ``gains`` is not given.
    r0, r1 : int
        The channel rows kept; rows of :meth:`crop` and :meth:`mean` are relative to ``r0``.
    max_frames : int
        Frames held (more only while one request needs them).
    gains : ndarray (n_frames,), optional
        Flicker gain per frame (a gain not finite or not > 0 counts as 1).

    Attributes
    ----------
    frames_read : int
        Frames read from the recording so far.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.measure import ArrayRecording
    >>> from pipeline.masks import build_mask_model
    >>> img = np.full((6, 40, 64), 200, np.uint16); img[:, 12:28] = 2000
    >>> rec = ArrayRecording(img, pixel_size_m=2.8e-6, frame_interval_s=1e-3)
    >>> cache = FrameCache(rec, build_mask_model(rec), 10, 30, gains=np.ones(6))
    >>> cache.crop([0, 1], (2, 6), (5, 9)).shape, float(cache.mean([2, 3], (4, 5), (0, 1))[0, 0])
    ((2, 4, 4), 2000.0)
    """

    def __init__(self, rec, mm: MaskModel, r0: int, r1: int, *, max_frames: int = 64,
                 gains: np.ndarray | None = None):
        self.rec, self.mm, self.r0, self.r1 = rec, mm, r0, r1
        self.max_frames = int(max_frames)
        self.gains = None if gains is None else np.asarray(gains, float)
        self._raw: OrderedDict[int, np.ndarray] = OrderedDict()
        self._gain: dict[int, float] = {}
        self._pool: list[np.ndarray] = []      # buffers of frames let go, for the next reads
        self.frames_read = 0

    def _load(self, frames: list[int], later=()) -> None:
        """Have ``frames`` in the cache. ``later``: frames the caller will ask for next, in
        ascending order (kept, if room allows, over the frames nobody asked for)."""
        want = set(frames)
        missing = sorted(f for f in want if f not in self._raw)
        keep = max(self.max_frames, len(want))
        # make room first: never more than ``keep`` frames held, not even while reading.
        # Let go of the least recently used frames not asked for, then of the frames asked
        # for later, the last needed first; the memory of the frames let go is reused for
        # the frames read next (already-touched pages: no page faults)
        n_out = len(self._raw) + len(missing) - keep
        if n_out > 0:
            later = set(later)
            free = [f for f in self._raw if f not in want and f not in later]
            if len(free) < n_out:
                free += sorted((f for f in self._raw if f not in want and f in later), reverse=True)
            for f in free[:n_out]:
                self._pool.append(self._raw.pop(f))
        for i in range(0, len(missing), 16):          # bounded read blocks
            chunk = missing[i:i + 16]
            block = read_rows(self.rec, self.r0, self.r1, chunk)
            self.frames_read += len(chunk)
            for f, img in zip(chunk, block):
                buf = self._pool.pop() if self._pool else None
                if buf is None or buf.shape != img.shape or buf.dtype != img.dtype:
                    buf = np.empty(img.shape, img.dtype)
                np.copyto(buf, img)          # own copy: the block is not kept
                if f not in self._gain:
                    if self.gains is not None:
                        g = float(self.gains[f])
                        g = g if np.isfinite(g) and g > 0 else 1.0
                    else:
                        g = self.mm.gain(smooth(np.asarray(buf, np.float32), *self.mm.sigma_px), self.r0,
                                         presmoothed=True)
                    self._gain[f] = float(g)
                self._raw[f] = buf
        # the spare buffers and the frames held stay within the cache's size
        del self._pool[max(0, self.max_frames - len(self._raw)):]
        for f in frames:
            self._raw.move_to_end(f)

    def gain(self, f: int) -> float:
        """Flicker gain of frame ``f``."""
        self._load([int(f)])
        return self._gain[int(f)]

    def crop(self, frames, rows=(0, None), cols=(0, None)) -> np.ndarray:
        """(n, rows, cols) float32 flicker-corrected sub-images; ``rows`` relative to ``r0``."""
        frames = [int(f) for f in frames]
        self._load(frames)
        ys, xs = slice(*rows), slice(*cols)
        first = self._raw[frames[0]][ys, xs]
        out = np.empty((len(frames),) + first.shape, np.float32)
        for i, f in enumerate(frames):
            # float32(raw) / g exactly as a whole frame would be corrected, only on the crop
            np.divide(self._raw[f][ys, xs], self._gain[f], out=out[i], dtype=np.float32, casting="unsafe")
        return out

    def mean(self, frames, rows=(0, None), cols=(0, None)) -> np.ndarray:
        """Mean of :meth:`crop` over the frames (the same float32 sums, without the stack)."""
        frames = [int(f) for f in frames]
        self._load(frames)
        ys, xs = slice(*rows), slice(*cols)
        acc = np.divide(self._raw[frames[0]][ys, xs], self._gain[frames[0]], dtype=np.float32, casting="unsafe")
        if len(frames) > 1:
            tmp = np.empty_like(acc)
            for f in frames[1:]:
                np.divide(self._raw[f][ys, xs], self._gain[f], out=tmp, dtype=np.float32, casting="unsafe")
                acc += tmp
        # np.mean's float32 sum over the frame axis, then the division by their number
        return np.true_divide(acc, len(frames), dtype=np.float32)

    def means(self, requests) -> list[np.ndarray]:
        """:meth:`mean` of several ``(frames, rows, cols)`` requests, each frame read once:
        the frames are visited in ascending order and added to every request that
        uses them (the same float32 sums, in the same order, as :meth:`mean`)."""
        need: dict[int, list[int]] = {}
        for k, (frames, _, _) in enumerate(requests):
            for f in frames:
                need.setdefault(int(f), []).append(k)
        acc: list = [None] * len(requests)
        tmps: dict = {}
        order = sorted(need)
        for i in range(0, len(order), 16):
            chunk = order[i:i + 16]
            self._load(chunk, later=order[i + 16:])
            for f in chunk:
                raw, g = self._raw[f], self._gain[f]
                for k in need[f]:
                    _, rows, cols = requests[k]
                    src = raw[slice(*rows), slice(*cols)]
                    if acc[k] is None:
                        acc[k] = np.divide(src, g, dtype=np.float32, casting="unsafe")
                    else:
                        # the same float32 quotient, added in place (no temporary per frame)
                        tmp = tmps.get(acc[k].shape)
                        if tmp is None:
                            tmp = tmps[acc[k].shape] = np.empty(acc[k].shape, np.float32)
                        np.divide(src, g, out=tmp, dtype=np.float32, casting="unsafe")
                        acc[k] += tmp
        return [np.true_divide(a, len(req[0]), dtype=np.float32) for a, req in zip(acc, requests)]

    def get(self, frames) -> np.ndarray:
        """(n, r1 - r0, width) float32: the whole channel rows of the frames."""
        return self.crop(frames)
