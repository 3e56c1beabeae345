"""The forward model's shear-force trace (pipeline.synth.force_trace) against closed forms.

Each check is computed here from the wave laws and the elastic model written
out by hand (loading rate G V0 / h, release G Δx / h over the passage L / |c|),
not from the module's own bookkeeping.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.config import load_config
from pipeline.errors import ParameterError
from pipeline.forcetrace import read_force_csv
from pipeline.synth import SynthConfig, WaveSpec, force_trace, write

PX, DT = 2.8e-6, 2e-4
G, AREA, H = 0.6e6, 25e-6, 5e-3
QUIET = dict(noise_n=0.0, offset_n=0.0, drift_n_per_s=0.0, hum_n=0.0)


def _force_cfg(waves, n_frames=200, v0=2.5e-3, **kw):
    return SynthConfig(width=128, height=32, n_frames=n_frames, pixel_size_m=PX, frame_interval_s=DT,
                       v0_m_s=v0, waves=waves, nu=0.46, **kw)


def _entry_exit(c, t_cross, length_m):
    """Times the zone centre enters / leaves a contact of this length centred on the view."""
    return t_cross - 0.5 * length_m / abs(c), t_cross + 0.5 * length_m / abs(c)


def test_periodic_waves_give_a_regular_saw_tooth():
    """Waves every Δx/V0 at one τr/G: each arrives at τr, each releases G Δx / h, loading at G V0 / h."""
    dx, c, v0 = 50e-6, 0.05, 2.5e-3
    period = dx / v0  # 20 ms
    waves = [WaveSpec("+", c, dx, t_cross_s=0.006 + i * period) for i in range(2)]
    cfg = _force_cfg(waves, v0=v0, tau_r_over_g=0.7)
    # 1 MHz: linear interpolation across a kink of the trace then errs by < 1e-5 of the force
    df = force_trace(cfg, shear_modulus_pa=G, contact_area_m2=AREA, block_height_m=H, sample_rate_hz=1e6, **QUIET)
    t, f = df.time_s.to_numpy(), df.force_n.to_numpy()
    L = 128 * PX
    for w in waves:
        t_in, t_out = _entry_exit(c, w.t_cross_s, L)
        assert np.interp(t_in, t, f) == pytest.approx(0.7 * G * AREA, rel=1e-5)
        # over the passage the force changes by loading (G V0/h)(t_out - t_in) minus the release G Δx / h
        expect = (G * v0 / H * (t_out - t_in) - G * dx / H) * AREA
        assert np.interp(t_out, t, f) - np.interp(t_in, t, f) == pytest.approx(expect, rel=1e-3)
    # between passages the slope is the elastic loading rate
    t_a = _entry_exit(c, waves[0].t_cross_s, L)[1] + 1e-3
    t_b = _entry_exit(c, waves[1].t_cross_s, L)[0] - 1e-3
    sel = (t > t_a) & (t < t_b)
    slope = np.polyfit(t[sel], f[sel], 1)[0]
    assert slope == pytest.approx(G * v0 / H * AREA, rel=1e-6)


def test_per_wave_tau_and_level_changes_both_ways():
    """Wave τr/G follows WaveSpec.tau_r_over_g; a lower next τr is a bigger drop, a higher one extra loading."""
    c, dx = -0.04, 40e-6
    taus = [0.9, 0.5, 1.1]
    waves = [WaveSpec("-", c, dx, t_cross_s=0.005 + 0.012 * i, tau_r_over_g=tau) for i, tau in enumerate(taus)]
    cfg = _force_cfg(waves, n_frames=200, v0=2e-3)
    df = force_trace(cfg, shear_modulus_pa=G, contact_area_m2=AREA, block_height_m=H, sample_rate_hz=1e6, **QUIET)
    t, f = df.time_s.to_numpy(), df.force_n.to_numpy()
    L = 128 * PX
    for w, tau in zip(waves, taus):
        t_in, t_out = _entry_exit(c, w.t_cross_s, L)
        assert np.interp(t_in, t, f) / (G * AREA) == pytest.approx(tau, abs=1e-5)
    # the drop from 0.9 to 0.5 happens during wave 0's passage (the stick phase after it is at the new level)
    t0_out = _entry_exit(c, waves[0].t_cross_s, L)[1]
    t1_in = _entry_exit(c, waves[1].t_cross_s, L)[0]
    stick = (t > t0_out) & (t < t1_in)
    assert np.all(np.abs(f[stick] / (G * AREA) - 0.5) < 0.01)
    # the rise from ~0.5 to 1.1 happens in the stick phase after wave 1, never during a passage
    t1_out = _entry_exit(c, waves[1].t_cross_s, L)[1]
    during = (t > t1_in) & (t < t1_out)
    assert np.all(np.diff(f[during]) <= 1e-12 + G * 2e-3 / H * AREA * 1e-6)
    attrs = df.attrs["truth"]
    assert [w["tau_r_over_g"] for w in attrs["waves"]] == taus


def test_sensor_noise_offset_drift_and_sampling():
    waves = [WaveSpec("+", 0.05, 50e-6, t_cross_s=0.01, tau_r_over_g=0.4)]
    cfg = _force_cfg(waves, n_frames=100, seed=3)
    clean = force_trace(cfg, sample_rate_hz=5000, pre_trigger_s=0.004, **QUIET)
    noisy = force_trace(cfg, sample_rate_hz=5000, pre_trigger_s=0.004, noise_n=0.01, offset_n=0.05,
                        drift_n_per_s=1.0, hum_n=0.0)
    t = clean.time_s.to_numpy()
    assert t[0] == pytest.approx(-0.004) and np.allclose(np.diff(t), 2e-4)
    assert t[-1] >= 99 * DT  # covers the last frame
    resid = noisy.force_n.to_numpy() - clean.force_n.to_numpy() - (0.05 + 1.0 * t)
    assert resid.std() == pytest.approx(0.01, rel=0.15) and abs(resid.mean()) < 0.003


def test_no_wave_is_a_steady_elastic_rise():
    cfg = _force_cfg([], n_frames=50, tau_r_over_g=0.3)
    df = force_trace(cfg, block_height_m=H, **QUIET)
    slope = np.polyfit(df.time_s, df.force_n, 1)[0]
    assert slope == pytest.approx(0.6e6 * cfg.v0_m_s / H * 25e-6, rel=1e-9)
    assert df.attrs["truth"]["waves"] == []


@pytest.mark.parametrize("name, value", [("sample_rate_hz", 0), ("shear_modulus_pa", -1.0),
                                         ("contact_area_m2", math.nan), ("block_height_m", "x")])
def test_bad_parameters_name_themselves(name, value):
    with pytest.raises(ParameterError, match=name):
        force_trace(_force_cfg([], n_frames=10), **{name: value})


def test_write_puts_csv_toml_key_and_truth(tmp_path):
    cfg = _force_cfg([WaveSpec("+", 0.05, 50e-6, tau_r_over_g=0.8)], n_frames=60)
    truth = write(cfg, tmp_path / "rec", fmt="b16", shear_force={"shear_modulus_pa": 0.5e6, "contact_area_m2": 2e-5})
    d = tmp_path / "rec"
    cfg_toml = load_config(d / "recording.toml")
    assert cfg_toml["shear_force_csv"] == str((d / "shear_force.csv").resolve())
    assert cfg_toml["shear_modulus_mpa"] == 0.5 and cfg_toml["contact_area_mm2"] == 20.0
    assert (d / "shear_force.csv").read_text().splitlines()[0] == "time_s,force_n"
    trace = read_force_csv(d / "shear_force.csv")
    assert len(trace) == truth["shear_force"]["n_samples"]
    assert truth["shear_force"]["waves"][0]["tau_r_over_g"] == 0.8
    # without the option nothing changes
    truth2 = write(cfg, tmp_path / "plain", fmt="b16")
    assert "shear_force" not in truth2 and not (tmp_path / "plain" / "shear_force.csv").exists()
    assert "shear_force_csv" not in load_config(tmp_path / "plain" / "recording.toml")
