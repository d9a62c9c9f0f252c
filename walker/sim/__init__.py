"""Simulation backends, the MuJoCo model they simulate, and sensing.

The only place that simulates with MuJoCo. Outside it, ``walker.robot_model`` reads a robot's
MJCF with MuJoCo's compiler (the model file is MuJoCo's format; nothing is simulated there), and
the renderers of a run (``walker.video``; the live viewer and its recordings) draw MuJoCo scenes
of its log; ``tests/test_layers.py`` keeps that list. What else asks MuJoCo about a model (the
checks against Pinocchio in ``walker.guards`` and ``walker.model_check``) asks
``walker.sim.probe``.
"""

from walker.sim.lipm_backend import LipmBackend
from walker.sim.sensing import bounded_gaussian

__all__ = ["LipmBackend", "bounded_gaussian"]
