"""Detachment-wave detection in space–time diagrams, and their signed speed with a standard error.

The package, one idea per module:

========================  ==========================================================
:mod:`.types`             Segment, LineFit, WaveTrack
:mod:`.settings`          WaveSettings: the tuning knobs (one frozen dataclass)
:mod:`.diagrams`          derived diagrams (baselines, frame differences) and kernels
:mod:`.segments`          per frame, the dark segments at several smoothing scales
:mod:`.linefit`           the robust straight-line fit with an honest standard error
:mod:`.linking`           segments linked into tracks; fragments joined, tracks split
:mod:`.track_fit`         a candidate's fits on the channel and on the lines P1–P3
:mod:`.speed`             where the speed and its error are decided
:mod:`.acceptance`        every rejection rule, under the name it reports
:mod:`.detect`            detect_waves: the passes and their reconciliation
========================  ==========================================================

Examples
--------
>>> from pipeline.waves import detect_waves, WaveSettings
>>> WaveSettings().baseline_q
25.0
"""
from .detect import detect_waves
from .diagrams import (baseline_correct, column_percentile, noise_level, piecewise_baseline_correct,
                       running_median_x, smooth_x)
from .linefit import fit_line
from .linking import link_segments
from .segments import find_segments, find_segments_block
from .settings import WaveSettings
from .speed import Speed, pair_xcorr_speed, windowed_centroid_fit
from .types import LineFit, Segment, WaveTrack

__all__ = ["Segment", "WaveTrack", "LineFit", "WaveSettings", "Speed", "find_segments", "find_segments_block",
           "link_segments", "fit_line", "detect_waves", "pair_xcorr_speed", "windowed_centroid_fit",
           "baseline_correct", "piecewise_baseline_correct", "noise_level", "smooth_x", "running_median_x",
           "column_percentile"]
