"""The rejection rules, each on a track made to pass or fail it by a known margin."""
import numpy as np
import pytest

from pipeline.errors import ParameterError
from pipeline.waves import LineFit, Segment, WaveSettings, WaveTrack
from pipeline.waves import acceptance as acc


def _fit(v, se=1.0, resid=0.2, x0=0.0):
    return LineFit(v=v, x0=x0, t_ref=0.0, se_v=se, n=10, resid_scale=resid, rho1=0.0)


def _track(frames, x=lambda f: 10.0 + 2.0 * f, mass=1.0, dt=1e-3, v=2000.0, width=6.0):
    tr = WaveTrack(segments=[Segment(f, f * dt, x(f) - 3, x(f) + 3, x(f), 1.0, mass) for f in frames])
    tr.fits = {"centre": LineFit(v=v, x0=10.0, t_ref=0.0, se_v=1.0, n=len(frames), resid_scale=0.2, rho1=0.0)}
    tr.width_px = width
    tr.v_px_s = v
    return tr


def test_frames_and_gaps():
    assert acc.too_few_frames(_track([0, 1]), 3) == acc.Rejected.TOO_FEW_FRAMES
    assert acc.too_few_frames(_track([0, 1, 2]), 3) is None
    # 4 segments over 8 frames: 50 % < 70 % -> gaps; over 5 frames: 80 % -> fine;
    # 6 segments (2 x min_frames) are not judged
    assert acc.short_track_with_gaps(_track([0, 2, 5, 7]), 3, 0.7) == acc.Rejected.SHORT_WITH_GAPS
    assert acc.short_track_with_gaps(_track([0, 1, 3, 4]), 3, 0.7) is None
    assert acc.short_track_with_gaps(_track([0, 3, 6, 9, 12, 15]), 3, 0.7) is None


def test_motion_rules_in_order():
    t = np.arange(10) * 1e-3          # 9 ms
    # 100 px/s over 9 ms = 0.9 px: too small; 2000 px/s = 18 px travels
    assert acc.motion_check(_fit(100.0), t, 6.0, 8.0) == acc.Rejected.TRAVEL_TOO_SMALL
    assert acc.travel_too_small(_fit(2000.0), t, 40.0, 8.0) == acc.Rejected.TRAVEL_TOO_SMALL   # < half width
    # residual 3 px > max(2, 15 % of 18 px): inconsistent
    assert acc.motion_check(_fit(2000.0, resid=3.0), t, 6.0, 8.0) == acc.Rejected.INCONSISTENT_VELOCITY
    # slope within 4 standard errors
    assert acc.motion_check(_fit(2000.0, se=600.0), t, 6.0, 8.0) == acc.Rejected.NOT_SIGNIFICANT
    assert acc.motion_check(_fit(2000.0), t, 6.0, 8.0) is None
    assert acc.speed_not_significant(100.0, 20.0) == acc.Rejected.NOT_SIGNIFICANT
    assert acc.speed_not_significant(100.0, 19.0) is None


def test_lines_and_channel_rules():
    tr = _track(range(5))
    assert acc.not_seen_on_lines(tr, {"centre": 0, "P1": 0}, ["P1", "P2", "P3"], 3) == acc.Rejected.NOT_ON_LINES
    assert acc.not_seen_on_lines(tr, {"P1": 0, "P3": 0}, ["P1", "P2", "P3"], 3) is None
    assert acc.not_seen_on_lines(_track(range(12)), {}, ["P1", "P2", "P3"], 3) is None     # long enough
    assert acc.not_dark_across_channel(np.array([0.3, 0.1, 0.3])) == acc.Rejected.NOT_ACROSS_CHANNEL
    assert acc.not_dark_across_channel(np.array([0.3, 0.11, 0.3])) is None       # 37 % of the darkest
    assert acc.never_seen_whole(np.nan, 5) == acc.Rejected.NEVER_WHOLE
    assert acc.never_seen_whole(6.0, 1) == acc.Rejected.NEVER_WHOLE and acc.never_seen_whole(6.0, 2) is None


def test_static_spots_were_dark_before_the_track_arrived():
    # a "track" over columns that were already as dark before: static spots; a zone
    # arriving on clear columns is not
    from pipeline.waves.diagrams import DerivedRows

    n, w = 30, 100
    D = np.zeros((n, w), np.float32)
    tr = _track(range(20, 25), x=lambda f: 10.0 + 8.0 * (f - 20), v=8000.0)
    for s in tr.segments:
        D[s.frame, int(s.lead_lo):int(s.lead_hi) + 1] = 1.0
    assert acc.static_spots(tr, DerivedRows(D, "array"), np.arange(n) * 1e-3) is None
    D[:, :] = D.max(axis=0)[None, :]          # the same columns dark in every frame
    assert acc.static_spots(tr, DerivedRows(D, "array"), np.arange(n) * 1e-3) == acc.Rejected.STATIC_SPOTS


def test_wake_of_a_stronger_wave_is_dropped():
    # a wave at 2 px/frame (mass 1 per segment) and, 20 px behind it, a track 0.3 as dark
    # per segment: its wake; 0.85 as dark and darker in total (50 segments against 40:
    # the next wave of a dense train): kept
    t = np.arange(60) * 1e-3
    strong = _track(range(0, 40), x=lambda f: 30.0 + 2.0 * f)
    strong.fits["centre"] = _fit(2000.0, x0=30.0)
    for ratio, kept in ((0.3, 1), (0.85, 2)):
        weak = _track(range(10, 60), x=lambda f: 10.0 + 2.0 * f, mass=ratio)
        info = {"rejected": {}}
        out = acc.drop_wakes([weak, strong], t, info)
        assert len(out) == kept and out[0] is strong
        assert info["rejected"].get(acc.Rejected.IN_WAKE, 0) == 2 - kept
    # WaveSettings.wake_mass_ratio moves the line
    weak = _track(range(10, 40), x=lambda f: 10.0 + 2.0 * f, mass=0.8)
    assert acc.in_wake(weak, strong, t, settings=WaveSettings(wake_mass_ratio=0.9))


def test_same_wave_and_counting():
    a, b = _track(range(10)), _track(range(5, 15))
    assert acc.same_wave(a, b)
    b.fits["centre"] = _fit(2000.0, x0=40.0)         # 30 px apart
    assert not acc.same_wave(a, b)
    info = {"rejected": {}}
    acc.count(info, acc.Rejected.NO_EDGES)
    acc.count(info, acc.Rejected.NO_EDGES)
    assert info["rejected"] == {"no edges to fit": 2}


def test_settings_are_checked():
    with pytest.raises(ParameterError, match="speed_from"):
        WaveSettings(speed_from="edges")
    with pytest.raises(ParameterError, match="fast_median_px"):
        WaveSettings(fast_median_px=30)
    with pytest.raises(AttributeError):
        WaveSettings().wake_frames = 3          # frozen: one set of knobs per detection


def test_plain_wave_superseded_by_the_difference_pass():
    # the same wave seen by the difference pass (positions within a width): superseded;
    # a wave elsewhere in the view, long and at another time: not
    t = np.arange(80) * 1e-3
    fast = _track(range(0, 6), x=lambda f: 10.0 + 40.0 * f, v=40000.0)
    same = _track(range(0, 6), x=lambda f: 11.0 + 40.0 * f, v=40000.0)
    same.fits["centre"] = _fit(40000.0, x0=11.0)
    fast.fits["centre"] = _fit(40000.0, x0=10.0)
    other = _track(range(40, 80), x=lambda f: 300.0 - 1.0 * f, v=-1000.0)
    other.fits["centre"] = _fit(-1000.0, x0=300.0)
    assert acc.superseded(same, [fast], t) == acc.Rejected.SUPERSEDED
    assert acc.superseded(other, [fast], t) is None
