"""Wave detection and speed fits on hand-made space–time diagrams with known motion."""
import numpy as np

from pipeline.waves import detect_waves, find_segments, fit_line


def test_fit_line_recovers_slope_and_its_stderr_is_honest():
    # compared with the generating law; the stated stderr must cover the error at the
    # 2-sigma level in >= 90 % of independent trials (Gaussian noise, OLS theory)
    rng = np.random.default_rng(0)
    t = np.linspace(0, 0.02, 40)
    hits = []
    for _ in range(200):
        x = 10 + 3000.0 * t + rng.normal(0, 0.4, t.size)
        f = fit_line(t, x)
        hits.append(abs(f.v - 3000.0) <= 2 * f.se_v)
    assert np.mean(hits) >= 0.9
    # with an outlier the robust fit stays close to the true slope
    x = 10 + 3000.0 * t + rng.normal(0, 0.2, t.size)
    x[5] += 40
    assert abs(fit_line(t, x).v - 3000.0) < 30


def test_segment_edges_of_a_box_at_half_level():
    # a box from x=20.3 to 34.8 with soft (Gaussian, sigma 1.5 px) edges: its profile is
    # 1/2 at the box edges (closed form with erf), so the half-level crossings are the edges
    from scipy.special import erf
    x = np.arange(64, dtype=float)
    k = 1.5 * np.sqrt(2)
    p = 0.5 * (erf((x - 20.3) / k) - erf((x - 34.8) / k))
    segs = find_segments(p, 0.1, frame=0, t=0.0)
    assert len(segs) == 1
    s = segs[0]
    assert abs(s.lead_lo - 20.3) < 0.03 and abs(s.lead_hi - 34.8) < 0.03


def _moving_box(n, w, v_px_frame, width, x0, noise=0.01, seed=0, blur=False):
    rng = np.random.default_rng(seed)
    D = rng.normal(0, noise, (n, w))
    x = np.arange(w)
    for i in range(n):
        c = x0 + v_px_frame * i
        if blur:  # box smeared over the frame's motion
            lo, hi = c - width / 2 - abs(v_px_frame) / 2, c + width / 2 + abs(v_px_frame) / 2
            D[i] += np.clip(np.minimum(x + 0.5 - lo, hi - (x - 0.5)), 0, 1) * width / (width + abs(v_px_frame))
        else:
            D[i] += np.clip(np.minimum(x + 0.5 - (c - width / 2), (c + width / 2) - (x - 0.5)), 0, 1)
    return D


def test_slow_and_fast_bands_speed_within_stderr():
    dt = 2e-4
    for v, n, w, blur in ((0.3, 400, 160, False), (4.0, 60, 256, False), (40.0, 12, 512, True)):
        D = _moving_box(n, w, v, 12, -10.0 if v > 0 else w + 10, blur=blur)
        tracks, info = detect_waves(D, np.arange(n) * dt, [("P1", D), ("P2", D), ("P3", D)])
        assert len(tracks) == 1, (v, info)
        tr = tracks[0]
        v_true = v / dt
        assert abs(tr.v_px_s - v_true) / v_true < 0.01
        assert abs(tr.v_px_s - v_true) <= 3 * tr.se_v_px_s + 1e-9


def test_negative_direction_and_two_waves():
    dt = 2e-4
    n, w = 300, 200
    D = _moving_box(n, w, -2.0, 10, w + 8) + _moving_box(n, w, 3.0, 10, -200.0, seed=1)
    tracks, _ = detect_waves(D, np.arange(n) * dt, [("P1", D), ("P2", D), ("P3", D)])
    vs = sorted(t.v_px_s * dt for t in tracks)
    assert len(vs) == 2
    assert abs(vs[0] + 2.0) < 0.02 and abs(vs[1] - 3.0) < 0.03


def test_no_waves_in_noise_or_static_dark_spots():
    rng = np.random.default_rng(3)
    D = rng.normal(0, 0.02, (200, 160))
    D[:, 50:56] += 0.5          # a static dark particle
    D[100:, 80:86] += 0.5       # a particle that appears (slipped there) and stays
    tracks, info = detect_waves(D, np.arange(200) * 2e-4, [("P1", D), ("P2", D), ("P3", D)])
    assert tracks == []


def test_particle_seen_on_one_line_only_is_not_a_wave():
    # a dark blob moving steadily (steady sliding) darkens only one of the three lines
    dt = 2e-4
    blob = _moving_box(300, 160, 0.3, 8, 20.0, noise=0.005)
    quiet = np.random.default_rng(5).normal(0, 0.005, blob.shape)
    tracks, info = detect_waves(0.3 * blob, np.arange(300) * dt, [("P1", blob), ("P2", quiet), ("P3", quiet)])
    assert tracks == []


def test_pair_xcorr_speed_of_a_blurred_travelling_pattern():
    # a smooth pattern moving at a known 150.3 px/frame (sub-pixel shifts by Fourier
    # interpolation of the same periodic pattern), box-blurred over a whole frame
    # interval as a camera with exposure = interval would see it: the frame-to-frame
    # shift must give the generating speed, within its stated error (3 se) and 1 %
    from scipy.ndimage import gaussian_filter1d, uniform_filter1d
    from pipeline.waves import pair_xcorr_speed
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
    from pipeline.waves import LineFit, windowed_centroid_fit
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
