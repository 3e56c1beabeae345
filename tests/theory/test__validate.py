"""The theory's parameter checks (theory/_validate.py), seen through the public functions that use them.

One set of checks: a bad ν, V0/c or tip zone gets the same ValueError, word for
word, from every entry point (the reference is the message of the first entry
point, and the rule that each message starts with ``<parameter>:``). The
private module itself is not imported: its behaviour is what the public
functions show.
"""
from __future__ import annotations

import pytest

from theory import WaveParameters, admissibility, coefficients, params, phase, process_zone, sif, solve, verdict


def _message(call) -> str:
    with pytest.raises(ValueError) as info:
        call()
    return str(info.value)


NU_ENTRY_POINTS = [
    lambda nu: solve(nu=nu, v0_over_c=0.1, tau_r_over_g=0.5),
    lambda nu: WaveParameters(nu=nu, v0_over_c=0.1, tau_r_over_g=0.5),
    lambda nu: params.elastic_constants(nu),
    lambda nu: coefficients.constants(nu),
    lambda nu: admissibility.is_admissible(0.1, 0.5, nu),
    lambda nu: admissibility.margin(0.1, 0.5, nu),
    lambda nu: sif.stress_intensity(0.1, 0.5, nu),
    lambda nu: verdict.classify(0.1, 0.5, nu=nu),
    lambda nu: process_zone.process_zone_size(3.0, nu=nu),
]


@pytest.mark.parametrize("bad", [0.7, -0.1, float("nan"), float("inf"), None, "soft"])
def test_a_bad_poisson_ratio_gets_one_message_everywhere(bad):
    messages = {_message(lambda: f(bad)) for f in NU_ENTRY_POINTS}
    assert len(messages) == 1, messages
    assert messages.pop().startswith("nu: ")


V_ENTRY_POINTS = [
    lambda v: solve(nu=0.5, v0_over_c=v, tau_r_over_g=0.5),
    lambda v: params.zone_half_width(v),
    lambda v: params.branch_of(v),
    lambda v: coefficients.edge_coefficients(v, 0.5),
    lambda v: admissibility.is_admissible(v, 0.5),
    lambda v: admissibility.tau_range(v),
    lambda v: sif.edge_index(v),
    lambda v: process_zone.normal_stress_ahead(0.1, v, 0.5),
]


@pytest.mark.parametrize("bad", [0.0, 1.0, -1.5, float("nan"), "fast"])
def test_a_bad_v0_over_c_gets_one_message_everywhere(bad):
    messages = {_message(lambda: f(bad)) for f in V_ENTRY_POINTS}
    assert len(messages) == 1, messages
    assert messages.pop().startswith("v0_over_c: ")


@pytest.mark.parametrize("call, name", [
    (lambda: admissibility.is_admissible(0.1, 0.5, tip_zone=0.5), "tip_zone"),
    (lambda: admissibility.is_admissible(0.1, 0.5, tip_zone=0.0), "tip_zone"),
    (lambda: admissibility.boundary([0.5], condition="open"), "condition"),
    (lambda: admissibility.v0_over_c_interval(0.5, branch="up"), "branch"),
    (lambda: verdict.classify(0.1, 0.5, nu=0.5, tip_length_over_dx=0.25), "tip_length_over_dx"),
    (lambda: phase.critical_slip_m(-1.0, 1e3), "shear_modulus_pa"),
    (lambda: phase.critical_slip_m(1e6, "tough"), "toughness_pa_sqrt_m"),
    (lambda: phase.thresholds(0.0), "dx_scaled"),
    (lambda: params.wavenumber(0.1, -1e-5), "dx"),
    (lambda: sif.stress_intensity_pa_sqrt_m(0.1, 5e4, 1e4, 1e5, 0.0), "dx_m"),
    (lambda: sif.stress_intensity(0.1, 0.5, length_over_dx=0.0), "length_over_dx"),
    (lambda: admissibility.max_abs_v0_over_c([0.5, float("nan")]), "tau_r_over_g"),
])
def test_other_checks_name_their_parameter(call, name):
    assert _message(call).startswith(f"{name}: ")


def test_good_values_pass_unchanged():
    """The checks convert and pass: the boundary at ν = 0.5 is the closed form 2|V0/c| / tan(π|V0/c|/2)."""
    import math

    lo, hi = admissibility.tau_range(0.1, "0.5")   # a numeric string is a number
    assert hi == pytest.approx(0.2 / math.tan(math.pi * 0.05), rel=1e-9)
