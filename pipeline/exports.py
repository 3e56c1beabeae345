"""Files of a result folder that other tools read: Fiji, trackpy, pandas, KymoButler.

Each function takes plain data (arrays, data frames, numbers) and returns the
file's bytes or text; :func:`write_exports` writes them all into a result
folder (:meth:`pipeline.job.Result.save` calls it)::

    spacetime/P1.tif …           each space–time diagram's intensity, 32-bit float,
    spacetime/channel.tif        calibrated for ImageJ/Fiji: x in µm, t in ms
    spacetime/P1_detached.tif …  the detached fraction (0 on contact, 1 detached)
    bands.csv                    per wave and line: the fitted straight band x(t), SI
    tracks.csv                   particle positions in trackpy's long form
    slip_profiles.csv            observed slip u_x(t) of each wave, long form

Conventions (:data:`FORMAT_VERSION` in ``summary.json["format_version"]``):

* every column, its unit and meaning are listed in :mod:`pipeline.schema`, the
  CSV text is :func:`pipeline.schema.csv_text`;
* x is along the image's x axis (the columns of the frames, from the left
  edge, increasing to the right), in bands.csv, tracks.csv and
  slip_profiles.csv alike, whatever the sliding direction; ``ux_m`` of
  slip_profiles.csv is the displacement along that axis too (multiply by the
  sliding sign, ``summary.json["parameters"]["sliding_direction"]``, for the
  slip along V0 that waves.csv's ``dx_um`` gives);
* times are those of the frames (``frame_times_s``: the camera's timestamps
  when it wrote them); the TIFFs are calibrated with the nominal frame
  interval, one row per frame.

With ``comment=True`` each CSV starts with one ``# detwave <version>`` line
(pandas: ``read_csv(path, comment="#")``); ``waves.csv`` never has it.

Examples
--------
>>> import numpy as np, tifffile, io
>>> data = spacetime_tiff(np.zeros((3, 4)), pixel_size_m=2e-6, frame_interval_s=5e-4)
>>> with tifffile.TiffFile(io.BytesIO(data)) as tif:
...     tif.imagej_metadata["unit"], tif.imagej_metadata["yunit"], tif.pages[0].dtype.name
('um', 'ms', 'float32')
"""
from __future__ import annotations

import io
import math
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd

from . import schema
from .schema import FORMAT_VERSION, version_comment

__all__ = ["FORMAT_VERSION", "BANDS_COLUMNS", "TRACKS_COLUMNS", "SLIP_COLUMNS", "version_comment",
           "spacetime_tiff", "bands_csv", "tracks_csv", "slip_profiles_csv", "write_exports"]

#: Columns of bands.csv (:data:`pipeline.schema.FILES`).
BANDS_COLUMNS = schema.names("bands.csv")
#: Columns of tracks.csv (trackpy's ``particle, frame, x, y`` first; x, y in pixels).
TRACKS_COLUMNS = schema.names("tracks.csv")
#: Columns of slip_profiles.csv.
SLIP_COLUMNS = schema.names("slip_profiles.csv")

_CHUNK_ROWS = 4096   # rows of a float16 diagram cast to float32 at a time (bounded temporary)


def _float32(image: Any) -> np.ndarray:
    """A C-contiguous float32 copy, cast in blocks of rows (a float16 diagram stays small)."""
    a = np.asarray(image)
    if a.dtype == np.float32 and a.flags.c_contiguous:
        return a
    out = np.empty(a.shape, np.float32)
    for r in range(0, a.shape[0], _CHUNK_ROWS):
        out[r:r + _CHUNK_ROWS] = a[r:r + _CHUNK_ROWS]
    return out


def spacetime_tiff(image: Any, *, pixel_size_m: float, frame_interval_s: float, label: str = "") -> bytes:
    """One space–time diagram as a calibrated 32-bit ImageJ TIFF.

    Parameters
    ----------
    image : array (n_frames, width)
        One row per frame, one column per image column.
    pixel_size_m, frame_interval_s : float
        The calibration: Fiji shows x in µm and t (the image's y) in ms.
    label : str
        Stored as the ImageJ ``info`` text (what the diagram is).

    Returns
    -------
    bytes

    Examples
    --------
    >>> import numpy as np, tifffile, io
    >>> b = spacetime_tiff(np.ones((2, 5), np.float16), pixel_size_m=2.8e-6, frame_interval_s=2e-4)
    >>> with tifffile.TiffFile(io.BytesIO(b)) as tif:
    ...     x = tif.pages[0].tags["XResolution"].value
    >>> round(x[0] / x[1], 6)      # pixels per µm
    0.357143
    """
    import tifffile

    a = _float32(image)
    if a.ndim != 2:
        raise ValueError(f"a space–time diagram is 2-D (frames, columns), not of shape {a.shape}")
    px_um, dt_ms = float(pixel_size_m) * 1e6, float(frame_interval_s) * 1e3
    if not (math.isfinite(px_um) and px_um > 0 and math.isfinite(dt_ms) and dt_ms > 0):
        raise ValueError(f"the calibration must be positive: pixel {pixel_size_m!r} m, interval {frame_interval_s!r} s")
    finite = a[np.isfinite(a)]
    meta: dict[str, Any] = {"unit": "um", "yunit": "ms"}
    if finite.size:
        meta.update(min=float(finite.min()), max=float(finite.max()))   # Fiji's display range
    if label:
        meta["info"] = label
    buf = io.BytesIO()
    tifffile.imwrite(buf, a, imagej=True, resolution=(1.0 / px_um, 1.0 / dt_ms), metadata=meta)
    return buf.getvalue()


def bands_csv(bands: pd.DataFrame, waves: pd.DataFrame, *, pixel_size_m: float, comment: bool = False) -> str:
    """bands.csv: each wave's straight-line fits x(t) = x_ref + v (t − t_ref), per line.

    Parameters
    ----------
    bands : DataFrame
        ``Measurement.bands``: ``wave_id, line, v_px_s, x0_px, t_ref_s, se_v_px_s,
        t_first_s, t_last_s, n`` (``line``: ``P1``…, ``centre``, ``edge_lo``,
        ``edge_hi`` — the band's two edges —, ``halfpeak``).
    waves : DataFrame
        The waves table (``wave_id, frame_first, frame_last``) for the frame range.
    pixel_size_m : float
    comment : bool
        Start with the ``# detwave <version>`` line.

    Returns
    -------
    str
        :data:`BANDS_COLUMNS`; x along the image axis, ``x_first_m``/``x_last_m``
        the fitted x at ``t_first_s``/``t_last_s``.

    Examples
    --------
    >>> b = pd.DataFrame({"wave_id": [0], "line": ["P1"], "v_px_s": [100.0], "x0_px": [50.0],
    ...                   "t_ref_s": [0.1], "se_v_px_s": [1.0], "t_first_s": [0.0], "t_last_s": [0.2], "n": [40]})
    >>> w = pd.DataFrame({"wave_id": [0], "frame_first": [0], "frame_last": [40]})
    >>> print(bands_csv(b, w, pixel_size_m=1e-6).splitlines()[1])
    0,P1,0,40,0,0.2,0.1,5e-05,0.0001,1e-06,4e-05,6e-05,50,100,40
    """
    px = float(pixel_size_m)
    b = bands.reset_index(drop=True)
    frames = waves.set_index("wave_id")[["frame_first", "frame_last"]] if len(waves) else None
    v = b["v_px_s"].astype(float)
    x0 = b["x0_px"].astype(float)
    t_ref = b["t_ref_s"].astype(float)
    t0, t1 = b["t_first_s"].astype(float), b["t_last_s"].astype(float)

    def frame(col: str) -> pd.Series:
        if frames is None:
            return pd.Series(pd.array([pd.NA] * len(b), dtype="Int64"))
        return pd.Series(pd.array(b["wave_id"].map(frames[col]).tolist(), dtype="Int64"))

    out = pd.DataFrame({
        "wave_id": b["wave_id"].astype(int), "line": b["line"].astype(str),
        "frame_first": frame("frame_first"), "frame_last": frame("frame_last"),
        "t_first_s": t0, "t_last_s": t1, "t_ref_s": t_ref,
        "x_ref_m": x0 * px, "v_m_s": v * px, "v_stderr_m_s": b["se_v_px_s"].astype(float) * px,
        "x_first_m": (x0 + v * (t0 - t_ref)) * px, "x_last_m": (x0 + v * (t1 - t_ref)) * px,
        "x_ref_px": x0, "v_px_s": v, "n_points": b["n"].astype(int),
    }, columns=list(BANDS_COLUMNS))
    return schema.csv_text(out, comment=comment)


def tracks_csv(tracks: pd.DataFrame, *, pixel_size_m: float, frame_times_s: Any, comment: bool = False) -> str:
    """tracks.csv: particle positions in trackpy's long form.

    ``particle, frame, x, y`` (x, y in pixels of the frame, trackpy's
    convention) then ``x_um, y_um`` (the same in µm), ``t_s`` (the frame's time)
    and ``wave_id`` (the wave whose unit slip the particle's step measures).
    One row per particle and frame; ``particle`` is unique over the recording.

    Parameters
    ----------
    tracks : DataFrame
        ``Measurement.tracks``: ``wave_id, track_id, frame, x_px, y_px``.
    pixel_size_m : float
    frame_times_s : array (n_frames,)
    comment : bool
        Start with the ``# detwave <version>`` line.

    Examples
    --------
    >>> t = pd.DataFrame({"wave_id": [3], "track_id": [7], "frame": [2], "x_px": [10.0], "y_px": [4.0]})
    >>> print(tracks_csv(t, pixel_size_m=2e-6, frame_times_s=[0, 0.001, 0.002]).splitlines()[1])
    7,2,10,4,20,8,0.002,3
    """
    times = np.asarray(frame_times_s, float)
    t = tracks.reset_index(drop=True)
    frame = t["frame"].to_numpy(np.int64)
    if frame.size and (frame.min() < 0 or frame.max() >= times.size):
        raise ValueError(f"track frames {frame.min()}..{frame.max()} outside the {times.size} frame times")
    x, y = t["x_px"].to_numpy(float), t["y_px"].to_numpy(float)
    um = float(pixel_size_m) * 1e6
    wave = t["wave_id"].to_numpy(np.int64) if "wave_id" in t else np.full(len(t), -1, np.int64)
    out = pd.DataFrame({"particle": t["track_id"].to_numpy(np.int64), "frame": frame, "x": x, "y": y,
                        "x_um": x * um, "y_um": y * um, "t_s": times[frame], "wave_id": wave},
                       columns=list(TRACKS_COLUMNS))
    return schema.csv_text(out.sort_values(["particle", "frame"], kind="stable"), comment=comment)


def slip_profiles_csv(profiles: Mapping[Any, pd.DataFrame], *, sliding_sign: int, comment: bool = False) -> str:
    """slip_profiles.csv: the observed slip of every wave, one row per sample.

    ``wave_id, t_s, x_m, ux_m, method, frame``: at the observation point
    ``x_m`` (image axis, from the left edge), the material's displacement
    ``ux_m`` since before the wave, along the image axis (+ to the right);
    ``method`` is ``texture`` (texture registration) or ``marker`` (a
    particle followed through the zone).

    Parameters
    ----------
    profiles : mapping wave_id -> DataFrame
        ``Measurement.slip_profiles`` (``t_s, x_m, ux_m[, method, frame]``; ``ux_m``
        positive along V0, as the theory link uses it).
    sliding_sign : {+1, -1}
        Direction of V0 along the image axis (to turn ``ux_m`` back to the image axis).
    comment : bool
        Start with the ``# detwave <version>`` line.

    Examples
    --------
    >>> p = {0: pd.DataFrame({"t_s": [0.0], "x_m": [1e-4], "ux_m": [2e-5], "method": ["texture"], "frame": [5]})}
    >>> print(slip_profiles_csv(p, sliding_sign=-1).splitlines()[1])
    0,0,0.0001,-2e-05,texture,5
    """
    sign = -1.0 if sliding_sign < 0 else 1.0
    parts = []
    for wid, prof in profiles.items():
        if prof is None or not len(prof):
            continue
        n = len(prof)
        parts.append(pd.DataFrame({
            "wave_id": np.full(n, int(wid), np.int64), "t_s": prof["t_s"].to_numpy(float),
            "x_m": prof["x_m"].to_numpy(float), "ux_m": prof["ux_m"].to_numpy(float) * sign,
            "method": prof["method"].astype(str).to_numpy() if "method" in prof else np.full(n, "texture"),
            "frame": pd.array(prof["frame"].tolist() if "frame" in prof else [pd.NA] * n, dtype="Int64"),
        }, columns=list(SLIP_COLUMNS)))
    out = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=list(SLIP_COLUMNS))
    return schema.csv_text(out, comment=comment)


def _diagrams(m: Any) -> list[Any]:
    lines = list(getattr(m, "lines", None) or [])
    ch = getattr(m, "channel_diagram", None)
    return lines + ([ch] if ch is not None else [])


def write_exports(folder: "str | os.PathLike[str]", result: Any, *, comment: bool = False) -> list[str]:
    """Write the files of this module into a result folder; returns their relative paths.

    ``result`` is a :class:`pipeline.job.Result`. A file whose data the
    measurement does not hold (no diagrams, no bands with fitted lines) is
    left out; the others do not depend on it.

    Examples
    --------
    >>> import tempfile, types
    >>> m = types.SimpleNamespace(lines=[], bands=None, tracks=None,
    ...                           slip_profiles={0: pd.DataFrame({"t_s": [0.0], "x_m": [1e-4], "ux_m": [2e-5]})})
    >>> result = types.SimpleNamespace(measurement=m, waves=pd.DataFrame(), recording=None,
    ...                                parameters={"pixel_size_m": 2e-6, "frame_interval_s": 1e-3})
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_exports(folder, result)
    ['slip_profiles.csv']
    """
    folder = Path(folder)
    m = result.measurement
    px = result.parameters.get("pixel_size_m")
    dt = result.parameters.get("frame_interval_s")
    written: list[str] = []

    def put(rel: str, data: "bytes | str") -> None:
        path = folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, str):
            path.write_text(data, encoding="utf-8", newline="\n")
        else:
            path.write_bytes(data)
        written.append(rel)

    if px and dt:
        for st in _diagrams(m):
            name = str(getattr(st, "name", "diagram"))
            for kind, suffix in (("intensity", ""), ("detached", "_detached")):
                img = getattr(st, kind, None)
                if img is not None and np.ndim(img) == 2:
                    put(f"spacetime/{name}{suffix}.tif",
                        spacetime_tiff(img, pixel_size_m=px, frame_interval_s=dt,
                                       label=f"detwave space-time diagram {name}: {kind}; x in um, t in ms"))
    bands = getattr(m, "bands", None)
    need = {"wave_id", "line", "v_px_s", "x0_px", "t_ref_s", "se_v_px_s", "t_first_s", "t_last_s", "n"}
    if px and isinstance(bands, pd.DataFrame) and need.issubset(bands.columns):
        put("bands.csv", bands_csv(bands, result.waves, pixel_size_m=px, comment=comment))
    tracks = getattr(m, "tracks", None)
    times = _frame_times(result)
    if px and times is not None and isinstance(tracks, pd.DataFrame) and \
            {"track_id", "frame", "x_px", "y_px"}.issubset(tracks.columns):
        put("tracks.csv", tracks_csv(tracks, pixel_size_m=px, frame_times_s=times, comment=comment))
    profiles = getattr(m, "slip_profiles", None)
    if isinstance(profiles, Mapping):
        put("slip_profiles.csv", slip_profiles_csv(profiles, sliding_sign=int(result.parameters.get("sliding_sign", 1)),
                                                   comment=comment))
    return written


def _frame_times(result: Any) -> np.ndarray | None:
    rec = result.recording
    md = getattr(rec, "metadata", None)
    times = getattr(md, "frame_times_s", None)
    if times is not None and len(times) == len(rec) and np.isfinite(times).all():
        return np.asarray(times, float)
    dt = result.parameters.get("frame_interval_s")
    return None if rec is None or not dt else np.arange(len(rec)) * float(dt)
