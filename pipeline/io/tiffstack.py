"""Multi-page TIFF, BigTIFF and ImageJ stacks.

:func:`scan_tiff` parses one TIFF file (with :class:`tifffile.TiffFile`) into a
frame table: per frame either the byte offset of its uncompressed contiguous
pixels (memory-mapped later) or the page index to decode strip by strip. It
also checks what can be checked without reading pixels: the file is a TIFF,
holds one stack of single-channel integer frames, and is not truncated (every
frame's data and the IFD chain end inside the file).

A stack written one frame per ``tifffile.TiffWriter.write()`` call carries a
"shaped" description on every page, which tifffile reads as one series per
page (and in time quadratic in the pages); such a file is read as one stack
of its pages, in time linear in the pages, when they agree in shape and dtype.
PCO's ``.pcoraw`` is a BigTIFF and is read like any TIFF; its proprietary
compression is refused with a line saying how to export instead.
"""
from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RecordingError
from .camera import merge_camera, rec_file_metadata, tiff_camera_metadata
from .formats import TIFF_MAGICS, format_by_extension
from .recording import SINGLE_CHANNEL_ONLY, Recording, check_frame_dtype
from .tifflog import quiet_tifffile

__all__ = ["TiffStack", "TiffInfo", "scan_tiff", "quick_scan_tiff", "is_tiff", "open_tiff_stack"]

EXPORT_HINT = "export the recording from CamWare as an uncompressed multi-page TIFF or as .b16 files"

# ImageJ 'unit' strings -> metres
_LENGTH_UNITS = {
    "m": 1.0, "meter": 1.0, "metre": 1.0,
    "cm": 1e-2, "mm": 1e-3,
    "um": 1e-6, "µm": 1e-6, "μm": 1e-6, "micron": 1e-6, "microns": 1e-6, "\\u00b5m": 1e-6,
    "nm": 1e-9,
}
_TIME_UNITS = {"s": 1.0, "sec": 1.0, "second": 1.0, "seconds": 1.0, "ms": 1e-3, "msec": 1e-3,
               "us": 1e-6, "µs": 1e-6, "μs": 1e-6, "usec": 1e-6, "min": 60.0, "ns": 1e-9}
# resolutions that software writes when nobody measured anything
_DEFAULT_DPI = (72.0, 96.0)



def _pread(fd: int, n: int, offset: int) -> bytes:
    """``n`` bytes at ``offset`` of an open file, without moving a shared file offset where possible."""
    if not hasattr(os, "pread"):  # pragma: no cover - Windows
        os.lseek(fd, offset, os.SEEK_SET)
        return os.read(fd, n)
    return os.pread(fd, n, offset)

def is_tiff(path: "str | os.PathLike[str]") -> bool:
    """Whether the file starts with a TIFF or BigTIFF signature."""
    try:
        with open(path, "rb") as fh:
            return fh.read(4) in TIFF_MAGICS
    except OSError:
        return False


@dataclass
class TiffInfo:
    """What :func:`scan_tiff` found in one file."""

    path: Path
    shape: tuple[int, int]
    dtype: np.dtype
    offsets: np.ndarray  # (n,) int64, -1 where the page must be decoded
    pages: np.ndarray  # (n,) int32 page index in the file
    tag_metadata: dict = field(default_factory=dict)
    # frame -> (strip offsets, strip byte counts) for compressed striped pages laid out like
    # the file's first page: reading them then needs no IFD parsing
    strips: dict = field(default_factory=dict)
    camera: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return len(self.offsets)


def _next_ifd_offset(tif, page) -> int:
    """The 'next IFD' pointer stored after a page's IFD (0 at the end of the chain)."""
    fh = tif.filehandle
    bo = tif.byteorder
    big = tif.is_bigtiff
    fh.seek(page.offset)
    if big:
        (n,) = struct.unpack(bo + "Q", fh.read(8))
        fh.seek(page.offset + 8 + n * 20)
        raw = fh.read(8)
        return struct.unpack(bo + "Q", raw)[0] if len(raw) == 8 else -1
    (n,) = struct.unpack(bo + "H", fh.read(2))
    fh.seek(page.offset + 2 + n * 12)
    raw = fh.read(4)
    return struct.unpack(bo + "I", raw)[0] if len(raw) == 4 else -1


def _ome_metadata(tif) -> dict:
    """PhysicalSizeX/Y and TimeIncrement of an OME-TIFF (units as the OME schema defines: µm, s)."""
    if not getattr(tif, "is_ome", False):
        return {}
    try:
        import xml.etree.ElementTree as ET

        root = ET.fromstring(tif.ome_metadata)
    except Exception:  # malformed XML: no metadata, not an error
        return {}
    pixels = next((e for e in root.iter() if e.tag.rsplit("}", 1)[-1] == "Pixels"), None)
    if pixels is None:
        return {}
    out: dict = {}

    def number(name: str) -> float | None:
        try:
            v = float(pixels.get(name, "nan"))
        except ValueError:
            return None
        return v if math.isfinite(v) and v > 0 else None

    px, py = number("PhysicalSizeX"), number("PhysicalSizeY")
    ux = pixels.get("PhysicalSizeXUnit", "µm")
    uy = pixels.get("PhysicalSizeYUnit", ux)
    fx, fy = _LENGTH_UNITS.get(ux.strip()), _LENGTH_UNITS.get(uy.strip())
    if px is not None and fx is not None:
        sx = px * fx
        sy = py * fy if (py is not None and fy is not None) else sx
        if abs(sx - sy) <= 1e-6 * sx:
            out["pixel_size_m"] = sx
    dt = number("TimeIncrement")
    ft = _TIME_UNITS.get(pixels.get("TimeIncrementUnit", "s").strip())
    if dt is not None and ft is not None:
        out["frame_interval_s"] = dt * ft
    return out


def _tag_metadata(tif, page) -> dict:
    """Pixel size and frame interval from tags that carry a unit; nothing else."""
    out: dict = {}
    ij = tif.imagej_metadata if tif.is_imagej else None
    xres = page.tags.get("XResolution")
    yres = page.tags.get("YResolution")
    runit = page.tags.get("ResolutionUnit")
    runit = int(runit.value) if runit is not None else 2  # TIFF default is inch
    pix = None
    if xres is not None:
        try:
            num, den = xres.value
            xr = num / den if den else math.nan
            if yres is not None:
                ynum, yden = yres.value
                yr = ynum / yden if yden else math.nan
            else:
                yr = xr
        except (TypeError, ValueError):
            xr = yr = math.nan
        square = math.isfinite(xr) and math.isfinite(yr) and xr > 0 and abs(xr - yr) <= 1e-6 * xr
        if square:
            unit_m = None
            if ij and isinstance(ij.get("unit"), str):
                unit_m = _LENGTH_UNITS.get(ij["unit"].strip().lower().replace("\u00b5", "µ"))
                if unit_m is None:
                    unit_m = _LENGTH_UNITS.get(ij["unit"].strip())
            elif runit == 3:  # centimetre
                unit_m = 1e-2
            elif runit == 2 and xr not in _DEFAULT_DPI:  # inch, unless a software default
                unit_m = 0.0254
            if unit_m is not None:
                pix = unit_m / xr
    ome = _ome_metadata(tif)
    if pix is None and "pixel_size_m" in ome:
        pix = ome["pixel_size_m"]
    if pix is not None and math.isfinite(pix) and 1e-9 <= pix <= 1e-2:
        out["pixel_size_m"] = pix
    if "frame_interval_s" in ome and 1e-9 <= ome["frame_interval_s"] <= 1e3:
        out["frame_interval_s"] = ome["frame_interval_s"]
    if ij:
        fi = ij.get("finterval")
        if isinstance(fi, (int, float)) and math.isfinite(fi) and fi > 0:
            tunit = str(ij.get("tunit", "sec")).strip().lower()
            factor = _TIME_UNITS.get(tunit)
            if factor is not None and 1e-9 <= fi * factor <= 1e3:
                out["frame_interval_s"] = float(fi) * factor
    return out


def scan_tiff(path: "str | os.PathLike[str]", *, tags: bool = True) -> TiffInfo:
    """Parse one TIFF file into a frame table, refusing what detwave cannot read.

    ``tags=False`` skips the pixel-size / frame-interval tags (only the first
    file of a sequence needs them).

    Raises
    ------
    RecordingError
        Not a TIFF, truncated, several image series, RGB / multi-sample, float or
        other non-integer pixels, or a hyperstack with more than one non-spatial axis.
    """
    import tifffile

    p = Path(path)
    try:
        size = os.path.getsize(p)
        with open(p, "rb") as fh:
            head = fh.read(4)
    except OSError as exc:
        raise RecordingError(p, f"cannot be read: {exc.strerror or exc}") from None
    if size == 0:
        raise RecordingError(p, "is an empty file (0 bytes)")
    if head not in TIFF_MAGICS:
        raise RecordingError(p, "is not a TIFF file (no TIFF signature at the start)")
    with quiet_tifffile():
        try:
            tif = tifffile.TiffFile(p)
        except Exception as exc:
            raise RecordingError(p, f"is not a readable TIFF (truncated or corrupt?): {exc}") from None
        try:
            if _written_frame_by_frame(tif):
                tif.is_shaped = False  # what TiffFile(is_shaped=False) does: one uniform series of pages
            return _scan_open_tiff(p, tif, size, tags)
        except RecordingError:
            raise
        except Exception as exc:
            raise RecordingError(p, f"cannot be parsed as an image stack (truncated or corrupt?): "
                                 f"{type(exc).__name__}: {exc}") from None
        finally:
            tif.close()


def _written_frame_by_frame(tif) -> bool:
    """Whether a tifffile "shaped" file's first series is one page of several: one
    ``TiffWriter.write()`` call per frame, the library's default in a loop."""
    import json
    import re

    try:
        if len(tif.pages) < 2 or not tif.is_shaped:
            return False
        first = tif.pages.first
        desc = first.shaped_description
        if desc.lstrip().startswith("{"):  # tifffile's JSON form
            shape = json.loads(desc)["shape"]
        else:  # the older 'shape=(h, w)' form
            shape = [int(x) for x in re.findall(r"\d+", desc.split("shape=", 1)[1].split(")", 1)[0])]
        return int(np.prod(shape)) == int(np.prod(first.shape))
    except Exception:  # not readable as shaped: let tifffile's own series logic decide
        return False


def _check_decodable(p: Path, compression: int) -> None:
    """Refuse on open a compression this installation cannot decode (e.g. LZW without imagecodecs)."""
    import tifffile

    if compression == 1:
        return
    try:
        name = tifffile.COMPRESSION(compression).name
    except ValueError:
        pco = " (in a PCO file, CamWare's proprietary compression)" if p.suffix.lower() == ".pcoraw" else ""
        raise RecordingError(p, f"is compressed with an unknown scheme, TIFF compression {compression}{pco}, "
                             f"which detwave cannot decode: {EXPORT_HINT}") from None
    try:
        tifffile.TIFF.DECOMPRESSORS[compression]
    except KeyError:
        raise RecordingError(p, f"is compressed with {name}, which needs the 'imagecodecs' package "
                             "(pip install imagecodecs) or an uncompressed copy of the file") from None


def _one_series(p: Path, tif):
    """``(keyframe, axes, shape, pages or None, dataoffset)`` of the file's one stack.

    Several series whose pages all have one shape and dtype (e.g. written one
    frame per call) are one stack of their pages; anything else is refused.
    """
    series = [s for s in tif.series if s is not None and len(s.shape) > 0]
    if not series:
        raise RecordingError(p, "holds no image series")
    if len(series) == 1:
        s = series[0]
        return s.keyframe, s.axes, tuple(int(x) for x in s.shape), None, s.dataoffset
    kinds: dict = {}
    for s in series:
        k = s.keyframe
        label = f"{tuple(int(x) for x in s.shape)} {k.dtype}" if k is not None else "unreadable"
        kinds[label] = kinds.get(label, 0) + 1
        frame = (tuple(k.shape[-2:]), k.dtype, int(k.samplesperpixel or 1), s.axes[-2:]) if k is not None else None
        if s is series[0]:
            want = frame
        lead = [n for n in s.shape[:-2] if n > 1]
        if frame != want or len(lead) > 1 or frame is None:
            parts = ", ".join(f"{n} of {lab}" for lab, n in list(kinds.items())[:4])
            raise RecordingError(p, f"holds {len(series)} image series that differ (first ones: {parts}); "
                                 "detwave reads one stack of equal frames: save one series as its own stack")
    pages = [pg for s in series for pg in s.pages]
    key = series[0].keyframe
    return key, "I" + key.axes[-2:], (len(pages), *key.shape[-2:]), pages, None


def _scan_open_tiff(p: Path, tif, size: int, tags: bool = True) -> TiffInfo:
    if len(tif.pages) == 0:
        raise RecordingError(p, "holds no image")
    try:
        key, axes, shape, merged, dataoffset = _one_series(p, tif)
    except RuntimeError as exc:  # tifffile: a page differs from the first ('page hash mismatch')
        raise RecordingError(p, f"{_first_differing_page(tif)}; detwave reads one stack of equal frames "
                             f"({exc})") from None
    if key is None:
        raise RecordingError(p, "holds no readable image")
    spp = int(getattr(key, "samplesperpixel", 1) or 1)
    if spp > 1 or "S" in axes:
        raise RecordingError(p, f"holds {spp}-sample (RGB or multi-channel) pixels; {SINGLE_CHANNEL_ONLY}")
    dtype = check_frame_dtype(p, key.dtype if key.dtype is not None else np.dtype("f8"), "its pixels")
    if len(axes) < 2 or axes[-2:] != "YX":
        raise RecordingError(p, f"has axes '{axes}', not frames of rows x columns")
    h, w = shape[-2], shape[-1]
    lead = [(a, n) for a, n in zip(axes[:-2], shape[:-2]) if n > 1]
    if len(lead) > 1:
        raise RecordingError(p, f"is a hyperstack with axes '{axes}' {shape}; detwave reads one stack of "
                             "single-channel frames: save one channel/plane as its own stack")
    n = int(np.prod(shape[:-2], dtype=np.int64)) if len(shape) > 2 else 1
    if h < 1 or w < 1 or n < 1:
        raise RecordingError(p, f"has an empty image of shape {shape}")
    raw_dtype = dtype.newbyteorder(tif.byteorder)
    frame_bytes = h * w * raw_dtype.itemsize
    _check_decodable(p, key.compression)
    if tif.is_imagej:
        ij = tif.imagej_metadata or {}
        expected = ij.get("images")
        if isinstance(expected, int) and expected > n:
            raise RecordingError(p, f"is truncated: its ImageJ header announces {expected} frames, "
                                 f"only {n} are in the file")
    # a broken IFD chain (file cut in the middle) shows as a 'next IFD' pointer past the end
    last = tif.pages[len(tif.pages) - 1]
    nxt = _next_ifd_offset(tif, last)
    if nxt < 0 or nxt >= size:
        raise RecordingError(p, f"is truncated or corrupt: the chain of image directories points past the "
                             f"end of the file ({size} bytes)")
    offsets = np.full(n, -1, dtype=np.int64)
    pages = np.zeros(n, dtype=np.int32)
    camera = _camera_metadata(p, key) if tags else {}
    tag_md = _tag_metadata(tif, key) if tags else {}
    if dataoffset is not None and key.compression == 1:
        offsets[:] = int(dataoffset) + np.arange(n, dtype=np.int64) * frame_bytes
        end = int(dataoffset) + n * frame_bytes
        if end > size:
            raise RecordingError(p, f"is truncated: {n} frames need {end} bytes, the file has {size}")
        pages[:] = 0  # not used for raw frames
        return TiffInfo(p, (h, w), raw_dtype, offsets, pages, tag_md, camera=camera)
    plist = merged if merged is not None else list(tif.series[0].pages)
    frames_unchecked = False
    strips: dict = {}
    key_is_first = isinstance(key.index, int) and key.index == 0
    if len(plist) != n:
        raise RecordingError(p, f"is truncated or corrupt: {n} frames announced, {len(plist)} pages found")
    for i, page in enumerate(plist):
        if page is None:
            raise RecordingError(p, f"is truncated or corrupt: page {i} is missing")
        idx = page.index
        if not isinstance(idx, int):
            raise RecordingError(p, "stores its frames in sub-IFDs, which detwave does not read")
        pages[i] = idx
        do, bc = page.dataoffsets, page.databytecounts
        if not len(do) or any(c == 0 for c in bc):
            raise RecordingError(p, f"is truncated or corrupt: page {i} has no pixel data")
        end = max(int(o) + int(c) for o, c in zip(do, bc))
        if end > size:
            raise RecordingError(p, f"is truncated: frame {i} needs bytes up to {end}, the file has {size}")
        pk = page.keyframe
        if pk.shape[-2:] != (h, w) or pk.dtype != dtype or int(pk.samplesperpixel or 1) != 1:
            raise RecordingError(p, f"page {i} has shape {pk.shape} {pk.dtype}, not ({h}, {w}) {dtype}")
        if pk.compression != key.compression:
            _check_decodable(p, pk.compression)
        stored = sum(int(c) for c in bc)
        if pk is not page:
            frames_unchecked = True
        if pk.compression == 1 and page.is_contiguous and stored >= frame_bytes:
            offsets[i] = int(do[0])
        elif key_is_first and not pk.is_tiled and len(do) > 1 and pk.hash == key.hash:
            strips[i] = (np.asarray(do, np.int64), np.asarray(bc, np.int64))
    if frames_unchecked:
        _check_page_layouts(p, tif, pages)
    _check_wrapped_offsets(p, offsets, size)
    return TiffInfo(p, (h, w), raw_dtype, offsets, pages, tag_md, strips, camera)


_LAYOUT_TAGS = (256, 257, 258, 259, 277, 339)  # width, length, bits, compression, samples, sample format


def _check_page_layouts(p: Path, tif, pages: np.ndarray) -> None:
    """Refuse a page whose shape, bits, compression or samples differ from the first page's.

    tifffile parses the pages of a uniform series as frames of the first page
    (it reads their data offsets, not their other tags), so each page's own
    layout tags are read here: two small positioned reads per page, linear in
    the pages, without building tifffile page objects.
    """
    bo = tif.byteorder
    big = tif.is_bigtiff
    cnt_fmt, ent, val, nxt_fmt = ("Q", 20, 8, "Q") if big else ("H", 12, 4, "I")
    csz = struct.calcsize(cnt_fmt)
    fd = os.open(p, os.O_RDONLY | getattr(os, "O_BINARY", 0))
    try:
        def pread(n: int, off: int) -> bytes:
            return _pread(fd, n, off)

        fh = pread(16, 0)
        ifd = struct.unpack(bo + "Q", fh[8:16])[0] if big else struct.unpack(bo + "I", fh[4:8])[0]
        layouts: list[tuple] = []
        while ifd and len(layouts) <= len(tif.pages):
            (count,) = struct.unpack(bo + cnt_fmt, pread(csz, ifd))
            block = pread(count * ent + struct.calcsize(nxt_fmt), ifd + csz)
            found = dict.fromkeys(_LAYOUT_TAGS)
            for k in range(count):
                e = block[k * ent : (k + 1) * ent]
                tag, typ = struct.unpack(bo + "HH", e[:4])
                if tag in found and typ in (3, 4):
                    fmt = "H" if typ == 3 else "I"
                    found[tag] = struct.unpack(bo + fmt, e[ent - val : ent - val + struct.calcsize(fmt)])[0]
            layouts.append(tuple(found.values()))
            (ifd,) = struct.unpack(bo + nxt_fmt, block[count * ent :])
    except (OSError, struct.error) as exc:
        raise RecordingError(p, f"is truncated or corrupt: an image directory cannot be read ({exc})") from None
    finally:
        os.close(fd)
    first = layouts[int(pages[0])] if len(layouts) > int(pages[0]) else None
    for i, pg in enumerate(pages):
        mine = layouts[int(pg)] if int(pg) < len(layouts) else None
        if mine != first:
            names = ("width", "height", "bits", "compression", "samples", "sample format")
            diff = ", ".join(f"{n} {a} not {b}" for n, a, b in zip(names, mine or (), first or ()) if a != b)
            raise RecordingError(p, f"page {i} differs from the first page ({diff or 'unreadable'}); "
                                 "detwave reads one stack of equal frames")


def _check_wrapped_offsets(p: Path, offsets: np.ndarray, size: int) -> None:
    """Refuse a ``.pcoraw`` over 4 GiB whose frames' pixels go back in the file.

    Bio-Formats' PCO-RAW reader notes that CamWare may store the offsets of
    such files modulo 2**32; read as they are, they would give other frames' pixels.
    """
    raw = offsets[offsets >= 0]
    if size >= 1 << 32 and p.suffix.lower() == ".pcoraw" and np.any(np.diff(raw) <= 0):
        k = int(np.flatnonzero(np.diff(raw) <= 0)[0]) + 1
        raise RecordingError(p, f"is over 4 GiB and frame {k}'s pixels lie before frame {k - 1}'s: its offsets "
                             f"may be stored modulo 2^32, which detwave does not guess; {EXPORT_HINT}")


def _first_differing_page(tif) -> str:
    """Which page differs from the first in shape or dtype (linear in the pages)."""
    tif.pages.useframes = False  # whole pages: a frame cannot differ from its keyframe
    tif.pages.set_keyframe(0)
    first = tif.pages.first
    for i in range(1, len(tif.pages)):
        page = tif.pages[i]
        if page.shape != first.shape or page.dtype != first.dtype:
            return f"page {i} has shape {page.shape} {page.dtype}, not {first.shape} {first.dtype}"
    return "its pages differ in layout"


def _camera_metadata(p: Path, key) -> dict:
    """The camera's metadata in the first page's tags, and a CamWare ``.rec`` beside a ``.pcoraw``."""
    cam = tiff_camera_metadata(key)
    fmt = format_by_extension(p)
    if fmt is not None and fmt.name == "pcoraw":
        cam = merge_camera(cam, rec_file_metadata(p.with_suffix(".rec")))
    return cam


_TYPE_FMT = {3: "H", 4: "I", 16: "Q"}  # SHORT, LONG, LONG8: the only types the quick scan accepts
_QUICK_TAGS = {256, 257, 258, 259, 262, 273, 277, 278, 279, 284, 339}
_REFUSE_TAGS = {322, 323, 324, 325, 330}  # tiles, sub-IFDs: leave them to tifffile


def quick_scan_tiff(path: "str | os.PathLike[str]") -> TiffInfo | None:
    """Fast header check of a plain single-page, uncompressed, single-channel TIFF.

    Reads the 8/16-byte header and the first IFD with two or three positioned
    reads, no tifffile objects. Returns None for anything else (compression,
    tiles, several pages, RGB, float, unusual tag types...), in which case the
    caller uses :func:`scan_tiff`. It exists because CamWare sequences hold
    tens of thousands of such files and every header is checked on open; a
    test checks it agrees with :func:`scan_tiff` wherever it answers.
    """
    p = Path(path)
    try:
        size = os.path.getsize(p)
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_BINARY", 0))
    except OSError:
        return None
    try:
        found = _quick_first_ifd(lambda n, off: _pread(fd, n, off), size)
        if found is None:
            return None
        bo, tags = found
        return _quick_info(p, bo, tags, size)
    except (OSError, struct.error, ValueError, OverflowError):
        return None
    finally:
        os.close(fd)


def _quick_first_ifd(pread, size: int) -> tuple[str, dict[int, tuple]] | None:
    """Byte order and the tags :func:`quick_scan_tiff` needs of the only IFD, or None."""
    head = pread(16, 0)
    if len(head) < 8 or head[:2] not in (b"II", b"MM"):
        return None
    bo = "<" if head[:2] == b"II" else ">"
    (magic,) = struct.unpack(bo + "H", head[2:4])
    if magic == 42:
        big, (ifd,) = False, struct.unpack(bo + "I", head[4:8])
        cnt_fmt, ent_size, val_size, next_fmt = "H", 12, 4, "I"
    elif magic == 43 and len(head) == 16:
        big, (ifd,) = True, struct.unpack(bo + "Q", head[8:16])
        cnt_fmt, ent_size, val_size, next_fmt = "Q", 20, 8, "Q"
    else:
        return None
    csz = struct.calcsize(cnt_fmt)
    raw = pread(csz, ifd)
    if len(raw) < csz:
        return None
    (count,) = struct.unpack(bo + cnt_fmt, raw)
    if not 1 <= count <= 512:
        return None
    nsz = struct.calcsize(next_fmt)
    block = pread(count * ent_size + nsz, ifd + csz)
    if len(block) < count * ent_size + nsz:
        return None
    tags: dict[int, tuple] = {}
    for k in range(count):
        e = block[k * ent_size : (k + 1) * ent_size]
        tag, typ, n = struct.unpack(bo + ("HHQ" if big else "HHI"), e[: 12 if big else 8])
        if tag in _REFUSE_TAGS:
            return None
        if tag not in _QUICK_TAGS:
            continue
        fmt = _TYPE_FMT.get(typ)
        if fmt is None or n < 1 or n > 1 << 20:
            return None
        nbytes = n * struct.calcsize(fmt)
        data = e[ent_size - val_size :][:nbytes] if nbytes <= val_size else None
        if data is None:
            (off,) = struct.unpack(bo + ("Q" if big else "I"), e[ent_size - val_size :])
            if off + nbytes > size:
                return None
            data = pread(nbytes, off)
            if len(data) < nbytes:
                return None
        tags[tag] = struct.unpack(bo + fmt * n, data)
    (nxt,) = struct.unpack(bo + next_fmt, block[count * ent_size :])
    return None if nxt != 0 else (bo, tags)  # more pages: let tifffile walk them


def _quick_info(p: Path, bo: str, tags: dict[int, tuple], size: int) -> TiffInfo | None:
    """The frame of a plain single-channel, uncompressed page with back-to-back strips, or None."""
    def one(tag: int, default: int | None = None) -> int | None:
        v = tags.get(tag)
        if v is None:
            return default
        return v[0] if len(v) == 1 else None

    w, h = one(256), one(257)
    bps, comp, spp = one(258, 1), one(259, 1), one(277, 1)
    phot, planar, fmt_ = one(262), one(284, 1), one(339, 1)
    if not (w and h) or comp != 1 or spp != 1 or phot != 1 or planar != 1 or fmt_ not in (1, 2):
        return None
    if bps not in (8, 16, 32):
        return None
    offs, counts = tags.get(273), tags.get(279)
    if not offs or not counts or len(offs) != len(counts):
        return None
    frame_bytes = w * h * bps // 8
    pos = offs[0]
    for o, c in zip(offs, counts):
        if o != pos:
            return None  # strips not back to back
        pos += c
    if pos - offs[0] != frame_bytes or pos > size:
        return None
    dtype = np.dtype(("u" if fmt_ == 1 else "i") + str(bps // 8)).newbyteorder(bo)
    return TiffInfo(p, (int(h), int(w)), dtype, np.array([offs[0]], np.int64), np.zeros(1, np.int32), {})


class TiffStack(Recording):
    """A multi-page TIFF, BigTIFF, ImageJ or PCO ``.pcoraw`` stack in one file."""

    format = "tiff-stack"


def open_tiff_stack(file: "str | os.PathLike[str]", *, path: "str | os.PathLike[str] | None" = None,
                    options: dict | None = None) -> TiffStack:
    """Open one (multi-page) TIFF file as a recording (``path``: what the user named, e.g. its folder)."""
    info = scan_tiff(file)
    rec = TiffStack(
        file if path is None else path, [info.path], shape=info.shape, raw_dtype=info.dtype,
        file_index=np.zeros(info.n_frames, np.int32), offsets=info.offsets, pages=info.pages,
        tag_metadata=info.tag_metadata, options=options, strips=info.strips, camera=info.camera,
    )
    fmt = format_by_extension(info.path)
    if fmt is not None and fmt.kind == "tiff":
        rec.format = fmt.name  # "pcoraw" for CamWare's files
    return rec
