"""The Examples in the docstrings of every module of pipeline and theory run as written.

Each example states its own expected output (a closed form, a known value or a
shape); a module that drifts from its documentation fails here.
"""
from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import pipeline
import theory


def _modules():
    for pkg in (pipeline, theory):
        for info in pkgutil.walk_packages(pkg.__path__, prefix=pkg.__name__ + "."):
            if ".cli" in info.name or info.name.endswith("__main__"):
                continue      # the command line is tested by running it
            yield info.name


@pytest.mark.parametrize("name", sorted(_modules()))
def test_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} failed"
