"""Slip profiles drawn by the theory at a known τ_r/G (three observation points, optional
noise), for the tests of the slip-profile fit and of the link. Not a test module."""
import numpy as np
import pandas as pd

from pipeline.link import predict_slip, wave_geometry
from theory import solve


def theory_profile(nu, v0_over_c, tau, dx, t_mid, noise=0.0, seed=0, sliding_sign=1):
    """(profile, c): u_x(t) at x = 0, 50, 100 µm of a wave with V0 = 0.5 mm/s passing x = 50 µm at t_mid."""
    v0 = 0.5e-3
    c = v0 / v0_over_c
    g = wave_geometry(v0, c, dx)
    sol = solve(nu=nu, v0_over_c=v0_over_c, tau_r_over_g=tau)
    dur = dx / abs(c)
    t = t_mid + np.arange(-2 * dur, 2 * dur, dur / 30)
    rng = np.random.default_rng(seed)
    parts = []
    for x0 in (0.0, 50e-6, 100e-6):
        u = predict_slip(sol, t, np.full_like(t, x0), c_m_s=c, k_per_m=g["k_per_m"], time_offset_s=t_mid,
                         x_ref_m=50e-6, alpha=g["alpha"])
        # the observation is in image x: along V0 times the sliding sign
        parts.append(pd.DataFrame({"t_s": t, "x_m": sliding_sign * x0,
                                   "ux_m": dx * (u + noise * rng.standard_normal(t.size))}))
    return pd.concat(parts, ignore_index=True), c
