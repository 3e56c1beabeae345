"""Existence of detachment waves: the public face of the theory's admissibility and verdict.

One namespace for what the pipeline and the scripts call (``from theory import
existence``; ``existence.margin``, ``existence.classify``). The functions live in
the modules below, lowest first, so that none of them imports this one:

* :mod:`theory.coefficients` — the exact solution's edge coefficients ``β0, β1``
  and the interface velocities and tractions built from them;
* :mod:`theory.admissibility` — where ``u̇_x/V0 >= 0`` (and the zone is open)
  holds: the tip-zone rule, the existence boundary, the margin (the mathematics
  is in that module's notes);
* :mod:`theory.verdict` — the per-wave verdict :func:`classify`.

Examples
--------
>>> from theory import existence
>>> existence.is_admissible(0.1, 0.5), existence.classify(0.1, 0.5, nu=0.5).admissible
(True, True)
"""
from __future__ import annotations

from .admissibility import (CONDITIONS, DEFAULT_CONDITION, TIP_ZONE, admissibility_grid, boundary,
                            incompressible_max_abs_v0_over_c, is_admissible, margin, max_abs_v0_over_c,
                            tau_max_over_g, tau_range, v0_over_c_interval)
from .coefficients import constants, edge_coefficients, tractions_over_g, ux_dot_over_c, uz_dot_over_c
from .verdict import WaveVerdict, classify, flip_tip_length, oscillation_zone, tip_zone_from_length

__all__ = [
    "TIP_ZONE",
    "CONDITIONS",
    "DEFAULT_CONDITION",
    "constants",
    "edge_coefficients",
    "ux_dot_over_c",
    "uz_dot_over_c",
    "tractions_over_g",
    "is_admissible",
    "tau_range",
    "max_abs_v0_over_c",
    "v0_over_c_interval",
    "tau_max_over_g",
    "margin",
    "boundary",
    "admissibility_grid",
    "incompressible_max_abs_v0_over_c",
    "classify",
    "WaveVerdict",
    "flip_tip_length",
    "oscillation_zone",
    "tip_zone_from_length",
]
