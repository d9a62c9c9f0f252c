"""Simulation backends (the only place that touches MuJoCo), pushes and sensing."""

from walker.sim.backend import Backend, TrueState
from walker.sim.lipm_backend import LipmBackend
from walker.sim.push import PushSchedule, PushWindow
from walker.sim.sensing import bounded_gaussian

__all__ = ["Backend", "LipmBackend", "PushSchedule", "PushWindow", "TrueState", "bounded_gaussian"]
