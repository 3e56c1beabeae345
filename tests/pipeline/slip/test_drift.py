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
    mm = build_mask_model(rec)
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


def _stepped_texture(offsets, *, h=48, w=256, seed=4):
    """Frames of a random texture (2-px grains) in the contact band, frame k shifted by
    ``offsets[k]`` px along +x: the material's position, known exactly."""
    rng = np.random.default_rng(seed)
    span = int(np.max(offsets) - np.min(offsets))
    base = np.repeat(rng.normal(size=(16, (w + span) // 2 + 8)), 2, axis=1)
    x0 = int(np.max(offsets))
    frames = np.full((len(offsets), h, w), 300.0)
    for k, off in enumerate(offsets):
        frames[k, 16:32] = 2000 * (1 + 0.1 * base[:, x0 - int(off):x0 - int(off) + w])
    return frames.astype(np.uint16)


def _stick_slip(steps, *, period=20, busy=4):
    """Offsets and coverage of a stick-slip train: a wave covers the whole view during
    ``busy`` frames every ``period`` frames, and the texture moves by ``steps[i]`` px at
    wave ``i`` (at rest between waves)."""
    n = period * (len(steps) + 1)
    offsets = np.zeros(n)
    covered = np.zeros((n, 256), bool)
    for i, s in enumerate(steps):
        f = period * (i + 1) - busy // 2
        covered[f:f + busy] = True
        offsets[f + busy // 2:] += s
    return offsets, covered


def test_known_drift_of_a_translated_texture():
    # truth: the texture is moved by 7 px at each wave, one wave every 20 frames:
    # V0 = 7 px / (20 frames * DT), exactly (integer shifts, no rendering)
    steps = [7, 7, 7, 7]
    offsets, covered = _stick_slip(steps)
    frames = _stepped_texture(offsets)
    rec, mm, cache = _setup(frames)
    times = np.arange(len(frames)) * DT
    v, span, se = texture_drift_v0(mm, times, covered, cache)
    v_true = 7 / (20 * DT)
    # 0.05 px over a 21 px chain (3 steps between the 4 stick phases after a wave): the
    # sub-pixel refinement of an integer shift is good to a few hundredths of a pixel
    assert abs(v - v_true) < 0.05 / span
    assert span == pytest.approx(3 * 20 * DT)
    assert 0 < se < 0.01 * v_true


def test_drift_beyond_one_search_is_nan_not_a_spurious_value():
    # one step of 120 px, beyond the registration's search (3/8 of the 256 px view = 96 px):
    # the match cannot be found, so the drift is NaN — never the best peak inside the search
    offsets, covered = _stick_slip([5, 120])
    frames = _stepped_texture(offsets)
    rec, mm, cache = _setup(frames)
    times = np.arange(len(frames)) * DT
    v, span, se = texture_drift_v0(mm, times, covered, cache)
    assert np.isnan(v) and np.isnan(span) and np.isnan(se)
    # the step alone: NaN as well
    s, s_se = register_step(mm, cache, [22, 23, 24, 25], [42, 43, 44, 45])
    assert np.isnan(s) and np.isnan(s_se)


def test_a_step_beyond_the_search_breaks_the_chain_and_the_rest_is_right():
    # waves moving the texture by 7, 7, 120, 7, 7, 7 px: the steps between the stick
    # phases after them are 7, 120, 7, 7, 7; the 120 px step is not found, and V0 comes
    # from the longest run of good steps (the last three), not from a chain through it
    offsets, covered = _stick_slip([7, 7, 120, 7, 7, 7])
    frames = _stepped_texture(offsets)
    rec, mm, cache = _setup(frames)
    times = np.arange(len(frames)) * DT
    v, span, se = texture_drift_v0(mm, times, covered, cache)
    assert abs(v - 7 / (20 * DT)) < 0.05 / span
    assert span == pytest.approx(3 * 20 * DT)
