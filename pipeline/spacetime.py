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
of frames, each chunk one task of the ``map_tasks`` it is given (forked processes
writing into shared memory, from :func:`pipeline.parallel.stream_workers`, in the
analysis); its memory is a chunk per worker plus the ``(n_frames, width)`` diagrams.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from .masks import MaskModel, flicker_gains, run_serially, smooth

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
        span = mm.span(r0, r1).astype(np.float32)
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
        T = mm.threshold_map(r0, r1, inside=ch_mask_rows)
        self.T = np.ascontiguousarray(T[a_all:b_all], np.float32)
        # at most 3000 pixels per frame: the gain's median needs no more, and the
        # per-frame cost of the gathering read stays small next to the smoothing
        self.gain_px = mm.gain_pixels(r0, r1, max_pixels=3000)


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
    sb = ws.raw.shape[0]
    for j0 in range(0, k, sb):
        j1 = min(j0 + sb, k)
        m = j1 - j0
        o0, o1 = at + j0, at + j1
        raw, sm, gT, det = ws.raw[:m], ws.sm[:m], ws.gT, ws.det[:m]
        np.copyto(raw, block[j0:j1], casting="unsafe")
        for j in range(m):
            smooth(raw[j], *plan.mm.sigma_px, out=sm[j])
        # the flicker gain on the mask model's gain pixels (np.take: faster than fancy indexing)
        g = flicker_gains(np.take(sm.reshape(m, -1), plan.gain_px.index, axis=1), plan.gain_px)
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


def stream_spacetime(rec, mm: MaskModel, times_s: np.ndarray, *,
                     line_fractions=(0.25, 0.5, 0.75), line_width_px: float | None = None,
                     chunk_frames: int = 16, progress: bool = True,
                     channel_fractions: tuple[float, float] = (0.05, 0.95),
                     dtype=np.float32, map_tasks=None, empty=None) -> SpaceTimeSet:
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
    chunk_frames : int
        Frames per read (one task of ``map_tasks``).
    progress : bool
        tqdm progress bar on stderr.
    channel_fractions : (float, float)
        Part of the channel width averaged by the ``"channel"`` diagram.
    dtype : numpy dtype
        Storage of the ``detached`` and ``darkness`` diagrams: ``np.float16`` halves
        their memory (abs. rounding error <= 2.4e-4 on [0, 1], <= 4.9e-4 up to 2; the
        values are computed in float32 and rounded once when stored). ``intensity``
        stays float32 (raw counts up to 65535 exceed float16's range).
    map_tasks : callable, optional
        ``map_tasks(task, n_tasks, *, on_done)`` runs the chunks (``task(c)`` reads
        and reduces chunk ``c`` and returns its gains; ``on_done(c, gains)`` is to be
        called in this thread as each one finishes); default
        :func:`pipeline.masks.run_serially`. Tasks may run in forked processes:
        they write their lines straight into the diagrams, which must then come
        from ``empty``.
    empty : callable, optional
        ``empty(shape, dtype)`` allocates the three diagram stacks (default
        ``np.empty``); memory shared with forked workers when ``map_tasks`` forks.
        :func:`pipeline.parallel.stream_workers` supplies both.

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
    dtype = np.dtype(dtype)
    if dtype not in (np.float16, np.float32, np.float64):
        raise ValueError(f"dtype: must be float16, float32 or float64, not {dtype}")
    map_tasks = map_tasks or run_serially
    empty = empty or np.empty
    ch = mm.channel
    r0, r1 = ch.row_range(margin=int(np.ceil(max(mm.sigma_px) * 3)) + 1)
    if line_width_px is None:
        line_width_px = max(3.0, 0.1 * ch.width_px)
    plan = _Plan(mm, r0, r1, _line_weights(ch, r0, r1, line_fractions, line_width_px, channel_fractions),
                 ch.weights(r0, r1, 0.0, 1.0) > 0.5)
    shape = (len(plan.lines), n_frames, w)
    run = _Pass(rec, plan, (empty(shape, np.float32), empty(shape, dtype), empty(shape, dtype)), chunk_frames,
                progress)
    # each worker reads its own chunks (one chunk in memory per worker)
    map_tasks(run.chunk, len(run.starts), on_done=run.done)
    run.close()
    return _diagram_set(ch, run.out, run.gains, np.asarray(times_s), line_fractions, line_width_px,
                        channel_fractions, (r0, r1))


class _Pass:
    """The chunks of one streaming pass: each task reads and reduces one, in a workspace
    per worker, and stores its lines straight into the diagrams (shared memory when the
    workers are forked processes); its gains come back to this thread."""

    def __init__(self, rec, plan: _Plan, out: tuple, chunk_frames: int, progress: bool):
        self.rec, self.plan, self.out, self.chunk_frames = rec, plan, out, chunk_frames
        n_frames = out[0].shape[1]
        self.starts = list(range(0, n_frames, chunk_frames))
        self.gains = np.empty(n_frames, np.float64)
        self.local = threading.local()     # one workspace per worker (thread or process)
        self.bar = None
        if progress:
            from tqdm import tqdm
            self.bar = tqdm(total=n_frames, desc="space-time", unit="frame", leave=False)

    def chunk(self, c: int) -> np.ndarray:
        """Read chunk ``c``, reduce it, store its lines; return its frames' gains."""
        plan, i0 = self.plan, self.starts[c]
        ws = getattr(self.local, "ws", None)
        if ws is None:
            ws = self.local.ws = _Workspace(plan.r1 - plan.r0, self.out[0].shape[2], *plan.det_rows)
        frames = np.arange(i0, min(i0 + self.chunk_frames, self.out[0].shape[1]))
        return _process_chunk(plan, read_rows(self.rec, plan.r0, plan.r1, frames), ws, out=self.out, at=i0)[3]

    def done(self, c: int, g: np.ndarray) -> None:
        self.gains[self.starts[c]:self.starts[c] + g.size] = g
        if self.bar is not None:
            self.bar.update(g.size)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _line_weights(ch, r0: int, r1: int, line_fractions, line_width_px: float, channel_fractions) -> list:
    """Pixel weights (rows r0:r1) of each line and, last, of the channel-wide diagram."""
    # the line width is measured across the strip; in rows it is width / cos(tilt)
    lw_rows = float(line_width_px) / ch.cos_tilt
    weights = [ch.band_weights(r0, r1, f, lw_rows) for f in line_fractions]
    weights.append(ch.weights(r0, r1, *channel_fractions))
    return weights


def _diagram_set(ch, stacks, gains, times_s, line_fractions, line_width_px, channel_fractions,
                 row_range) -> SpaceTimeSet:
    """The diagrams of one pass as a :class:`SpaceTimeSet` (views of the stacks)."""
    inten, det, dark = stacks
    lines = []
    for li, f in enumerate(line_fractions):
        lines.append(SpaceTime(name=f"P{li + 1}", rows=ch.line_rows(f), fraction=float(f),
                               line_width_px=float(line_width_px), intensity=inten[li],
                               detached=det[li], darkness=dark[li], times_s=times_s))
    f0, f1 = channel_fractions
    chan = SpaceTime(name="channel", rows=ch.line_rows(0.5 * (f0 + f1)), fraction=0.5 * (f0 + f1),
                     line_width_px=float((f1 - f0) * ch.width_px), intensity=inten[-1],
                     detached=det[-1], darkness=dark[-1], times_s=times_s)
    return SpaceTimeSet(lines=lines, channel=chan, gain=gains, times_s=times_s, row_range=row_range)
