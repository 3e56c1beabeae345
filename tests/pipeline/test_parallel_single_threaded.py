"""pipeline.parallel.single_threaded (the section "from slip"): one BLAS/OpenCV thread, restored after.

Reference: the thread counts OpenCV and OpenBLAS report themselves, before, inside and
after the block (also when the block raises).
"""
import cv2
import pytest

from pipeline.parallel import blas_threads, single_threaded


def test_single_threaded_restores_thread_counts():
    before = (cv2.getNumThreads(), blas_threads())
    with single_threaded():
        assert cv2.getNumThreads() == 1
        assert blas_threads() in (0, 1)       # 0: numpy does not use OpenBLAS here
    assert (cv2.getNumThreads(), blas_threads()) == before


def test_single_threaded_restores_after_an_error():
    before = (cv2.getNumThreads(), blas_threads())
    with pytest.raises(ZeroDivisionError):
        with single_threaded():
            1 / 0
    assert (cv2.getNumThreads(), blas_threads()) == before
