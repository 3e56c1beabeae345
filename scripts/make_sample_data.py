#!/usr/bin/env python
"""Regenerate the bundled sample recordings in ``sample_data/`` exactly.

    python scripts/make_sample_data.py            # rewrites sample_data/{plus_wave,minus_wave,no_wave}
    python scripts/make_sample_data.py --out /tmp/sd

Three small recordings with ``recording.toml`` and ``truth.json`` each (under
10 MB in all):

* ``plus_wave/``  — two '+' (Schallamach) waves, one zlib-compressed multi-page TIFF,
  with ``shear_force.csv``: the first wave at a τ_r/G the theory does not admit,
  the second at one it admits;
* ``minus_wave/`` — one '−' (separation) wave (admitted), numbered TIFF sequence
  with PCO binary timestamps and one dropped frame, with ``shear_force.csv``;
* ``no_wave/``    — pure sticking, PCO ``.b16`` files.

The slip during a passage is resolved in time: a point takes Δx/|c| = 1 ms =
5 frames to slip.

Everything is deterministic (fixed seeds); the files are byte-identical on
every run with the same library versions.
"""
from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.synth import SynthConfig, WaveSpec, write  # noqa: E402

PX = 2.8e-6
NU = 0.46  # PDMS, the default of `detwave analyze --nu`
G_PA = 0.6e6  # PDMS shear modulus of the force traces
AREA_M2 = 25e-6  # 25 mm x 1 mm nominal contact
FORCE = {"shear_modulus_pa": G_PA, "contact_area_m2": AREA_M2, "sample_rate_hz": 10_000.0, "pre_trigger_s": 0.005}


def plus_wave() -> SynthConfig:
    # 0.2 ms frames, c = +0.05 m/s (3.6 px/frame), dx = 50 um (17.9 px): a point slips for
    # dx/c = 1 ms = 5 frames; ~80 frames across the 256 px view. V0 = 2.5 mm/s -> V0/c = 0.05,
    # one wave every dx/V0 = 20 ms = 100 frames. Wave 0 at tau_r/G = 1.24 (beyond the existence
    # boundary 1.18 at nu = 0.46: not admitted), wave 1 at 1.0 (admitted).
    dt = 2e-4
    c = 0.05
    t0 = (10 + (128 + 9) / (c * dt / PX)) * dt  # leading edge enters at frame ~10
    waves = [WaveSpec("+", c, 50e-6, t_cross_s=t0, tau_r_over_g=1.24),
             WaveSpec("+", 0.049, 50e-6, t_cross_s=t0 + 0.020, tau_r_over_g=1.0)]
    return SynthConfig(width=256, height=64, n_frames=200, pixel_size_m=PX, frame_interval_s=dt, exposure_s=1e-4,
                       v0_m_s=2.5e-3, waves=waves, strip_tilt_deg=1.5, strip_bow_px=2.0, strip_width_px=32,
                       nu=NU, sigma_r_over_g=0.0, snr=20.0, seed=101,
                       description="synthetic: two '+' (Schallamach) waves, V0 = 2.5 mm/s, c = 0.05 m/s, dx = 50 um; "
                                   "tau_r/G = 1.24 (not admitted) then 1.0 (admitted); shear-force trace")


def minus_wave() -> SynthConfig:
    # 0.2 ms frames, c = -0.04 m/s (2.9 px/frame), dx = 40 um (14.3 px): a point slips for
    # 1 ms = 5 frames; ~95 frames across the view. V0 = 2 mm/s -> V0/c = -0.05; tau_r/G = 0.6 (admitted)
    dt = 2e-4
    c = -0.04
    t0 = (10 + (128 + 7) / (abs(c) * dt / PX)) * dt
    waves = [WaveSpec("-", c, 40e-6, t_cross_s=t0, tau_r_over_g=0.6)]
    return SynthConfig(width=256, height=64, n_frames=118, pixel_size_m=PX, frame_interval_s=dt, exposure_s=1e-4,
                       v0_m_s=2.0e-3, waves=waves, strip_tilt_deg=-1.0, strip_bow_px=-1.5, strip_width_px=32,
                       nu=NU, sigma_r_over_g=0.0, snr=20.0, timestamps=True, dropped_frames=[60], seed=202,
                       description="synthetic: one '-' (separation) wave, V0 = 2 mm/s, c = -0.04 m/s, dx = 40 um, "
                                   "tau_r/G = 0.6 (admitted); PCO timestamps, one dropped frame; shear-force trace")


def no_wave() -> SynthConfig:
    return SynthConfig(width=256, height=64, n_frames=40, pixel_size_m=PX, frame_interval_s=2e-4,
                       v0_m_s=0.5e-3, strip_tilt_deg=0.8, strip_width_px=32, snr=20.0, seed=303,
                       description="synthetic: pure sticking, no wave (V0 applied, interface stuck)")


#: name -> (config maker, format, zlib-compress TIFF pages, shear-force trace keywords or False)
CASES = {
    "plus_wave": (plus_wave, "tiff", True, FORCE),
    "minus_wave": (minus_wave, "sequence", True, FORCE),
    "no_wave": (no_wave, "b16", False, False),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "sample_data"), help="folder to write the cases into")
    ap.add_argument("--max-mb", type=float, default=10.0, help="fail if the recordings exceed this in all")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    total = 0
    for name, (make, fmt, compress, force) in CASES.items():
        d = out / name
        if d.exists():
            shutil.rmtree(d)
        truth = write(make(), d, fmt=fmt, compress=compress, prefix=name, shear_force=force)
        size = sum(f.stat().st_size for f in d.iterdir())
        total += size
        waves = ", ".join(f"{w['branch']} c={w['c_m_s']:+.3f} m/s dx={w['dx_um']:.0f} um "
                          f"tau_r/G={w['tau_r_over_g']:.2f} admissible={w['theory_admissible']} "
                          f"frames {w['frame_first']}-{w['frame_last']}"
                          for w in truth["waves"]) or "none"
        print(f"{name:11s} {fmt:8s} {truth['shape']} {size / 1e6:5.2f} MB  SNR {truth['camera']['snr']:.0f}  waves: {waves}")
    print(f"total {total / 1e6:.2f} MB")
    if total > args.max_mb * 1e6:
        print(f"error: sample data exceed {args.max_mb} MB", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
