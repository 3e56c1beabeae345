"""The tuning knobs of wave detection: one frozen dataclass, documented.

These are not user options (the command line has none of them): they were set on
the physics of the recordings (docs/analysis.md says how each was chosen) and are
gathered here so that a study can vary one without editing the code, e.g.
``detect_waves(D, t, lines, settings=WaveSettings(wake_frames=40))``.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError

__all__ = ["WaveSettings", "SPEED_CHOICES"]

#: the values :attr:`WaveSettings.speed_from` accepts
SPEED_CHOICES = ("lead+centres", "centres", "lead")


@dataclass(frozen=True)
class WaveSettings:
    """The live knobs of :func:`pipeline.waves.detect_waves`.

    Attributes
    ----------
    baseline_q : float
        Percentile (in time) of each column taken as its contact state, the
        baseline the darkness is measured from (waves and wakes are dark
        excursions above it).
    piecewise_baseline : bool
        With two or more waves found, run the plain pass again on baselines
        between the passages (:func:`pipeline.waves.piecewise_baseline_correct`):
        marks carried into the view by the waves then stand still between passages.
    noise_max_pairs : int
        The detection noise levels are the MAD of frame-to-frame differences over
        at most this many frame pairs (all pairs up to ``noise_max_pairs + 1``
        frames, else runs of 20 consecutive pairs spread evenly): the estimator's
        cost stays bounded on long recordings.
    speed_from : str
        Which slopes give the speed: ``"lead+centres"`` (median of the centre
        slopes on the channel and the lines and of the leading edge counted
        twice), ``"centres"`` (the centre slopes) or ``"lead"`` (the leading edge).
    short_track_coverage : float
        A track of fewer than ``2 * min_frames`` segments must have one in at
        least this fraction of the frames it spans.
    trim_mass_fraction : float
        A track's end segments below this fraction of its median darkness are
        dropped before the fits.
    static_end_frames : int
        A still run of at least this many segments at an end of a moving track
        is a mark, trimmed off (a zone seen in that many frames has moved by
        several px).
    fast_pass : bool
        Also detect in the frame-to-frame difference diagram (fast,
        motion-blurred waves whose smear is shallower than their wake).
    fast_median_px : int
        Odd length of the running median along x applied to the frame
        differences (removes narrow things: particles that jumped, wake patches).
    fast_xcorr_check : bool
        Check the speed of the difference pass's waves by the frame-to-frame
        shift of the difference profiles (it replaces their speed, see
        :func:`pipeline.waves.speed.fast_wave_speed`).
    fast_windowed : bool
        The difference pass's waves take their speed from the windowed centroid
        of the difference profiles (with ``fast_xcorr_check``).
    xcorr_combine_px : float or None
        Plain-diagram waves moving at least this many px per frame combine their
        fitted speed with the frame-to-frame shift speed (None: never).
    wake_frames : int
        Frames a wake may linger behind a wave (for rejecting wake artefacts).
    wake_mass_ratio : float
        A track behind a wave is its wake when darker than this fraction of the
        wave per segment (the synth's '+' wakes are at most ~0.35 of their zone),
        or when it follows within 3 frames and is weaker in total.

    Examples
    --------
    >>> WaveSettings().speed_from
    'lead+centres'
    >>> WaveSettings(speed_from="edges")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pipeline.errors.ParameterError: WaveSettings.speed_from: must be one of 'lead+centres', ..., not 'edges'
    """

    baseline_q: float = 25.0
    piecewise_baseline: bool = True
    noise_max_pairs: int = 1000
    speed_from: str = "lead+centres"
    short_track_coverage: float = 0.7
    trim_mass_fraction: float = 0.04
    static_end_frames: int = 5
    fast_pass: bool = True
    fast_median_px: int = 31
    fast_xcorr_check: bool = True
    fast_windowed: bool = True
    xcorr_combine_px: float | None = 8.0
    wake_frames: int = 30
    wake_mass_ratio: float = 0.6

    def __post_init__(self):
        if self.speed_from not in SPEED_CHOICES:
            raise ParameterError("WaveSettings.speed_from", f"must be one of "
                                 f"{', '.join(map(repr, SPEED_CHOICES))}, not {self.speed_from!r}")
        if self.fast_median_px < 1 or self.fast_median_px % 2 == 0:
            raise ParameterError("WaveSettings.fast_median_px",
                                 f"must be a positive odd integer, not {self.fast_median_px!r}")
