"""What the camera wrote about a recording: exposure, frame rate, camera name, ROI, binning.

Read from, in this order (later ones do not overwrite earlier ones):

* TIFF tags with a defined meaning: Make (271) and Model (272) -> ``camera``,
  Software (305), DateTime (306), ExposureTime (33434, EXIF, in seconds; in the
  page or in its EXIF IFD);
* free text carrying ``key: value`` or ``key = value`` lines with an explicit
  unit: a TIFF ImageDescription (270) that is not tifffile JSON, ImageJ or OME
  XML; tag 50495 (``PCO_RAW`` in tifffile's tag table) when it holds text;
  the ASCII comment of a ``.b16`` header; a ``.rec`` parameter file beside a
  ``.pcoraw`` (its ``Exposure / Delay``, ``Camera serial number`` and
  ``Binning horz./vert.`` keys are the ones Bio-Formats' PCO-RAW reader reads);
* the ``.b16`` extended header: colour mode and the black/white LUT settings.

A number is taken only with a unit next to it (``5000 Hz``, ``100 µs``, or the
unit in brackets in the key, ``Frame rate [fps]: 5000``): a bare number is kept
as text, never given a unit. The frame interval is ``1 / frame rate``. The
pixel size is never taken from the camera: a sensor's pixel pitch is not the
size of a pixel in the object plane.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

__all__ = ["parse_camera_text", "tiff_camera_metadata", "b16_camera_metadata", "rec_file_metadata",
           "merge_camera"]

_MAX_TEXT = 160  # characters kept of any text value (it reaches summary.json and the report)
_MAX_SOURCE_BYTES = 64 << 10  # a description, tag or comment longer than this is not parsed
_TIME = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "msec": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6, "usec": 1e-6,
         "ns": 1e-9}
_RATE = {"hz": 1.0, "khz": 1e3, "mhz": 1e6, "fps": 1.0, "frames/s": 1.0, "1/s": 1.0}
_NUMBER = re.compile(r"^\s*([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)\s*([A-Za-zµμ/1]+)?")
_LINE = re.compile(r"^\s*([^:=\n]{1,60}?)\s*[:=]\s*(.*?)\s*$")
_BRACKET_UNIT = re.compile(r"^(.*?)\s*[\[(]\s*([A-Za-zµμ/1]+)\s*[\])]\s*$")


def _clean(text: str) -> str:
    """Printable, one line, bounded: the value reaches JSON, HTML and terminals."""
    s = "".join(ch if ch.isprintable() else " " for ch in str(text))
    s = " ".join(s.split())
    return s if len(s) <= _MAX_TEXT else s[: _MAX_TEXT - 1] + "…"


def _key(raw: str) -> tuple[str, str | None]:
    m = _BRACKET_UNIT.match(raw)
    unit = None
    if m:
        raw, unit = m.group(1), m.group(2)
    return " ".join(raw.lower().replace("_", " ").split()), unit


def _quantity(value: str, unit_hint: str | None, table: dict, low: float, high: float) -> float | None:
    m = _NUMBER.match(value)
    if not m:
        return None
    unit = (m.group(2) or unit_hint or "").strip().lower()
    factor = table.get(unit)
    if factor is None:
        return None  # no unit, or one we do not know: not guessed
    v = float(m.group(1)) * factor
    return v if math.isfinite(v) and low <= v <= high else None


def parse_camera_text(text: str, *, origin: str) -> dict:
    """Camera quantities from ``key: value`` lines; units must be written.

    Parameters
    ----------
    text : str
        Free text (a TIFF ImageDescription, a ``.b16`` comment, a ``.rec`` file).
    origin : str
        Where the text came from, recorded in ``read_from``.

    Returns
    -------
    dict
        Some of ``frame_rate_hz``, ``frame_interval_s``, ``exposure_s``, ``camera``,
        ``serial_number``, ``binning``, ``roi``, and ``read_from`` (list of origins).

    Examples
    --------
    >>> md = parse_camera_text("Camera: pco.dimax HS4\\nFrame rate: 5000 Hz\\nExposure time: 150 us\\n"
    ...                        "Delay = 3", origin="ImageDescription")
    >>> md["camera"], md["frame_interval_s"], md["exposure_s"]
    ('pco.dimax HS4', 0.0002, 0.00015)
    >>> "delay" in md   # a bare number: not given a unit
    False
    """
    out: dict[str, Any] = {}
    if not isinstance(text, str) or len(text) > _MAX_SOURCE_BYTES:
        return out
    for line in text.replace("\r", "\n").replace(";", "\n").split("\n"):
        m = _LINE.match(line)
        if not m:
            continue
        key, unit = _key(m.group(1))
        value = m.group(2)
        if not value:
            continue
        if key in ("frame rate", "framerate", "fps", "frame rate hz", "acquisition frame rate"):
            rate = _quantity(value, unit, _RATE, 1e-3, 1e9)
            if rate is not None and "frame_rate_hz" not in out:
                out["frame_rate_hz"] = rate
                out["frame_interval_s"] = 1.0 / rate
        elif key.startswith("exposure"):  # "exposure", "exposure time", "exposure / delay"
            exp = _quantity(value, unit, _TIME, 1e-9, 1e3)
            if exp is not None and "exposure_s" not in out:
                out["exposure_s"] = exp
        elif "serial" in key:
            out.setdefault("serial_number", _clean(value))
        elif key in ("camera", "camera name", "camera type", "camera model", "model"):
            out.setdefault("camera", _clean(value))
        elif key.startswith("binning"):
            out.setdefault("binning", _clean(value))
        elif key in ("roi", "region of interest"):
            out.setdefault("roi", _clean(value))
    if out:
        out["read_from"] = [origin]
    return out


def merge_camera(*parts: dict) -> dict:
    """Merge camera dicts; the first one to give a key wins; ``read_from`` is concatenated."""
    out: dict[str, Any] = {}
    origins: list[str] = []
    for part in parts:
        for k, v in (part or {}).items():
            if k == "read_from":
                origins += [o for o in v if o not in origins]
            elif v is not None:
                out.setdefault(k, v)
    if out:
        out["read_from"] = origins
    return out


def _rational(value: Any) -> float | None:
    try:
        if isinstance(value, (tuple, list)) and len(value) == 2:
            num, den = float(value[0]), float(value[1])
            return num / den if den else None
        return float(value)
    except (TypeError, ValueError):
        return None


def _is_structured(description: str) -> bool:
    s = description.lstrip()
    return s.startswith(("{", "<", "ImageJ=")) or "shape=" in s[:20]


def tiff_camera_metadata(page: Any) -> dict:
    """Camera metadata from the tags of a TIFF page (a :class:`tifffile.TiffPage`)."""
    tags = page.tags
    parts: list[dict] = []
    own: dict[str, Any] = {}
    names = []
    for code in (271, 272):  # Make, Model
        tag = tags.get(code)
        if tag is not None and isinstance(tag.value, str) and tag.value.strip():
            names.append(tag.value.strip())
    if names:
        own["camera"] = _clean(" ".join(names))
    for code, key in ((305, "software"), (306, "datetime")):
        tag = tags.get(code)
        if tag is not None and isinstance(tag.value, str) and tag.value.strip():
            own[key] = _clean(tag.value)
    exposure = tags.get(33434)
    value = exposure.value if exposure is not None else None
    exif = tags.get(34665)  # the EXIF IFD, read by tifffile as a dict
    if value is None and exif is not None and isinstance(exif.value, dict):
        value = exif.value.get("ExposureTime")
    exp = _rational(value) if value is not None else None
    if exp is not None and math.isfinite(exp) and 1e-9 <= exp <= 1e3:
        own["exposure_s"] = exp
    if own:
        own["read_from"] = ["TIFF tags"]
        parts.append(own)
    desc = tags.get(270)
    if desc is not None and isinstance(desc.value, str) and not _is_structured(desc.value):
        parts.append(parse_camera_text(desc.value, origin="TIFF ImageDescription"))
    pco = tags.get(50495)
    if pco is not None:
        raw = pco.value
        text = raw.decode("latin-1") if isinstance(raw, (bytes, bytearray)) else raw
        parsed = parse_camera_text(text, origin="TIFF tag 50495 (PCO_RAW)") if isinstance(text, str) else {}
        size = len(raw) if hasattr(raw, "__len__") else 1
        parsed.setdefault("read_from", ["TIFF tag 50495 (PCO_RAW)"])
        parsed["pco_raw_tag_bytes"] = int(size)
        parts.append(parsed)
    return merge_camera(*parts)


def b16_camera_metadata(header: bytes) -> dict:
    """Camera metadata from a ``.b16`` header (the bytes before the first pixel).

    The extended header (flag -1 at byte 20) gives the colour mode and the
    black/white LUT settings (bytes 24-39, per the PCO camera manuals); printable
    ASCII runs of 4 or more characters after the fixed fields form the comment.
    """
    import struct

    out: dict[str, Any] = {}
    if len(header) >= 40 and struct.unpack_from("<i", header, 20)[0] == -1:
        colour, bw_min, bw_max, linlog = struct.unpack_from("<4i", header, 24)
        out["b16_colour_mode"] = int(colour)
        out["b16_bw_lut"] = [int(bw_min), int(bw_max), "log" if linlog == 1 else "linear"]
    start = 40 if out else 24
    runs = re.findall(rb"[\x20-\x7e\t\r\n]{4,}", header[start:_MAX_SOURCE_BYTES])
    comment = "\n".join(r.decode("ascii").strip() for r in runs if r.strip())
    parts = [out]
    if comment:
        parsed = parse_camera_text(comment, origin=".b16 comment")
        parsed["comment"] = _clean(comment)
        parsed.setdefault("read_from", [".b16 comment"])
        parts.append(parsed)
    if out:
        out["read_from"] = [".b16 header"]
    return merge_camera(*parts)


def rec_file_metadata(path: "str | Path") -> dict:
    """The ``key: value`` lines of a CamWare ``.rec`` parameter file (a bounded read)."""
    p = Path(path)
    try:
        if not p.is_file() or p.stat().st_size > _MAX_SOURCE_BYTES:
            return {}
        text = p.read_bytes().decode("latin-1")
    except OSError:
        return {}
    return parse_camera_text(text, origin=p.name)
