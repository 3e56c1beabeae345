"""Writers for the three recording formats a PCO dimax user meets, and the sidecars.

* multi-page TIFF (BigTIFF when large), via :mod:`tifffile`, one page per frame;
* numbered single-frame TIFF sequence ``name_000001.tif`` (CamWare style, 1-based);
* a ``.pcoraw``-named BigTIFF (CamWare's multi-image format is "based on the
  BigTIFF format", per the PCO camera manuals), uncompressed, with Make/Model/
  Software tags and a tag 50495 (tifffile's ``PCO_RAW``); what CamWare puts in
  that tag is not documented, so this writer puts plain ``key: value`` text
  there (camera, frame rate with its unit, exposure with its unit);
* PCO ``.b16`` files, one frame each, written byte by byte: a 1024-byte header
  (``'PCO-'`` magic, int32 file size, int32 header length = pixel data offset,
  int32 width, int32 height at offsets 0/4/8/12/16; then extended-header flag
  −1, colour mode 0 (b/w), b/w min, b/w max, lin/log 0), then little-endian
  uint16 rows;
* the PCO binary timestamp (first 14 pixels of row 0: pixel k holds two BCD
  digits in its low byte; 0–3 image counter, 4–5 year, 6 month, 7 day, 8 hour,
  9 minute, 10 second, 11–13 microseconds);
* ``recording.toml`` (flat keys in lab units) and ``truth.json``.

The formats are written from their specifications only (nothing here reads
them back), so a reader tested against these files is tested independently.
"""
from __future__ import annotations

import json
import math
import os
import struct
from datetime import datetime
from pathlib import Path
from typing import Iterable

import numpy as np

from ..errors import OutputError

__all__ = [
    "encode_pco_timestamp",
    "B16_HEADER_LENGTH",
    "b16_bytes",
    "write_b16",
    "write_b16_sequence",
    "write_tiff_stack",
    "write_tiff_sequence",
    "write_pcoraw",
    "PCO_RAW_TAG",
    "write_recording_toml",
    "write_truth_json",
    "sequence_name",
    "prepare_out_dir",
]

B16_HEADER_LENGTH = 1024


def _bcd(two_digits: int) -> int:
    return ((two_digits // 10) << 4) | (two_digits % 10)


def encode_pco_timestamp(counter: int, when: datetime, bit_depth: int = 12,
                         msb_aligned: bool = False) -> np.ndarray:
    """The 14 pixel values of a PCO binary timestamp.

    Parameters
    ----------
    counter : int
        Image counter, 0 .. 99 999 999 (8 BCD digits in pixels 0–3).
    when : datetime.datetime
        Time of the frame (year 0..9999, microseconds used).
    bit_depth, msb_aligned :
        With `msb_aligned` the values are shifted left by ``16 − bit_depth``
        (the setups that store data MSB-aligned in uint16 do so for the stamp too).

    Returns
    -------
    numpy.ndarray
        uint16 array of shape (14,).

    Examples
    --------
    >>> from datetime import datetime
    >>> v = encode_pco_timestamp(42, datetime(2026, 3, 14, 9, 26, 53, 123456))
    >>> [hex(int(x)) for x in v[:4]], hex(int(v[4])), hex(int(v[13]))
    (['0x0', '0x0', '0x0', '0x42'], '0x20', '0x56')
    """
    counter = int(counter)
    if not 0 <= counter <= 99_999_999:
        raise ValueError(f"counter: must be 0..99999999 for 8 BCD digits, got {counter}")
    digits = f"{counter:08d}{when.year:04d}{when.month:02d}{when.day:02d}{when.hour:02d}" \
             f"{when.minute:02d}{when.second:02d}{when.microsecond:06d}"
    vals = np.array([_bcd(int(digits[2 * k:2 * k + 2])) for k in range(14)], dtype=np.uint16)
    if msb_aligned:
        vals <<= np.uint16(16 - bit_depth)
    return vals


def sequence_name(prefix: str, number: int, ext: str) -> str:
    """CamWare-style numbered file name: ``prefix_000001.ext``.

    Examples
    --------
    >>> sequence_name("rec", 12, "b16")
    'rec_000012.b16'
    """
    return f"{prefix}_{number:06d}.{ext}"


# ----------------------------------------------------------------------------- .b16
def b16_bytes(frame: np.ndarray, bw_max: int = 4095) -> bytes:
    """One frame as the bytes of a PCO ``.b16`` file (header + little-endian uint16 rows).

    Examples
    --------
    >>> raw = b16_bytes(np.zeros((2, 3), dtype=np.uint16))
    >>> raw[:4], len(raw) == B16_HEADER_LENGTH + 2 * 3 * 2
    (b'PCO-', True)
    """
    frame = np.asarray(frame)
    if frame.ndim != 2 or frame.dtype != np.uint16:
        raise ValueError("frame: a .b16 holds one 2-D uint16 image")
    h, w = frame.shape
    data = frame.astype("<u2", copy=False).tobytes(order="C")
    size = B16_HEADER_LENGTH + len(data)
    header = bytearray(B16_HEADER_LENGTH)
    header[0:4] = b"PCO-"
    struct.pack_into("<iiii", header, 4, size, B16_HEADER_LENGTH, w, h)
    # extended header: -1, colour mode 0 (b/w), b/w min 0, b/w max, lin/log 0 (linear)
    struct.pack_into("<iiiii", header, 20, -1, 0, 0, int(bw_max), 0)
    return bytes(header) + data


def write_b16(path: str | os.PathLike, frame: np.ndarray, bw_max: int = 4095) -> None:
    """Write one frame as a PCO ``.b16`` file."""
    with open(path, "wb") as fh:
        fh.write(b16_bytes(frame, bw_max))


def write_b16_sequence(out_dir: Path, frames: Iterable[np.ndarray], prefix: str, bw_max: int = 4095,
                       start: int = 1) -> list[str]:
    names = []
    for i, fr in enumerate(frames):
        name = sequence_name(prefix, start + i, "b16")
        write_b16(out_dir / name, fr, bw_max)
        names.append(name)
    return names


# ----------------------------------------------------------------------------- TIFF
def _tiff_kwargs(pixel_size_m: float | None, compress: bool) -> dict:
    kw: dict = {"photometric": "minisblack", "metadata": None}
    if compress:  # deflate with horizontal differencing: lossless, standard TIFF
        kw["compression"] = "zlib"
        kw["compressionargs"] = {"level": 9}
        kw["predictor"] = True
    if pixel_size_m:
        ppcm = 1.0 / (pixel_size_m * 100.0)  # pixels per centimetre
        kw["resolution"] = (ppcm, ppcm)
        kw["resolutionunit"] = "CENTIMETER"
    return kw


def write_tiff_stack(path: str | os.PathLike, frames: Iterable[np.ndarray], n_frames: int | None = None,
                     frame_shape: tuple[int, int] | None = None, pixel_size_m: float | None = None,
                     compress: bool = False, bigtiff: bool | None = None) -> int:
    """Write frames as one multi-page TIFF (streaming, one page per frame).

    BigTIFF is used when `bigtiff` is True or, with None, when the
    uncompressed size would exceed 3.5 GiB. Returns the number of pages.
    """
    import tifffile

    if bigtiff is None:
        est = (n_frames or 0) * (frame_shape[0] * frame_shape[1] * 2 if frame_shape else 0)
        bigtiff = est > 3.5 * 2 ** 30
    kw = _tiff_kwargs(pixel_size_m, compress)
    n = 0
    with tifffile.TiffWriter(path, bigtiff=bigtiff) as tw:
        for fr in frames:
            tw.write(fr, contiguous=not compress, **kw)
            n += 1
    return n


PCO_RAW_TAG = 50495


def pco_raw_text(frame_interval_s: float, exposure_s: float | None = None) -> bytes:
    """The ``key: value`` text this writer stores in tag 50495 (units written out).

    Examples
    --------
    >>> pco_raw_text(2e-4, 1e-4).decode().splitlines()
    ['Camera: detwave synth (synthetic)', 'Frame rate: 5000 Hz', 'Exposure time: 100 us']
    """
    lines = ["Camera: detwave synth (synthetic)", f"Frame rate: {1.0 / frame_interval_s:.10g} Hz"]
    if exposure_s is not None:
        lines.append(f"Exposure time: {exposure_s * 1e6:.10g} us")
    return "\n".join(lines).encode("ascii")


def write_pcoraw(path: str | os.PathLike, frames: Iterable[np.ndarray], *, frame_interval_s: float,
                 exposure_s: float | None = None, pixel_size_m: float | None = None) -> int:
    """Write frames as an uncompressed BigTIFF named ``.pcoraw``, one contiguous page per frame.

    Returns the number of pages.
    """
    import tifffile

    kw = _tiff_kwargs(pixel_size_m, False)
    text = pco_raw_text(frame_interval_s, exposure_s)
    tags = [(PCO_RAW_TAG, 7, len(text), text, True), (271, "s", 0, "PCO", True),
            (272, "s", 0, "synthetic camera", True)]
    n = 0
    with tifffile.TiffWriter(path, bigtiff=True) as tw:
        for fr in frames:
            tw.write(fr, contiguous=True, software="detwave synth", extratags=tags if n == 0 else (), **kw)
            n += 1
    return n


def write_tiff_sequence(out_dir: Path, frames: Iterable[np.ndarray], prefix: str,
                        pixel_size_m: float | None = None, compress: bool = False, start: int = 1) -> list[str]:
    """Write frames as numbered single-frame TIFFs ``prefix_000001.tif`` …"""
    import tifffile

    kw = _tiff_kwargs(pixel_size_m, compress)
    names = []
    for i, fr in enumerate(frames):
        name = sequence_name(prefix, start + i, "tif")
        tifffile.imwrite(out_dir / name, fr, **kw)
        names.append(name)
    return names


# ----------------------------------------------------------------------------- sidecars
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError("recording.toml: non-finite value")
        return repr(float(v))
    s = str(v).replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ")
    return f'"{s}"'


def write_recording_toml(path: str | os.PathLike, values: dict) -> None:
    """Write flat ``key = value`` lines (lab units, see :mod:`pipeline.config`)."""
    lines = ["# recording.toml — metadata of a synthetic recording (lab units)"]
    for k, v in values.items():
        if v is None:
            continue
        lines.append(f"{k} = {_toml_value(v)}")
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, datetime):
        return o.isoformat()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def write_truth_json(path: str | os.PathLike, truth: dict) -> None:
    Path(path).write_text(json.dumps(truth, indent=1, default=_json_default) + "\n", encoding="utf-8")


def prepare_out_dir(out_dir: str | os.PathLike, overwrite: bool) -> Path:
    """Create `out_dir`; refuse a non-empty one unless `overwrite`.

    Examples
    --------
    >>> import tempfile, os
    >>> prepare_out_dir(os.path.join(tempfile.mkdtemp(), "new"), False).is_dir()
    True
    """
    p = Path(out_dir)
    if p.exists() and not p.is_dir():
        raise OutputError(p, "exists and is not a folder")
    if p.is_dir() and any(p.iterdir()):
        if not overwrite:
            raise OutputError(p, "folder is not empty; choose another or pass --force to overwrite")
        for child in p.iterdir():  # only what a previous synth run writes
            if child.is_file() and (child.suffix.lower() in (".tif", ".tiff", ".b16", ".pcoraw")
                                    or child.name in ("truth.json", "recording.toml", "shear_force.csv")):
                child.unlink()
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(p, f"cannot create the folder ({exc.strerror})") from None
    return p
