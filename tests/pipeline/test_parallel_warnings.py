"""DetwaveWarnings reach summary.json from any worker; a worker's error keeps its traceback.

Compared with what was raised: the warning texts, in order and once each, and
the name of the function that failed in the worker's traceback text.
"""
from __future__ import annotations

import warnings

import pytest

from pipeline.errors import DetwaveWarning, collect_warnings
from pipeline.parallel import RemoteTraceback, parallel_map


def _task(i):
    if i in (1, 3):
        warnings.warn(f"check --v0-mm-s (task {i})", DetwaveWarning)
    return i * i


def failing_in_the_worker(i):
    if i == 2:
        raise KeyError("the key that was missing")
    return i


@pytest.mark.parametrize("workers", [1, 2])
def test_warnings_of_workers_are_collected_once(workers):
    with collect_warnings() as seen:
        out = parallel_map(_task, 5, workers)
        warnings.warn("check --v0-mm-s (task 1)", DetwaveWarning)   # the same text again
    assert out == [0, 1, 4, 9, 16]
    assert seen == ["check --v0-mm-s (task 1)", "check --v0-mm-s (task 3)"]


def test_other_warnings_are_not_swallowed():
    with pytest.warns(RuntimeWarning, match="numpy-like"):
        with collect_warnings() as seen:
            warnings.warn("numpy-like", RuntimeWarning)
    assert seen == []


def test_a_worker_error_carries_its_traceback():
    with pytest.raises(KeyError) as info:
        parallel_map(failing_in_the_worker, 4, 2, processes=True)
    cause = info.value.__cause__
    assert isinstance(cause, RemoteTraceback)
    assert "failing_in_the_worker" in cause.text and "the key that was missing" in cause.text
