"""V0 from the images (pipeline.slip.drift.texture_drift_v0) against the truth of tests/train_render.py.

The renderer shares no code with the pipeline: its V0 is Δx / period by construction.
The wave coverage given to the drift is the renderer's own (frames in which a zone is
in view), so these tests exercise the registration chain alone.
"""
import numpy as np
import pytest

from pipeline.slip import FrameCache, register_step, stick_phases, texture_drift_v0
from pipeline.frequency import texture_drift_v0 as reexported
from pipeline.masks import build_mask_model
from pipeline.measure import ArrayRecording
from train_render import render_train

PX, DT = 2.8e-6, 2e-4


def _covered_from_truth(truth, n_frames, width, guard=4):
    cov = np.zeros((n_frames, width), bool)
    for w in truth["waves"]:
        # the whole view while a zone is in it (and a few frames after: its wake)
        cov[w["frame_first"]:min(n_frames, w["frame_last"] + guard + 1)] = True
    return cov


def _setup(frames):
    rec = ArrayRecording(frames, PX, DT)
    mm = build_mask_model(rec, workers=1)
    ra, rb = mm.channel.row_range(margin=0)
    return rec, mm, FrameCache(rec, mm, ra, rb, gains=np.ones(len(frames)))


@pytest.fixture(scope="module")
def train():
    # 12 waves of 14 px: the texture drifts ~170 px between the first and the last,
    # beyond one registration's search (3/8 of the 384 px view = 144 px)
    frames, truth = render_train(n_frames=720, width=384, height=64, branch="+", c_px_frame=14.0, dx_px=14.0,
                                 period_frames=58.0, first_frame=5.0, n_markers=20, seed=3)
    return frames, truth


def test_reexported_from_frequency():
    assert reexported is texture_drift_v0


def test_chained_drift_beyond_one_search_is_right(train):
    frames, truth = train
    n, _, w = frames.shape
    assert 11 * 14.0 > 0.375 * w                     # the case the single registration got wrong
    rec, mm, cache = _setup(frames)
    times = np.arange(n) * DT
    v, span, se = texture_drift_v0(mm, times, _covered_from_truth(truth, n, w), cache)
    v_true = truth["v0_m_s"] / PX
    # 0.5 %: the registration is good to ~0.05 px per step (the stated se), over >= 10 steps
    # of 14 px; the span is a whole number of periods (the renderer's waves are regular)
    assert abs(v / v_true - 1) < 0.005
    assert span > 0.8 * (n * DT)
    assert 0 < se and abs(v - v_true) <= 4 * se + 1e-3 * v_true


def test_stick_phases_split_at_the_waves(train):
    frames, truth = train
    cov = _covered_from_truth(truth, *frames.shape[::2])
    phases = stick_phases(cov)
    assert len(phases) == len(truth["waves"]) + (0 if cov[0].any() else 1) - (1 if cov[-1].any() else 0)
    assert all(not cov[p].any() for p in phases)


def test_periodic_texture_gives_nan_not_a_spurious_match():
    # a texture that repeats every 16 px matches itself at every multiple of 16 px: the
    # registration must say it cannot tell (NaN), not return one of the peaks
    n, h, w = 8, 48, 256
    x = np.arange(w)
    frames = np.full((n, h, w), 300.0)
    for k in range(n):
        shift = 5.0 if k >= 4 else 0.0
        frames[k, 16:32] = 2000 * (1 + 0.1 * np.sin(2 * np.pi * (x - shift) / 16.0))
    frames = frames.astype(np.uint16)
    rec, mm, cache = _setup(frames)
    s, se = register_step(mm, cache, [0, 1], [4, 5])
    assert np.isnan(s) and np.isnan(se)


def test_random_texture_step_is_its_shift():
    # the same construction with a random texture: one unambiguous match at the true shift
    rng = np.random.default_rng(2)
    n, h, w = 8, 48, 256
    base = np.repeat(rng.normal(size=(16, w // 2 + 20)), 2, axis=1)
    frames = np.full((n, h, w), 300.0)
    for k in range(n):
        off = 10 - (6 if k >= 4 else 0)               # texture moved by +6 px
        frames[k, 16:32] = 2000 * (1 + 0.1 * base[:, off:off + w])
    rec, mm, cache = _setup(frames.astype(np.uint16))
    s, se = register_step(mm, cache, [0, 1], [4, 5])
    assert abs(s - 6.0) < 0.1 and se < 0.1


def test_no_waves_no_drift():
    frames, truth = render_train(n_frames=60, width=256, height=48, first_frame=1e9, seed=1)
    rec, mm, cache = _setup(frames)
    out = texture_drift_v0(mm, np.arange(60) * DT, np.zeros((60, 256), bool), cache)
    assert all(np.isnan(v) for v in out)
