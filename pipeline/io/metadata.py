"""Physical metadata of a recording and where each value came from.

Order of precedence for every quantity (the first that gives a value wins):

1. ``"argument"``: API / command-line arguments;
2. ``"sidecar"``: the ``recording.toml`` next to the data (:mod:`pipeline.config`);
3. ``"timestamp"``: the PCO binary timestamps (frame interval only);
4. ``"tiff-tag"``: TIFF tags with a real unit (ImageJ ``unit``/``finterval``,
   resolution tags in cm or inch; resolution tags without a unit are refused);
5. ``"camera"``: frame interval only, ``1 / frame rate`` written by the camera
   software with a unit (:mod:`pipeline.io.camera`; never a pixel size);
6. bit depth only: ``"dtype"`` (8-bit containers) or ``"data"`` (the smallest
   of 8, 10, 12, 14, 16 bits that holds the maximum of a few sampled frames).

Nothing else is guessed: a pixel size or frame interval nobody gave stays
``None`` and :meth:`pipeline.io.Recording.require` says how to supply it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ParameterError

__all__ = ["Metadata", "HOW_TO_SUPPLY", "check_argument", "bit_depth_from_max"]


@dataclass
class Metadata:
    """Physical metadata of a recording (SI units).

    Attributes
    ----------
    pixel_size_m : float or None
        Size of a pixel in the object plane, m.
    frame_interval_s : float or None
        Nominal time between frames, s.
    bit_depth : int or None
        Significant bits of the data.
    frame_times_s : ndarray (n,) or None
        Time of each frame since the first one, s: exact from the timestamps
        when there are any, else ``frame number × frame_interval_s`` (the file
        numbers of a sequence are used, so missing files leave a gap in time),
        else None.
    dropped_frames : list of (after_index, n_missing)
        Gaps found in the timestamp counters (or, without timestamps, in the
        numbering of a file sequence). ``after_index`` is the index of the last
        frame before the gap.
    has_timestamps : bool
        Whether the frames carry PCO binary timestamps.
    sources : dict
        For each of ``pixel_size_m, frame_interval_s, bit_depth, frame_times_s,
        dropped_frames``: ``"argument" | "sidecar" | "timestamp" | "tiff-tag" |
        "camera" | "dtype" | "data" | "numbering" | None``.
    frame_counters : ndarray (n,) or None
        PCO image counters (-1 where the timestamp did not decode).
    start_time : datetime or None
        Camera clock time of the first frame (from the timestamp).
    timestamp_shift : int or None
        0 for LSB-aligned timestamps, ``16 - bit_depth`` for MSB-aligned data.
    bad_timestamps : list of int
        Frames whose timestamp did not decode, or decoded but is not trusted
        (it goes backwards or out of order: :func:`pipeline.io.timestamps.trusted_stamps`);
        their time in ``frame_times_s`` is interpolated from the neighbouring frames.
    sidecar_path : str or None
        The ``recording.toml`` used, if any.
    sidecar : dict
        All keys of that file converted to SI (:func:`pipeline.config.config_to_si`),
        e.g. ``v0_m_s``, ``sliding_sign``, ``nu`` for the analysis.
    camera : dict
        What the camera software wrote (:mod:`pipeline.io.camera`): some of
        ``camera``, ``exposure_s``, ``frame_rate_hz``, ``frame_interval_s``,
        ``serial_number``, ``binning``, ``roi``, ``software``, ``comment``, and
        ``read_from`` (where each part was found). Informational except the
        frame interval, which is used when nobody else gives one.
    """

    pixel_size_m: float | None = None
    frame_interval_s: float | None = None
    bit_depth: int | None = None
    frame_times_s: np.ndarray | None = None
    dropped_frames: list = field(default_factory=list)
    has_timestamps: bool = False
    sources: dict = field(default_factory=dict)
    frame_counters: np.ndarray | None = None
    start_time: Any = None
    timestamp_shift: int | None = None
    bad_timestamps: list = field(default_factory=list)
    sidecar_path: str | None = None
    sidecar: dict = field(default_factory=dict)
    camera: dict = field(default_factory=dict)


#: How a user supplies each quantity: (command-line flag, recording.toml key, words).
HOW_TO_SUPPLY = {
    "pixel_size_m": ("--pixel-size-um", "pixel_size_um", "pixel size"),
    "frame_interval_s": ("--frame-interval-ms", "frame_interval_ms", "frame interval"),
    "bit_depth": (None, "bit_depth", "bit depth"),  # no command-line flag: the data tell it
}

_ARG_RANGE = {
    "pixel_size_m": (1e-9, 1e-2),
    "frame_interval_s": (1e-9, 1e3),
}


def check_argument(name: str, value: Any) -> Any:
    """Validate an API argument (SI units); None passes through.

    Raises
    ------
    ParameterError
        For a non-number, non-finite, zero, negative or absurd value.
    """
    if value is None:
        return None
    if name == "bit_depth":
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= int(value) <= 32:
            raise ParameterError("bit_depth", f"must be an integer from 1 to 32, not {value!r}")
        return int(value)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(name, f"must be a number, not {type(value).__name__} {value!r}")
    v = float(value)
    low, high = _ARG_RANGE[name]
    if not math.isfinite(v) or v <= 0:
        raise ParameterError(name, f"must be a positive finite number, not {value!r}")
    if not low <= v <= high:
        raise ParameterError(name, f"= {v:g} is outside the plausible range [{low:g}, {high:g}] (SI units)")
    return v


def bit_depth_from_max(max_value: int, container_bits: int) -> int:
    """Smallest of 8, 10, 12, 14, 16, ... bits holding ``max_value`` (at most the container)."""
    for bits in range(8, container_bits + 1, 2):
        if max_value < (1 << bits):
            return bits
    return container_bits
