"""Numbered file sequences (``name_000001.tif`` ...) and what a path names.

:func:`discover` turns what the user gave (a file, a folder, a glob pattern, the
first file of a numbered sequence) into a list of files in natural order with
their numbers; :func:`open_sequence` checks every file's header (shape, dtype,
layout: fast, no pixels read) and builds one lazy :class:`Recording`.
"""
from __future__ import annotations

import glob as _glob
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import warnings

import numpy as np
import tifffile

from ..errors import DetwaveWarning, RecordingError
from .b16 import B16_DTYPE, B16Recording, scan_b16, trailing_warning
from .formats import extension_words, extensions, format_by_content, format_by_extension
from .recording import Recording
from .tiffstack import is_tiff, quick_scan_tiff, scan_tiff

__all__ = ["Found", "discover", "natural_key", "open_sequence", "TiffSequence"]

TIFF_EXT = extensions("tiff")
B16_EXT = extensions("b16")
_NUMBERED = re.compile(r"^(?P<prefix>.*?)(?P<number>\d+)$")
_GLOB_CHARS = set("*?[")


def natural_key(name: str) -> list:
    """Sort key that orders ``a2`` before ``a10``."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", name)]


@dataclass
class Found:
    """What a path names: ``kind`` is ``"tiff"`` or ``"b16"``; ``numbers`` may be None."""

    kind: str
    files: list[Path]
    numbers: list[int] | None
    single: bool  # one file that is the whole recording (a stack, or one .b16 frame)


def _kind_by_ext(p: Path) -> str | None:
    fmt = format_by_extension(p)
    return None if fmt is None else fmt.kind


def _kind_by_content(p: Path) -> str | None:
    fmt = format_by_content(p)
    return None if fmt is None else fmt.kind


def _split_number(p: Path) -> tuple[str, int, str] | None:
    m = _NUMBERED.match(p.stem)
    if not m:
        return None
    return m.group("prefix"), int(m.group("number")), p.suffix.lower()


def _visible_files(folder: Path) -> list[Path]:
    try:
        entries = list(os.scandir(folder))
    except OSError as exc:
        raise RecordingError(folder, f"cannot be listed: {exc.strerror or exc}") from None
    # '._name' AppleDouble files and other hidden files are never frames
    return [Path(e.path) for e in entries if not e.name.startswith(".") and e.is_file()]


def _group_numbered(where: Path, files: list[Path]) -> tuple[list[Path], list[int]]:
    """Files that form one numbered sequence, sorted by number; else a RecordingError."""
    groups: dict[tuple[str, str], list[tuple[int, Path]]] = {}
    unnumbered = []
    for f in files:
        s = _split_number(f)
        if s is None:
            unnumbered.append(f)
            continue
        groups.setdefault((s[0], s[2]), []).append((s[1], f))
    if unnumbered or len(groups) != 1:
        names = [f"{pre}<n>{ext}" for pre, ext in sorted(groups)] + [f.name for f in sorted(unnumbered)[:3]]
        raise RecordingError(where, f"holds image files of several recordings or without numbers "
                             f"({', '.join(names[:5])}{', ...' if len(names) > 5 else ''}); "
                             "give one file, the first file of a sequence or a glob pattern")
    items = sorted(next(iter(groups.values())), key=lambda t: (t[0], natural_key(t[1].name)))
    nums = [n for n, _ in items]
    for a, b in zip(items[:-1], items[1:]):
        if a[0] == b[0]:
            raise RecordingError(where, f"two files carry the same number {a[0]}: {a[1].name}, {b[1].name}")
    return [f for _, f in items], nums


def discover(path: "str | os.PathLike[str]") -> Found:
    """Find the frame files a path names.

    * an existing file: a TIFF stack, or the first file of a numbered sequence
      when numbered siblings (same prefix and extension) exist — the sequence
      then runs from this file's number upwards;
    * a folder: exactly one TIFF (a stack), or one numbered sequence of TIFF
      or ``.b16`` files;
    * a glob pattern (``*``, ``?``, ``[``): the matching TIFF or ``.b16`` files
      in natural order.

    Raises
    ------
    RecordingError
        Missing path, empty folder, nothing readable, or several recordings at once.
    """
    raw = os.fspath(path)
    p = Path(raw)
    if not p.exists() and _GLOB_CHARS & set(raw):
        matches = [Path(m) for m in _glob.glob(raw) if os.path.isfile(m)]
        matches = [m for m in matches if _kind_by_ext(m) is not None]
        if not matches:
            raise RecordingError(p, f"no {extension_words()} file matches this pattern")
        kinds = {_kind_by_ext(m) for m in matches}
        if len(kinds) > 1:
            raise RecordingError(p, "matches both TIFF and .b16 files; give one kind")
        matches.sort(key=lambda m: natural_key(m.name))
        nums = [_split_number(m) for m in matches]
        numbers = [s[1] for s in nums] if all(s is not None for s in nums) else None
        if numbers is not None and len(set(numbers)) != len(numbers):
            numbers = None  # e.g. a_1.tif and b_1.tif: keep natural order, no numbering
        if numbers is not None:
            order = np.argsort(numbers, kind="stable")
            matches = [matches[i] for i in order]
            numbers = [numbers[i] for i in order]
        return Found(kinds.pop(), matches, numbers, single=False)
    if not p.exists():
        raise RecordingError(p, "does not exist")
    if p.is_dir():
        files = _visible_files(p)
        if not files:
            raise RecordingError(p, "is an empty folder")
        tiffs = [f for f in files if _kind_by_ext(f) == "tiff"]
        b16s = [f for f in files if _kind_by_ext(f) == "b16"]
        if tiffs and b16s:
            raise RecordingError(p, "holds both TIFF and .b16 files; give the files of one recording")
        if not tiffs and not b16s:
            raise RecordingError(p, f"holds no {extension_words()} file ({len(files)} other files)")
        if len(tiffs) == 1:
            return Found("tiff", tiffs, None, single=True)
        if tiffs:
            fs, nums = _group_numbered(p, tiffs)
            return Found("tiff", fs, nums, single=False)
        if len(b16s) == 1:
            return Found("b16", b16s, None, single=True)
        fs, nums = _group_numbered(p, b16s)
        return Found("b16", fs, nums, single=False)
    if not p.is_file():
        raise RecordingError(p, "is neither a file nor a folder")
    kind = _kind_by_content(p)
    if kind is None:
        try:
            empty = p.stat().st_size == 0
        except OSError:
            empty = False
        raise RecordingError(p, "is an empty file (0 bytes)" if empty else
                             "is neither a TIFF nor a PCO .b16 file (unknown signature)")
    s = _split_number(p)
    if s is not None and not (kind == "tiff" and _has_several_pages(p)):
        # a numbered single-frame file starts a sequence; a multi-page stack named
        # like run_2000.tif is a recording of its own, whatever lies beside it
        prefix, number, ext = s
        sibs = []
        for f in _visible_files(p.parent):
            t = _split_number(f)
            if t is not None and t[0] == prefix and t[2] == ext and t[1] >= number:
                sibs.append((t[1], f))
        if len(sibs) > 1:
            sibs.sort(key=lambda t: (t[0], natural_key(t[1].name)))
            fs, nums = _group_numbered(p.parent, [f for _, f in sibs])
            return Found(kind, fs, nums, single=False)
    return Found(kind, [p], None, single=True)


def _has_several_pages(path: Path) -> bool:
    """Whether a TIFF file holds more than one image page (a stack, not a sequence frame)."""
    try:
        with tifffile.TiffFile(path) as tif:
            return len(tif.pages) > 1
    except Exception:  # noqa: BLE001 - unreadable here: let the reader report it properly
        return False


class TiffSequence(Recording):
    """Numbered TIFF files (one or more frames each) read as one recording."""

    format = "tiff-sequence"


def _gaps_from_numbers(numbers: Sequence[int], frames_per_file: Sequence[int]) -> list[tuple[int, int]]:
    ends = np.cumsum(frames_per_file) - 1  # index of each file's last frame
    out = []
    for k in range(len(numbers) - 1):
        d = numbers[k + 1] - numbers[k]
        if d > 1:
            out.append((int(ends[k]), int(d - 1)))
    return out


def open_sequence(found: Found, *, path: "str | os.PathLike[str]", options: dict | None = None,
                  progress: bool = False) -> Recording:
    """Build one lazy recording from the files of :func:`discover`, checking every header.

    Raises
    ------
    RecordingError
        A file is unreadable, truncated, of another format, or its frames differ
        in shape or dtype from the first file's.
    """
    files = found.files
    it = files
    bar = None
    if progress and len(files) > 1:
        from tqdm import tqdm

        bar = tqdm(total=len(files), unit="file", desc="checking headers", leave=False)
    file_index, offsets, pages, counts = [], [], [], []
    strips: dict = {}
    shape = dtype = None
    first = files[0]
    tag_md: dict = {}
    camera: dict = {}
    padded: list[tuple[Path, int]] = []
    try:
        for fi, f in enumerate(it):
            if found.kind == "b16":
                info = scan_b16(f, camera=(fi == 0), warn=False)
                fshape, fdtype, n = (info.height, info.width), B16_DTYPE, 1
                offs, pgs = np.array([info.header_length], np.int64), np.zeros(1, np.int32)
                if info.trailing_bytes:
                    padded.append((f, info.trailing_bytes))
                if fi == 0:
                    camera = info.camera
            else:
                # the first file gets the full check (and its tags); the rest a quick one when plain
                info = quick_scan_tiff(f) if fi > 0 else None
                if info is None:
                    if not is_tiff(f):
                        raise RecordingError(f, "is not a TIFF file (no TIFF signature at the start)")
                    info = scan_tiff(f, tags=(fi == 0))
                fshape, fdtype, n = info.shape, info.dtype, info.n_frames
                offs, pgs = info.offsets, info.pages
                base = sum(counts)
                strips.update({base + k: v for k, v in info.strips.items()})
                if fi == 0:
                    tag_md, camera = info.tag_metadata, info.camera
            if shape is None:
                shape, dtype = fshape, fdtype
            elif fshape != shape:
                raise RecordingError(f, f"frames are {fshape[0]}x{fshape[1]} but {first.name}'s are "
                                     f"{shape[0]}x{shape[1]}; all frames of a sequence must have one shape")
            elif fdtype != dtype:
                raise RecordingError(f, f"pixels are {fdtype.name} but {first.name}'s are {dtype.name}; "
                                     "all frames of a sequence must have one dtype")
            file_index.append(np.full(n, fi, np.int32))
            offsets.append(offs)
            pages.append(pgs)
            counts.append(n)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    if padded:
        warnings.warn(trailing_warning(padded[0][0], padded[0][1], len(padded)), DetwaveWarning, stacklevel=3)
    numbers = found.numbers
    single_frames = all(c == 1 for c in counts)
    gaps = _gaps_from_numbers(numbers, counts) if numbers is not None else []
    cls = B16Recording if found.kind == "b16" else TiffSequence
    rec = cls(
        path, files, shape=shape, raw_dtype=dtype,
        file_index=np.concatenate(file_index), offsets=np.concatenate(offsets), pages=np.concatenate(pages),
        frame_numbers=np.asarray(numbers) if (numbers is not None and single_frames) else None,
        tag_metadata=tag_md, options=options, strips=strips, camera=camera,
    )
    rec.numbering_gaps = gaps
    return rec
