"""Contact mask, channel and detached zone, with one threshold per recording.

The camera sees the adhesive contact as a light strip along x on a dark
background; a detachment wave is a dark zone moving inside the strip. The image
is ``I = g(t) * L(x, y) * R(x, y)``: a slowly flickering LED gain ``g(t)``, a
smooth vignetting field ``L`` and the reflectance ``R`` (contact light,
non-contact dark). :func:`build_mask_model` estimates, from a sample of frames
spread over the recording,

* the smooth *contact level* ``C(x, y)`` and *background level* ``B(x, y)``
  (low-order polynomial surfaces fitted to the contact and non-contact pixels of
  the temporal median frame), so that ``n = (I / g - B) / (C - B)`` is ~1 on
  contact and ~0 off contact whatever the vignetting;
* the per-frame gain ``g`` (median ratio of the frame to the median frame on
  contact pixels), which removes flicker;
* one threshold on ``n`` (Otsu on the sampled, smoothed, normalised frames);
* the :class:`~pipeline.channel.Channel`: per column the rows in contact in
  most sampled frames, whose two edges are fitted as straight lines (tilt, width;
  :mod:`pipeline.channel`).

The detached zone of a frame is then the non-contact part of the channel: a
pixel of the smoothed frame ``s`` is detached when ``s <= g T`` with the
threshold map ``T = B + thr (C - B)`` (:meth:`MaskModel.threshold_map`), and the
flicker gain of a frame is :func:`flicker_gains` on the pixels of
:meth:`MaskModel.gain_pixels`. The streaming pass (:mod:`pipeline.spacetime`)
uses the same three.

:func:`build_mask_model` runs its steps in the order of the functions below it;
tasks that may run on several threads (reading and normalising the sample
frames, the median frame in bands of rows) go through its ``map_tasks``
argument (the serial :func:`run_serially` by default;
:func:`pipeline.parallel.thread_map_tasks` supplies threads).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

from ._stats import mad, median_1d, median_frames, median_rows, otsu_threshold
from .channel import Channel, find_channel
from .errors import AnalysisError, ResourceError
from .surfaces import fit_surface

__all__ = ["Channel", "GAIN_CONTACT_MARGIN", "GainPixels", "MASK_MODEL_FRAMES", "MaskModel", "build_mask_model",
           "check_frame_memory", "flicker_gains", "median_1d", "otsu_threshold", "run_serially", "sample_indices",
           "smooth"]


# --------------------------------------------------------------------------- helpers
def sample_indices(n_frames: int, n_samples: int = 40) -> np.ndarray:
    """Frame indices spread evenly over the recording (first and last included)."""
    n_samples = int(max(1, min(n_frames, n_samples)))
    return np.unique(np.round(np.linspace(0, n_frames - 1, n_samples)).astype(int))


def smooth(img: np.ndarray, sigma_y: float, sigma_x: float, *, out: np.ndarray | None = None) -> np.ndarray:
    """Gaussian smoothing of a 2-D image as float32 (OpenCV: fast, releases the GIL).

    Parameters
    ----------
    img : ndarray (h, w)
    sigma_y, sigma_x : float
        Standard deviations in pixels (rows, columns); both <= 0: no smoothing.
    out : ndarray (h, w) of float32, optional
        Written in place (no allocation; ``img`` must then be float32): the
        separable filter with ``cv2.GaussianBlur``'s own kernels, which gives its
        values bit for bit without its per-call kernel set-up.

    Returns
    -------
    ndarray (h, w) of float32
        Reflecting borders.

    Examples
    --------
    >>> import numpy as np
    >>> img = np.zeros((9, 9), np.float32); img[4, 4] = 1.0
    >>> s = smooth(img, 1.0, 1.0)
    >>> round(float(s.sum()), 4), bool(s[4, 4] < 0.2)
    (1.0, True)
    """
    if out is not None:
        kernels = _gaussian_kernels(float(sigma_y), float(sigma_x))
        if kernels is None:
            np.copyto(out, img)
        else:
            cv2.sepFilter2D(img, cv2.CV_32F, kernels[0], kernels[1], dst=out, borderType=cv2.BORDER_REFLECT)
        return out
    img = np.ascontiguousarray(img, dtype=np.float32)
    if sigma_x <= 0 and sigma_y <= 0:
        return img
    return cv2.GaussianBlur(img, (_kernel_size(sigma_x), _kernel_size(sigma_y)), sigmaX=max(sigma_x, 1e-3),
                            sigmaY=max(sigma_y, 1e-3), borderType=cv2.BORDER_REFLECT)


def _kernel_size(sigma: float) -> int:
    """Odd Gaussian kernel size: +-3 sigma (sigma at least 0.3 px)."""
    return 2 * int(np.ceil(3 * max(sigma, 0.3))) + 1


@lru_cache(maxsize=16)
def _gaussian_kernels(sigma_y: float, sigma_x: float):
    """(kx, ky): the float32 kernels ``cv2.GaussianBlur`` builds for :func:`smooth` (None: no smoothing)."""
    if sigma_x <= 0 and sigma_y <= 0:
        return None
    return (cv2.getGaussianKernel(_kernel_size(sigma_x), max(sigma_x, 1e-3), cv2.CV_32F),
            cv2.getGaussianKernel(_kernel_size(sigma_y), max(sigma_y, 1e-3), cv2.CV_32F))


# --------------------------------------------------------------------------- mask model
#: A frame's pixels still in contact, for the second pass of its flicker gain, are those
#: whose normalised value exceeds the threshold by this much (a wide dark zone would
#: otherwise pull the median ratio down).
GAIN_CONTACT_MARGIN = 0.15


@dataclass(frozen=True)
class GainPixels:
    """The pixels a frame's flicker gain is measured on, in a band of rows.

    Attributes
    ----------
    index : ndarray (n,) of intp
        Flat indices within the band of rows.
    reference, background, span : ndarray (n,)
        The median frame (at least 1e-6), ``B`` and ``C - B`` there (the model's
        dtype: float32 for a model from :func:`build_mask_model`).
    keep_level : float
        Normalised level above which a pixel is still in contact in a frame.
    """

    index: np.ndarray
    reference: np.ndarray
    background: np.ndarray
    span: np.ndarray
    keep_level: float


def flicker_gains(values: np.ndarray, px: GainPixels) -> np.ndarray:
    """Flicker gain of frames from their smoothed values at the gain pixels.

    The median ratio of each frame to the median frame, then again on the pixels
    still in contact in that frame (normalised value above ``px.keep_level``;
    when at least 20 and not all of them are). A gain that is not finite and
    positive becomes 1.

    Parameters
    ----------
    values : ndarray (m, n), float
        Row ``j``: frame ``j`` smoothed as the mask model smooths, at ``px.index``.
    px : GainPixels
        From :meth:`MaskModel.gain_pixels`.

    Returns
    -------
    ndarray (m,)
        In the dtype of ``values``.

    Examples
    --------
    >>> import numpy as np
    >>> px = GainPixels(np.arange(30), np.full(30, 100, np.float32), np.zeros(30, np.float32),
    ...                 np.full(30, 100, np.float32), keep_level=0.65)
    >>> frames = np.full((2, 30), 100, np.float32); frames[1] *= 1.25; frames[1, :14] = 5.0
    >>> flicker_gains(frames, px).tolist()       # frame 1: brighter, with a dark zone
    [1.0, 1.25]
    """
    ratio = values / px.reference
    g = median_rows(ratio)
    nsel = np.divide(values, np.maximum(g, 1e-6)[:, None])
    nsel -= px.background
    nsel /= px.span
    keep = nsel > px.keep_level
    for j in range(keep.shape[0]):
        nk = np.count_nonzero(keep[j])
        if 20 <= nk < keep.shape[1]:      # (all kept: the same median)
            g[j] = median_1d(ratio[j][keep[j]])   # (row first: 2-D mixed indexing is slower)
    return np.where(np.isfinite(g) & (g > 0), g, g.dtype.type(1.0)).astype(g.dtype)


@dataclass
class MaskModel:
    """Per-recording model of the image: illumination, threshold and channel.

    Use :meth:`normalize` (float image ~1 on contact, ~0 off contact),
    :meth:`contact` and :meth:`detached` on any frame of the recording; the
    streaming pass uses :meth:`threshold_map` and :meth:`gain_pixels`.
    """

    contact_level: np.ndarray      # C(x, y), float32 (h, w)
    background_level: np.ndarray   # B(x, y), float32 (h, w)
    reference: np.ndarray          # temporal median of the sampled frames, float32 (h, w)
    threshold: float               # on the normalised scale
    channel: Channel
    valid_mask: np.ndarray         # (h, w) bool
    sigma_px: tuple[float, float] = (2.0, 1.0)   # smoothing (rows, columns) before thresholding
    contrast: float = float("nan")  # median C - B in counts
    noise: float = float("nan")     # per-pixel noise in counts (robust estimate)
    _gain_sel: np.ndarray = field(default=None, repr=False)
    _gain_cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        if self._gain_sel is None:
            ref_n = (self.reference - self.background_level) / self.span()
            sel = (ref_n > 0.75) & self.valid_mask & self.channel.mask()
            # a fixed, spread subsample of the contact pixels is plenty for a median gain
            idx = np.flatnonzero(sel)
            if idx.size > 4000:
                idx = idx[:: idx.size // 4000]
                sel = np.zeros(sel.shape, bool)
                sel.ravel()[idx] = True
            self._gain_sel = sel

    def span(self, r0: int = 0, r1: int | None = None) -> np.ndarray:
        """``C - B`` (at least 1e-6) in rows ``r0:r1``: the contrast that normalises a frame."""
        return np.maximum(self.contact_level[r0:r1] - self.background_level[r0:r1], 1e-6)

    def threshold_map(self, r0: int = 0, r1: int | None = None, *,
                      inside: np.ndarray | None = None) -> np.ndarray:
        """The detached-zone threshold in counts: ``T = B + thr (C - B)``, float32.

        A pixel of a frame smoothed by ``sigma_px`` with flicker gain ``g`` is
        detached when its value is at most ``g T`` (``n <= thr`` without forming
        ``n``).

        Parameters
        ----------
        r0, r1 : int
            Rows of the image the map covers.
        inside : ndarray (r1 - r0, w) of bool, optional
            Where detachment can be; elsewhere (and on invalid pixels) the map is
            -inf (never detached).

        Examples
        --------
        >>> import numpy as np
        >>> from pipeline.channel import Channel
        >>> ch = Channel(2.0, 0.0, 7.0, 0.0, width=4, height=10)
        >>> mm = MaskModel(np.full((10, 4), 1000, np.float32), np.full((10, 4), 200, np.float32),
        ...                np.full((10, 4), 1000, np.float32), 0.5, ch, np.ones((10, 4), bool))
        >>> mm.threshold_map(0, 2).tolist()
        [[600.0, 600.0, 600.0, 600.0], [600.0, 600.0, 600.0, 600.0]]
        """
        B = self.background_level[r0:r1].astype(np.float32)
        T = (B + self.threshold * self.span(r0, r1).astype(np.float32)).astype(np.float32)
        if inside is None:
            return T
        return np.where(inside & self.valid_mask[r0:r1], T, -np.inf).astype(np.float32)

    def gain_pixels(self, r0: int = 0, r1: int | None = None, *, max_pixels: int | None = None) -> GainPixels:
        """The pixels of rows ``r0:r1`` that the flicker gain is measured on (cached).

        A fixed subsample of the contact pixels of the median frame (all valid
        pixels of the band when it holds fewer than 20), thinned evenly to at
        most ``max_pixels`` when given.
        """
        r1 = self.valid_mask.shape[0] if r1 is None else r1
        key = (r0, r1, max_pixels)
        got = self._gain_cache.get(key)
        if got is None:
            sel = self._gain_sel[r0:r1]
            if sel.sum() < 20:
                sel = self.valid_mask[r0:r1]
            idx = np.flatnonzero(sel)
            if max_pixels is not None and idx.size > max_pixels:
                idx = idx[:: idx.size // max_pixels]
            got = GainPixels(idx, np.maximum(self.reference[r0:r1].ravel()[idx], 1e-6),
                             self.background_level[r0:r1].ravel()[idx], self.span(r0, r1).ravel()[idx],
                             self.threshold + GAIN_CONTACT_MARGIN)
            self._gain_cache[key] = got
        return got

    # -- per frame -------------------------------------------------------------------
    def gain(self, frame: np.ndarray, r0: int = 0, presmoothed: bool = False) -> float:
        """Flicker gain of a frame (or of rows ``r0:r0+len(frame)`` of one).

        :func:`flicker_gains` on the pixels of :meth:`gain_pixels`; only those
        pixels are read, so this costs little more than the smoothing.
        """
        px = self.gain_pixels(r0, r0 + frame.shape[0])
        f = frame if presmoothed else smooth(frame, *self.sigma_px)
        return float(flicker_gains(np.asarray(f).reshape(1, -1)[:, px.index], px)[0])

    def normalize(self, frame: np.ndarray, r0: int = 0, smoothed: bool = True,
                  gain: float | None = None, return_gain: bool = False):
        """Normalised float32 image: ~1 on contact, ~0 off contact (flicker removed).

        ``frame`` may be a horizontal slab of rows starting at ``r0``. Invalid
        (timestamp) pixels are set to 1 so they never count as detached.
        """
        r1 = r0 + frame.shape[0]
        f = smooth(frame, *self.sigma_px) if smoothed else np.asarray(frame, np.float32)
        g = self.gain(f, r0, presmoothed=True) if gain is None else gain
        n = (f / g - self.background_level[r0:r1]) / self.span(r0, r1)
        valid = self.valid_mask[r0:r1]
        if not valid.all():
            n = np.where(valid, n, 1.0)
        n = n.astype(np.float32, copy=False)
        return (n, g) if return_gain else n

    def contact(self, frame: np.ndarray) -> np.ndarray:
        """(h, w) bool: adhesive contact (light) in this frame; False on invalid pixels."""
        return (self.normalize(frame) > self.threshold) & self.valid_mask

    def detached(self, frame: np.ndarray) -> np.ndarray:
        """(h, w) bool: detached zone = non-contact pixels inside the channel."""
        n = self.normalize(frame)
        return (n <= self.threshold) & self.channel.mask() & self.valid_mask


# --------------------------------------------------------------------------- memory
#: Full frames the contact model holds at once (its 40 samples as float32, plus working copies).
MASK_MODEL_FRAMES = 48


def check_frame_memory(height: int, width: int, *, where: str, total_bytes: int | None = None) -> None:
    """Refuse frames whose contact model alone would not fit in this machine's memory.

    The contact model needs :data:`MASK_MODEL_FRAMES` whole frames as float32 at
    once; everything after it streams rows. ``total_bytes`` defaults to the
    physical memory (``os.sysconf``); nothing is checked where that is unknown.

    Raises
    ------
    ResourceError
        Naming the frame size, the memory it needs and the memory there is.

    Examples
    --------
    >>> check_frame_memory(512, 1024, where="rec.tif", total_bytes=8 << 30)   # 100 MB of 8 GiB: fine
    """
    if total_bytes is None:
        try:
            total_bytes = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            return   # not a POSIX system that says: the analysis will find out itself
    need = MASK_MODEL_FRAMES * int(height) * int(width) * 4
    if need > 0.8 * total_bytes:
        raise ResourceError(where, f"frames of {height} × {width} px need about {need / 2**30:.1f} GiB for the "
                                   f"contact model ({MASK_MODEL_FRAMES} frames as float32), more than this "
                                   f"machine's {total_bytes / 2**30:.1f} GiB allow: crop the frames to the "
                                   "contact strip before the analysis")


# --------------------------------------------------------------------------- building the model
def run_serially(task, n_tasks: int, *, on_done=None) -> list:
    """The default ``map_tasks``: ``[task(0), ..., task(n_tasks - 1)]`` in this thread.

    Any callable with this signature will do (``on_done(i, result)``, when given,
    is called as each task finishes); :func:`pipeline.parallel.parallel_map` with
    its workers bound is one.

    Examples
    --------
    >>> run_serially(lambda i: i * i, 4)
    [0, 1, 4, 9]
    """
    out = []
    for i in range(int(n_tasks)):
        out.append(task(i))
        if on_done is not None:
            on_done(i, out[-1])
    return out


def _valid_pixels(rec, h: int, w: int) -> np.ndarray:
    """The recording's valid-pixel mask (all True when it has none)."""
    valid = getattr(rec, "valid_mask", None)
    return np.asarray(valid if valid is not None else np.ones((h, w), bool), bool)


def _read_samples(rec, idx: np.ndarray, valid: np.ndarray, map_tasks) -> list:
    """The sample frames, each an (h, w) array in its stored dtype.

    Half the memory of float32 for uint16 data, and each one is dropped as soon
    as it is normalised. Invalid pixels (a PCO timestamp) take the median of the
    frame's valid pixels, so they look neither like contact nor like background.
    """
    frames = map_tasks(lambda i: np.asarray(rec[int(idx[i])]), len(idx))
    if any(f.dtype.kind not in "ui" or f.dtype.itemsize > 2 for f in frames):
        frames = [np.asarray(f, np.float32) for f in frames]
    if not valid.all():
        frames = [np.asarray(f, np.float32) for f in frames]
        for f in frames:
            f[~valid] = median_1d(f[valid])
    return frames


def _median_frame(frames: list, map_tasks) -> np.ndarray:
    """The per-pixel median of the sample frames (float32), in bands of 64 rows (one task each)."""
    h = frames[0].shape[0]
    bands = [b for b in np.array_split(np.arange(h), max(1, h // 64)) if b.size]
    parts = map_tasks(lambda i: median_frames([f[bands[i][0]:bands[i][-1] + 1] for f in frames]), len(bands))
    return np.concatenate(parts, axis=0)


def _column_levels(ref_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per column the dark (5 %) and light (95 %) levels of the smoothed median frame,
    blurred along x (handles vignetting along x): ``(lo, span = hi - lo)``."""
    w = ref_s.shape[1]
    # percentiles along the contiguous axis of the transposed image: the same values
    ref_sT = np.ascontiguousarray(ref_s.T)
    lo = np.percentile(ref_sT, 5, axis=1)
    hi = np.percentile(ref_sT, 95, axis=1)
    del ref_sT
    k = max(3, (w // 8) | 1)
    lo = cv2.blur(lo.astype(np.float32)[None, :], (k, 1), borderType=cv2.BORDER_REFLECT).ravel()
    hi = cv2.blur(hi.astype(np.float32)[None, :], (k, 1), borderType=cv2.BORDER_REFLECT).ravel()
    return lo, hi - lo


def _refuse_without_contrast(ref_s: np.ndarray, span: np.ndarray, noise: float, where: str) -> None:
    """AnalysisError when the columns have no light band (naming a band along y if there is one)."""
    min_span = max(3.0 * noise / np.sqrt(50), 1e-3)
    if not np.isfinite(span).all() or np.median(span) < min_span or np.median(span) <= 0:
        # no contrast down the columns: is there a light band across them (a strip along y)?
        row_span = np.percentile(ref_s, 95, axis=1) - np.percentile(ref_s, 5, axis=1)
        if np.isfinite(row_span).all() and np.median(row_span) >= max(min_span, 5.0 * noise):
            raise AnalysisError(where, "contact strip is not along x: the light band runs along the "
                                       "image columns (y); rotate the recording so the strip runs along x.")
        raise AnalysisError(where, "no contact strip found: looked for a light band along x "
                                   "brighter than the dark background, but the image has no contrast "
                                   "(too dark or uniform).")


def _cores(cls1: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Contact and background pixels away from the soft strip edges (and the smoothing's
    leakage): the rough classes eroded, less where too few pixels would remain."""
    ker = np.ones((7, 7), np.uint8)
    contact_core = cv2.erode(cls1.astype(np.uint8), ker).astype(bool)
    if contact_core.sum() < 50:
        contact_core = cv2.erode(cls1.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    back_core = cv2.erode((~cls1 & valid).astype(np.uint8), np.ones((11, 11), np.uint8)).astype(bool)
    if back_core.sum() < 50:
        back_core = cv2.erode((~cls1 & valid).astype(np.uint8), ker).astype(bool)
    return contact_core, back_core


def _level_surfaces(ref: np.ndarray, ref_s: np.ndarray, cls1: np.ndarray, valid: np.ndarray,
                    span: np.ndarray, where: str):
    """Smooth surfaces C (contact level) and B (background level) fitted to the lightly
    smoothed median frame; returns ``(C, B, contact_core, contrast)``.

    The contact band is narrow in y: a low y-degree there. Without visible
    background, B is the low tail of the median frame.
    """
    h = ref.shape[0]
    contact_core, back_core = _cores(cls1, valid)
    ref_fit = smooth(ref, 1.0, 1.0)
    band_rows = float(np.median(cls1.sum(axis=0)))
    C = fit_surface(ref_fit, contact_core, deg_x=4, deg_y=2 if band_rows > 0.4 * h else 1)
    B = fit_surface(ref_fit, back_core, deg_x=4, deg_y=2)
    if C is None:
        raise AnalysisError(where, "no contact strip found: looked for a light band along x "
                                   "and found almost no light pixels.")
    if B is None:
        B = np.full(ref.shape, float(np.percentile(ref_s[valid], 1)), np.float32)
    C = np.maximum(C, B + 0.05 * max(float(np.median(span)), 1e-3)).astype(np.float32)
    contrast = float(np.median((C - B)[contact_core])) if contact_core.any() else float("nan")
    return C, B.astype(np.float32), contact_core, contrast


def _normalised_samples(frames: list, ref: np.ndarray, C: np.ndarray, B: np.ndarray,
                        contact_core: np.ndarray, valid: np.ndarray, sigma_px, map_tasks):
    """The sample frames smoothed, flicker-corrected and normalised (float32, in place),
    and Otsu's sample of them: ``(norm, sample)``.

    Each raw frame is released as it is normalised (``frames[j] = None``). The
    gain is the median ratio to the median frame on at most ~4000 contact-core
    pixels. Otsu's sample is every third valid pixel of each frame, thinned
    further on big frames (at most ~1e6 values in all: the histogram's shape does
    not need more).
    """
    idx = np.flatnonzero(contact_core)
    if idx.size > 4000:
        idx = idx[:: idx.size // 4000]
    ref_sel = np.maximum(ref.ravel()[idx], 1e-6)
    span_cb = C - B
    k_s = len(frames)
    vidx = np.flatnonzero(valid)
    step = max(3, int(np.ceil(k_s * vidx.size / 1_000_000)))
    vidx = vidx[::step]
    sample = np.empty((k_s, vidx.size), np.float32)

    def normalise(j):
        fs = smooth(frames[j], *sigma_px)
        frames[j] = None
        g = float(np.median(fs.ravel()[idx] / ref_sel)) if idx.size else 1.0
        # n = (fs / g - B) / (C - B), in place
        np.divide(fs, g, out=fs)
        np.subtract(fs, B, out=fs)
        np.divide(fs, span_cb, out=fs)
        sample[j] = fs.ravel()[vidx]
        return fs

    return map_tasks(normalise, k_s), sample


def build_mask_model(rec, *, n_samples: int = 40, sigma_px: tuple[float, float] = (2.0, 1.0),
                     where: str | None = None, map_tasks=None) -> MaskModel:
    """Estimate illumination, threshold and channel from frames spread over ``rec``.

    Parameters
    ----------
    rec : Recording-like
        Anything with ``len()``, ``shape``, ``__getitem__`` (frame index) and
        optionally ``valid_mask``.
    n_samples : int
        Number of frames sampled (evenly spread over the recording).
    sigma_px : (float, float)
        Gaussian smoothing (rows, columns) applied before thresholding, against noise.
    where : str, optional
        Name used in error messages (the recording's path).
    map_tasks : callable, optional
        ``map_tasks(task, n_tasks)`` runs independent tasks (reading, smoothing and
        normalising sample frames; the median frame in bands of rows) and returns
        their results in order; default :func:`run_serially`. The result does not
        depend on it. ``recording.rows``-style readers must allow concurrent reads
        if it runs tasks on threads.

    Returns
    -------
    MaskModel

    Raises
    ------
    AnalysisError
        When there is no light strip along x, or the strip is not along x.

    Notes
    -----
    The steps, each a function of this module: the sample frames
    (:func:`sample_indices`, ``_read_samples``); their median frame
    (``_median_frame``); per-column levels and rough classes (``_column_levels``,
    Otsu on them); the level surfaces C and B (``_level_surfaces``); the
    normalised samples and the threshold (``_normalised_samples``, Otsu, kept in
    [0.25, 0.75]); the channel (:func:`pipeline.channel.find_channel`).

    Reads ``n_samples`` whole frames (the strip has to be found first). Memory is
    about ``n_samples`` normalised float32 frames (the raw ones, kept in their
    stored dtype, are dropped one by one as they are normalised): ~90 MB for 40
    frames of 1024 x 512.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.measure import ArrayRecording
    >>> rng = np.random.default_rng(0)
    >>> img = np.full((5, 40, 64), 200.0); img[:, 12:28] = 2000
    >>> img = (img + rng.normal(0, 60, img.shape)).astype(np.uint16)
    >>> rec = ArrayRecording(img, pixel_size_m=2.8e-6, frame_interval_s=1e-3)
    >>> mm = build_mask_model(rec)
    >>> abs(mm.channel.width_px - 16) < 1.0, abs(mm.channel.tilt_deg) < 0.5
    (True, True)
    """
    where = where or str(getattr(rec, "path", None) or "recording")
    map_tasks = map_tasks or run_serially
    n_frames, h, w = (int(s) for s in rec.shape)
    valid = _valid_pixels(rec, h, w)
    frames = _read_samples(rec, sample_indices(n_frames, n_samples), valid, map_tasks)
    ref = _median_frame(frames, map_tasks)
    ref_s = smooth(ref, 3.0, 3.0)
    # pass 1: per-column normalisation -> rough classes
    lo, span = _column_levels(ref_s)
    noise = float(mad(np.diff(np.asarray(frames[len(frames) // 2], np.float32), axis=1), centre=0)) / np.sqrt(2)
    _refuse_without_contrast(ref_s, span, noise, where)
    n1 = (ref_s - lo[None, :]) / np.maximum(span[None, :], 1e-6)
    cls1 = (n1 > otsu_threshold(n1[valid])) & valid
    # pass 2: level surfaces, then the threshold on the normalised sample frames
    C, B, contact_core, contrast = _level_surfaces(ref, ref_s, cls1, valid, span, where)
    norm, sample = _normalised_samples(frames, ref, C, B, contact_core, valid, sigma_px, map_tasks)
    del frames
    thr = otsu_threshold(sample)
    del sample
    if not np.isfinite(thr) or not 0.25 <= thr <= 0.75:
        thr = 0.5
    ch = find_channel(norm, thr, valid, where=where)
    return MaskModel(contact_level=C, background_level=B, reference=ref, threshold=float(thr), channel=ch,
                     valid_mask=valid, sigma_px=tuple(sigma_px), contrast=contrast, noise=noise)
