"""The former home of the job, kept so that ``import pipeline.job`` goes on working.

The job itself is :mod:`pipeline.analysis` (:func:`analyze`, in named steps), the
result it returns :mod:`pipeline.result` (:class:`Result`) and the parameter table
:mod:`pipeline.parameters` (:data:`PARAMETERS`, :func:`check_parameter`).

Examples
--------
>>> from pipeline.job import PARAMETERS, check_parameter
>>> PARAMETERS["pixel_size_m"][2], check_parameter("nu", 0.5)
('--pixel-size-um', 0.5)
"""
from __future__ import annotations

from .analysis import analyze
from .figures import FIGURE_NAMES
from .parameters import PARAMETERS, check_parameter
from .result import Result

__all__ = ["analyze", "Result", "PARAMETERS", "check_parameter", "FIGURE_NAMES"]
