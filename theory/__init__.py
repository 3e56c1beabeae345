"""Elastodynamic theory of slow detachment waves at an elastic-rigid interface.

The package solves the coupled singular integral equations of Ansari &
Viswanathan ("Opposite moving detachment waves mediate stick-slip friction at
soft interfaces") for every Poisson ratio and provides the derived fields,
the existence diagram of the two branches, stress intensity factors, process
zone and phase diagram. It never imports :mod:`pipeline`.
"""
from __future__ import annotations

import importlib

from .params import WaveParameters
from .solution import Solution, solve

__all__ = ["solve", "Solution", "WaveParameters", "existence"]

# Submodules written by other parts are imported on first access, so that
# ``from theory import solve, existence`` works without an import cycle and
# ``import theory`` stays cheap.
_LAZY = {"existence", "coefficients", "admissibility", "verdict", "gap", "sif", "process_zone", "phase",
         "figures", "exact", "jacobi", "incompressible", "params"}


def __getattr__(name):
    if name in _LAZY:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
