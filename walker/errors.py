"""The one exceptions module: every error walker raises on purpose derives from WalkerError."""

from __future__ import annotations

__all__ = ["WalkerError", "ScenarioError", "IKError", "ModelError", "BackendUnavailableError"]


class WalkerError(Exception):
    """Root of all walker errors."""


class ScenarioError(WalkerError):
    """A scenario file or override is malformed; the message names file, field and what is allowed."""

    def __init__(self, source: str, field: str, problem: str) -> None:
        self.source = source
        self.field = field
        self.problem = problem
        super().__init__(f"{source}: field '{field}': {problem}")


class IKError(WalkerError):
    """Inverse kinematics could not reach its targets."""


class ModelError(WalkerError):
    """A robot model file is missing, malformed, or inconsistent between MuJoCo and Pinocchio."""


class BackendUnavailableError(WalkerError):
    """The requested simulation backend does not exist (yet)."""
