"""Simulation backends (the only place that touches MuJoCo), pushes and sensing."""

from walker.sim.lipm_backend import LipmBackend
from walker.sim.sensing import bounded_gaussian

__all__ = ["LipmBackend", "bounded_gaussian"]
