"""The renderer's configuration (pipeline.synth.config): invalid values refused by name, waves resolved, dicts round-trip.

References: the rules stated in the docstrings of SynthConfig and WaveSpec
(a branch follows the sign of c; defaults by branch; exposure <= frame interval).
"""
from __future__ import annotations

import pytest

from pipeline.errors import ParameterError
from pipeline.synth import SynthConfig, WaveSpec, render
from pipeline.synth.config import check_positive


def _camera_cfg(**kw):
    base = dict(width=96, height=48, n_frames=12, frame_interval_s=2e-4, v0_m_s=0.5e-3, seed=2)
    base.update(kw)
    return SynthConfig(**base)


def test_invalid_parameters_raise_parameter_error():
    with pytest.raises(ParameterError):
        render(_camera_cfg(exposure_s=1e-3))  # longer than the frame interval
    with pytest.raises(ParameterError):
        render(_camera_cfg(sliding_direction="up"))
    with pytest.raises(ParameterError):
        render(_camera_cfg(waves=[WaveSpec("+", -0.1)]))  # sign contradicts branch
    with pytest.raises(ParameterError):
        render(_camera_cfg(snr=0.0))


@pytest.mark.parametrize("spec, branch, c", [
    (WaveSpec("+"), "+", 0.1),                 # the branch's default speed, with its sign
    (WaveSpec("-"), "-", -0.03),
    (WaveSpec(c_m_s=-0.05), "-", -0.05),       # the branch follows the sign of c
    (WaveSpec(None, 0.2), "+", 0.2),
])
def test_wave_spec_resolves_branch_and_speed(spec, branch, c):
    r = spec.resolved()
    assert (r.branch, r.c_m_s) == (branch, c)


@pytest.mark.parametrize("spec, name", [
    (WaveSpec(), "branch"), (WaveSpec("x"), "branch"), (WaveSpec("+", 0.0), "c_m_s"),
    (WaveSpec("+", 0.1, dx_m=-1e-6), "dx_m"), (WaveSpec("+", 0.1, zone_width_m=0.0), "zone_width_m"),
    (WaveSpec("+", 0.1, t_cross_s=0.0, t_start_s=0.0), "t_cross_s"),
    (WaveSpec("+", 0.1, x_start_px=100.0, x_end_px=50.0), "x_end_px"),   # '+' moves towards +x here
])
def test_wave_spec_refuses_contradictions_by_name(spec, name):
    with pytest.raises(ParameterError) as info:
        spec.resolved()
    assert info.value.where == name


def test_config_round_trips_through_its_dict():
    cfg = SynthConfig(width=64, height=32, waves=[WaveSpec("-", -0.02, 30e-6, t_cross_s=1e-3)], dropped_frames=[3],
                      marker_radius_px=(1.0, 2.0), seed=9)
    assert SynthConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.validate() is cfg


@pytest.mark.parametrize("field, value", [("width", 8), ("n_frames", 0), ("nu", 0.6), ("bit_depth", 17),
                                          ("vignetting", 0.95), ("contact_level", 0.05)])
def test_config_refuses_out_of_range_values_by_name(field, value):
    with pytest.raises(ParameterError) as info:
        SynthConfig(**{field: value}).validate()
    assert info.value.where in (field, "width")


def test_check_positive():
    assert check_positive("snr", "2.5") == 2.5
    assert check_positive("x", None, allow_none=True) is None
    for bad, kw in ((0.0, {}), (-1.0, {"allow_zero": True}), (float("inf"), {}), ("a", {})):
        with pytest.raises(ParameterError):
            check_positive("x", bad, **kw)
