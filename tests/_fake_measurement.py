"""A hand-made Measurement with known truth, for testing the link and the outputs
independently of the image analysis (pipeline.measure). Not a test module."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from theory import solve
from pipeline.link import predict_slip, wave_geometry

V0 = 0.5e-3          # m/s
PX = 2.8e-6          # m
DT = 0.2e-3          # s
NU = 0.46

# wave_id, branch, c (m/s), dx (um), tau_r/G used to draw its slip profile, t centre (s)
TRUTH = [
    (0, "+", 0.012, 42.0, 0.55, 0.004),
    (1, "-", -0.006, 30.0, 0.35, 0.010),
    (2, "+", 0.55e-3, 42.0, 1.10, 0.016),  # |V0/c| = 0.91 at τ 1.1: outside the + branch, even ±0.5 in τ
]


@dataclass
class _ST:
    name: str
    rows: np.ndarray
    intensity: np.ndarray
    detached: np.ndarray


class _Masks:
    def __init__(self, shape):
        self.shape = shape

    def contact(self, frame):
        m = np.zeros(self.shape, bool)
        m[self.shape[0] // 3: 2 * self.shape[0] // 3] = True
        return m

    def detached(self, frame):
        m = np.zeros(self.shape, bool)
        x = int(frame) % self.shape[1]
        m[self.shape[0] // 3 + 2: 2 * self.shape[0] // 3 - 2, x: x + 6] = True
        return m


@dataclass
class FakeMeasurement:
    waves: pd.DataFrame
    summary: dict
    lines: list
    bands: pd.DataFrame
    slip_profiles: dict
    tracks: pd.DataFrame
    mask_model: Any
    channel: Any = None
    timings: dict = field(default_factory=dict)


def profile_for(c, dx_um, tau, t_mid, noise=0.0, seed=0):
    dx = dx_um * 1e-6
    g = wave_geometry(V0, c, dx)
    sol = solve(nu=NU, v0_over_c=g["v0_over_c"], tau_r_over_g=tau)
    dur = dx / abs(c)
    t = t_mid + np.arange(-2.5 * dur, 2.5 * dur, dur / 25)
    rng = np.random.default_rng(seed)
    parts = []
    for x0 in (60e-6, 120e-6, 180e-6):
        u = predict_slip(sol, t, np.full_like(t, x0), c_m_s=c, k_per_m=g["k_per_m"],
                         time_offset_s=t_mid, x_ref_m=120e-6, alpha=g["alpha"])
        parts.append(pd.DataFrame({"t_s": t, "x_m": x0, "ux_m": u * dx + noise * dx * rng.standard_normal(t.size)}))
    return pd.concat(parts, ignore_index=True)


def make(shape=(20, 48, 96), truth=TRUTH, noise=0.0):
    n, h, w = shape
    rows = []
    profiles = {}
    bands = []
    for wid, br, c, dxu, tau, tm in truth:
        dur = 200e-6 / abs(c)
        rows.append(dict(wave_id=wid, branch=br, c_m_s=c, c_stderr_m_s=abs(c) * 0.01, dx_um=dxu,
                         dx_stderr_um=0.5, dx_tracks_um=dxu, zone_width_um=dxu, frame_first=int((tm - dur / 2) / DT),
                         frame_last=int((tm + dur / 2) / DT), t_first_s=tm - dur / 2, t_last_s=tm + dur / 2,
                         t_center_s=tm, complete=True))
        profiles[wid] = profile_for(c, dxu, tau, tm, noise=noise, seed=wid)
        for li in range(3):
            bands.append(dict(wave_id=wid, line=f"P{li + 1}", x0_m=0.0, t0_s=tm - dur / 2, x1_m=200e-6, t1_s=tm + dur / 2))
    waves = pd.DataFrame(rows)
    rng = np.random.default_rng(1)
    lines = [_ST(f"P{i + 1}", np.array([h // 4 * (i + 1)]), rng.random((n, w)), np.zeros((n, w))) for i in range(3)]
    tracks = pd.DataFrame({"track_id": [0] * n, "frame": np.arange(n), "x_px": np.linspace(10, 20, n),
                           "y_px": np.full(n, float(h // 4))})
    summary = {"n_waves": len(waves), "n_plus": int((waves.branch == "+").sum()),
               "n_minus": int((waves.branch == "-").sum()), "v0_measured_m_s": 0.49e-3}
    return FakeMeasurement(waves, summary, lines, pd.DataFrame(bands), profiles, tracks, _Masks((h, w)))


def analyze_with_force_trace(root):
    """``pipeline.analyze`` of a noise recording in ``root`` with :func:`make` as its
    measurement and a sinusoidal force trace; the result, saved to ``root / "out"``.

    Returns (Result, path of the result folder). Shared by the report tests.
    """
    import pytest
    import tifffile

    import pipeline.analysis as analysis

    rec = root / "rec.tif"
    tifffile.imwrite(rec, (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))
    csv = root / "force.csv"
    t = np.arange(-0.02, 0.03, 1e-4)
    csv.write_text("time_s,force_n\n" + "".join(f"{a:.5f},{4.5 + 0.5 * np.sin(300 * a):.6f}\n" for a in t))
    mp = pytest.MonkeyPatch()
    mp.setattr(analysis, "run_measurement", lambda r, **kw: make())
    try:
        res = analysis.analyze(rec, pixel_size_m=PX, frame_interval_s=DT, v0_m_s=V0, nu=NU, progress=False,
                               shear_force=csv, shear_modulus_pa=0.6e6, contact_area_m2=25e-6)
        out = res.save(root / "out")
    finally:
        mp.undo()
    return res, out
