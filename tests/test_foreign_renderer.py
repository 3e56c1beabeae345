"""Waves rendered by tests/foreign_render.py (not pipeline.synth), measured with known truth.

The truth is the renderer's input: one wave per recording, its branch, speed
(px/frame) and slip (px). Two of these cases gave a second, false wave before
the short-track gap rule of pipeline.waves (three spots of static texture in
scattered frames linked into a fast "wave").
"""
import numpy as np
import pytest

from pipeline.measure import ArrayRecording, measure_recording
from foreign_render import render

PX, DT = 2.8e-6, 2e-4


@pytest.mark.parametrize("c_px, dx_px, zone_px, sign, seed", [
    (3.57, 14.3, 40, +1, 1),
    (1.0, 8.0, 30, +1, 2),
    (10.0, 20.0, 60, +1, 3),   # gave a false '-' wave at -65 px/frame
    (2.0, 10.0, 30, -1, 4),    # gave a false '-' wave at -22 px/frame
    (8.0, 12.0, 50, -1, 5),
])
def test_one_wave_measured(c_px, dx_px, zone_px, sign, seed):
    frames = render(c_px, dx_px, zone_px, sign=sign, seed=seed)
    m = measure_recording(ArrayRecording(frames, PX, DT), progress=False)
    assert len(m.waves) == 1, m.waves[["branch", "c_m_s", "frame_first", "frame_last"]]
    w = m.waves.iloc[0]
    assert w["branch"] == ("+" if sign > 0 else "-")
    c_px_meas = w["c_m_s"] / PX * DT
    assert abs(abs(c_px_meas) / c_px - 1) < 0.01
    assert abs(w["dx_um"] * 1e-6 / PX - dx_px) < 0.5


@pytest.mark.parametrize("sign", [+1, -1])
def test_train_of_three_waves(sign):
    """Three waves in turn, each slipping the material by Δx: three waves, each Δx, same speed."""
    c_px, dx_px = (3.0, 12.0) if sign > 0 else (2.0, 10.0)
    frames = render(c_px, dx_px, 40, sign=sign, seed=5, n_waves=3, gap_frames=20)
    m = measure_recording(ArrayRecording(frames, PX, DT), progress=False)
    assert len(m.waves) == 3
    assert set(m.waves["branch"]) == {"+" if sign > 0 else "-"}
    np.testing.assert_allclose(np.abs(m.waves["c_m_s"]) / PX * DT, c_px, rtol=0.01)
    np.testing.assert_allclose(m.waves["dx_um"] * 1e-6 / PX, dx_px, atol=0.5)


def test_shallow_wave_after_a_large_slip_is_found():
    """Two shallow '-' zones on a strongly textured strip, each slipping 37 px: the
    second one used to be missed (its plain-diagram segments were swallowed by the
    static spots the first slip leaves, and the difference pass' track was dropped
    as "slow, the plain diagram measures it")."""
    # a harsher random case of the second renderer (3x noise range, low contrast), exactly
    frames = render(8.269393111997504, 36.87011885264369, 56.03643190102554, sign=-1, seed=310,
                    depth=0.3147034253928119, texture=0.11862575147671188, noise=1.8625474249669454,
                    light=1520.5522030162738, n_waves=2, gap_frames=13)
    m = measure_recording(ArrayRecording(frames, PX, DT), progress=False)
    assert len(m.waves) == 2
    assert set(m.waves["branch"]) == {"-"}
    np.testing.assert_allclose(np.abs(m.waves["c_m_s"]) / PX * DT, 8.2694, rtol=0.01)
    np.testing.assert_allclose(m.waves["dx_um"] * 1e-6 / PX, 36.870, atol=0.5)


@pytest.mark.parametrize("sign, x_end", [(-1, 200), (+1, 330)])
def test_wave_that_heals_in_view(sign, x_end):
    """A zone that heals where it stands leaves a static mark (the slip ends there); the
    linker used to keep its faint segments for the 40 still frames and the speed was
    9 % low. The truth: the speed of the zone while it moved."""
    frames = render(3.0, 10.0, 36, sign=sign, seed=3, x_end=x_end)
    m = measure_recording(ArrayRecording(frames, PX, DT), progress=False)
    assert len(m.waves) == 1
    w = m.waves.iloc[0]
    assert w["branch"] == ("+" if sign > 0 else "-")
    assert abs(abs(w["c_m_s"]) / PX * DT / 3.0 - 1) < 0.01
