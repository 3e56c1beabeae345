"""pipeline.zone: the closed-form zone profile against a numerical convolution, and the
width fit on noisy profiles of known width (both blur hypotheses)."""
import numpy as np
import pytest
from scipy.signal import fftconvolve

from pipeline.zone import fit_profiles, fit_zone_profile, zone_model


@pytest.mark.parametrize("width, blur, sigma", [(14.0, 0.0, 0.8), (14.0, 17.9, 1.0), (30.0, 6.0, 2.0), (5.0, 20.0, 0.7)])
def test_closed_form_equals_numerical_convolution(width, blur, sigma):
    # box(width) * box(blur) * Gaussian(sigma), convolved on a 0.01 px grid (FFT):
    # agreement to 5e-3 (the boxes' edges fall on the grid to within one step h = 0.01 px,
    # an error of h times the steepest slope, 1/(sqrt(2 pi) sigma) <= 0.5/px)
    h = 0.01
    x = np.arange(-60, 60 + h / 2, h)
    f = (np.abs(x) <= width / 2).astype(float)
    if blur > 0:
        k = (np.abs(x) <= blur / 2).astype(float)
        f = fftconvolve(f, k / k.sum(), mode="same")
    g = np.exp(-0.5 * (x / sigma) ** 2)
    f = fftconvolve(f, g / g.sum(), mode="same")
    xs = np.arange(-40.0, 40.0, 0.5)
    num = np.interp(xs, x, f)
    assert np.max(np.abs(zone_model(xs, 0.0, width, blur, sigma) - num)) < 5e-3


@pytest.mark.parametrize("blur", [0.0, 12.0])
def test_width_from_noisy_profiles(blur):
    # 200 profiles of a 16 px zone (depth 0.5, noise 0.04, a base slope): the median width
    # within 2 %, and their spread (the per-frame error) below 10 %
    rng = np.random.default_rng(1)
    x = np.arange(0, 70.0)
    xc = rng.uniform(30, 40, 200)
    D = np.array([0.03 + 0.001 * (x - 35) + 0.5 * zone_model(x, c, 16.0, blur, 1.0) + rng.normal(0, 0.04, x.size)
                  for c in xc])
    fits = fit_profiles(np.tile(x, (200, 1)), D, xc + rng.normal(0, 2, 200), 20.0, np.full(200, blur))
    ws = np.array([r["width"] for r in fits])
    assert abs(np.median(ws) / 16.0 - 1) < 0.02
    assert np.std(ws) / 16.0 < 0.1


def test_unknown_exposure_picks_the_blur_that_fits():
    # without the exposure, the better of "no blur" and "blurred over a whole frame": a
    # profile blurred by 17 px is fitted as such, an unblurred one as unblurred
    x = np.arange(0, 80.0)
    for blur_true in (0.0, 17.0):
        d = 0.02 + 0.8 * zone_model(x, 41.3, 14.0, blur_true, 0.8)
        r = fit_zone_profile(x, d, 40.0, 20.0, blur=None, blur_max=17.0)
        assert r["blur"] == blur_true and abs(r["width"] - 14.0) < 0.05


def test_no_zone_no_fit():
    rng = np.random.default_rng(2)
    x = np.arange(0, 60.0)
    out = fit_profiles(x[None], rng.normal(0, 0.03, (1, x.size)), np.array([30.0]), 12.0, np.array([0.0]))
    assert out[0] is None or out[0]["depth"] < 0.15


# --- the width measured on whole recordings against the renderers' truth --------------
# (scripts/zone_width_check.py runs the full table: 10-80 µm, both branches, both
# exposures, long trains; these are a few of its cases, kept fast)

PX, DT = 2.8e-6, 2e-4


def _synth_row(branch, zone_um, exposure_s, *, seed, stated=True, speed=None):
    from pipeline.measure import ArrayRecording, measure_recording
    from pipeline.synth import SynthConfig, WaveSpec, render

    c = speed if speed is not None else (0.08 if branch == "+" else -0.04)
    n = int(np.ceil((256 + zone_um * 1e-6 / PX + 8) / (abs(c) * DT / PX) + 16))
    cfg = SynthConfig(width=256, height=64, n_frames=n, frame_interval_s=DT, exposure_s=exposure_s, seed=seed,
                      waves=[WaveSpec(branch, c, 30e-6, t_start_s=3 * DT, zone_width_m=zone_um * 1e-6)])
    frames, truth = render(cfg)
    rec = ArrayRecording(frames, PX, DT)
    if stated:
        rec.metadata.exposure_s = cfg.exposure     # as a camera file states it
    m = measure_recording(rec, progress=False, workers=1)
    assert len(m.waves) == 1
    return m.waves.iloc[0], truth["waves"][0]


@pytest.mark.parametrize("branch, zone_um, exposure_s, seed", [
    ("-", 20.0, DT, 14),          # smear |c|·T = 2.9 px on a 7.1 px zone, deconvolved
    ("-", 80.0, 0.1 * DT, 20),    # a wide lens-shaped zone, short exposure
    ("+", 40.0, 0.1 * DT, 7),     # a chevron with wrinkles and a wake, short exposure
    ("+", 80.0, DT, 9),           # ... and smeared by 5.7 px
])
def test_width_against_the_synth_truth(branch, zone_um, exposure_s, seed):
    # the zone width is set apart from the unit slip (30 µm): the measured width is the
    # renderer's zone width within 5 % (the target; scripts/zone_width_check.py
    # finds <= 1 % on these cases), its ratio to Δx the true ratio within 5 % + the
    # slip's error, and the stated error covers the error (2 se)
    row, tw = _synth_row(branch, zone_um, exposure_s, seed=seed)
    err = row["zone_width_um"] - tw["zone_width_um"]
    assert abs(err) < 0.05 * tw["zone_width_um"]
    assert abs(err) < 2 * row["zone_width_stderr_um"]
    assert abs(row["zone_width_over_dx"] / (tw["zone_width_um"] / tw["dx_um"]) - 1) < 0.06


def test_a_zone_smeared_over_more_than_its_width_is_not_measured():
    # a 10 µm (3.6 px) '+' zone smeared by |c|·T = 8.6 px (2.4 widths, beyond the 1.5
    # allowed): width, depth and optical blur trade off (the profile's plateau is
    # depth·W/b, its ramps W long under a free σ): absent rather than wrong
    row, _ = _synth_row("+", 10.0, DT, seed=1, speed=0.12)
    assert np.isnan(row["zone_width_um"]) and np.isnan(row["zone_width_stderr_um"])
    assert np.isnan(row["zone_width_over_dx"])
    # exposure unknown and a 5.7 px smear (1.6 widths): "no smear" and "smeared over the
    # whole interval" fit alike, and the second has the smear wider than the zone, so
    # that which is the zone and which the smear cannot be told
    row, _ = _synth_row("+", 10.0, DT, seed=3, stated=False)
    assert np.isnan(row["zone_width_um"])
    # the same zone exposed for a tenth of the interval (0.6 px of smear) is measured
    row, tw = _synth_row("+", 10.0, 0.1 * DT, seed=2)
    assert abs(row["zone_width_um"] - 10.0) < 2 * row["zone_width_stderr_um"]


@pytest.mark.parametrize("sign, zone_um", [(+1, 20.0), (-1, 40.0)])
def test_width_on_the_second_renderer(sign, zone_um):
    # tests/foreign_render.py (no code shared with pipeline.synth: a soft ellipse, an
    # instantaneous frame, the exposure not stated): within 2 % (the check finds <= 1 %)
    # and within 2 stated errors
    from foreign_render import render as foreign_render

    from pipeline.measure import ArrayRecording, measure_recording

    frames = foreign_render(6.0, 30e-6 / PX, zone_um * 1e-6 / PX, sign=sign, width=384, height=96, seed=3)
    m = measure_recording(ArrayRecording(frames, PX, DT), progress=False, workers=1)
    row = m.waves.iloc[0]
    err = row["zone_width_um"] - zone_um
    assert abs(err) < 0.02 * zone_um and abs(err) < 2 * row["zone_width_stderr_um"]
