"""Unit slip Δx of each wave from the shift of the material texture, slip profiles u_x(t), V0 drift.

Modules, in the order the per-wave stage uses them:

- :mod:`~pipeline.slip.framecache` — :class:`FrameCache`, the channel rows of the
  frames around a wave, read back on demand and flicker-corrected.
- :mod:`~pipeline.slip.windows` — :class:`WaveGeometry` (a wave's fitted law),
  :func:`coverage` (columns covered by a zone per frame), :func:`window_plan`.
- :mod:`~pipeline.slip.registration` — band-pass, template matching and
  sub-pixel (upsampled DFT) registration of texture windows, also on stacks.
- :mod:`~pipeline.slip.unit_slip` — :func:`measure_slip`, Δx of one wave.
- :mod:`~pipeline.slip.profile` — :func:`slip_profile`, u_x(t) at one window.
- :mod:`~pipeline.slip.particles` — Δx and u_x(t) from marker/dirt particles.
- :mod:`~pipeline.slip.drift` — :func:`texture_drift_v0`, V0 from the images.

The science here starts no thread or process and sets no thread count; the
caller runs it under :func:`pipeline.parallel.single_threaded` for speed.
"""
from .drift import DriftMatch, register_step, stick_phases, texture_drift_v0
from .framecache import FrameCache
from .particles import detect_particles, marker_profile, particle_step, particles_with_step
from .profile import slip_profile
from .registration import (hann_taper, prepare_texture, prepare_texture_stack, robust_z, shift_scores, shift_scores_stack,
                           texture_shift, texture_shift_stack)
from .unit_slip import SlipResult, SlipWindow, coarse_search, common_shift, measure_slip
from .windows import TextureWindow, WaveGeometry, WindowPlan, clean_frames, coverage, texture_windows, window_plan

__all__ = ["FrameCache", "WaveGeometry", "WindowPlan", "TextureWindow", "clean_frames", "coverage", "window_plan",
           "texture_windows", "SlipWindow", "SlipResult", "coarse_search", "common_shift",
           "prepare_texture", "prepare_texture_stack", "hann_taper", "shift_scores", "shift_scores_stack",
           "texture_shift", "texture_shift_stack", "measure_slip", "slip_profile",
           "detect_particles", "particle_step", "particles_with_step", "marker_profile",
           "texture_drift_v0", "stick_phases", "register_step", "DriftMatch", "robust_z"]
