"""What the user chooses to measure: the lines, the frame range and the region.

The measurement places its space–time lines P1, P2, ... at fractions of the
contact strip's width (0 its top edge, 1 its bottom edge), so that they follow
a tilted strip. A user can choose them

- as fractions (``--lines 0.2,0.5,0.8``),
- as image rows (``--line-rows 20,32,44``): each is the fraction of the strip
  at that row in the middle column of the frame,
- as lines drawn in Fiji (an ImageJ ``.roi`` or RoiSet ``.zip`` with line or
  polyline ROIs): each is the fraction of the strip at the line's midpoint;
  the P-line then runs parallel to the strip's edges.

A rectangle ROI in the same file, or ``--crop X0:X1,Y0:Y1``, is the region
analysed; ``--frames START:STOP`` the frames (Python's slice rules).

Examples
--------
>>> parse_fractions("0.2, 0.5,0.8")
(0.2, 0.5, 0.8)
>>> parse_frame_range("100:2000")
slice(100, 2000, None)
>>> parse_crop("0:512,16:80")
Crop(x0=0, x1=512, y0=16, y1=80)
"""
from __future__ import annotations

import dataclasses
import math
import os
from typing import Sequence

import numpy as np

from .errors import ConfigError, ParameterError
from .io.view import Crop

__all__ = ["Crop", "UserLines", "parse_fractions", "parse_rows", "parse_frame_range", "parse_crop",
           "read_imagej_rois", "line_fractions", "steer_recording", "MAX_LINES"]

#: More lines than this make the report unreadable and cost time without informing.
MAX_LINES = 12
#: A drawn line this far from the strip's direction is probably not meant as a P-line.
MAX_LINE_ANGLE_DEG = 10.0


@dataclasses.dataclass(frozen=True)
class UserLines:
    """The user's choice of lines: at most one of the three ways is set.

    Attributes
    ----------
    fractions : tuple of float or None
        Fractions of the strip's width, in (0, 1).
    rows : tuple of float or None
        Image rows (of the analysed region), read at its middle column.
    segments : tuple of ((x0, y0), (x1, y1)) or None
        Lines drawn in Fiji, in the analysed region's pixels.
    source : str
        Where the choice came from (a flag or a file), for messages.
    """

    fractions: tuple | None = None
    rows: tuple | None = None
    segments: tuple | None = None
    source: str = ""


def _numbers(text: str, where: str, what: str) -> tuple[float, ...]:
    parts = [p.strip() for p in str(text).split(",") if p.strip()]
    if not parts:
        raise ParameterError(where, f"give one or more {what} separated by commas, e.g. 0.25,0.5,0.75")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise ParameterError(where, f"{text!r} is not a comma-separated list of {what}") from None
    if not all(math.isfinite(v) for v in values):
        raise ParameterError(where, f"{text!r} holds a value that is not finite")
    if len(values) > MAX_LINES:
        raise ParameterError(where, f"{len(values)} lines; at most {MAX_LINES}")
    if len(set(values)) != len(values):
        raise ParameterError(where, f"{text!r} names a line twice")
    return values


def parse_fractions(text: str, *, where: str = "--lines") -> tuple[float, ...]:
    """Fractions of the strip's width from ``"0.2,0.5,0.8"``; each strictly inside (0, 1)."""
    values = _numbers(text, where, "fractions of the strip's width")
    outside = [v for v in values if not 0.0 < v < 1.0]
    if outside:
        raise ParameterError(where, f"{outside[0]:g} is not inside the strip: fractions lie strictly "
                             "between 0 (its top edge) and 1 (its bottom edge)")
    return values


def parse_rows(text: str, *, where: str = "--line-rows") -> tuple[float, ...]:
    """Image rows from ``"20,32,44"`` (non-negative)."""
    values = _numbers(text, where, "image rows")
    if min(values) < 0:
        raise ParameterError(where, f"row {min(values):g} is negative")
    return values


def parse_frame_range(text: str, *, where: str = "--frames") -> slice:
    """``"START:STOP"`` (either may be empty, negative counts from the end) as a slice."""
    start, sep, stop = str(text).partition(":")
    if not sep or ":" in stop:
        raise ParameterError(where, f"{text!r} is not START:STOP (e.g. 100:2000, 100: or :-50)")
    try:
        bounds = [int(b) if b.strip() else None for b in (start, stop)]
    except ValueError:
        raise ParameterError(where, f"{text!r}: START and STOP must be whole frame numbers") from None
    return slice(*bounds)


def parse_crop(text: str, *, where: str = "--crop") -> Crop:
    """``"X0:X1,Y0:Y1"`` in pixels (columns then rows, one past the end) as a :class:`Crop`."""
    try:
        xs, ys = str(text).split(",")
        x0, x1 = (int(v) for v in xs.split(":"))
        y0, y1 = (int(v) for v in ys.split(":"))
    except ValueError:
        raise ParameterError(where, f"{text!r} is not X0:X1,Y0:Y1 in pixels (e.g. 0:512,16:80)") from None
    if x1 <= x0 or y1 <= y0 or min(x0, y0) < 0:
        raise ParameterError(where, f"{text!r}: need 0 <= X0 < X1 and 0 <= Y0 < Y1")
    return Crop(x0, x1, y0, y1)


def _roi_segment(roi) -> tuple[tuple[float, float], tuple[float, float]] | None:
    import roifile

    kind = roi.roitype
    if kind == roifile.ROI_TYPE.LINE:
        return (float(roi.x1), float(roi.y1)), (float(roi.x2), float(roi.y2))
    if kind in (roifile.ROI_TYPE.POLYLINE, roifile.ROI_TYPE.FREELINE):
        pts = np.asarray(roi.coordinates(), float)
        return (float(pts[0, 0]), float(pts[0, 1])), (float(pts[-1, 0]), float(pts[-1, 1]))
    return None


def read_imagej_rois(path: "str | os.PathLike[str]") -> tuple[UserLines | None, Crop | None]:
    """Lines and a region from an ImageJ ``.roi`` file or RoiSet ``.zip`` (read with roifile).

    Line, polyline and freehand-line ROIs become lines (their end points); one
    rectangle ROI becomes the crop. Any other ROI type, or two rectangles, is an
    error naming the file and the ROI.

    Returns
    -------
    (UserLines or None, Crop or None)
    """
    try:
        import roifile
    except ImportError:  # pragma: no cover - roifile is a dependency
        raise ConfigError(path, "reading ImageJ ROIs needs the roifile package: pip install roifile") from None
    if not os.path.isfile(path):
        raise ConfigError(path, "ImageJ ROI file not found")
    try:
        rois = roifile.roiread(os.fspath(path))
    except (OSError, ValueError, KeyError, EOFError) as exc:
        raise ConfigError(path, f"is not an ImageJ .roi file or RoiSet .zip ({exc})") from None
    rois = rois if isinstance(rois, list) else [rois]
    segments, crop = [], None
    for k, roi in enumerate(rois):
        name = roi.name or f"ROI {k + 1}"
        seg = _roi_segment(roi)
        if seg is not None:
            segments.append(seg)
        elif roi.roitype == roifile.ROI_TYPE.RECT:
            if crop is not None:
                raise ConfigError(path, f"{name}: a second rectangle; keep one to give the region")
            crop = Crop(int(roi.left), int(roi.right), int(roi.top), int(roi.bottom))
        else:
            raise ConfigError(path, f"{name}: a {roi.roitype.name.lower()} ROI; only line, polyline "
                              "and rectangle ROIs are understood")
    if len(segments) > MAX_LINES:
        raise ConfigError(path, f"{len(segments)} line ROIs; at most {MAX_LINES}")
    lines = UserLines(segments=tuple(segments), source=os.fspath(path)) if segments else None
    return lines, crop


def shift_segments(lines: UserLines, crop: Crop | None) -> UserLines:
    """Lines drawn on the whole frame, moved into the coordinates of ``crop``."""
    if crop is None or lines.segments is None:
        return lines
    moved = tuple(((x0 - crop.x0, y0 - crop.y0), (x1 - crop.x0, y1 - crop.y0))
                  for (x0, y0), (x1, y1) in lines.segments)
    return dataclasses.replace(lines, segments=moved)


def line_fractions(channel, lines: UserLines | None, *, default: Sequence[float] = (0.25, 0.5, 0.75)
                   ) -> tuple[float, ...]:
    """The fractions of the strip's width at which to place the P-lines.

    Parameters
    ----------
    channel : pipeline.masks.Channel
        The strip found in the recording (its edges as ``row = a + b x``).
    lines : UserLines or None
        The user's choice; None gives ``default``.

    Raises
    ------
    ParameterError
        A line outside the strip, or drawn at more than 10° to it, naming where it came from.

    Examples
    --------
    >>> from pipeline.masks import Channel
    >>> ch = Channel(top_a=10.0, top_b=0.0, bottom_a=50.0, bottom_b=0.0, width=200, height=64)
    >>> line_fractions(ch, UserLines(rows=(20.0, 30.0), source="--line-rows"))
    (0.25, 0.5)
    >>> line_fractions(ch, UserLines(segments=(((0, 38), (199, 42)),), source="rois.zip"))
    (0.75,)
    """
    if lines is None:
        return tuple(float(f) for f in default)
    if lines.fractions is not None:
        return tuple(float(f) for f in lines.fractions)
    if lines.rows is not None:
        xm = 0.5 * (channel.width - 1)
        points = [(xm, r) for r in lines.rows]
    else:
        points = []
        for (x0, y0), (x1, y1) in lines.segments:
            angle = math.degrees(math.atan2(y1 - y0, x1 - x0))
            angle = (angle + 90.0) % 180.0 - 90.0
            if abs(angle - channel.tilt_deg) > MAX_LINE_ANGLE_DEG:
                raise ParameterError(lines.source, f"the line from ({x0:g}, {y0:g}) to ({x1:g}, {y1:g}) "
                                     f"runs at {angle:.0f}° to the image axis, the strip at "
                                     f"{channel.tilt_deg:.0f}°: draw P-lines along the strip")
            points.append((0.5 * (x0 + x1), 0.5 * (y0 + y1)))
    out = []
    for x, row in points:
        top, bottom = float(channel.top(x)), float(channel.bottom(x))
        f = (row - top) / (bottom - top)
        if not 0.0 < f < 1.0:
            raise ParameterError(lines.source, f"row {row:g} at column {x:g} lies outside the contact "
                                 f"strip (rows {top:.1f} to {bottom:.1f} there)")
        out.append(round(f, 6))
    return tuple(out)


def steer_recording(rec, *, frames: str | None = None, crop: str | None = None, roi=None,
                    lines: Sequence[float] | None = None, line_rows: Sequence[float] | None = None):
    """The recording as the user chose to measure it, and the user's lines.

    Parameters
    ----------
    rec : Recording
        The whole recording.
    frames, crop : str, optional
        ``"START:STOP"`` and ``"X0:X1,Y0:Y1"`` (as :func:`parse_frame_range`, :func:`parse_crop`).
    roi : path, optional
        An ImageJ ``.roi`` / RoiSet ``.zip``: its lines (and a rectangle, as the crop).
    lines, line_rows : sequence of float, optional
        Fractions of the strip's width, or image rows of the analysed region.

    Returns
    -------
    (Recording or RecordingView, UserLines or None)
        ``rec`` itself when nothing is selected.

    Raises
    ------
    ParameterError
        Two ways of choosing the lines, or a crop given twice (flag and rectangle ROI).

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.measure import ArrayRecording
    >>> rec = ArrayRecording(np.zeros((20, 32, 64), np.uint16), 1e-6, 1e-3)
    >>> view, chosen = steer_recording(rec, frames="5:15", lines=(0.3, 0.7))
    >>> view.shape, chosen.fractions
    ((10, 32, 64), (0.3, 0.7))
    """
    from .io.view import RecordingView

    given = [name for name, v in (("--lines", lines), ("--line-rows", line_rows), ("--roi", roi)) if v is not None]
    if len(given) > 1:
        raise ParameterError(" and ".join(given), "choose the lines one way only")
    region = None if crop is None else parse_crop(crop)
    chosen = None
    if roi is not None:
        chosen, roi_region = read_imagej_rois(roi)
        if roi_region is not None and region is not None:
            raise ParameterError("--crop", f"the ROI file {os.fspath(roi)} has a rectangle too; give the region once")
        region = region or roi_region
        if chosen is not None:
            chosen = shift_segments(chosen, region)
    elif lines is not None:
        chosen = UserLines(fractions=tuple(float(f) for f in lines), source="--lines")
    elif line_rows is not None:
        chosen = UserLines(rows=tuple(float(r) for r in line_rows), source="--line-rows")
    if frames is None and region is None:
        return rec, chosen
    return RecordingView(rec, frames=None if frames is None else parse_frame_range(frames), crop=region), chosen
