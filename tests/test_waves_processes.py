"""The two detection passes of pipeline.waves.detect_waves on forked processes, on
threads and one after the other (threads=1, the reference) give the same tracks."""
import numpy as np
import pytest

from pipeline import parallel, waves
from pipeline.waves import detect_waves


def _diagram(v_fast=-25.0, seed=12, n=240, w=512, width=12.0):
    # a slow wave and a fast, motion-blurred one. At -25 px/frame the fast one is kept
    # from the difference pass (its speed check reads the materialized difference
    # diagram and the rebuilt line differences); at -40 from the plain pass (its speed
    # is combined with the frame-to-frame shift in those same diagrams)
    rng = np.random.default_rng(seed)
    x = np.arange(w)
    D = rng.normal(0, 0.01, (n, w))
    for i in range(n):
        c = -10.0 + 1.5 * i
        D[i] += np.clip(np.minimum(x + 0.5 - (c - 6.0), (c + 6.0) - (x - 0.5)), 0, 1) * 0.5
        c = w + 10.0 + v_fast * (i - 100)
        lo, hi = c - width / 2 - abs(v_fast) / 2, c + width / 2 + abs(v_fast) / 2
        D[i] += np.clip(np.minimum(x + 0.5 - lo, hi - (x - 0.5)), 0, 1) * width / (width + abs(v_fast))
    return D.astype(np.float32)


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


def _detect(D, threads):
    dt = 2e-4
    lines = [("P1", D), ("P2", D * 0.9), ("P3", D)]
    return detect_waves(D, np.arange(D.shape[0]) * dt, lines, threads=threads)


@pytest.mark.parametrize("handoff,v_fast,source", [(True, -25.0, "difference"), (False, -25.0, "difference"),
                                                    (True, -40.0, "diagram")])
def test_processes_give_the_sequential_detections(monkeypatch, handoff, v_fast, source):
    if not parallel.processes_available():
        pytest.skip("no forked processes here")
    calls = []
    real = parallel.parallel_map

    def spy(task, n_tasks, workers=2, **kw):
        calls.append((n_tasks, workers, kw.get("processes")))
        return real(task, n_tasks, workers, **kw)

    monkeypatch.setattr(parallel, "parallel_map", spy)
    # set before the fork: the children see it (False: the plain child makes its lines)
    monkeypatch.setattr(waves, "HANDOFF_LINES", handoff)
    real_pass = waves._detect_pass

    def plain_waits(src, line_src, *a, **kw):
        # in the plain child: wait for the handed-over lines (so that they are used, not
        # raced), and tell the parent whether they were (their levels come made)
        if not hasattr(line_src, "ready_event"):
            return real_pass(src, line_src, *a, **kw)
        if handoff:
            assert line_src.ready_event.wait(60)
        lines = line_src.result()
        handed = [bool(sc._lv) for _, sc in lines] if lines and isinstance(lines[0][1], waves._Scales) else []
        acc, info = real_pass(src, lines, *a, **kw)
        info["handed_over"] = handed
        return acc, info

    monkeypatch.setattr(waves, "_detect_pass", plain_waits)
    D = _diagram(v_fast)
    ref = _state(*_detect(D, 1))
    assert not calls                        # threads=1: one pass after the other, here
    tracks, info = _detect(D, 2)
    assert calls == [(2, 2, True)]          # the passes ran on two processes
    assert info.pop("handed_over") == ([True] * 3 if handoff else [])
    assert len(ref[0]) == 2 and f"'{source}'" in ref[0][1]
    assert _state(tracks, info) == ref


def test_threads_fallback_gives_the_sequential_detections(monkeypatch):
    monkeypatch.setenv("DETWAVE_PARALLEL", "threads")
    assert not parallel.processes_available()
    D = _diagram(seed=3)
    assert _state(*_detect(D, 2)) == _state(*_detect(D, 1))


def test_short_recording_without_fast_pass_on_processes():
    # fewer than 4 frames: no difference pass, nothing to run side by side
    D = _diagram(n=3)
    assert _state(*_detect(D, 2)) == _state(*_detect(D, 1))


def test_processes_after_opencv_started_its_threads():
    # a forked child that inherits OpenCV's running worker pool hung when it set OpenCV
    # single-threaded (pipeline.parallel's child set-up): parallel_map stops the pool
    # before forking. Run in a fresh interpreter, with a time limit (a hang fails)
    assert parallel.processes_available(), "this Linux test machine can fork"
    import os

    from _fresh_python import run_fresh_python

    code = "\n".join([
        "import sys, numpy as np, cv2",
        f"sys.path.insert(0, {os.path.dirname(__file__)!r})",
        "from test_waves_processes import _diagram",
        "from pipeline.waves import detect_waves",
        "cv2.setNumThreads(2)",
        "img = np.random.default_rng(0).random((2000, 2000)).astype(np.float32)",
        "for _ in range(3):",
        "    cv2.GaussianBlur(img, (31, 31), 5.0)      # OpenCV's worker threads run now",
        "D = _diagram()",
        "tr, info = detect_waves(D, np.arange(D.shape[0]) * 2e-4, [('P1', D), ('P2', D), ('P3', D)], threads=2)",
        "assert cv2.getNumThreads() == 2                # restored",
        "print('detected', len(tr))",
    ])
    assert run_fresh_python(code, "detect_waves").strip() == "detected 2"
