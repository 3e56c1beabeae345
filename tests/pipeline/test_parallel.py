"""pipeline.parallel: forked workers give the results of a serial loop, errors arrive whole,
shared memory is seen by the parent, and recordings reopen their files in a child."""
import os
import pickle

import numpy as np
import pytest

from pipeline.errors import AnalysisError, ParameterError, RecordingError
from pipeline.parallel import parallel_map, processes_available, shared_empty


def test_results_in_task_order_as_a_serial_loop():
    # compared with the plain list comprehension it replaces
    def task(i):
        return {"i": i, "sq": i * i, "arr": np.arange(i)}

    got = parallel_map(task, 9, workers=2)
    want = [task(i) for i in range(9)]
    assert [g["sq"] for g in got] == [w["sq"] for w in want]
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g["arr"], w["arr"])


def test_tasks_run_in_other_processes_where_fork_is_available():
    assert processes_available(), "this Linux test machine can fork"
    pids = parallel_map(lambda i: os.getpid(), 6, workers=2)
    assert os.getpid() not in pids
    assert 1 <= len(set(pids)) <= 2


def test_threads_when_asked_by_the_environment(monkeypatch):
    monkeypatch.setenv("DETWAVE_PARALLEL", "threads")
    assert not processes_available()
    pids = parallel_map(lambda i: os.getpid(), 4, workers=2)
    assert set(pids) == {os.getpid()}


def test_on_done_sees_every_task_once():
    seen = []
    parallel_map(lambda i: i + 100, 7, workers=2, on_done=lambda i, r: seen.append((i, r)))
    assert sorted(seen) == [(i, i + 100) for i in range(7)]


@pytest.mark.parametrize("exc", [RecordingError("/data/a b.tif", "frame 3 is truncated"),
                                 ParameterError("nu", "must lie in [0, 0.5], not 0.7"),
                                 AnalysisError("rec.tif", "no contact strip")])
def test_an_error_in_a_worker_arrives_with_its_type_and_line(exc):
    def task(i):
        if i == 2:
            raise exc
        return i

    with pytest.raises(type(exc)) as info:
        parallel_map(task, 5, workers=2)
    assert str(info.value) == str(exc)
    assert info.value.where == exc.where and info.value.problem == exc.problem


def test_detwave_errors_pickle_whole():
    e = pickle.loads(pickle.dumps(RecordingError("x.tif", "bad")))
    assert (type(e), e.where, e.problem, str(e)) == (RecordingError, "x.tif", "bad", "x.tif: bad")


def test_an_unpicklable_error_becomes_a_runtime_error_naming_it():
    class Local(Exception):       # defined in a function: cannot be pickled
        pass

    def task(i):
        raise Local("only here")

    with pytest.raises(RuntimeError, match="Local: only here"):
        parallel_map(task, 3, workers=2, processes=True)


def test_shared_memory_written_by_children_is_seen_here():
    out = shared_empty((6, 5), np.float32)

    def task(i):
        out[i] = i + 0.5
        return None

    parallel_map(task, 6, workers=2)
    np.testing.assert_array_equal(out, np.repeat(np.arange(6) + 0.5, 5).reshape(6, 5).astype(np.float32))


def test_compressed_tiff_read_in_children_equals_a_serial_read(tmp_path):
    # zlib strips are read by seek + read on a tifffile handle; a forked child must not
    # share that handle's offset with its siblings (compared with tifffile's own decoding)
    tifffile = pytest.importorskip("tifffile")
    from pipeline.io import open_recording

    rng = np.random.default_rng(1)
    stack = rng.integers(0, 4096, (24, 32, 40), dtype=np.uint16)
    path = tmp_path / "zlib stack é.tif"
    tifffile.imwrite(path, stack, compression="zlib", rowsperstrip=8)
    rec = open_recording(path, pixel_size_m=1e-6, frame_interval_s=1e-3)
    rec.rows(0, 8, frames=[0])       # a handle is open in the parent before the fork
    got = parallel_map(lambda i: rec.rows(4, 28, frames=np.arange(i * 3, i * 3 + 3)), 8, workers=2)
    np.testing.assert_array_equal(np.concatenate(got), stack[:, 4:28])
    np.testing.assert_array_equal(rec.rows(0, 32, frames=[5])[0], stack[5])


def test_fork_after_opencv_started_its_threads_does_not_hang():
    # a forked child that inherits OpenCV's running worker pool hangs when it resizes the
    # pool; parallel_map stops the pool before forking (and restores the thread count).
    # Run in a fresh interpreter with a time limit: a hang fails the test
    from _fresh_python import run_fresh_python

    code = "\n".join([
        "import numpy as np, cv2",
        "from pipeline.parallel import parallel_map",
        "cv2.setNumThreads(2)",
        "img = np.random.default_rng(0).random((2000, 2000)).astype(np.float32)",
        "for _ in range(3):",
        "    cv2.GaussianBlur(img, (31, 31), 5.0)      # OpenCV's worker threads run now",
        "out = parallel_map(lambda i: float(cv2.GaussianBlur(img[:64, :64], (5, 5), 1.0).sum()) + i, 4, 2)",
        "assert cv2.getNumThreads() == 2                # restored",
        "print(len(out), out[1] - out[0])",
    ])
    assert run_fresh_python(code, "parallel_map").split() == ["4", "1.0"]


def test_cap_threads_caps_opencv_and_the_blas_environment_of_its_process():
    """In a fresh interpreter (the cap is per process): OpenCV's pool and the variables
    BLAS/OpenMP read at load time, compared with what was asked for."""
    import json
    import subprocess
    import sys

    code = ("import json, os, cv2; from pipeline.parallel import THREAD_ENV, cap_threads; "
            "[os.environ.pop(n, None) for n in THREAD_ENV]; cap_threads(2); "
            "print(json.dumps([cv2.getNumThreads(), sorted({os.environ[n] for n in THREAD_ENV})]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert json.loads(out) == [2, ["2"]]


def test_gc_frozen_freezes_for_the_block_only():
    import gc

    from pipeline.parallel import gc_frozen

    before = gc.get_freeze_count()
    with gc_frozen():
        assert gc.get_freeze_count() >= before and gc.get_freeze_count() > 0
    assert gc.get_freeze_count() == 0
