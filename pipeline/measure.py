"""measure_recording: every detachment wave of a recording — branch, speed, unit slip, frequency.

One streaming pass reads the channel's rows of every frame once (masks →
space–time diagrams along P1–P3 and over the channel); the waves are found and
fitted in the diagrams; then only the frames around each wave are read back
(texture registration, particles, slip profiles).
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .errors import AnalysisError, MetadataError, ParameterError
from .masks import Channel, MaskModel, build_mask_model, check_frame_memory
from .parallel import parallel_map, process_map, release_memory, shared_empty, stream_workers, thread_map_tasks
from . import steering
from .spacetime import SpaceTime, stream_spacetime
from .waves import WaveTrack, detect_waves

__all__ = ["Measurement", "measure_recording", "measure_waves", "ArrayRecording", "ImageScale", "WAVE_COLUMNS"]

WAVE_COLUMNS = ["wave_id", "branch", "c_m_s", "c_stderr_m_s", "dx_um", "dx_stderr_um", "dx_tracks_um",
                "zone_width_um", "frame_first", "frame_last", "t_first_s", "t_last_s",
                # extras
                "t_center_s", "x_first_px", "x_last_px", "n_frames_fit", "lines_used", "dx_agreement_um",
                "dx_tracks_stderr_um", "n_slip_windows", "c_lines_m_s",
                "zone_width_stderr_um", "zone_width_over_dx", "complete"]


@dataclass
class _Meta:
    pixel_size_m: float | None
    frame_interval_s: float | None
    frame_times_s: np.ndarray | None = None
    dropped_frames: np.ndarray | None = None
    has_timestamps: bool = False
    bit_depth: int | None = None
    exposure_s: float | None = None


class ArrayRecording:
    """A numpy stack (n, h, w) seen as a recording (same duck type as ``pipeline.io.Recording``).

    Examples
    --------
    >>> import numpy as np
    >>> rec = ArrayRecording(np.zeros((4, 8, 16), np.uint16), pixel_size_m=2.8e-6, frame_interval_s=1e-3)
    >>> rec.rows(2, 5).shape
    (4, 3, 16)
    """

    def __init__(self, frames, pixel_size_m=None, frame_interval_s=None, frame_times_s=None,
                 valid_mask=None, path="array"):
        self._a = np.asarray(frames)
        if self._a.ndim != 3:
            raise ValueError("frames must be (n_frames, height, width)")
        has_ts = frame_times_s is not None
        if frame_times_s is None and frame_interval_s is not None:
            frame_times_s = np.arange(len(self._a)) * float(frame_interval_s)
        self.metadata = _Meta(pixel_size_m, frame_interval_s,
                              None if frame_times_s is None else np.asarray(frame_times_s, float),
                              np.array([], int), has_ts)
        self.valid_mask = (np.ones(self._a.shape[1:], bool) if valid_mask is None
                           else np.asarray(valid_mask, bool))
        self.path = path

    def __len__(self):
        return self._a.shape[0]

    @property
    def shape(self):
        return self._a.shape

    @property
    def dtype(self):
        return self._a.dtype

    def __getitem__(self, i):
        return self._a[i]

    def rows(self, r0, r1, frames=None):
        if frames is None:
            return self._a[:, r0:r1]
        return self._a[np.asarray(frames, int), r0:r1]

    def iter_chunks(self, n):
        for i in range(0, len(self), n):
            yield i, self._a[i:i + n]


# --------------------------------------------------------------------------- result
@dataclass
class Measurement:
    """Everything measured in one recording (see docs/architecture.md)."""

    waves: pd.DataFrame
    summary: dict
    channel: Channel
    lines: list[SpaceTime]
    bands: pd.DataFrame
    slip_profiles: dict
    tracks: pd.DataFrame
    mask_model: MaskModel
    timings: dict = field(default_factory=dict)
    channel_diagram: SpaceTime | None = None
    detection: dict = field(default_factory=dict)


# --------------------------------------------------------------------------- image -> SI
@dataclass(frozen=True)
class ImageScale:
    """The measurement's one conversion from image units to SI, signed along V0.

    Lengths and speeds in the image are along its columns (x, pixels); along the
    tilted strip they are ``1 / cos_tilt`` longer. Quantities measured along the
    strip already (the unit slip of :func:`pipeline.slip.measure_slip`, the
    texture drift) only take the pixel size. "Signed" quantities are positive
    along V0: multiplied by ``sign`` (+1 when V0 points to +x in the image).

    Attributes
    ----------
    pixel_m : float
        Pixel size (m).
    cos_tilt : float
        cos of the channel's tilt (:attr:`pipeline.masks.Channel.cos_tilt`).
    sign : {+1, -1}
        Direction of V0 along the image's x.

    Examples
    --------
    >>> s = ImageScale(pixel_m=2.5e-6, cos_tilt=1.0, sign=-1)
    >>> s.speed_m_s(-20_000.0), s.slip_um(8.0), s.length_um(4.0)
    (0.05, -20.0, 10.0)
    """

    pixel_m: float
    cos_tilt: float
    sign: int

    def speed_m_s(self, v_px_s):
        """An image-x speed (px/s) as a speed along the strip (m/s), signed along V0."""
        return v_px_s * self.pixel_m / self.cos_tilt * self.sign

    def speed_se_m_s(self, se_px_s):
        """The standard error of :meth:`speed_m_s` (unsigned)."""
        return se_px_s * self.pixel_m / self.cos_tilt

    def length_um(self, x_px):
        """An image-x length (px) as a length along the strip (µm, unsigned)."""
        return x_px / self.cos_tilt * self.pixel_m * 1e6

    def slip_um(self, dx_px):
        """A displacement along the strip (px) in µm, signed along V0."""
        return dx_px * self.pixel_m * 1e6 * self.sign

    def slip_se_um(self, se_px):
        """A standard error of a displacement along the strip (px) in µm."""
        return se_px * self.pixel_m * 1e6

    def drift_m_s(self, v_px_s):
        """A texture drift along the strip (px/s) in m/s, signed along V0."""
        return v_px_s * self.pixel_m * self.sign

    def drift_se_m_s(self, se_px_s):
        """The standard error of :meth:`drift_m_s` (unsigned)."""
        return se_px_s * self.pixel_m

    def width_um(self, w_px):
        """A width across the strip (px, measured perpendicular to it) in µm."""
        return w_px * self.pixel_m * 1e6

    def along_v0(self, q):
        """A quantity signed along the image's +x, signed along V0 instead."""
        return q * self.sign


def _require(rec, name: str, where: str):
    if hasattr(rec, "require"):
        return rec.require(name)
    value = getattr(getattr(rec, "metadata", None), name, None)
    if value is None:
        what = {"pixel_size_m": "pixel size", "frame_interval_s": "frame interval"}.get(name, name)
        raise MetadataError(where, f"the {what} is unknown: give it as an argument or in recording.toml")
    return value


def _frame_times(rec, dt: float, where: str) -> np.ndarray:
    """The exact frame times (s) from the metadata, else ``i * dt``; refuses recordings
    too short for a wave and frames too large for the contact model."""
    n_frames, h, w = (int(s) for s in rec.shape)
    check_frame_memory(h, w, where=where)
    if n_frames < 3:
        raise AnalysisError(where, f"the recording has {n_frames} frame(s); a wave needs at least 3 "
                                   "frames to be detected and its speed fitted")
    times = getattr(rec.metadata, "frame_times_s", None)
    times = np.arange(n_frames) * dt if times is None else np.asarray(times, float)
    if times.size != n_frames or not np.all(np.diff(times) > 0):
        times = np.arange(n_frames) * dt
    return times


def _progress_bar(total: int, desc: str, unit: str):
    """A tqdm bar on stderr that disappears when done."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=False)


def _empty_waves() -> pd.DataFrame:
    df = pd.DataFrame({c: pd.Series(dtype=float) for c in WAVE_COLUMNS})
    for c in ("wave_id", "frame_first", "frame_last", "n_frames_fit", "n_slip_windows"):
        df[c] = df[c].astype("int64")
    df["branch"] = df["branch"].astype(object)
    df["lines_used"] = df["lines_used"].astype(object)
    df["complete"] = df["complete"].astype(bool)
    return df


def measure_recording(rec, *, v0_m_s: float | None = None, sliding_sign: int = +1,
                      line_fractions=(0.25, 0.5, 0.75), line_width_px: float | None = None,
                      user_lines=None, workers: int = 2, progress: bool = True) -> Measurement:
    """Measure every detachment wave of a recording.

    Parameters
    ----------
    rec : Recording
        From :func:`pipeline.io.open_recording` (or any object with the same
        duck type, e.g. :class:`ArrayRecording`). Needs the pixel size and the
        frame interval; exact frame times (PCO timestamps, dropped frames) are
        used when the metadata has them.
    v0_m_s : float, optional
        The imposed sliding speed, for the check n·Δx = V0 (else the measured drift).
    sliding_sign : {+1, -1}
        +1 when V0 points to +x (image columns), -1 when to -x. Speeds and
        slips are reported signed along V0.
    line_fractions : sequence of float
        Lines P1, P2, ... across the channel (0 top edge, 1 bottom edge).
    user_lines : pipeline.steering.UserLines, optional
        The user's lines (fractions, rows or drawn lines), placed on the channel once it
        is found; they replace ``line_fractions``.
    line_width_px : float, optional
        Width each line averages over (default 10 % of the channel width).
    workers : int
        Workers of the streaming pass, the detection and the per-wave stage: forked
        processes where available, else threads (:mod:`pipeline.parallel`); the
        results do not depend on it.
    progress : bool
        tqdm progress on stderr.

    Returns
    -------
    Measurement

    Raises
    ------
    MetadataError
        Pixel size or frame interval unknown.
    AnalysisError
        No contact strip along x, or too few frames.

    Examples
    --------
    >>> from pipeline.synth import SynthConfig, render
    >>> frames, truth = render(SynthConfig(width=192, height=48, n_frames=40, n_waves=1,
    ...                        wave_c_m_s=0.05, wave_dx_m=30e-6, seed=2))
    >>> m = measure_recording(ArrayRecording(frames, 2.8e-6, 2e-4), progress=False)
    >>> list(m.waves["branch"])
    ['+']
    """
    where, px, dt, times = _checked_inputs(rec, sliding_sign, v0_m_s)
    timings = {}

    t0 = time.perf_counter()
    mm = build_mask_model(rec, where=where, map_tasks=thread_map_tasks(workers))
    line_fractions = steering.line_fractions(mm.channel, user_lines, default=line_fractions)
    timings["mask_s"] = time.perf_counter() - t0
    release_memory()

    t0 = time.perf_counter()
    map_tasks, empty = stream_workers(workers)
    st = stream_spacetime(rec, mm, times, line_fractions=line_fractions, line_width_px=line_width_px,
                          map_tasks=map_tasks, empty=empty, progress=progress,
                          # detached fraction and darkness lie in [0, 1]: float16 keeps 3 significant
                          # digits (far below the diagrams' noise) in half the memory
                          dtype=np.float16)
    timings["spacetime_s"] = time.perf_counter() - t0
    release_memory()

    t0 = time.perf_counter()
    n_pass = min(2, max(1, int(workers)))      # two independent detection passes
    tracks, det = detect_waves(st.channel.darkness, times, [(l.name, l.darkness) for l in st.lines],
                               map_tasks=process_map(n_pass),
                               diff_out=shared_empty(st.channel.darkness.shape, np.float32, shared=n_pass > 1))
    timings["waves_s"] = time.perf_counter() - t0
    release_memory()

    t0 = time.perf_counter()
    from .parallel import single_threaded

    # thousands of small matrix products and filters: extra BLAS/OpenCV threads only cost CPU
    with single_threaded():
        waves_df, bands_df, profiles, tracks_df, v0_meas, v0_meas_se = measure_waves(
            rec, mm, tracks, times, px, dt, sliding_sign=sliding_sign, gains=st.gain, workers=workers,
            progress=progress)
    timings["slip_s"] = time.perf_counter() - t0

    ch = mm.channel
    summary = _summary(waves_df, det, mm, times, v0_m_s=v0_m_s, v0_meas=v0_meas, v0_meas_se=v0_meas_se,
                       scale=ImageScale(px, ch.cos_tilt, sliding_sign), dt=dt)
    return Measurement(waves=waves_df, summary=summary, channel=ch, lines=st.lines, bands=bands_df,
                       slip_profiles=profiles, tracks=tracks_df, mask_model=mm, timings=timings,
                       channel_diagram=st.channel, detection=det)


def _checked_inputs(rec, sliding_sign: int, v0_m_s: float | None) -> tuple[str, float, float, np.ndarray]:
    """The recording's name, pixel size, frame interval and frame times, after checking the options."""
    where = str(getattr(rec, "path", None) or "recording")
    if sliding_sign not in (1, -1):
        raise ParameterError("sliding_sign", f"must be +1 or -1, got {sliding_sign!r}")
    if v0_m_s is not None and not (np.isfinite(v0_m_s) and v0_m_s > 0):
        raise ParameterError("v0_m_s", f"must be a positive speed, got {v0_m_s!r}")
    px = float(_require(rec, "pixel_size_m", where))
    dt = float(_require(rec, "frame_interval_s", where))
    return where, px, dt, _frame_times(rec, dt, where)


def _summary(waves_df: pd.DataFrame, det: dict, mm: MaskModel, times: np.ndarray, *,
             v0_m_s, v0_meas: float, v0_meas_se: float, scale: ImageScale, dt: float) -> dict:
    """The measurement's summary: counts, frequencies and V0 checks, geometry, detection."""
    from .frequency import frequency_summary

    ch = mm.channel
    v0_check = v0_m_s if v0_m_s is not None else (v0_meas if np.isfinite(v0_meas) else None)
    freq = frequency_summary(waves_df, v0_check, None if v0_m_s is not None else v0_meas_se)
    summary = {
        "n_waves": int(len(waves_df)),
        "n_plus": int((waves_df["branch"] == "+").sum()) if len(waves_df) else 0,
        "n_minus": int((waves_df["branch"] == "-").sum()) if len(waves_df) else 0,
        "frequency_plus_hz": freq["frequency_plus_hz"],
        "frequency_minus_hz": freq["frequency_minus_hz"],
        "v0_measured_m_s": v0_meas,
        "v0_measured_stderr_m_s": v0_meas_se,
        "v0_from_n_dx_m_s": freq["v0_from_n_dx_m_s"],
        "v0_from_n_dx_m_s_stderr": freq["v0_from_n_dx_m_s_stderr"],
        "frequency": freq["branches"],
        "v0_given_m_s": v0_m_s,
        "n_dx_over_v0": freq["n_dx_over_v0"],
        "pixel_size_m": scale.pixel_m, "frame_interval_s": dt, "n_frames": int(times.size),
        "duration_s": float(times[-1] - times[0]),
        "channel_tilt_deg": ch.tilt_deg, "channel_width_um": scale.width_um(ch.width_px),
        "threshold": mm.threshold,
        "detection_level": det["level"], "diagram_noise": det["noise"],
        "rejected_candidates": det["rejected"],
    }
    if not len(waves_df):
        why = ", ".join(f"{n} {r}" for r, n in det["rejected"].items())
        summary["reason"] = ("no detachment wave found: no dark band moved coherently along the strip "
                             f"(darker than {det['level']:.3f} of the contact contrast, seen in >= 3 frames)"
                             + (f"; candidates rejected: {why}" if why else ""))
    return summary


def measure_waves(rec, mm: MaskModel, tracks: list[WaveTrack], times: np.ndarray, px: float, dt: float, *,
                  sliding_sign: int = +1, gains: np.ndarray | None = None, workers: int = 1,
                  progress: bool = False):
    """The per-wave stage of :func:`measure_recording`: slip, particles, slip profiles, V0 drift.

    Reads back only the frames (and the channel rows the windows reach) around
    each wave, through a bounded cache (:class:`pipeline.slip.FrameCache`, 64 frames per worker
    of raw rows). Call it inside :func:`pipeline.parallel.single_threaded` for speed.

    Parameters
    ----------
    rec : Recording-like
        The recording (``rows(r0, r1, frames)``).
    mm : MaskModel
        From :func:`pipeline.masks.build_mask_model`.
    tracks : list of WaveTrack
        From :func:`pipeline.waves.detect_waves`.
    times : ndarray (n_frames,)
        Frame times (s).
    px, dt : float
        Pixel size (m) and frame interval (s).
    sliding_sign : {+1, -1}
        Direction of V0 along x.
    gains : ndarray (n_frames,), optional
        The streaming pass's flicker gain per frame (else computed again for each frame read).
    workers : int
        Processes (threads where forking is not available, see
        :mod:`pipeline.parallel`) measuring waves at once, one frame cache each;
        the output does not depend on it.
    progress : bool
        tqdm progress on stderr.

    Returns
    -------
    waves_df, bands_df : DataFrame
        One row per wave (:data:`WAVE_COLUMNS`) and per wave and line.
    profiles : dict
        wave_id -> DataFrame of the slip profiles.
    tracks_df : DataFrame
        Marker/dirt particle positions.
    v0_measured_m_s, v0_measured_stderr_m_s : float
        V0 from the texture drift, chained over the stick phases
        (:func:`pipeline.slip.texture_drift_v0`), and its standard error; NaN with
        fewer than 2 waves or when no step of the chain matched unambiguously.
    """
    n_frames, h, w = (int(s) for s in rec.shape)
    from .slip import FrameCache, WaveGeometry, coverage, texture_drift_v0

    ch = mm.channel
    x_mid = 0.5 * (w - 1)
    geoms = [WaveGeometry.from_track(tr) for tr in tracks]
    covered = coverage(geoms, times, w)
    ra, rb = _cache_rows(ch, w)
    # one bounded frame cache per worker (a cache is not shared): 64 frames of these rows
    # each (~20 MB at 1024 px; a request holds more only while it needs them). With half of
    # it per worker, the slip profiles and markers would read again frames the texture
    # windows had just read
    n_workers = max(1, min(int(workers), len(tracks) + 1))
    cache_frames = 64
    local = threading.local()

    def cache_of_thread():
        c = getattr(local, "cache", None)
        if c is None:
            c = local.cache = FrameCache(rec, mm, ra, rb, max_frames=cache_frames, gains=gains)
        return c

    exposure = getattr(getattr(rec, "metadata", None), "exposure_s", None)
    bar = _progress_bar(len(tracks), "waves", "wave") if progress and tracks else None

    def task(k):
        """Wave ``k``, or the texture drift for the last task."""
        if k < len(tracks):
            return _measure_one_wave(rec, mm, tracks[k], geoms[k], times, covered, cache_of_thread(), px, dt,
                                     sliding_sign, x_mid, exposure)
        return (texture_drift_v0(mm, times, covered, cache_of_thread()) if len(tracks) >= 2
                else (np.nan, np.nan, np.nan))

    def done(k, _res):
        if bar is not None and k < len(tracks):
            bar.update(1)

    # the waves are independent: on ``workers`` forked processes (or threads), each with its
    # own frame cache; results are collected in wave order (the same output as serial)
    outs = parallel_map(task, len(tracks) + 1, n_workers, on_done=done)
    drift_res = outs.pop()
    if bar is not None:
        bar.close()
    waves_df, bands_df, profiles, tracks_df = _collect(outs)

    # V0 from the drift of the texture over whole cycles (needs >= 2 waves)
    drift_px_s, _span, drift_se = drift_res
    si = ImageScale(px, ch.cos_tilt, sliding_sign)
    v0_meas, v0_se = ((si.drift_m_s(drift_px_s), si.drift_se_m_s(drift_se))
                      if len(tracks) >= 2 and np.isfinite(drift_px_s) else (float("nan"), float("nan")))
    return waves_df, bands_df, profiles, tracks_df, v0_meas, v0_se


def _cache_rows(ch: Channel, w: int) -> tuple[int, int]:
    """Rows the per-wave frame cache keeps: those the windows (and the markers in them)
    can reach, 12-88 % across the channel plus the row shifts of a match and a marker's
    patch (the whole channel when that band would be narrower than 40 rows)."""
    ra, rb = ch.row_range(margin=0)
    xs_end = np.array([0.0, w - 1.0])
    lo = int(np.floor(min(ch.line_rows(0.12, xs_end)))) - 12
    hi = int(np.ceil(max(ch.line_rows(0.88, xs_end)))) + 13
    if hi - lo >= 40:
        ra, rb = max(ra, lo), min(rb, hi)
    return ra, rb


def _collect(outs: list):
    """The per-wave results, in wave order, as the waves, bands and particle-track tables
    and the slip profiles by wave id (track ids unique over the recording)."""
    rows, bands, profiles, all_tracks = [], [], {}, []
    n_ids = 0
    for k, (row, bnd, prof, tdf) in enumerate(outs):
        rows.append(dict(row, wave_id=k))
        bands.extend(dict(b, wave_id=k) for b in bnd)
        profiles[k] = prof
        if tdf is not None and len(tdf):
            # track ids unique over the recording, in wave order
            tdf = tdf.copy()
            tdf["track_id"] = tdf["track_id"] + n_ids
            n_ids += len(tdf["track_id"].unique())
            tdf.insert(0, "wave_id", k)
            all_tracks.append(tdf)

    waves_df = pd.DataFrame(rows, columns=WAVE_COLUMNS) if rows else _empty_waves()
    bands_df = pd.DataFrame(bands, columns=["wave_id", "line", "v_px_s", "x0_px", "t_ref_s", "se_v_px_s",
                                            "t_first_s", "t_last_s", "n"])
    tracks_df = (pd.concat(all_tracks, ignore_index=True) if all_tracks
                 else pd.DataFrame(columns=["wave_id", "track_id", "frame", "x_px", "y_px"]))
    return waves_df, bands_df, profiles, tracks_df


def _complete(g, times: np.ndarray, width: int) -> bool:
    """False when the recording's first or last frame cuts the wave: it is seen in the
    first (last) two frames and its law still has the zone in view there."""
    n = times.size

    def in_view(t):
        x = float(g.x(t))
        return -g.half_width <= x <= width - 1 + g.half_width

    cut_start = g.frame_first <= 1 and in_view(times[0])
    cut_end = g.frame_last >= n - 2 and in_view(times[-1])
    return not (cut_start or cut_end)


def _measure_one_wave(rec, mm: MaskModel, tr: WaveTrack, g, times: np.ndarray, covered: np.ndarray, cache,
                      px: float, dt: float, sliding_sign: int, x_mid: float, exposure_s: float | None = None):
    """One wave of :func:`measure_waves`: (row of the waves table, band rows, slip profiles,
    particle tracks with this wave's own track ids from 0, or None)."""
    from .slip import marker_profile, measure_slip, particle_step, particles_with_step, slip_profile
    from .zone import zone_width

    ch = mm.channel
    cos = ch.cos_tilt
    sl = measure_slip(rec, mm, g, times, covered, cache)
    dxp = sl.dx_px
    max_slip = max(3.0 * 2 * g.half_width, 40.0)
    step, step_se, tdf = (particle_step(sl.windows, mm, max_slip, ch.slope, sign=sliding_sign)
                          if sl.windows else (np.nan, np.nan, None))
    # slip profiles at up to three windows spread along the crossing
    wins = sl.windows
    if wins:
        pick = sorted({int(round(q * (len(wins) - 1))) for q in (0.25, 0.5, 0.75)})
        j_mid = len(wins) // 2
        # in time order, the markers right after the texture profile of (about) the same
        # window: its frames are still in the cache
        texture = {j: slip_profile(mm, g, times, cache, wins[j], px).assign(method="texture")
                   for j in pick if j <= j_mid}
        # markers stay visible inside the zone: they give the slip during the passage
        follow = tdf
        if (follow is None or not len(follow)) and np.isfinite(dxp):
            follow = particles_with_step(wins, mm, dxp / cos, ch.slope)
        mp = None
        if follow is not None and len(follow):
            mp = marker_profile(cache, mm, follow, wins[j_mid], times, px, geom=g)
        texture.update({j: slip_profile(mm, g, times, cache, wins[j], px).assign(method="texture")
                        for j in pick if j > j_mid})
        dfs = [texture[j] for j in pick]
        if mp is not None and len(mp):
            dfs.append(mp.assign(method="marker"))
        prof = pd.concat(dfs, ignore_index=True)
    else:
        # no window saw the slip (e.g. a wave cut off by the recording's end): an empty
        # profile with the usual columns and types
        prof = pd.DataFrame({"t_s": pd.Series(dtype=float), "x_m": pd.Series(dtype=float),
                             "ux_m": pd.Series(dtype=float), "frame": pd.Series(dtype="int64"),
                             "in_zone": pd.Series(dtype=bool), "method": pd.Series(dtype=object)})
    si = ImageScale(px, cos, sliding_sign)
    if wins:
        prof["ux_m"] = si.along_v0(prof["ux_m"].astype(float))
    f = tr.fits["centre"]
    c = si.speed_m_s(tr.v_px_s)
    se_c = si.speed_se_m_s(tr.se_v_px_s)
    t_c = float(f.t_at(x_mid))
    tt = tr.times
    if not (tt.min() - dt <= t_c <= tt.max() + dt):
        t_c = float("nan")
    dx_um = si.slip_um(dxp)
    zw_px, zw_se_px = zone_width(cache, mm, g, times, exposure_s=exposure_s, covered=covered)
    zw_um = si.length_um(zw_px)
    dx_se_um = si.slip_se_um(sl.dx_stderr_px)
    dxt_um = si.along_v0(si.length_um(step)) if np.isfinite(step) else np.nan
    lines_used = [n for n in tr.fits if n.startswith("P")]
    row = {
        "wave_id": None, "branch": "+" if c > 0 else "-", "c_m_s": c, "c_stderr_m_s": se_c,
        "dx_um": dx_um, "dx_stderr_um": dx_se_um, "dx_tracks_um": dxt_um,
        "zone_width_um": zw_um,
        "frame_first": int(tr.frames.min()), "frame_last": int(tr.frames.max()),
        "t_first_s": float(times[tr.frames.min()]), "t_last_s": float(times[tr.frames.max()]),
        "t_center_s": t_c, "x_first_px": float(f.x(tt.min())), "x_last_px": float(f.x(tt.max())),
        "n_frames_fit": int(f.n), "lines_used": ",".join(lines_used),
        "dx_agreement_um": dxt_um - dx_um if np.isfinite(dxt_um) and np.isfinite(dx_um) else np.nan,
        "dx_tracks_stderr_um": si.slip_se_um(step_se) if np.isfinite(step_se) else np.nan,
        "n_slip_windows": int(sl.n_windows),
        "c_lines_m_s": ";".join(f"{n}={si.speed_m_s(tr.fits[n].v):.6g}" for n in lines_used),
        "zone_width_stderr_um": si.length_um(zw_se_px),
        "zone_width_over_dx": zw_um / abs(dx_um) if np.isfinite(dx_um) and dx_um != 0 else np.nan,
        "complete": _complete(g, times, mm.channel.width),
    }
    bands = [{"wave_id": None, "line": name, "v_px_s": fl.v, "x0_px": fl.x0, "t_ref_s": fl.t_ref,
              "se_v_px_s": fl.se_v, "t_first_s": float(tt.min()), "t_last_s": float(tt.max()), "n": fl.n}
             for name, fl in tr.fits.items()]
    return row, bands, prof, tdf
