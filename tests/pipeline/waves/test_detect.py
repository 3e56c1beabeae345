"""detect_waves on hand-made space–time diagrams with known motion: speeds against the
generating law, rejections of what is not a wave, and the same detections whatever
runs the passes (serial, forked processes, threads)."""
import numpy as np
import pytest

from pipeline import parallel
from pipeline.waves import WaveSettings, detect_waves
from wave_diagrams import moving_box, slow_and_fast


def test_slow_and_fast_bands_speed_within_stderr():
    # compared with the generating speed: within 1 % and within 3 stated standard errors
    dt = 2e-4
    for v, n, w, blur in ((0.3, 400, 160, False), (4.0, 60, 256, False), (40.0, 12, 512, True)):
        D = moving_box(n, w, v, 12, -10.0 if v > 0 else w + 10, blur=blur)
        tracks, info = detect_waves(D, np.arange(n) * dt, [("P1", D), ("P2", D), ("P3", D)])
        assert len(tracks) == 1, (v, info)
        tr = tracks[0]
        v_true = v / dt
        assert abs(tr.v_px_s - v_true) / v_true < 0.01
        assert abs(tr.v_px_s - v_true) <= 3 * tr.se_v_px_s + 1e-9


def test_negative_direction_and_two_waves():
    # two generating laws (-2 and +3 px/frame): both found, each speed within 1 %
    dt = 2e-4
    n, w = 300, 200
    D = moving_box(n, w, -2.0, 10, w + 8) + moving_box(n, w, 3.0, 10, -200.0, seed=1)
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
    assert info["n_candidates"] >= 1        # there were candidates, all rejected


def test_particle_seen_on_one_line_only_is_not_a_wave():
    # a dark blob moving steadily (steady sliding) darkens only one of the three lines
    dt = 2e-4
    blob = moving_box(300, 160, 0.3, 8, 20.0, noise=0.005)
    quiet = np.random.default_rng(5).normal(0, 0.005, blob.shape)
    tracks, info = detect_waves(0.3 * blob, np.arange(300) * dt, [("P1", blob), ("P2", quiet), ("P3", quiet)])
    assert tracks == []
    assert "not dark across the whole channel (a particle, not a detached zone)" in info["rejected"]


def test_float16_diagrams_give_the_float32_detections():
    # a moving dark box whose values are exact in float16: the same waves from both dtypes
    # (the kernels work in float32 whatever the input precision)
    dt = 2e-4
    n, w = 200, 256
    rng = np.random.default_rng(7)
    x = np.arange(w)
    D = np.round(rng.normal(0, 0.01, (n, w)) * 1024) / 1024
    for i in range(n):
        D[i] += np.clip(np.minimum(x + 0.5 - (-10 + 2.5 * i - 6), (-10 + 2.5 * i + 6) - (x - 0.5)), 0, 1) * 0.5
    D32 = D.astype(np.float32)
    D16 = D.astype(np.float16)
    assert np.array_equal(D16.astype(np.float32), D32)
    t32, _ = detect_waves(D32, np.arange(n) * dt, [("P1", D32), ("P2", D32), ("P3", D32)])
    t16, _ = detect_waves(D16, np.arange(n) * dt, [("P1", D16), ("P2", D16), ("P3", D16)])
    assert len(t32) == len(t16) == 1
    assert t32[0].v_px_s == t16[0].v_px_s and t32[0].se_v_px_s == t16[0].se_v_px_s
    assert abs(t32[0].v_px_s * dt - 2.5) < 0.03


def test_settings_reach_the_detection():
    # WaveSettings(fast_pass=False): no frame-difference pass (it found the fast wave
    # by default), so no count of its waves
    D = slow_and_fast(-25.0)
    lines = [("P1", D), ("P2", D * 0.9), ("P3", D)]
    t = np.arange(D.shape[0]) * 2e-4
    _, info = detect_waves(D, t, lines)
    _, info_off = detect_waves(D, t, lines, settings=WaveSettings(fast_pass=False))
    assert info["fast_pass_waves"] == 1 and "fast_pass_waves" not in info_off


# ---------------------------------------------------------------- who runs the passes
def _state(tracks, info):
    """Everything detect_waves returns, as comparable plain values (NaN as text)."""
    out = []
    for tr in tracks:
        out.append(repr((tr.v_px_s, tr.se_v_px_s, tr.width_px, tr.width_int_px, tr.source, tr.use_run,
                         tr.v_xcorr_px_s, tr.se_xcorr_px_s, tr.v_windowed_px_s,
                         None if tr.line_depth is None else tr.line_depth.tolist(),
                         sorted((k, tuple(vars(f).values())) for k, f in tr.fits.items()),
                         [sorted(vars(s).items()) for s in tr.segments])))
    return out, repr(sorted(info.items()))


def _detect(D, workers):
    # the caller's scheduling, as pipeline.measure passes it
    lines = [("P1", D), ("P2", D * 0.9), ("P3", D)]
    if workers == 1:
        return detect_waves(D, np.arange(D.shape[0]) * 2e-4, lines)
    return detect_waves(D, np.arange(D.shape[0]) * 2e-4, lines, map_tasks=parallel.process_map(workers),
                        diff_out=parallel.shared_empty(D.shape, np.float32))


@pytest.mark.parametrize("v_fast,source", [(-25.0, "difference"), (-40.0, "diagram")])
def test_processes_give_the_serial_detections(monkeypatch, v_fast, source):
    # compared with the builtin map (the passes one after the other, here): identical
    # tracks and info, down to every segment; the passes ran on two forked processes
    assert parallel.processes_available(), "this Linux test machine can fork"
    calls = []
    real = parallel.parallel_map

    def spy(task, n_tasks, workers=2, **kw):
        calls.append((n_tasks, workers, kw.get("processes"), parallel.processes_available()))
        return real(task, n_tasks, workers, **kw)

    monkeypatch.setattr(parallel, "parallel_map", spy)
    D = slow_and_fast(v_fast)
    ref = _state(*_detect(D, 1))
    assert not calls
    got = _state(*_detect(D, 2))
    assert calls == [(2, 2, True, True)]
    assert len(ref[0]) == 2 and f"'{source}'" in ref[0][1]
    assert got == ref


def test_diagram_returned_without_shared_memory():
    # a map that gives no shared memory (diff_out=None): the difference pass returns its
    # diagram with its result; the same detections as the builtin map
    D = slow_and_fast(seed=5)
    t = np.arange(D.shape[0]) * 2e-4
    lines = [("P1", D), ("P2", D * 0.9), ("P3", D)]
    seen = []

    def listed_map(fn, items):
        seen.extend(items)
        return [fn(i) for i in items]

    assert _state(*detect_waves(D, t, lines, map_tasks=listed_map)) == _state(*detect_waves(D, t, lines))
    assert seen == ["plain", "difference"]


def test_threads_fallback_gives_the_serial_detections(monkeypatch):
    monkeypatch.setenv("DETWAVE_PARALLEL", "threads")
    assert not parallel.processes_available()
    D = slow_and_fast(seed=3)
    assert _state(*_detect(D, 2)) == _state(*_detect(D, 1))


def test_short_recording_without_fast_pass():
    # fewer than 4 frames: no difference pass, nothing handed to map_tasks
    D = slow_and_fast(n=3)

    def no_map(fn, items):
        raise AssertionError("map_tasks called")

    tracks, info = detect_waves(D, np.arange(3) * 2e-4, [("P1", D)], map_tasks=no_map)
    assert tracks == [] and "fast_pass_waves" not in info


def test_processes_after_opencv_started_its_threads():
    # a forked child that inherits OpenCV's running worker pool hung when it set OpenCV
    # single-threaded (pipeline.parallel's child set-up): parallel_map stops the pool
    # before forking. Run in a fresh interpreter, with a time limit (a hang fails)
    assert parallel.processes_available(), "this Linux test machine can fork"
    import os

    from _fresh_python import run_fresh_python

    code = "\n".join([
        "import sys, numpy as np, cv2",
        f"sys.path.insert(0, {os.path.dirname(os.path.dirname(os.path.dirname(__file__)))!r})",
        "from wave_diagrams import slow_and_fast",
        "from pipeline.parallel import process_map, shared_empty",
        "from pipeline.waves import detect_waves",
        "cv2.setNumThreads(2)",
        "img = np.random.default_rng(0).random((2000, 2000)).astype(np.float32)",
        "for _ in range(3):",
        "    cv2.GaussianBlur(img, (31, 31), 5.0)      # OpenCV's worker threads run now",
        "D = slow_and_fast()",
        "tr, info = detect_waves(D, np.arange(D.shape[0]) * 2e-4, [('P1', D), ('P2', D), ('P3', D)],",
        "                        map_tasks=process_map(2), diff_out=shared_empty(D.shape, np.float32))",
        "assert cv2.getNumThreads() == 2                # restored",
        "print('detected', len(tr))",
    ])
    assert run_fresh_python(code, "detect_waves").strip() == "detected 2"
