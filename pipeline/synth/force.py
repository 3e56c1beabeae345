"""Shear-force trace of a synthetic recording, as a Kistler dynamometer would record it.

Model (stress τ averaged over the nominal contact area A, force F = τ A):

* **Loading.** Between waves the interface sticks and the remote sliding V0
  shears the block elastically: τ rises at ``k = G V0 / h`` (G the shear
  modulus, h the block height that carries the shear strain).
* **Release.** A wave slips the interface by Δx as it sweeps the contact, so
  it releases ``Δτ = G Δx / h`` in proportion to the fraction of the contact
  length L (along V0) it has swept: the force falls linearly over the wave's
  passage time ``L / |c|`` across the contact. The contact is centred on the
  view; by default it is as long as the view (the camera sees the whole
  contact along V0).
* **Per-wave τ_r.** The stress at the moment a wave enters the contact is
  that wave's ``τ_r = (τ_r/G) G``, the same τ_r/G the renderer used for its
  slip profile (``WaveSpec.tau_r_over_g``, default ``SynthConfig.tau_r_over_g``).
  When successive waves have different τ_r/G the trace gets there as a
  physicist would expect: a *lower* next τ_r makes the wave release more (a
  larger drop during its passage); a *higher* one is reached by extra loading
  during the stick phase that follows the passage.
* **Sensor.** White noise, a constant offset with a slow linear drift and a
  little mains hum (50 Hz), sampled at ``sample_rate_hz``; times on the
  frames' clock (t = 0 at the exposure start of the first frame, as when the
  dynamometer and the camera are triggered together), covering the recording.

With waves repeating at ``n = V0/Δx`` and one τ_r/G for all, loading and
release balance exactly (a regular saw-tooth of amplitude ``G Δx / h``).

Examples
--------
>>> from pipeline.synth import SynthConfig, WaveSpec, force_trace
>>> cfg = SynthConfig(width=128, height=32, n_frames=50, v0_m_s=1e-3, tau_r_over_g=0.4,
...                   waves=[WaveSpec("+", 0.05, 40e-6, t_cross_s=5e-3)])
>>> df = force_trace(cfg, noise_n=0.0, offset_n=0.0, drift_n_per_s=0.0, hum_n=0.0)
>>> list(df.columns), bool(df.time_s.iloc[0] == 0.0)
(['time_s', 'force_n'], True)
>>> w = df.attrs["truth"]["waves"][0]
>>> round(w["force_at_entry_n"] / (0.6e6 * 25e-6), 6)   # F / (G A) = tau_r/G when the wave arrives
0.4
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from .camera import Camera
from .config import check_positive as _check
from .scene import Scene
from .truth import build_truth

__all__ = ["force_trace", "write_force_csv", "FORCE_CSV_NAME", "FORCE_DEFAULTS"]

#: File name of the trace written next to a synthetic recording.
FORCE_CSV_NAME = "shear_force.csv"

#: Defaults of :func:`force_trace` (PDMS block on glass, Kistler 9254-like sensor).
FORCE_DEFAULTS = {
    "sample_rate_hz": 10_000.0,
    "shear_modulus_pa": 0.6e6,      # PDMS 10:1
    "contact_area_m2": 25e-6,       # 25 mm x 1 mm
    "contact_length_m": None,       # along V0; None: the view's width
    "block_height_m": 5e-3,         # shear-strained height of the block
    "noise_n": 0.004,               # rms sensor + charge-amplifier noise
    "offset_n": 0.03,               # zero offset at t = 0
    "drift_n_per_s": 0.2,           # charge-amplifier drift
    "hum_n": 0.002,                 # 50 Hz mains pick-up amplitude
    "pre_trigger_s": 0.0,           # trace starts this long before the first frame
}




def force_trace(cfg, truth: dict | None = None, *, sample_rate_hz: float = 10_000.0,
                shear_modulus_pa: float = 0.6e6, contact_area_m2: float = 25e-6,
                contact_length_m: float | None = None, block_height_m: float = 5e-3,
                noise_n: float = 0.004, offset_n: float = 0.03, drift_n_per_s: float = 0.2,
                hum_n: float = 0.002, pre_trigger_s: float = 0.0, seed: int | None = None) -> pd.DataFrame:
    """Render the shear-force trace consistent with a synthetic recording's waves.

    Parameters
    ----------
    cfg : SynthConfig
        The recording's configuration (its waves, V0, timing, τ_r/G).
    truth : dict, optional
        The recording's truth (from :func:`pipeline.synth.build`); only its
        frame times are used (to cover the recording). Rebuilt when None.
    sample_rate_hz : float
        Sampling rate of the dynamometer.
    shear_modulus_pa, contact_area_m2 : float
        G and the nominal contact area A (F = τ A).
    contact_length_m : float, optional
        Length of the contact along V0, centred on the view (default: the view's width).
    block_height_m : float
        Height h of the sheared block: loading rate G V0 / h, release G Δx / h per wave.
    noise_n, offset_n, drift_n_per_s, hum_n : float
        Sensor: rms white noise, offset, linear drift, 50 Hz hum amplitude (N).
    pre_trigger_s : float
        Start the trace this long before the first frame (negative times).
    seed : int, optional
        Noise seed (default: derived from ``cfg.seed``).

    Returns
    -------
    pandas.DataFrame
        Columns ``time_s, force_n``; ``attrs["truth"]`` holds the model's
        parameters and, per wave, τ_r/G, τ_r, the force when the wave enters
        the contact, its release and its contact entry/exit times.
    """
    rate = _check("sample_rate_hz", sample_rate_hz)
    G = _check("shear_modulus_pa", shear_modulus_pa)
    A = _check("contact_area_m2", contact_area_m2)
    L_m = _check("contact_length_m", contact_length_m, allow_none=True)
    h = _check("block_height_m", block_height_m)
    for name, v in (("noise_n", noise_n), ("offset_n", abs(offset_n) if offset_n is not None else None),
                    ("drift_n_per_s", abs(drift_n_per_s) if drift_n_per_s is not None else None),
                    ("hum_n", hum_n), ("pre_trigger_s", pre_trigger_s)):
        _check(name, v, allow_zero=True)
    if truth is None:  # what pipeline.synth.build gives
        truth = build_truth(Scene(cfg), Camera(cfg))
    scene = Scene(cfg)
    px = scene.px
    L_px = (cfg.width * px if L_m is None else L_m) / px
    v0 = cfg.v0_m_s
    k = G * v0 / h  # Pa/s, elastic loading while stuck
    events = _contact_events(scene, L_px, G, h)
    knots_t, knots_v = _loading_knots(events, k)
    tau0 = (cfg.tau_r_over_g * G) if not events else None

    times = truth["frame_times_s"]
    t_end = float(times[-1]) + cfg.frame_interval_s if times else cfg.n_frames * cfg.frame_interval_s
    n = int(math.floor((t_end + pre_trigger_s) * rate + 1e-9)) + 1
    t = -float(pre_trigger_s) + np.arange(n) / rate
    tau = _shear_stress(t, events, knots_t, knots_v, k, tau0)
    rng = np.random.default_rng([int(cfg.seed if seed is None else seed), 555])
    sensor = offset_n + drift_n_per_s * t + hum_n * np.sin(2 * math.pi * 50.0 * t + rng.uniform(0, 2 * math.pi))
    force = tau * A + sensor + noise_n * rng.standard_normal(n)
    df = pd.DataFrame({"time_s": t, "force_n": force})
    df.attrs["truth"] = {
        "file": FORCE_CSV_NAME,
        "columns": "time_s,force_n (s, N); time on the frames' clock, t = 0 at the first frame's exposure start",
        "shear_modulus_pa": G, "shear_modulus_mpa": G / 1e6,
        "contact_area_m2": A, "contact_area_mm2": A * 1e6,
        "contact_length_m": L_px * px, "block_height_m": h,
        "loading_rate_pa_s": k, "sample_rate_hz": rate, "n_samples": n,
        "t_first_s": float(t[0]), "t_last_s": float(t[-1]),
        "noise_n": noise_n, "offset_n": offset_n, "drift_n_per_s": drift_n_per_s, "hum_n": hum_n,
        "model": ("tau(t) = tau_load(t) - sum_i release_i * clip((t - t_enter_i) / (t_exit_i - t_enter_i), 0, 1); "
                  "tau_load rises at G V0 / h between waves and equals tau_r_i + released stress when wave i "
                  "enters; F = tau A + offset + drift t + hum + noise"),
        "waves": _wave_truths(events, knots_t, knots_v, G, A),
    }
    return df


def _contact_events(scene, L_px: float, G: float, h: float) -> list[dict]:
    """Each wave's entry and exit times of the contact (zone centre law), its τ_r and release, by entry time."""
    events = []
    for wv in scene.waves:
        sgn = 1.0 if wv.c_m_s > 0 else -1.0
        a = max(-L_px / 2, sgn * wv.xi_birth if math.isfinite(wv.xi_birth) else -math.inf)
        b = min(L_px / 2, sgn * wv.xi_death if math.isfinite(wv.xi_death) else math.inf)
        spd = abs(wv.speed_px_s)
        if b <= a:  # nucleates and stops outside the contact: no release
            continue
        events.append({"wave": wv, "t_in": wv.t_cross_s + a / spd, "t_out": wv.t_cross_s + b / spd,
                       "tau": wv.tau_r_over_g * G, "release": G * wv.dx_m / h})
    events.sort(key=lambda e: e["t_in"])
    return events


def _frac(e: dict, t):
    """Fraction of the contact wave ``e`` has swept at times ``t`` (0 before entry, 1 after exit)."""
    t = np.asarray(t, dtype=float)
    return np.clip((t - e["t_in"]) / (e["t_out"] - e["t_in"]), 0.0, 1.0)


def _loading_knots(events: list[dict], k: float) -> tuple[list[float], list[float]]:
    """Knots of the piecewise-linear load τ_load(t) (slope ``k`` outside them).

    The load equals each wave's τ_r plus the stress released so far when the
    wave enters the contact; a wave that would leave more than that releases
    the excess during its passage (its ``release`` is raised in place).
    """
    knots_t: list[float] = []
    knots_v: list[float] = []
    if events:
        knots_t.append(events[0]["t_in"])
        knots_v.append(events[0]["tau"])
        for i in range(len(events) - 1):
            e, nxt = events[i], events[i + 1]
            t_next = nxt["t_in"]
            released = sum(ej["release"] * float(_frac(ej, t_next)) for ej in events[: i + 1])
            natural = knots_v[-1] + k * (t_next - knots_t[-1]) - released
            excess = natural - nxt["tau"]
            f_e = float(_frac(e, t_next))
            if excess > 0 and f_e >= 0.999:
                # the wave releases more: the drop happens during its passage
                e["release"] += excess
                knots_t.append(t_next)
                knots_v.append(knots_v[-1] + k * (t_next - knots_t[-2]))
            else:
                # extra loading during the stick phase after the passage (or spread, if waves overlap)
                t_end = e["t_out"]
                if knots_t[-1] < t_end < t_next:
                    knots_t.append(t_end)
                    knots_v.append(knots_v[-1] + k * (t_end - knots_t[-2]))
                knots_t.append(t_next)
                knots_v.append(nxt["tau"] + released)
    return knots_t, knots_v


def _shear_stress(t: np.ndarray, events: list[dict], knots_t, knots_v, k: float, tau0) -> np.ndarray:
    """τ(t): the load through the knots (slope ``k`` beyond them) minus the releases so far."""
    if events:
        kt, kv = np.asarray(knots_t), np.asarray(knots_v)
        tau_load = np.interp(t, kt, kv)
        tau_load = np.where(t < kt[0], kv[0] + k * (t - kt[0]), tau_load)
        tau_load = np.where(t > kt[-1], kv[-1] + k * (t - kt[-1]), tau_load)
        return tau_load - sum(e["release"] * _frac(e, t) for e in events)
    return tau0 + k * t  # pure sticking: the elastic load keeps rising


def _wave_truths(events: list[dict], knots_t, knots_v, G: float, A: float) -> list[dict]:
    """Per wave (by id): τ_r/G, τ_r, the force when it enters the contact, its release, entry/exit times."""
    out = []
    kt, kv = np.asarray(knots_t), np.asarray(knots_v)
    for e in sorted(events, key=lambda e: e["wave"].wave_id):
        wv = e["wave"]
        t_in = e["t_in"]
        tau_in = (float(np.interp(t_in, kt, kv)) - sum(ej["release"] * float(_frac(ej, t_in)) for ej in events))
        out.append({
            "wave_id": wv.wave_id, "branch": wv.branch, "tau_r_over_g": wv.tau_r_over_g,
            "tau_r_pa": wv.tau_r_over_g * G, "force_at_entry_n": tau_in * A,
            "release_pa": e["release"], "release_n": e["release"] * A,
            "t_contact_enter_s": t_in, "t_contact_exit_s": e["t_out"],
        })
    return out


def write_force_csv(path: str | os.PathLike, df: pd.DataFrame) -> None:
    """Write a trace as ``time_s,force_n`` lines (fixed decimals: byte-reproducible).

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "f.csv")
    >>> write_force_csv(p, pd.DataFrame({"time_s": [0.0, 1e-4], "force_n": [0.5, 0.25]}))
    >>> open(p).read().splitlines()
    ['time_s,force_n', '0.0000000,0.500000', '0.0001000,0.250000']
    """
    lines = ["time_s,force_n"]
    lines += [f"{t:.7f},{f:.6f}" for t, f in zip(df["time_s"].to_numpy(float), df["force_n"].to_numpy(float))]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
