"""The one registry of recording formats: extension, signature, how it is opened.

Discovery (:mod:`pipeline.io.sequence`) and every error
that lists what detwave reads iterate :data:`FORMATS`, so a new format is
named everywhere by adding one entry here (tifffile keeps its
``FILE_EXTENSIONS`` the same way).

``kind`` groups formats that are opened by the same reader: ``"tiff"``
(multi-page TIFF, BigTIFF, ImageJ, OME-TIFF and PCO's ``.pcoraw``, which is a
BigTIFF; see ``docs/architecture.md``) and ``"b16"``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

__all__ = ["Format", "FORMATS", "TIFF_MAGICS", "B16_MAGIC", "format_by_extension", "format_by_content",
           "extensions", "extension_words"]

TIFF_MAGICS = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
B16_MAGIC = b"PCO-"


def _starts_with(path: "str | os.PathLike[str]", magics: tuple[bytes, ...]) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(4) in magics
    except OSError:
        return False


@dataclass(frozen=True)
class Format:
    """One file format detwave reads.

    Attributes
    ----------
    name : str
        Short name, also ``Recording.format`` for a single file of it.
    kind : str
        Reader family: ``"tiff"`` or ``"b16"``.
    extensions : tuple of str
        Lower-case extensions with the dot.
    words : str
        What it is, for help and docs.
    sniff : callable
        ``sniff(path) -> bool``: whether the file's first bytes are of this kind.
    """

    name: str
    kind: str
    extensions: tuple[str, ...]
    words: str
    sniff: Callable[["str | os.PathLike[str]"], bool]


FORMATS: tuple[Format, ...] = (
    Format("tiff-stack", "tiff", (".tif", ".tiff"),
           "multi-page TIFF / BigTIFF / ImageJ / OME-TIFF stack, or a numbered sequence of TIFF files",
           lambda p: _starts_with(p, TIFF_MAGICS)),
    Format("pcoraw", "tiff", (".pcoraw",),
           "PCO CamWare .pcoraw (a BigTIFF; uncompressed only)",
           lambda p: _starts_with(p, TIFF_MAGICS)),
    Format("b16", "b16", (".b16",),
           "PCO .b16, one frame per file (a single file or a numbered sequence)",
           lambda p: _starts_with(p, (B16_MAGIC,))),
)


def format_by_extension(path: "str | os.PathLike[str]") -> Format | None:
    """The format whose extension the file name has (case-insensitive), or None.

    Examples
    --------
    >>> format_by_extension("run7.PCORAW").name, format_by_extension("a.tif").kind
    ('pcoraw', 'tiff')
    >>> format_by_extension("notes.txt") is None
    True
    """
    ext = Path(path).suffix.lower()
    return next((f for f in FORMATS if ext in f.extensions), None)


def format_by_content(path: "str | os.PathLike[str]") -> Format | None:
    """The format whose signature the file starts with (the extension decides between
    formats of the same signature, e.g. ``.pcoraw`` vs ``.tif``), or None."""
    by_ext = format_by_extension(path)
    if by_ext is not None and by_ext.sniff(path):
        return by_ext
    return next((f for f in FORMATS if f.sniff(path)), None)


def extensions(kind: str | None = None) -> tuple[str, ...]:
    """Every extension detwave reads (of one ``kind``, or all)."""
    return tuple(e for f in FORMATS if kind is None or f.kind == kind for e in f.extensions)


def extension_words() -> str:
    """``".tif, .tiff, .pcoraw or .b16"``: for error messages."""
    exts = list(extensions())
    return ", ".join(exts[:-1]) + " or " + exts[-1]

