"""Fitting a candidate: edges on the lines against closed-form zones, and the trimming
of faint and still ends."""
import numpy as np

from pipeline.waves import Segment, WaveTrack
from pipeline.waves.track_fit import edges_near_rows, trim_faint_ends, trim_static_ends


def test_line_edges_are_the_half_peak_crossings_of_known_zones():
    # Gaussian zones (sigma 5 px, peak 0.4) near predicted positions: the half-peak
    # crossings are at centre -+ sigma sqrt(2 ln 2); 0.1 px: the peak is a sample (up
    # to 0.5 % low: crossings <= 0.02 px out), linear interpolation on the curved flank
    # (<= 0.01 px) and noise 0.001 against a flank slope of 0.047/px (0.02 px rms, x 3)
    rng = np.random.default_rng(9)
    k, w, sigma = 40, 200, 5.0
    x = np.arange(w)
    centres = rng.uniform(20, w - 20, k)
    R = rng.normal(0, 0.001, (k, w)) + 0.4 * np.exp(-0.5 * ((x[None, :] - centres[:, None]) / sigma) ** 2)
    xp = centres + rng.normal(0, 2, k)          # the prediction is a few px off
    lo, hi = edges_near_rows(R.astype(np.float32), xp, 6.0, 5.0, 0.05)
    half = sigma * np.sqrt(2 * np.log(2))
    np.testing.assert_allclose(lo, centres - half, atol=0.1)
    np.testing.assert_allclose(hi, centres + half, atol=0.1)
    # a band of columns gives the same edges; a zone below twice the level is not found
    band = (40, 160)
    inside = (centres - 15 > band[0]) & (centres + 15 < band[1])
    res = edges_near_rows(R[inside, band[0]:band[1]], xp[inside], 6.0, 5.0, 0.05, c0=band[0], n_full=w)
    np.testing.assert_allclose(res[0], lo[inside], atol=1e-9)
    lo2, _ = edges_near_rows(R, xp, 6.0, 5.0, 0.3)
    assert np.isnan(lo2).all()


def test_band_too_narrow_for_the_zone_asks_for_whole_rows():
    R = np.zeros((1, 30))
    R[0, 5:25] = 1.0
    assert edges_near_rows(R[:, 10:20], np.array([15.0]), 3.0, 1.0, 0.1, c0=10, n_full=30) is None


def _track(xs, mass=None):
    mass = np.ones(len(xs)) if mass is None else mass
    return WaveTrack(segments=[Segment(f, f * 1e-3, x - 3, x + 3, x, 1.0, m) for f, (x, m) in enumerate(zip(xs, mass))])


def test_faint_ends_are_trimmed():
    # a zone healing in view: its last segments carry 1 % of its median darkness
    mass = np.r_[np.ones(10), [0.01, 0.01, 0.01]]
    tr = _track(np.arange(13) * 2.0, mass)
    trim_faint_ends(tr, fraction=0.04)
    assert len(tr.segments) == 10
    tr = _track(np.arange(13) * 2.0, np.r_[np.ones(10), [0.05, 0.05, 0.05]])
    trim_faint_ends(tr, fraction=0.04)
    assert len(tr.segments) == 13          # 5 %: part of the zone


def test_still_end_runs_are_trimmed():
    # a mark still at x = 10 for 6 frames, then the wave moving 5 px/frame for 20 frames
    xs = np.r_[np.full(6, 10.0), 40.0 + 5.0 * np.arange(20)]
    tr = _track(xs)
    trim_static_ends(tr, min_run=5)
    assert [s.frame for s in tr.segments] == list(range(6, 26))
    tr = _track(xs[2:])                    # a still run of 4: not a mark
    trim_static_ends(tr, min_run=5)
    assert len(tr.segments) == 24
