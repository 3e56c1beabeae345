"""Batched blob detection and the slip-profile table against their one-by-one references.

References kept here: :func:`pipeline.tracks.detect_particles` window by window (and the
former row-wise construction of the slip-profile table), on random windows of a mask
model with blobs touching borders, windows of several shapes, tiny windows and none.
"""
import numpy as np
import pandas as pd
import pytest

from pipeline.masks import build_mask_model
from pipeline.measure import ArrayRecording
from pipeline.slip import _profile_frame
from pipeline.tracks import detect_particles, detect_particles_stack


@pytest.fixture(scope="module")
def mm():
    img = np.full((4, 120, 300), 200, np.uint16)
    img[:, 25:95] = 2000
    rng = np.random.default_rng(3)
    img = (img * rng.uniform(0.97, 1.03, img.shape)).astype(np.uint16)
    return build_mask_model(ArrayRecording(img, pixel_size_m=2.8e-6, frame_interval_s=1e-3))


def _items(mm, rng, shapes):
    H, W = mm.valid_mask.shape
    items = []
    for h, w in shapes:
        r0 = int(rng.integers(0, H - h + 1))
        x0 = int(rng.integers(0, W - w + 1))
        img = mm.contact_level[r0:r0 + h, x0:x0 + w].astype(np.float32).copy()
        # dark blobs of random sizes, some on the border, some merging
        for _ in range(int(rng.integers(0, 12))):
            cy, cx = rng.integers(0, h), rng.integers(0, w)
            rad = rng.uniform(0.5, 4)
            yy, xx = np.ogrid[:h, :w]
            img[(yy - cy) ** 2 + (xx - cx) ** 2 <= rad ** 2] *= rng.uniform(0.1, 0.6)
        img *= rng.uniform(0.95, 1.05, img.shape).astype(np.float32)
        items.append((img, r0, x0))
    return items


@pytest.mark.parametrize("seed", range(8))
def test_detect_particles_stack_equals_one_by_one(mm, seed):
    rng = np.random.default_rng(seed)
    shapes = [(60, 96)] * 5 + [(61, 96), (20, 40), (3, 5), (1, 1), (60, 96)]
    items = _items(mm, rng, [shapes[i] for i in rng.permutation(len(shapes))])
    got = detect_particles_stack(items, mm)
    assert len(got) == len(items)
    n_found = 0
    for (img, r0, x0), g in zip(items, got):
        ref = detect_particles(img, mm, r0, x0)
        assert g.shape == ref.shape and g.dtype == ref.dtype
        np.testing.assert_array_equal(g, ref)
        n_found += len(ref)
    assert n_found > 0
    # the keyword thresholds too
    kw = dict(min_area=1, max_area=20, level=0.7)
    for (img, r0, x0), g in zip(items, detect_particles_stack(items, mm, **kw)):
        np.testing.assert_array_equal(g, detect_particles(img, mm, r0, x0, **kw))


def test_detect_particles_stack_without_windows_or_blobs(mm):
    assert detect_particles_stack([], mm) == []
    flat = mm.contact_level[30:60, 10:70].astype(np.float32)
    out = detect_particles_stack([(flat, 30, 10), (flat, 30, 10)], mm)
    assert [o.shape for o in out] == [(0, 2), (0, 2)]


def _profile_frame_ref(times, frames, u_px, hidden, xc, pixel_size_m):
    """The former construction: a row per frame, then a column inserted, one replaced."""
    out = [(times[f], u_px[int(f)], int(f), bool(hidden[f])) for f in frames]
    df = pd.DataFrame(out, columns=["t_s", "ux_px", "frame", "in_zone"])
    df.insert(1, "x_m", xc * pixel_size_m)
    df["ux_m"] = df.pop("ux_px") * pixel_size_m
    return df[["t_s", "x_m", "ux_m", "frame", "in_zone"]]


@pytest.mark.parametrize("n", [1, 7, 60])
def test_profile_table_equals_the_row_wise_table(n):
    rng = np.random.default_rng(n)
    times = np.cumsum(rng.uniform(1e-4, 3e-4, 200))
    frames = np.unique(rng.integers(0, 200, n))
    u_px = {int(f): (np.nan if rng.random() < 0.3 else float(rng.normal(0, 5))) for f in frames}
    hidden = rng.random(200) < 0.5
    new = _profile_frame(times, frames, u_px, hidden, 41.5, 2.8e-6)
    ref = _profile_frame_ref(times, frames, u_px, hidden, 41.5, 2.8e-6)
    pd.testing.assert_frame_equal(new, ref, check_exact=True)
    assert new.to_csv() == ref.to_csv()


def test_marker_templates_in_one_pass_equal_one_mean_each():
    # reference: FrameCache.mean per marker patch (as marker_profile took its templates)
    from pipeline.slip import FrameCache

    rng = np.random.default_rng(0)
    frames = rng.integers(100, 4000, size=(30, 40, 60)).astype(np.uint16)
    rec = ArrayRecording(frames, pixel_size_m=2.8e-6, frame_interval_s=1e-3)
    cache = FrameCache(rec, None, 5, 35, max_frames=4, gains=rng.uniform(0.9, 1.1, 30))
    ref_frames = [3, 4, 5, 6, 7, 8, 9, 10]
    reqs = [(ref_frames, (cy - 6, cy + 7), (cx - 6, cx + 7)) for cy, cx in [(6, 6), (10, 30), (23, 53), (10, 30)]]
    got = cache.means(reqs)
    for (fr, rows, cols), g in zip(reqs, got):
        np.testing.assert_array_equal(g, cache.mean(fr, rows, cols))
