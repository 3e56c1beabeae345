"""Forward model: synthetic PCO-dimax recordings of ± detachment waves with known truth.

The scene (:mod:`.scene`, configured by :mod:`.config`): a light adhesive contact strip along x on a dark
background, a polymer texture and black marker/dirt particles that move with
the material, and detachment waves — '+' (Schallamach) chevrons with wrinkles
and a patchy wake moving with V0, '−' (separation) smooth lens-shaped zones
moving against it — each slipping the material by Δx with the theory's u_x
profile (:mod:`.slip_law`, moved as :mod:`.kinematics` says, textured by
:mod:`.texture`). The camera (:mod:`.camera`): vignetting, flicker, motion blur over the
exposure, shot and read noise, hot pixels, 12-bit data (optionally MSB-aligned),
PCO binary timestamps, dropped frames. Writers (:mod:`.writers`): multi-page
TIFF, numbered TIFF sequence, PCO ``.b16``; plus ``recording.toml`` and
``truth.json`` (:mod:`.truth`). The shear-force trace a dynamometer would
record alongside (:mod:`.force`): elastic loading towards each wave's τ_r,
release as the wave sweeps the contact, sensor noise and drift. :mod:`.rendering`
puts them together (:func:`render`, :func:`write`); :mod:`.random` draws random
plausible configurations.

Examples
--------
>>> from pipeline.synth import SynthConfig, render
>>> cfg = SynthConfig(width=128, height=48, n_frames=20, n_waves=1, wave_c_m_s=0.05,
...                   frame_interval_s=2e-4, v0_m_s=0.5e-3, seed=1)
>>> frames, truth = render(cfg, progress=False)
>>> frames.shape, frames.dtype.name, truth["waves"][0]["branch"]
((20, 48, 128), 'uint16', '+')
"""
from __future__ import annotations

from .config import DEFAULT_SPEED_M_S, SynthConfig, WaveSpec
from .force import FORCE_CSV_NAME, FORCE_DEFAULTS, force_trace, write_force_csv
from .random import random_config
from .rendering import (FORMATS, build, iter_detached, iter_frames, recording_toml_values, render,
                        strip_fraction, write)
from .scene import Scene
from .slip_law import closed_form_ux_over_dx, slip_profile

__all__ = [
    "SynthConfig",
    "WaveSpec",
    "Scene",
    "render",
    "iter_frames",
    "iter_detached",
    "strip_fraction",
    "write",
    "build",
    "force_trace",
    "write_force_csv",
    "FORCE_CSV_NAME",
    "FORCE_DEFAULTS",
    "slip_profile",
    "closed_form_ux_over_dx",
    "random_config",
    "DEFAULT_SPEED_M_S",
    "FORMATS",
]
