"""Trains of waves from tests/train_render.py (no code shared with pipeline.synth), measured
against the renderer's truth: the count, c, Δx, the zone width, complete/cut-off waves,
the frequency and V0 from the images; and the truth itself checked against the renderer's
own kinematics.
"""
import numpy as np
import pytest

from pipeline.measure import ArrayRecording, measure_recording
from train_render import render_train

PX, DT = 2.8e-6, 2e-4


def _measure(frames, sign=+1):
    return measure_recording(ArrayRecording(frames, PX, DT), sliding_sign=sign, progress=False, workers=1)


def test_truth_counts_the_waves_and_their_cuts():
    # independent of the pipeline: the first wave is already in view at frame 0 (the
    # schedule starts 5 frames before its zone centre reaches the entry column), the
    # last one is still crossing at the last frame
    frames, t = render_train(n_frames=200, width=256, height=48, c_px_frame=10.0, dx_px=10.0,
                             period_frames=40.0, first_frame=-5.0, n_markers=0, seed=0)
    ws = t["waves"]
    assert [w["complete"] for w in ws][:2] == [False, True] and not ws[-1]["complete"]
    # between two waves (stick) nothing moves but the noise: two frames of the same stick
    # phase differ by noise only, the frames before and after a wave by the slip
    a, b = frames[ws[1]["frame_last"] + 3].astype(float), frames[ws[2]["frame_first"] - 2].astype(float)
    c = frames[ws[2]["frame_last"] + 3].astype(float)
    assert np.std(a - b) < 0.6 * np.std(a - c)
    assert t["v0_m_s"] == pytest.approx(10.0 * PX / (40.0 * DT))


@pytest.fixture(scope="module")
def marks_train():
    # '+' waves entering at the left edge; dark lines across the strip upstream of the
    # view are carried in by the waves, then stand still at the left of the view between
    # two passages. With one baseline per column such a mark merged with the zones passing
    # it: tracks broke in two, with a wrong speed (22 waves for 17, c 6.2 for 6.7 px/frame)
    frames, t = render_train(n_frames=1550, width=384, height=64, branch="+", c_px_frame=6.7, dx_px=10.8,
                             period_frames=94.0, n_markers=20, marker_depth=0.6, n_bars=8, seed=3,
                             first_frame=5.0)
    return frames, t, _measure(frames)


def test_marks_carried_into_the_view_are_not_linked_into_the_tracks(marks_train):
    frames, t, m = marks_train
    assert len(m.waves) == len(t["waves"])
    for (_, r), tw in zip(m.waves.iterrows(), t["waves"]):
        # no mark linked at either end: the track starts no earlier and ends no later than
        # the zone is in view (2 frames: a zone reaching 1 px into the view); the entry,
        # among the marks (the zone passes over them as they jump), may be seen late by up
        # to 12 frames (80 px of the 384 px crossing)
        assert -2 <= r["frame_first"] - tw["frame_first"] <= 12
        assert -8 <= r["frame_last"] - tw["frame_last"] <= 2
        if tw["complete"]:
            # 1 %: the measurement is good to ~0.2 % on such waves (tests/test_foreign_renderer.py)
            assert abs(r["c_m_s"] / tw["c_m_s"] - 1) < 0.01
            assert abs(r["dx_um"] * 1e-6 / PX - tw["dx_px"]) < 0.5
    assert list(m.waves["complete"]) == [w["complete"] for w in t["waves"]]


def test_train_frequency_v0_and_zone_width(marks_train):
    frames, t, m = marks_train
    # V0 from the images: the drift over 15 cycles (~160 px) exceeds one registration's
    # search; chained over the stick phases it is within 1 % (the steps are good to
    # ~0.05 px of 10.8 px each)
    assert abs(m.summary["v0_measured_m_s"] / t["v0_m_s"] - 1) < 0.01
    assert abs(m.summary["frequency_plus_hz"] / t["frequency_hz"] - 1) < 0.01
    # the zone width on the centre line: 5 % (the target; median of <= 9 frames of a sharp,
    # unblurred zone), and its ratio to the unit slip is the renderer's zone/dx
    comp = m.waves[m.waves["complete"]]
    err = comp["zone_width_um"] * 1e-6 / PX / t["waves"][1]["zone_px"] - 1
    assert np.median(np.abs(err)) < 0.05 and np.max(np.abs(err)) < 0.15
    assert np.allclose(comp["zone_width_over_dx"], 1.0, atol=0.1)
    assert (comp["zone_width_stderr_um"] > 0).all()


def test_cut_off_waves_sliding_to_minus_x():
    # V0 along -x, '-' waves (moving along +x in the image); the first wave in view at
    # frame 0, the last still crossing at the end: measured, and marked incomplete
    frames, t = render_train(n_frames=260, width=320, height=64, branch="-", c_px_frame=9.0, dx_px=12.0,
                             period_frames=55.0, first_frame=-12.0, direction=-1, vignetting=0.3, seed=5)
    m = _measure(frames, sign=-1)
    assert len(m.waves) == len(t["waves"])
    assert list(m.waves["complete"]) == [w["complete"] for w in t["waves"]]
    full = m.waves[m.waves["complete"]]
    assert (full["branch"] == "-").all() and (full["c_m_s"] < 0).all() and (full["dx_um"] > 0).all()
    assert np.allclose(np.abs(full["c_m_s"]) / PX * DT, 9.0, rtol=0.01)
