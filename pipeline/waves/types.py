"""The records of wave detection: a frame's dark segment, a straight-line fit, a track.

Coordinates are pixels along the view (x) and seconds (t); a speed is in px/s,
signed along +x.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Segment", "LineFit", "WaveTrack"]


@dataclass
class Segment:
    """A dark run of one frame's darkness profile (:func:`pipeline.waves.find_segments`)."""

    frame: int
    t: float
    lead_lo: float    # sub-pixel left edge (NaN if it touches the view's left border)
    lead_hi: float    # sub-pixel right edge (NaN if it touches the right border)
    x_mass: float     # darkness-weighted centroid (always defined)
    peak: float
    mass: float       # integrated darkness (px)
    x_run: float = float("nan")   # centroid over the whole run (coarse profile)
    run_touches: bool = False     # the run reaches the view's border


@dataclass
class LineFit:
    """Robust straight-line fit x = x0 + v (t - t_ref) (:func:`pipeline.waves.fit_line`)."""

    v: float
    x0: float
    t_ref: float
    se_v: float
    n: int
    resid_scale: float
    rho1: float

    def x(self, t):
        """The fitted position at times ``t``."""
        return self.x0 + self.v * (np.asarray(t, float) - self.t_ref)

    def t_at(self, x):
        """The time the fitted line reaches ``x`` (NaN for a zero slope)."""
        return self.t_ref + (np.asarray(x, float) - self.x0) / self.v if self.v else np.nan


@dataclass
class WaveTrack:
    """A wave: its segments, its line fits and its speed.

    The speed fields are set only from a :class:`pipeline.waves.speed.Speed`
    (:meth:`set_speed`): the module :mod:`pipeline.waves.speed` decides them.
    """

    segments: list[Segment] = field(default_factory=list)
    fits: dict = field(default_factory=dict)   # name -> LineFit
    v_px_s: float = float("nan")
    se_v_px_s: float = float("nan")
    width_px: float = float("nan")
    width_int_px: float = float("nan")
    line_depth: np.ndarray | None = None
    source: str = "diagram"       # or "difference" (found in the frame-to-frame difference)
    use_run: bool = False         # also fit the centroid of the whole run (fast pass)
    v_xcorr_px_s: float = float("nan")   # frame-to-frame shift speed (fast pass check)
    se_xcorr_px_s: float = float("nan")
    v_windowed_px_s: float = float("nan")   # windowed smear centroid speed (fast pass)

    @property
    def frames(self) -> np.ndarray:
        """The frame index of each segment."""
        return np.array([s.frame for s in self.segments], int)

    @property
    def times(self) -> np.ndarray:
        """The time of each segment (s)."""
        return np.array([s.t for s in self.segments], float)

    def set_speed(self, speed) -> None:
        """Record a :class:`pipeline.waves.speed.Speed` (every one of its fields)."""
        self.v_px_s, self.se_v_px_s = speed.v_px_s, speed.se_v_px_s
        self.v_xcorr_px_s, self.se_xcorr_px_s = speed.v_xcorr_px_s, speed.se_xcorr_px_s
        self.v_windowed_px_s = speed.v_windowed_px_s
