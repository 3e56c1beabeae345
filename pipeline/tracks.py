"""Moved to :mod:`pipeline.slip.particles`; this path keeps working."""
from .slip.particles import detect_particles, marker_profile, particle_step, particles_with_step  # noqa: F401

__all__ = ["detect_particles", "particle_step", "particles_with_step", "marker_profile"]
