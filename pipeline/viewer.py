"""A result folder in napari: the recording, its detached zones, lines, particles, diagrams.

``detwave view RESULT`` (:mod:`pipeline.cli.view`) and :func:`open_viewer` need
the optional ``[viewer]`` extra (napari, a Qt binding, dask, xarray). Every layer
is built first by a pure function that imports no napari and returns napari's
*LayerData* tuples ``(data, kwargs, layer_type)`` (what a napari reader plugin
returns), so what is shown is tested without a screen; :func:`add_layers` and
:func:`open_viewer` only hand them over.

What comes from where:

* the recording: opened again from ``summary.json["provenance"]["input"]["path"]``
  (or ``recording=``) with the analysis's calibration, read lazily
  (:meth:`pipeline.io.Recording.to_dask`, one frame per chunk);
* the detached-zone masks: a result folder does not store them (one bit per pixel
  and frame would be as large as the recording itself), so they are recomputed
  lazily, frame by frame as napari asks, with the mask model the analysis used
  (:func:`pipeline.masks.build_mask_model` with its defaults: the same sampled
  frames, threshold and strip);
* the P-lines and the strip's edges: from that mask model's strip, at the line
  fractions of the analysis;
* the particles: ``tracks.csv``; the space–time diagrams: ``spacetime/*.tif``
  (memory-mapped, in a second viewer), with each wave's fitted bands (``bands.csv``).

The world coordinates are lab units (t in ms, x and y in µm); every layer's data
stays in frames and pixels, its ``scale`` makes the conversion once.
"""
from __future__ import annotations

import inspect
import json
import math
import os
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .atomic import result_marker_problem
from .errors import DetwaveError, DetwaveWarning, OutputError, RecordingError

__all__ = ["ViewerUnavailable", "ResultFolder", "read_result", "view_layers", "recording_layer", "mask_layer",
           "lines_layer", "tracks_layer", "spacetime_layers", "split_layers", "add_layers", "open_viewer", "napari_or_error", "display_problem",
           "INSTALL_HINT"]

#: What to do when napari is missing (the CLI prints it in its one error line).
INSTALL_HINT = "install detwave[viewer] (pip install 'detwave[viewer]')"

#: ``kwargs["metadata"]["detwave_viewer"]`` of a layer shown in the second (space–time) viewer
SPACETIME_VIEWER = "spacetime"

LayerData = tuple[Any, dict, str]


class ViewerUnavailable(DetwaveError):
    """The optional viewer extra (napari and a Qt binding) is not installed."""


@dataclass(frozen=True)
class ResultFolder:
    """What the viewer reads from a result folder.

    Attributes
    ----------
    path : Path
        The folder.
    summary : dict
        ``summary.json``.
    recording_path : Path
        The analysed recording (absolute, as the analysis recorded it).
    pixel_size_m, frame_interval_s : float
        The analysis's calibration.
    bit_depth : int or None
    shape : tuple of int
        ``(n_frames, height, width)`` of the analysed recording.
    """

    path: Path
    summary: dict
    recording_path: Path
    pixel_size_m: float
    frame_interval_s: float
    bit_depth: int | None
    shape: tuple[int, int, int]


def _value(summary: dict, name: str) -> Any:
    entry = (summary.get("parameters") or {}).get(name)
    return entry.get("value") if isinstance(entry, dict) else entry


def read_result(result_dir: "str | os.PathLike[str]") -> ResultFolder:
    """Check that ``result_dir`` is a detwave result and read what the viewer needs.

    Raises
    ------
    OutputError
        Not a folder, or not a finished detwave result (no valid marker), or its
        summary lacks the calibration.

    Examples
    --------
    >>> import tempfile
    >>> try:
    ...     read_result(tempfile.mkdtemp())
    ... except OutputError as exc:
    ...     print(exc.problem)
    is not a detwave result folder (it is empty)
    """
    path = Path(result_dir)
    if not path.is_dir():
        raise OutputError(path, "is not a folder: give a result folder written by 'detwave analyze'")
    if not any(path.iterdir()):
        raise OutputError(path, "is not a detwave result folder (it is empty)")
    problem = result_marker_problem(path)
    if problem is not None:
        raise OutputError(path, problem)
    try:
        summary = json.loads((path / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise OutputError(path / "summary.json", f"cannot be read: {exc}") from None
    px, dt = _value(summary, "pixel_size_m"), _value(summary, "frame_interval_s")
    if not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in (px, dt)):
        raise OutputError(path / "summary.json", "has no pixel size or frame interval: the analysis did not finish")
    bd = _value(summary, "bit_depth")
    inp = (summary.get("provenance") or {}).get("input") or {}
    shape = tuple(int(s) for s in (inp.get("shape") or (summary.get("recording") or {}).get("shape") or ()))
    rec_path = inp.get("path") or (summary.get("recording") or {}).get("path")
    if not rec_path or len(shape) != 3:
        raise OutputError(path / "summary.json", "does not name the analysed recording and its shape")
    return ResultFolder(path=path, summary=summary, recording_path=Path(rec_path), pixel_size_m=float(px),
                        frame_interval_s=float(dt), bit_depth=int(bd) if isinstance(bd, int) else None,
                        shape=shape)  # type: ignore[arg-type]


def _scale(res: ResultFolder) -> tuple[float, float, float]:
    """``(t, y, x)`` world units per frame and pixel: ms and µm (lab units, converted once here)."""
    um = res.pixel_size_m * 1e6
    return (res.frame_interval_s * 1e3, um, um)


def _open_analysed_recording(res: ResultFolder, recording: "str | os.PathLike[str] | None"):
    from .io import open_recording

    path = Path(recording) if recording is not None else res.recording_path
    if recording is None and not path.exists():
        raise RecordingError(path, "the analysed recording is no longer there: give its new place with --recording")
    rec = open_recording(path, pixel_size_m=res.pixel_size_m, frame_interval_s=res.frame_interval_s,
                         bit_depth=res.bit_depth)
    if tuple(rec.shape) != res.shape:
        raise RecordingError(path, f"has {rec.shape[0]} frames of {rec.shape[1]}x{rec.shape[2]}, the result "
                             f"{res.path} was made from {res.shape[0]} of {res.shape[1]}x{res.shape[2]}: "
                             "give the recording it was made from with --recording")
    return rec


def _check_strip(res: ResultFolder, mm) -> None:
    """Warn when the strip found now is not the analysed one (another recording, other frames)."""
    m = res.summary.get("measurement") or {}
    tilt, width_um = m.get("channel_tilt_deg"), m.get("channel_width_um")
    if not isinstance(tilt, (int, float)) or not isinstance(width_um, (int, float)):
        return
    # the same frames give the same strip to rounding; a different recording, a different one
    if abs(mm.channel.tilt_deg - tilt) > 0.05 or abs(mm.channel.width_px * res.pixel_size_m * 1e6 - width_um) > 0.5:
        warnings.warn(f"{res.path}: the contact strip found in the recording now (tilt {mm.channel.tilt_deg:.2f}°, "
                      f"width {mm.channel.width_px * res.pixel_size_m * 1e6:.1f} µm) is not the analysed one "
                      f"({tilt:.2f}°, {width_um:.1f} µm): check --recording", DetwaveWarning, stacklevel=3)


def recording_layer(rec, *, scale: tuple[float, float, float], frames_per_chunk: int = 1,
                    contrast_limits: tuple[float, float] | None = None) -> LayerData:
    """The recording as a lazy image layer (nothing is read until napari shows a frame).

    Examples
    --------
    >>> import numpy as np, tifffile, tempfile, os
    >>> from pipeline.io import open_recording
    >>> f = os.path.join(tempfile.mkdtemp(), "s.tif")
    >>> tifffile.imwrite(f, np.zeros((5, 6, 8), np.uint16))
    >>> data, kw, kind = recording_layer(open_recording(f), scale=(0.2, 2.8, 2.8))
    >>> kind, data.shape, data.chunks[0], kw["name"]
    ('image', (5, 6, 8), (1, 1, 1, 1, 1), 'recording')
    """
    kwargs: dict[str, Any] = {"name": "recording", "scale": tuple(scale), "colormap": "gray", "rgb": False,
                              "multiscale": False, "metadata": {"detwave_viewer": "recording"}}
    if contrast_limits is not None:
        kwargs["contrast_limits"] = tuple(float(c) for c in contrast_limits)
    return rec.to_dask(frames_per_chunk=frames_per_chunk), kwargs, "image"


def _detached_block(block: np.ndarray, mm) -> np.ndarray:
    out = np.empty(block.shape, np.uint8)
    for k in range(block.shape[0]):
        out[k] = mm.detached(block[k])
    return out


def mask_layer(rec, mm, *, scale: tuple[float, float, float], frames_per_chunk: int = 1) -> LayerData:
    """The detached zone of every frame as a lazy labels layer (1 detached, 0 not).

    ``rec`` is a :class:`pipeline.io.Recording` (read with ``to_dask``) or a dask
    array of its frames.

    ``mm.detached`` of each frame (:meth:`pipeline.masks.MaskModel.detached`:
    the normalised frame at or below the threshold, inside the strip), computed
    only for the frames napari shows.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.measure import ArrayRecording
    >>> from pipeline.masks import build_mask_model
    >>> img = np.full((3, 40, 64), 200, np.uint16); img[:, 12:28] = 2000; img[1, 12:28, 20:30] = 200
    >>> import dask.array as da
    >>> mm = build_mask_model(ArrayRecording(img, pixel_size_m=2.8e-6, frame_interval_s=1e-3))
    >>> data, kw, kind = mask_layer(da.from_array(img, chunks=(1, -1, -1)), mm, scale=(1.0, 2.8, 2.8))
    >>> kind, int(data[1].sum().compute()) > 0, int(data[0].sum().compute())
    ('labels', True, 0)
    """
    frames = rec.to_dask(frames_per_chunk=frames_per_chunk) if hasattr(rec, "to_dask") else rec
    data = frames.map_blocks(_detached_block, mm, dtype=np.uint8)
    kwargs = {"name": "detached zone", "scale": tuple(scale), "opacity": 0.45,
              "metadata": {"detwave_viewer": "recording"}}
    return data, kwargs, "labels"


def _analysed_line_fractions(summary: dict) -> tuple[float, ...]:
    """The fractions of the strip the P-lines were drawn at: the summary's, else the analysis's default."""
    given = _value(summary, "line_fractions")
    if isinstance(given, (list, tuple)) and given:
        return tuple(float(f) for f in given)
    from .measure import measure_recording

    return tuple(inspect.signature(measure_recording).parameters["line_fractions"].default)


def lines_layer(channel, fractions, *, scale: tuple[float, float]) -> LayerData:
    """The P-lines (their centres) and the strip's two edges as a 2-D shapes layer.

    2-D, so napari shows it on every frame. ``channel`` is a
    :class:`pipeline.masks.Channel`; the lines follow its tilt.

    Examples
    --------
    >>> from pipeline.masks import Channel
    >>> ch = Channel(top_a=10.0, top_b=0.0, bottom_a=30.0, bottom_b=0.1, width=101, height=50)
    >>> data, kw, kind = lines_layer(ch, (0.25, 0.5), scale=(2.8, 2.8))
    >>> kind, kw["features"]["line"], data[1].tolist()
    ('shapes', ['P1', 'P2', 'edge top', 'edge bottom'], [[20.0, 0.0], [25.0, 100.0]])
    """
    x = np.array([0.0, channel.width - 1.0])
    names, shapes, colours = [], [], []
    for k, f in enumerate(fractions):
        names.append(f"P{k + 1}")
        shapes.append(np.column_stack([channel.line_rows(float(f), x), x]))
        colours.append("yellow")
    for name, rows in (("edge top", channel.top(x)), ("edge bottom", channel.bottom(x))):
        names.append(name)
        shapes.append(np.column_stack([rows, x]))
        colours.append("cyan")
    kwargs = {"name": "lines", "shape_type": "line", "edge_color": colours, "edge_width": 1.0,
              "scale": tuple(scale), "features": {"line": names},
              "text": {"string": "{line}", "color": "white", "anchor": "upper_left", "size": 9},
              "metadata": {"detwave_viewer": "recording"}}
    return shapes, kwargs, "shapes"


def tracks_layer(tracks: pd.DataFrame, *, scale: tuple[float, float, float]) -> LayerData:
    """The tracked particles (tracks.csv: ``particle, frame, x, y`` in pixels) as points.

    Each point is at ``(frame, y, x)``; ``particle`` and ``wave_id`` are its features.

    Examples
    --------
    >>> t = pd.DataFrame({"particle": [7, 7], "frame": [2, 3], "x": [10.0, 12.5], "y": [4.0, 4.0], "wave_id": [0, 0]})
    >>> data, kw, kind = tracks_layer(t, scale=(0.2, 2.8, 2.8))
    >>> kind, data.tolist(), kw["name"]
    ('points', [[2.0, 4.0, 10.0], [3.0, 4.0, 12.5]], 'particles (1 tracked)')
    """
    need = ["particle", "frame", "x", "y"]
    missing = [c for c in need if c not in tracks.columns]
    if missing:
        raise ValueError(f"tracks: missing columns {', '.join(missing)} (trackpy's particle, frame, x, y)")
    data = tracks[["frame", "y", "x"]].to_numpy(float).reshape(-1, 3)
    features = {"particle": tracks["particle"].to_numpy(np.int64)}
    if "wave_id" in tracks.columns:
        features["wave_id"] = tracks["wave_id"].to_numpy(np.int64)
    n = int(tracks["particle"].nunique())
    kwargs = {"name": f"particles ({n} tracked)", "scale": tuple(scale), "features": features, "size": 4.0,
              "face_color": "magenta", "metadata": {"detwave_viewer": "recording"}}
    return data, kwargs, "points"


def _read_diagram(path: Path) -> np.ndarray:
    import tifffile

    try:
        return tifffile.memmap(path, mode="r")      # the diagrams detwave writes are contiguous
    except ValueError:                              # (another writer's compressed TIFF)
        return tifffile.imread(path)


def _band_segments(bands: pd.DataFrame, *, pixel_size_m: float, frame_interval_s: float,
                   offsets: dict[str, float], meta: dict) -> list[LayerData]:
    """One shapes layer per P-line: each wave's fitted band in its diagram's (row, column)."""
    out: list[LayerData] = []
    on_lines = bands[bands["line"].astype(str).isin(list(offsets))]
    for line, g in on_lines.groupby("line", sort=True):
        # a diagram has one row per frame at the nominal interval (as its TIFF calibration)
        seg = np.stack([np.column_stack([g["t_first_s"] / frame_interval_s, g["x_first_m"] / pixel_size_m]),
                        np.column_stack([g["t_last_s"] / frame_interval_s, g["x_last_m"] / pixel_size_m])], axis=1)
        keep = np.isfinite(seg).all(axis=(1, 2))
        if keep.any():
            out.append((list(seg[keep]), {"name": f"{line} bands", "shape_type": "line", "edge_color": "cyan",
                                          "edge_width": 1.0, "translate": (0.0, offsets[str(line)]),
                                          "metadata": dict(meta),
                                          "features": {"wave_id": g["wave_id"].to_numpy(np.int64)[keep]}},
                        "shapes"))
    return out


#: columns left between two diagrams side by side
DIAGRAM_GAP_PX = 16


def spacetime_layers(result_dir: "str | os.PathLike[str]", *, pixel_size_m: float, frame_interval_s: float,
                     bands: pd.DataFrame | None = None) -> list[LayerData]:
    """The space–time diagrams of ``spacetime/`` side by side, and each wave's fitted bands.

    One image layer per file, memory-mapped, in frames (rows) and image columns:
    a diagram's two axes have different units, so it is drawn as Fiji shows it,
    one pixel per frame and column (the TIFFs keep their calibration). P1, P2, …
    then ``channel`` lie side by side, ``DIAGRAM_GAP_PX`` apart; each detached
    fraction lies on its diagram, hidden until switched on. ``bands`` (bands.csv)
    adds one shapes layer per P-line: each wave's fitted straight band from
    ``t_first_s`` to ``t_last_s``. Every layer's metadata names the second viewer
    (``{"detwave_viewer": "spacetime"}``).

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> from pipeline.exports import spacetime_tiff
    >>> d = pathlib.Path(tempfile.mkdtemp()); (d / "spacetime").mkdir()
    >>> for name in ("P1", "P2", "P2_detached"):
    ...     _ = (d / "spacetime" / f"{name}.tif").write_bytes(
    ...         spacetime_tiff(np.ones((5, 8)), pixel_size_m=2.8e-6, frame_interval_s=2e-4))
    >>> b = pd.DataFrame({"wave_id": [0], "line": ["P2"], "t_first_s": [2e-4], "t_last_s": [6e-4],
    ...                   "x_first_m": [2.8e-6], "x_last_m": [14e-6]})
    >>> layers = spacetime_layers(d, pixel_size_m=2.8e-6, frame_interval_s=2e-4, bands=b)
    >>> [(kw["name"], kind, kw["translate"]) for data, kw, kind in layers]
    [('P1', 'image', (0.0, 0.0)), ('P2', 'image', (0.0, 24.0)), ('P2 detached', 'image', (0.0, 24.0)), ('P2 bands', 'shapes', (0.0, 24.0))]
    >>> layers[-1][0][0].round(6).tolist()        # frames 1 to 3, columns 1 to 5
    [[1.0, 1.0], [3.0, 5.0]]
    """
    folder = Path(result_dir) / "spacetime"
    files = sorted(folder.glob("*.tif")) if folder.is_dir() else []
    # lines first (P1, P2 ..., then channel), each followed by its detached fraction
    files.sort(key=lambda p: (p.stem.removesuffix("_detached") == "channel", p.stem.removesuffix("_detached"),
                              p.stem.endswith("_detached")))
    meta = {"detwave_viewer": SPACETIME_VIEWER}
    out: list[LayerData] = []
    offsets: dict[str, float] = {}
    right = 0.0
    for f in files:
        line = f.stem.removesuffix("_detached")
        detached = f.stem.endswith("_detached")
        image = _read_diagram(f)
        if line not in offsets:
            offsets[line] = right
            right += image.shape[-1] + DIAGRAM_GAP_PX
        kw: dict[str, Any] = {"name": f"{line} detached" if detached else line, "translate": (0.0, offsets[line]),
                              "colormap": "inferno" if detached else "gray", "rgb": False, "multiscale": False,
                              "metadata": dict(meta)}
        if detached:
            kw.update(contrast_limits=(0.0, 1.0), visible=False, blending="additive")
        out.append((image, kw, "image"))
    if bands is not None and len(bands):
        out += _band_segments(bands, pixel_size_m=pixel_size_m, frame_interval_s=frame_interval_s,
                              offsets=offsets, meta=meta)
    return out


def _read_csv(path: Path) -> pd.DataFrame | None:
    if not path.is_file():
        return None
    try:
        return pd.read_csv(path, comment="#")
    except (OSError, ValueError) as exc:
        raise OutputError(path, f"cannot be read: {exc}") from None


def view_layers(result_dir: "str | os.PathLike[str]", *, recording: "str | os.PathLike[str] | None" = None,
                masks: bool = True, frames_per_chunk: int = 1) -> list[LayerData]:
    """Every layer of a result folder, as napari LayerData tuples ``(data, kwargs, layer_type)``.

    Parameters
    ----------
    result_dir : path
        A folder written by ``detwave analyze`` (or ``Result.save``).
    recording : path, optional
        Where the analysed recording is now (default: where the analysis read it).
    masks : bool
        Include the detached-zone labels (recomputed lazily, see the module notes).
    frames_per_chunk : int
        Frames read together when napari asks for one.

    Returns
    -------
    list of (data, dict, str)
        In order: ``recording`` (image, lazy), ``detached zone`` (labels, lazy),
        ``lines`` (shapes), ``particles`` (points, when tracks.csv exists), then the
        space–time diagrams and their bands, whose ``kwargs["metadata"]`` holds
        ``{"detwave_viewer": "spacetime"}`` (:func:`open_viewer` shows them in a
        second viewer).

    Raises
    ------
    OutputError
        Not a detwave result folder.
    RecordingError
        The recording is gone, or is not the analysed one (other shape).

    Examples
    --------
    >>> # layers = view_layers("results/plus_wave")
    >>> # [(kw["name"], kind) for _, kw, kind in layers][:3]
    >>> # [('recording', 'image'), ('detached zone', 'labels'), ('lines', 'shapes')]
    """
    from .masks import build_mask_model

    res = read_result(result_dir)
    rec = _open_analysed_recording(res, recording)
    scale = _scale(res)
    # the analysis's mask model (same defaults, same sampled frames): its strip and threshold
    mm = build_mask_model(rec, where=str(rec.path))
    _check_strip(res, mm)
    lo, hi = np.percentile(mm.reference[mm.valid_mask], [0.1, 99.9]) if mm.valid_mask.any() else (0.0, 1.0)
    layers = [recording_layer(rec, scale=scale, frames_per_chunk=frames_per_chunk,
                              contrast_limits=(float(lo), float(max(hi, lo + 1))))]
    if masks:
        layers.append(mask_layer(rec, mm, scale=scale, frames_per_chunk=frames_per_chunk))
    layers.append(lines_layer(mm.channel, _analysed_line_fractions(res.summary), scale=scale[1:]))
    tracks = _read_csv(res.path / "tracks.csv")
    if tracks is not None:
        layers.append(tracks_layer(tracks, scale=scale))
    layers += spacetime_layers(res.path, pixel_size_m=res.pixel_size_m, frame_interval_s=res.frame_interval_s,
                               bands=_read_csv(res.path / "bands.csv"))
    return layers


def napari_or_error():
    """The napari module, or :class:`ViewerUnavailable` saying to install the extra.

    Examples
    --------
    >>> # napari = napari_or_error()   # ViewerUnavailable: ... install detwave[viewer] ...
    """
    try:
        import napari
    except ImportError as exc:
        raise ViewerUnavailable("detwave view", f"napari cannot be imported ({exc}): {INSTALL_HINT}") from None
    try:
        import napari.qt  # noqa: F401  (napari imports without Qt; its windows need a binding)
    except ImportError as exc:    # qtpy's QtBindingsNotFoundError is an ImportError
        raise ViewerUnavailable("detwave view", f"napari finds no Qt binding ({exc}): {INSTALL_HINT}") from None
    return napari


def display_problem(environ: "dict[str, str] | None" = None, platform: str | None = None) -> str | None:
    """Why no window can open here (None: one can), checked before Qt aborts the process.

    On Linux, Qt needs an X or Wayland display unless ``QT_QPA_PLATFORM`` names
    another platform (``offscreen`` ...); without one it aborts the interpreter.

    Examples
    --------
    >>> display_problem({}, "linux")
    'no display to open a window on (neither DISPLAY nor WAYLAND_DISPLAY is set): run it in a desktop session or over ssh -X'
    >>> display_problem({"DISPLAY": ":0"}, "linux") is None, display_problem({}, "darwin") is None
    (True, True)
    """
    env = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if not platform.startswith("linux") or any(env.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")):
        return None
    return ("no display to open a window on (neither DISPLAY nor WAYLAND_DISPLAY is set): "
            "run it in a desktop session or over ssh -X")


def split_layers(layers: list[LayerData]) -> tuple[list[LayerData], list[LayerData]]:
    """``(recording's, diagrams')``: the layers of the first and of the second viewer, in order.

    Examples
    --------
    >>> split_layers([(None, {"name": "a"}, "image"), (None, {"metadata": {"detwave_viewer": "spacetime"}}, "image")])
    ([(None, {'name': 'a'}, 'image')], [(None, {'metadata': {'detwave_viewer': 'spacetime'}}, 'image')])
    """
    second = [(kw.get("metadata") or {}).get("detwave_viewer") == SPACETIME_VIEWER for _, kw, _ in layers]
    return ([ld for ld, s in zip(layers, second) if not s], [ld for ld, s in zip(layers, second) if s])


def add_layers(viewer, layers: list[LayerData]) -> list:
    """Add LayerData tuples to a napari viewer (or a headless ``napari.components.ViewerModel``).

    Returns the layers napari made, in order.

    Examples
    --------
    >>> # add_layers(napari.components.ViewerModel(), view_layers("results/plus_wave"))
    """
    return [getattr(viewer, f"add_{kind}")(data, **kwargs) for data, kwargs, kind in layers]


def open_viewer(result_dir: "str | os.PathLike[str]", *, recording: "str | os.PathLike[str] | None" = None,
                masks: bool = True, show: bool = True) -> tuple[Any, Any]:
    """Open napari on a result folder: the recording with its layers, and the diagrams beside it.

    Returns
    -------
    (napari.Viewer, napari.Viewer or None)
        The recording's viewer and the space–time diagrams' viewer (None without
        diagrams). Call ``napari.run()`` to hand control to the user.

    Raises
    ------
    ViewerUnavailable
        napari (the ``[viewer]`` extra) is not installed.

    Examples
    --------
    >>> # main, diagrams = open_viewer("results/plus_wave"); import napari; napari.run()
    """
    napari = napari_or_error()
    layers = view_layers(result_dir, recording=recording, masks=masks)
    on_main, on_diagrams = split_layers(layers)
    name = Path(result_dir).name
    main = napari.Viewer(title=f"detwave: {name}", show=show)
    for layer in add_layers(main, on_main):
        if hasattr(layer, "units"):       # napari >= 0.6: the scale bar reads the layers' units
            layer.units = ("ms", "um", "um")[-layer.ndim:]
    # napari 0.9 moved the scale bar to the canvas (the old attribute warns)
    canvas = getattr(main, "canvas", None)
    bar = canvas.overlays.scale_bar if hasattr(canvas, "overlays") else main.scale_bar
    if not hasattr(main.layers[0], "units"):
        bar.unit = "um"
    bar.visible = True
    main.dims.axis_labels = ("t (ms)", "y (µm)", "x (µm)")
    diagrams = None
    if on_diagrams:
        diagrams = napari.Viewer(title=f"detwave: {name}: space-time diagrams (frames x columns)", show=show)
        add_layers(diagrams, on_diagrams)
        diagrams.dims.axis_labels = ("frame", "x (px)")
    return main, diagrams
