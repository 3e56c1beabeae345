"""Where the speed is decided: each estimator against a generating speed, and the
choices and error terms against their closed forms."""
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d, uniform_filter1d

from pipeline.waves import LineFit, WaveTrack, pair_xcorr_speed, windowed_centroid_fit
from pipeline.waves.speed import Speed, combined_speed, fitted_speed


def _fit(v, se=1.0, n=10):
    return LineFit(v=v, x0=0.0, t_ref=0.0, se_v=se, n=n, resid_scale=0.2, rho1=0.0)


def test_pair_xcorr_speed_of_a_blurred_travelling_pattern():
    # a smooth pattern moving at a known 150.3 px/frame (sub-pixel shifts by Fourier
    # interpolation of the same periodic pattern), box-blurred over a whole frame
    # interval as a camera with exposure = interval would see it: the frame-to-frame
    # shift must give the generating speed, within its stated error (3 se) and 1 %
    rng = np.random.default_rng(3)
    n, nf, v, dt = 1024, 7, 150.3, 1e-3
    base = gaussian_filter1d(rng.normal(0, 1, n), 6, mode="wrap")
    k = np.fft.rfftfreq(n)

    def shifted(s):
        return np.fft.irfft(np.fft.rfft(base) * np.exp(-2j * np.pi * k * s), n)

    times = np.arange(nf) * dt
    rows = np.array([uniform_filter1d(shifted(v * j), int(v), mode="wrap") for j in range(nf)])
    rows += rng.normal(0, 0.02 * rows.std(), rows.shape)
    est, se, npair = pair_xcorr_speed([rows], times, range(nf - 1), 1.1 * v / dt)
    assert npair == nf - 1
    assert abs(est - v / dt) <= max(3 * se, 1e-9) and abs(est / (v / dt) - 1) < 0.01
    # fewer than three measurable pairs: no estimate
    est2, _, n2 = pair_xcorr_speed([rows], times, range(2), v / dt)
    assert n2 == 2 and np.isnan(est2)


def test_windowed_centroid_follows_a_blurred_zone_with_a_wake():
    # a zone of 12 px moving 170.4 px/frame, box-blurred over the whole frame interval
    # (exposure = interval, smear 2-4 % deep), followed by a wake 4x darker fading over
    # 10 frames; in the frame-to-frame difference the windowed centroid must recover
    # the generating speed (within 1 % and 3 stated se) from a guess 4 % off
    rng = np.random.default_rng(5)
    n, nf, v, dt, W = 1024, 8, 170.4, 1e-3, 12.0
    x = np.arange(n, dtype=float)
    times = np.arange(nf) * dt
    sub = np.linspace(0, 1, 64, endpoint=False)

    def frame(j):
        # average over the exposure [t_j, t_j + dt] of the zone and of the wake behind it
        acc = np.zeros(n)
        for u in sub:
            xc = -150.0 + v * (j + u)
            zone = (np.abs(x - xc) <= W / 2).astype(float)
            age = (xc - W / 2 - x) / v              # frames since the zone passed x
            wake = np.where(age > 0, 0.12 * np.exp(-age / 10.0), 0.0)
            acc += 0.6 * zone + wake
        return acc / sub.size

    D = np.array([frame(j) for j in range(nf)])
    D += rng.normal(0, 0.002, D.shape)
    P = np.zeros_like(D)
    P[1:] = D[1:] - D[:-1]
    guess = LineFit(v=1.04 * v / dt, x0=-150.0 + v * 4.5 + 6.0, t_ref=4 * dt, se_v=0.0, n=0,
                    resid_scale=0.0, rho1=0.0)
    fl = windowed_centroid_fit(P, times, guess, guess.v)
    assert fl is not None
    assert abs(fl.v / (v / dt) - 1) < 0.01 and abs(fl.v - v / dt) <= 3 * fl.se_v


def test_fitted_speed_choices_and_error_terms():
    # closed forms: centres 100 (channel), 102, 98, 104 (lines); leading edge (hi for a
    # positive speed) 101 counted twice; every slope's spread enters the error
    fits = {"centre": _fit(100.0, 2.0), "edge_lo": _fit(90.0), "edge_hi": _fit(101.0),
            "P1": _fit(102.0, 1.0), "P2": _fit(98.0, 3.0), "P3": _fit(104.0, 1.0)}
    centres = [100.0, 102.0, 98.0, 104.0]
    allv = np.array([100.0, 90.0, 101.0, 102.0, 98.0, 104.0])
    s = fitted_speed(fits)
    assert s.v_px_s == np.median(centres + [101.0, 101.0])
    se_stat = np.median([2.0, 1.0, 3.0, 1.0])
    assert s.se_v_px_s == pytest.approx(np.sqrt(se_stat ** 2 + allv.var(ddof=1) / 6 + (1e-3 * s.v_px_s) ** 2),
                                        rel=1e-12)
    assert fitted_speed(fits, speed_from="lead").v_px_s == 101.0
    assert fitted_speed(fits, speed_from="centres").v_px_s == np.median(centres)
    # a leading edge of fewer than 3 points is not used; negative speeds lead with edge_lo
    few = dict(fits, edge_hi=_fit(101.0, n=2))
    assert fitted_speed(few).v_px_s == np.median(centres)
    neg = {"centre": _fit(-100.0), "edge_lo": _fit(-110.0), "edge_hi": _fit(-50.0)}
    assert fitted_speed(neg, speed_from="lead").v_px_s == -110.0


def test_fitted_speed_halfpeak_difference_enters_the_error():
    fits = {"centre": _fit(100.0, 1.0), "halfpeak": _fit(96.0, 1.0)}
    s = fitted_speed(fits)
    assert s.v_px_s == 100.0        # the half-peak centre is not an estimate of its own
    spread2 = np.var([100.0, 96.0], ddof=1) / 2
    assert s.se_v_px_s == pytest.approx(np.sqrt(1.0 + 16.0 + spread2 + 0.01), rel=1e-12)


def test_combined_speed_is_the_inverse_variance_mean_with_the_birge_ratio(monkeypatch):
    # two estimates 100 +- 2 (fits) and 110 +- 4 (frame shift, set here: chi2 = 100 / 20
    # = 5): the inverse-variance mean, its error scaled by sqrt(chi2) (closed forms)
    import pipeline.waves.speed as speed_mod

    tr = WaveTrack(fits={"centre": _fit(100.0)})
    tr.set_speed(Speed(100.0, 2.0))
    D, t = np.zeros((10, 50)), np.arange(10) * 1e-3
    monkeypatch.setattr(speed_mod, "pair_xcorr_speed", lambda *a, **k: (110.0, 4.0, 8))
    s = combined_speed(tr, [D], t)
    w1, w2 = 1 / 4.0, 1 / 16.0
    assert s.v_px_s == pytest.approx((w1 * 100 + w2 * 110) / (w1 + w2), rel=1e-12)
    assert s.se_v_px_s == pytest.approx(np.sqrt(5.0) / np.sqrt(w1 + w2), rel=1e-12)
    assert (s.v_xcorr_px_s, s.se_xcorr_px_s) == (110.0, 4.0)
    assert tr.v_px_s == 100.0       # the estimator returns a value, the track is unchanged
    # the shift gives the opposite sign: the fitted speed stays
    monkeypatch.setattr(speed_mod, "pair_xcorr_speed", lambda *a, **k: (-110.0, 4.0, 8))
    s_opp = combined_speed(tr, [D], t)
    assert (s_opp.v_px_s, s_opp.se_v_px_s) == (100.0, 2.0)
