"""Moved to :mod:`pipeline.slip.drift`; this path keeps working."""
from .slip.drift import register_step, stick_phases, texture_drift_v0  # noqa: F401

__all__ = ["texture_drift_v0", "stick_phases", "register_step"]
