"""Space–time diagrams along lines of the contact strip, built in one streaming pass.

A space–time diagram stacks one line of each frame over time (the paper's P1–P3):
a detachment wave is a dark inclined band whose slope is its speed. Along every
line we keep, per frame and column,

* ``intensity`` — the raw intensity averaged over the line width;
* ``detached`` — the fraction of the line's pixels in the detached zone (binary mask);
* ``darkness`` — the mean of ``1 - n`` (``n`` the normalised image, 1 on contact,
  0 off contact). Unlike the binary fraction it is linear in the time a pixel is
  dark during the exposure, so a motion-blurred fast wave keeps its centre and its
  integrated darkness; detection uses it.

:func:`stream_spacetime` reads only the channel's rows (``rec.rows``), in chunks
of frames, on ``workers`` threads; its memory is the chunk plus the
``(n_frames, width)`` diagrams.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field

import cv2
import numpy as np

from ._stats import median_1d, median_rows
from .masks import MaskModel, smooth
from .parallel import parallel_map, processes_available, shared_empty

__all__ = ["SpaceTime", "SpaceTimeSet", "stream_spacetime", "read_rows"]


@dataclass
class SpaceTime:
    """One space–time diagram: (n_frames, width) arrays along a line of the strip.

    Attributes
    ----------
    name : str
        ``"P1"``, ``"P2"``, ... or ``"channel"`` (whole channel width).
    rows : ndarray (width,)
        Row (float) of the line's centre per column.
    fraction : float
        Position of the line across the channel (0 = top edge, 1 = bottom edge).
    line_width_px : float
        Width averaged over (pixels, across the strip).
    intensity, detached, darkness : ndarray (n_frames, width)
        float32 (``detached`` and ``darkness`` float16 when the pass was asked to store
        them compactly: cast per block of rows before arithmetic).
    times_s : ndarray (n_frames,)
        Exact frame times.
    """

    name: str
    rows: np.ndarray
    fraction: float
    line_width_px: float
    intensity: np.ndarray
    detached: np.ndarray
    darkness: np.ndarray
    times_s: np.ndarray

    def to_xarray(self, *, pixel_size_m: float, quantity: str = "darkness"):
        """One of the diagrams as an :class:`xarray.DataArray` with labelled coordinates.

        Parameters
        ----------
        pixel_size_m : float
            Size of a pixel in the object plane (the diagram itself is in columns).
        quantity : {"darkness", "detached", "intensity"}
            Which diagram.

        Returns
        -------
        xarray.DataArray
            Dims ``("t", "x")``, named after the line (``"P1"`` ...). Coordinates:
            ``t`` the frame times (s), ``x`` the column centres from the image's
            left edge (m, as in bands.csv), ``frame`` (on t) the frame index and
            ``row_px`` (on x) the row of the line's centre. ``attrs``: the
            quantity, its units, ``fraction``, ``line_width_px``, ``pixel_size_m``.
            The values are the diagram's own array (not a copy).

        Examples
        --------
        >>> import numpy as np
        >>> st = SpaceTime("P2", rows=np.full(4, 10.0), fraction=0.5, line_width_px=3.0,
        ...                intensity=np.zeros((3, 4), np.float32), detached=np.zeros((3, 4), np.float32),
        ...                darkness=np.zeros((3, 4), np.float32), times_s=np.array([0.0, 2e-4, 4e-4]))
        >>> da = st.to_xarray(pixel_size_m=2e-6)
        >>> da.name, da.dims, float(da.x[-1]), da.x.attrs["units"], da.t.attrs["units"]
        ('P2', ('t', 'x'), 6e-06, 'm', 's')
        """
        import xarray as xr

        units = {"darkness": "1", "detached": "1", "intensity": "counts"}
        if quantity not in units:
            raise ValueError(f"quantity: one of {', '.join(units)}, not {quantity!r}")
        px = float(pixel_size_m)
        if not (np.isfinite(px) and px > 0):
            raise ValueError(f"pixel_size_m: must be a positive finite number, not {pixel_size_m!r}")
        data = getattr(self, quantity)
        n, w = data.shape
        coords = {
            "t": ("t", np.asarray(self.times_s, float), {"units": "s", "long_name": "frame time"}),
            "x": ("x", np.arange(w) * px, {"units": "m", "long_name": "x along the image, from its left edge"}),
            "frame": ("t", np.arange(n), {"long_name": "frame index"}),
            "row_px": ("x", np.asarray(self.rows, float), {"units": "px", "long_name": "row of the line's centre"}),
        }
        attrs = {"quantity": quantity, "units": units[quantity], "line": self.name, "fraction": float(self.fraction),
                 "line_width_px": float(self.line_width_px), "pixel_size_m": px}
        return xr.DataArray(data, dims=("t", "x"), coords=coords, name=self.name, attrs=attrs)


@dataclass
class SpaceTimeSet:
    """All diagrams of one pass plus per-frame quantities."""

    lines: list[SpaceTime]
    channel: SpaceTime
    gain: np.ndarray            # (n_frames,) flicker gain per frame
    times_s: np.ndarray
    row_range: tuple[int, int]
    extra: dict = field(default_factory=dict)


def read_rows(rec, r0: int, r1: int, frames) -> np.ndarray:
    """``rec.rows(r0, r1, frames)`` with a fallback to whole frames for plain arrays."""
    frames = np.asarray(frames, dtype=int)
    if hasattr(rec, "rows"):
        try:
            return np.asarray(rec.rows(r0, r1, frames=frames))
        except TypeError:
            return np.asarray(rec.rows(r0, r1, frames=list(frames)))
    return np.stack([np.asarray(rec[int(i)])[r0:r1] for i in frames])


def _core_split(O: np.ndarray, Wb: np.ndarray, a: int):
    """Split a line's band of rows into a core (rows whose pixels all lie wholly in the
    line: there the weight is one number per column, so the weighted sum is a plain
    column sum times it) and the ragged rows at its ends (weighted sums).

    Returns ``(c0, c1, s, ragged)`` in slab rows: core rows ``c0:c1``, column weights
    ``s`` (w,), and ``[(r0, r1, Wb[r0 - a:r1 - a]), ...]``.
    """
    full = np.all(O == 1.0, axis=1)
    c0 = c1 = a
    if full.any():
        d = np.diff(np.concatenate([[0], full.astype(np.int8), [0]]))
        st, sp = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        k = int(np.argmax(sp - st))
        c0, c1 = a + int(st[k]), a + int(sp[k])
    b = a + O.shape[0]
    if c1 - c0 < 4:     # nothing to gain: all rows weighted
        c0 = c1 = a
    s = np.ascontiguousarray(Wb[c0 - a]) if c1 > c0 else None
    ragged = [(r0, r1, np.ascontiguousarray(Wb[r0 - a:r1 - a])) for r0, r1 in ((a, c0), (c1, b)) if r1 > r0]
    if c1 == c0:
        ragged = [(a, b, Wb)]
    return c0, c1, s, ragged


def _blur_kernels(sigma_y: float, sigma_x: float):
    """``(needed, kx, ky)``: the float32 kernels of :func:`pipeline.masks.smooth`'s
    ``cv2.GaussianBlur``. ``sepFilter2D`` with them gives its values bit for bit (tested)
    at about half the cost (no per-call kernel set-up)."""
    kx = 2 * int(np.ceil(3 * max(sigma_x, 0.3))) + 1
    ky = 2 * int(np.ceil(3 * max(sigma_y, 0.3))) + 1
    return (sigma_x > 0 or sigma_y > 0,
            cv2.getGaussianKernel(kx, max(sigma_x, 1e-3), cv2.CV_32F),
            cv2.getGaussianKernel(ky, max(sigma_y, 1e-3), cv2.CV_32F))


class _Plan:
    """Everything per pixel that the streaming pass needs, computed once.

    The darkness of a line is linear in the smoothed frame ``s``:
    ``1 - sum_r W n = 1 - (1/g) sum_r (W / span) s + sum_r W B / span``, so the
    normalised image is never formed; a pixel is detached when ``s <= g (B + thr span)``.
    """

    def __init__(self, mm: MaskModel, r0: int, r1: int, weights: list[np.ndarray],
                 ch_mask_rows: np.ndarray):
        self.mm, self.r0, self.r1 = mm, r0, r1
        valid = mm.valid_mask[r0:r1]
        B = mm.background_level[r0:r1].astype(np.float32)
        span = mm._span(r0, r1).astype(np.float32)
        self.lines = []
        self.cores = []
        for W in weights:
            O = np.where(valid, W, 0.0).astype(np.float32)      # pixel overlaps with the line
            W = O / np.maximum(O.sum(axis=0, keepdims=True), 1e-6)
            rows = np.flatnonzero(W.any(axis=1))
            a, b = (int(rows[0]), int(rows[-1]) + 1) if rows.size else (0, 1)
            Wb = np.ascontiguousarray(W[a:b])
            self.lines.append((a, b, Wb, np.ascontiguousarray(Wb / span[a:b]),
                               (Wb * B[a:b] / span[a:b]).sum(axis=0)))
            self.cores.append(_core_split(O[a:b], Wb, a))
        # detached pixels are only ever read inside the lines' rows: the threshold map
        # covers those rows, -inf outside the channel (never detached)
        a_all = min(a for a, *_ in self.lines)
        b_all = max(b for _, b, *_ in self.lines)
        self.det_rows = (a_all, b_all)
        T = (B + mm.threshold * span).astype(np.float32)
        self.T = np.ascontiguousarray(np.where(ch_mask_rows & valid, T, -np.inf)[a_all:b_all], np.float32)
        self._smooth, self._kx, self._ky = _blur_kernels(*mm.sigma_px)
        sel = mm._gain_sel[r0:r1]
        if sel.sum() < 20:
            sel = valid
        idx = np.flatnonzero(sel)
        if idx.size > 3000:
            idx = idx[:: idx.size // 3000]
        self.gidx = idx
        self.ref = np.maximum(mm.reference[r0:r1].ravel()[idx], 1e-6)
        self.B_sel = B.ravel()[idx]
        self.span_sel = span.ravel()[idx]

    def smooth_into(self, src: np.ndarray, dst: np.ndarray) -> None:
        """``dst[...] = masks.smooth(src, *sigma_px)`` without allocating."""
        if not self._smooth:
            np.copyto(dst, src)
            return
        cv2.sepFilter2D(src, cv2.CV_32F, self._kx, self._ky, dst=dst, borderType=cv2.BORDER_REFLECT)


class _Workspace:
    """Per-thread scratch images of a few frames' slabs, allocated once and reused.

    Fresh multi-MB temporaries per frame cost page faults that used to take more
    time than the arithmetic itself; a few frames at a time (not a whole chunk)
    keep the working set near the cache and the Python overhead per frame low.
    """

    def __init__(self, nr: int, w: int, d0: int, d1: int, frames: int = 4):
        self.raw = np.empty((frames, nr, w), np.float32)
        self.sm = np.empty((frames, nr, w), np.float32)
        self.gT = np.empty((d1 - d0, w), np.float32)
        self.det = np.empty((frames, d1 - d0, w), bool)


def _process_chunk(plan: _Plan, block: np.ndarray, ws: _Workspace, out=None, at: int = 0):
    """Per-frame work of the streaming pass for a (k, rows, w) block.

    Returns ``(intensity, detached, darkness, gain)``, the first three
    (n_lines, k, w) float32. A few frames at a time go through reused buffers:
    each frame is smoothed once (OpenCV); the flicker gain is the median ratio to
    the median frame on a fixed subsample of contact pixels (then on those still in
    contact); detached pixels are one compare against the precomputed threshold map
    ``g T`` (``T = B + thr (C - B)``, -inf outside the channel); every line is a
    column sum over its core rows times its weight plus weighted sums over its
    ragged end rows (no BLAS; numpy and OpenCV release the GIL).

    With ``out = (intensity, detached, darkness)``, (n_lines, n_frames, w) arrays of
    any float dtype, the lines go straight into their frames ``at:at + k`` (one
    rounding where the dtype is narrower: the same numbers as storing the float32
    results) and those views are returned; no (n_lines, k, w) temporaries.
    """
    mm = plan.mm
    k, nr, w = block.shape
    n_lines = len(plan.lines)
    if out is None:
        inten = np.empty((n_lines, k, w), np.float32)
        detf = np.empty((n_lines, k, w), np.float32)
        dark = np.empty((n_lines, k, w), np.float32)
        at = 0
    else:
        inten, detf, dark = out
    gains = np.empty(k, np.float64)
    d0, d1 = plan.det_rows
    thr2 = mm.threshold + 0.15
    sb = ws.raw.shape[0]
    for j0 in range(0, k, sb):
        j1 = min(j0 + sb, k)
        m = j1 - j0
        o0, o1 = at + j0, at + j1
        raw, sm, gT, det = ws.raw[:m], ws.sm[:m], ws.gT, ws.det[:m]
        np.copyto(raw, block[j0:j1], casting="unsafe")
        for j in range(m):
            plan.smooth_into(raw[j], sm[j])
        # flicker gain: median ratio to the median frame on contact pixels, then again on
        # the pixels still in contact in this frame (a wide dark zone biases the first)
        smf = np.take(sm.reshape(m, -1), plan.gidx, axis=1)      # (3x faster than fancy indexing)
        ratio = smf / plan.ref
        g = median_rows(ratio)
        nsel = np.divide(smf, g[:, None])
        nsel -= plan.B_sel
        nsel /= plan.span_sel
        keep = nsel > thr2
        for j in range(m):
            nk = np.count_nonzero(keep[j])
            if 20 <= nk < keep.shape[1]:      # (all kept: the same median)
                g[j] = median_1d(ratio[j][keep[j]])   # (row first: 2-D mixed indexing is ~8x slower)
        g = np.where(np.isfinite(g) & (g > 0), g, np.float32(1.0)).astype(np.float32)
        gains[j0:j1] = g
        for j in range(m):      # frame by frame: the threshold map stays in cache for the compare
            np.multiply(plan.T, g[j], out=gT)
            np.less_equal(sm[j, d0:d1], gT, out=det[j])
        inv_g = (np.float32(1.0) / g)[:, None]
        det8 = det.view(np.uint8)
        for li, ((a, b, Wb, Ws, const), (c0, c1, s, ragged)) in enumerate(zip(plan.lines, plan.cores)):
            if s is not None:
                ti = np.add.reduce(raw[:, c0:c1], axis=1)
                ti *= s
                td = np.add.reduce(det8[:, c0 - d0:c1 - d0], axis=1,
                                   dtype=np.uint16 if c1 - c0 < 65536 else np.uint32).astype(np.float32)
                td *= s
            else:
                ti = np.zeros((m, w), np.float32)
                td = np.zeros((m, w), np.float32)
            for r0_, r1_, Wr in ragged:
                ti += np.einsum("krx,rx->kx", raw[:, r0_:r1_], Wr)
                td += np.einsum("krx,rx->kx", det[:, r0_ - d0:r1_ - d0], Wr)
            inten[li, o0:o1] = ti
            detf[li, o0:o1] = td
            dark[li, o0:o1] = 1.0 - inv_g * np.einsum("krx,rx->kx", sm[:, a:b], Ws) + const
    if out is not None:
        inten, detf, dark = (q[:, at:at + k] for q in out)
    return inten, detf, dark, gains


def stream_spacetime(rec, mm: MaskModel, times_s: np.ndarray,
                     line_fractions=(0.25, 0.5, 0.75), line_width_px: float | None = None,
                     chunk_frames: int = 16, workers: int = 2, progress: bool = True,
                     channel_fractions: tuple[float, float] = (0.05, 0.95),
                     dtype=np.float32) -> SpaceTimeSet:
    """One streaming pass over the recording: diagrams along lines and over the channel.

    Parameters
    ----------
    rec : Recording-like
        Needs ``shape`` and ``rows(r0, r1, frames)`` (or ``__getitem__``).
    mm : MaskModel
        From :func:`pipeline.masks.build_mask_model`.
    times_s : ndarray (n_frames,)
        Exact frame times (use the camera timestamps when there are any).
    line_fractions : sequence of float
        Lines across the channel (0 = top edge, 1 = bottom edge), following its tilt.
    line_width_px : float, optional
        Width each line averages over; default 10 % of the channel width (at least 3 px).
    chunk_frames, workers : int
        Frames per read, threads computing (OpenCV/numpy release the GIL).
    progress : bool
        tqdm progress bar on stderr.
    channel_fractions : (float, float)
        Part of the channel width averaged by the ``"channel"`` diagram.
    dtype : numpy dtype
        Storage of the ``detached`` and ``darkness`` diagrams: ``np.float16`` halves
        their memory (abs. rounding error <= 2.4e-4 on [0, 1], <= 4.9e-4 up to 2; the
        values are computed in float32 and rounded once when stored). ``intensity``
        stays float32 (raw counts up to 65535 exceed float16's range).

    Returns
    -------
    SpaceTimeSet

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.measure import ArrayRecording
    >>> from pipeline.masks import build_mask_model
    >>> img = np.full((6, 40, 64), 200, np.uint16); img[:, 12:28] = 2000
    >>> rec = ArrayRecording(img, pixel_size_m=2.8e-6, frame_interval_s=1e-3)
    >>> st = stream_spacetime(rec, build_mask_model(rec), np.arange(6) * 1e-3, progress=False)
    >>> st.channel.darkness.shape
    (6, 64)
    """
    n_frames, h, w = (int(s) for s in rec.shape)
    ch = mm.channel
    r0, r1 = ch.row_range(margin=int(np.ceil(max(mm.sigma_px) * 3)) + 1)
    if line_width_px is None:
        line_width_px = max(3.0, 0.1 * ch.width_px)
    # the line width is measured across the strip; in rows it is width / cos(tilt)
    lw_rows = float(line_width_px) / ch.cos_tilt
    weights = [ch.band_weights(r0, r1, f, lw_rows) for f in line_fractions]
    weights.append(ch.weights(r0, r1, *channel_fractions))
    ch_mask_rows = ch.weights(r0, r1, 0.0, 1.0) > 0.5
    plan = _Plan(mm, r0, r1, weights, ch_mask_rows)
    n_lines = len(weights)
    dtype = np.dtype(dtype)
    if dtype not in (np.float16, np.float32, np.float64):
        raise ValueError(f"dtype: must be float16, float32 or float64, not {dtype}")
    starts = list(range(0, n_frames, chunk_frames))
    # forked workers write their chunks straight into the diagrams (shared memory)
    shared = bool(workers and workers > 1 and len(starts) > 1 and processes_available())
    inten = shared_empty((n_lines, n_frames, w), np.float32, shared)
    det = shared_empty((n_lines, n_frames, w), dtype, shared)
    dark = shared_empty((n_lines, n_frames, w), dtype, shared)
    gains = np.empty(n_frames, np.float64)

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n_frames, desc="space-time", unit="frame", leave=False)

    local = threading.local()     # one workspace per worker (thread or process)

    def chunk(c):
        """Read chunk ``c``, reduce it, store its lines; return its frames' gains."""
        i0 = starts[c]
        i1 = min(i0 + chunk_frames, n_frames)
        ws = getattr(local, "ws", None)
        if ws is None:
            ws = local.ws = _Workspace(r1 - r0, w, *plan.det_rows)
        # the lines are stored straight into the diagrams (shared memory with processes)
        return _process_chunk(plan, read_rows(rec, r0, r1, np.arange(i0, i1)), ws,
                              out=(inten, det, dark), at=i0)[3]

    def done(c, g):
        gains[starts[c]:starts[c] + g.size] = g
        if bar is not None:
            bar.update(g.size)

    # the workers are the parallelism: OpenCV's own threads inside each worker's filter
    # calls would only oversubscribe the cores (the call is global: restored after)
    n_cv = cv2.getNumThreads()
    if workers and workers > 1:
        cv2.setNumThreads(1)
    try:
        # each worker reads its own chunks (one chunk in memory per worker)
        parallel_map(chunk, len(starts), workers or 1, on_done=done, processes=shared)
    finally:
        cv2.setNumThreads(n_cv)
    if bar is not None:
        bar.close()

    lines = []
    for li, f in enumerate(line_fractions):
        lines.append(SpaceTime(name=f"P{li + 1}", rows=ch.line_rows(f), fraction=float(f),
                               line_width_px=float(line_width_px), intensity=inten[li],
                               detached=det[li], darkness=dark[li], times_s=np.asarray(times_s)))
    f0, f1 = channel_fractions
    chan = SpaceTime(name="channel", rows=ch.line_rows(0.5 * (f0 + f1)), fraction=0.5 * (f0 + f1),
                     line_width_px=float((f1 - f0) * ch.width_px), intensity=inten[-1],
                     detached=det[-1], darkness=dark[-1], times_s=np.asarray(times_s))
    return SpaceTimeSet(lines=lines, channel=chan, gain=gains, times_s=np.asarray(times_s),
                        row_range=(r0, r1))
