#!/usr/bin/env python
"""Regenerate the bundled sample recordings in ``sample_data/`` exactly.

    python scripts/make_sample_data.py            # rewrites sample_data/{plus_wave,minus_wave,no_wave}
    python scripts/make_sample_data.py --out /tmp/sd

Three small recordings with ``recording.toml`` and ``truth.json`` each (under
10 MB in all):

* ``plus_wave/``  — two '+' (Schallamach) waves, one zlib-compressed multi-page TIFF;
* ``minus_wave/`` — two '−' (separation) waves, numbered TIFF sequence with PCO
  binary timestamps and one dropped frame;
* ``no_wave/``    — pure sticking, PCO ``.b16`` files.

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


def plus_wave() -> SynthConfig:
    # c = 0.1 m/s, 0.4 ms frames: 14.3 px/frame, ~22 frames across the 320 px view;
    # dx = 20 um (7.1 px), V0 = 0.8 mm/s -> n = 40 Hz, one wave every 25 ms = 62.5 frames
    dt = 4e-4
    waves = [WaveSpec("+", 0.10, 20e-6, t_cross_s=22 * dt), WaveSpec("+", 0.097, 20e-6, t_cross_s=22 * dt + 0.025)]
    return SynthConfig(width=320, height=72, n_frames=105, pixel_size_m=PX, frame_interval_s=dt, exposure_s=1e-4,
                       v0_m_s=0.8e-3, waves=waves, strip_tilt_deg=1.5, strip_bow_px=2.0, strip_width_px=38,
                       nu=0.5, tau_r_over_g=0.5, snr=15.0, seed=101,
                       description="synthetic: two '+' (Schallamach) waves, V0 = 0.8 mm/s, c = 0.1 m/s, dx = 20 um")


def minus_wave() -> SynthConfig:
    # c = -0.02 m/s, 1 ms frames: 7.1 px/frame, ~45 frames across the view;
    # dx = 20 um (7.1 px), V0 = 0.4 mm/s -> n = 20 Hz, one wave every 50 ms = 50 frames
    dt = 1e-3
    waves = [WaveSpec("-", -0.020, 20e-6, t_cross_s=26 * dt), WaveSpec("-", -0.021, 20e-6, t_cross_s=26 * dt + 0.05)]
    return SynthConfig(width=320, height=72, n_frames=106, pixel_size_m=PX, frame_interval_s=dt, exposure_s=5e-4,
                       v0_m_s=0.4e-3, waves=waves, strip_tilt_deg=-1.0, strip_bow_px=-1.5, strip_width_px=36,
                       nu=0.5, tau_r_over_g=0.5, snr=12.0, timestamps=True, dropped_frames=[51], seed=202,
                       description="synthetic: two '-' (separation) waves, V0 = 0.4 mm/s, c = -0.02 m/s, dx = 20 um; "
                                   "PCO timestamps, one dropped frame")


def no_wave() -> SynthConfig:
    return SynthConfig(width=256, height=64, n_frames=40, pixel_size_m=PX, frame_interval_s=2e-4,
                       v0_m_s=0.5e-3, strip_tilt_deg=0.8, strip_width_px=32, snr=20.0, seed=303,
                       description="synthetic: pure sticking, no wave (V0 applied, interface stuck)")


CASES = {
    "plus_wave": (plus_wave, "tiff", True),
    "minus_wave": (minus_wave, "sequence", True),
    "no_wave": (no_wave, "b16", False),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "sample_data"), help="folder to write the cases into")
    ap.add_argument("--max-mb", type=float, default=10.0, help="fail if the recordings exceed this in all")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    total = 0
    for name, (make, fmt, compress) in CASES.items():
        d = out / name
        if d.exists():
            shutil.rmtree(d)
        truth = write(make(), d, fmt=fmt, compress=compress, prefix=name)
        size = sum(f.stat().st_size for f in d.iterdir())
        total += size
        waves = ", ".join(f"{w['branch']} c={w['c_m_s']:+.3f} m/s frames {w['frame_first']}-{w['frame_last']}"
                          for w in truth["waves"]) or "none"
        print(f"{name:11s} {fmt:8s} {truth['shape']} {size / 1e6:5.2f} MB  SNR {truth['camera']['snr']:.0f}  waves: {waves}")
    print(f"total {total / 1e6:.2f} MB")
    if total > args.max_mb * 1e6:
        print(f"error: sample data exceed {args.max_mb} MB", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
