"""The parameter checks of the theory package: one function per kind of parameter.

Every public function of :mod:`theory` validates its input with these helpers, so
that a bad value raises the same :class:`ValueError` whatever the entry point.
Each message starts with the parameter's name followed by a colon
(``"nu: Poisson ratio must lie in [0, 0.5], got 0.7"``): callers (the pipeline's
CLI) show it as it is. The helpers return the value converted (``float`` or a
float ndarray) so that a function checks and converts in one line.

This module is private to the package: only :mod:`theory` modules import it.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["CONDITIONS", "TIP_MIN", "check_real", "check_finite", "check_positive", "check_nu", "check_v0_over_c",
           "check_v0_over_c_scalar", "check_tip_zone", "check_tip_length_over_dx", "check_condition", "check_branch"]

#: The conditions a wave can be judged by (see :func:`theory.admissibility.is_admissible`).
CONDITIONS = ("slip", "gap", "both")
#: Smallest tip zone δ: 1 − δ is still < 1 with 4 significant digits of δ.
TIP_MIN = 1e-15


def check_real(name: str, value: Any) -> float:
    """``value`` as a finite float, or a ValueError naming ``name``.

    Examples
    --------
    >>> check_real("dx", "2e-5")
    2e-05
    >>> check_real("dx", float("nan"))
    Traceback (most recent call last):
    ...
    ValueError: dx: must be finite, got nan
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {v!r}")
    return v


def check_finite(name: str, value: Any) -> np.ndarray:
    """``value`` as a float ndarray of finite numbers (any shape), or a ValueError naming ``name``.

    Examples
    --------
    >>> check_finite("tau_r_over_g", [0.1, 0.2]).tolist()
    [0.1, 0.2]
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a real number, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return arr


def check_positive(name: str, value: Any, what: str = "") -> np.ndarray:
    """``value`` as a float ndarray of finite numbers > 0; ``what`` names the quantity in the message.

    Examples
    --------
    >>> float(check_positive("dx", 1e-5, "unit slip"))
    1e-05
    >>> check_positive("dx", 0.0, "unit slip")
    Traceback (most recent call last):
    ...
    ValueError: dx: unit slip must be positive, got 0.0
    """
    arr = check_finite(name, value)
    if np.any(arr <= 0):
        raise ValueError(f"{name}: {what + ' ' if what else ''}must be positive, got {value!r}")
    return arr


def check_nu(value: Any) -> float:
    """The Poisson ratio ν as a float in [0, 0.5].

    Examples
    --------
    >>> check_nu(0.46)
    0.46
    """
    v = check_real("nu", value)
    if not 0.0 <= v <= 0.5:
        raise ValueError(f"nu: Poisson ratio must lie in [0, 0.5], got {v!r}")
    return v


def _v0_range(v: np.ndarray, value: Any) -> None:
    if np.any(v == 0.0):
        raise ValueError(f"v0_over_c: must be non-zero (V0 = 0 or an infinitely fast wave), got {value!r}")
    if np.any(np.abs(v) >= 1.0):
        raise ValueError(f"v0_over_c: |V0/c| must be < 1 (the detached zone 2α = 2π|V0/c| must be shorter "
                         f"than the period), got {value!r}")


def check_v0_over_c(value: Any) -> np.ndarray:
    """Signed ``V0/c`` as a float ndarray with ``0 < |V0/c| < 1`` (its sign is the branch).

    Examples
    --------
    >>> check_v0_over_c([0.1, -0.5]).tolist()
    [0.1, -0.5]
    """
    v = check_finite("v0_over_c", value)
    _v0_range(v, value)
    return v


def check_v0_over_c_scalar(value: Any) -> float:
    """Signed ``V0/c`` as one float, checked as :func:`v0_over_c`.

    Examples
    --------
    >>> check_v0_over_c_scalar(-0.2)
    -0.2
    """
    v = check_real("v0_over_c", value)
    _v0_range(np.asarray(v), value)
    return v


def check_tip_zone(value: Any) -> float:
    """The relative tip-zone size δ in ``[TIP_MIN, 0.5)``.

    Examples
    --------
    >>> check_tip_zone(0.01)
    0.01
    """
    d = check_real("tip_zone", value)
    if not TIP_MIN <= d < 0.5:
        raise ValueError(f"tip_zone: must be in [{TIP_MIN:g}, 0.5) (1 − δ must differ from 1 in double "
                         f"precision), got {value!r}")
    return d


def check_tip_length_over_dx(value: Any) -> float:
    """The tip length over the unit slip ``ℓ/Δx``, in ``[TIP_MIN/2, 0.25)`` (so that δ = 2ℓ/Δx is a tip zone).

    Examples
    --------
    >>> check_tip_length_over_dx(0.005)
    0.005
    """
    x = check_real("tip_length_over_dx", value)
    if not TIP_MIN / 2 <= x < 0.25:
        raise ValueError(f"tip_length_over_dx: must be in [{TIP_MIN / 2:g}, 0.25) (δ = 2ℓ/Δx < 0.5), got {x!r}")
    return x


def check_condition(value: Any) -> str:
    """One of :data:`CONDITIONS`.

    Examples
    --------
    >>> check_condition("both")
    'both'
    """
    if value not in CONDITIONS:
        raise ValueError(f"condition: must be one of {CONDITIONS}, got {value!r}")
    return value


def check_branch(value: Any) -> int:
    """The branch as ``+1`` or ``-1`` from ``'+'``, ``'-'`` (or ``'−'``), ``+1`` or ``-1``.

    Examples
    --------
    >>> check_branch("-"), check_branch(1)
    (-1, 1)
    """
    if value in ("+", +1, 1):
        return 1
    if value in ("-", "−", -1):
        return -1
    raise ValueError(f"branch: must be '+', '-', +1 or -1, got {value!r}")
