"""The library's own exception hierarchy.

Every error that user input can trigger is one of these, raised early with a message that names the bad value
and says how to fix it. ``assert`` is never used for user input.
"""

from __future__ import annotations

__all__ = [
    "DeadlockCBFError",
    "InvalidParameterError",
    "InvalidInputError",
    "ScenarioError",
    "SolverNotFoundError",
    "ImpossibleTaskWarning",
]


class DeadlockCBFError(Exception):
    """Base class of every error raised by deadlock-cbf."""


class InvalidParameterError(DeadlockCBFError, ValueError):
    """A controller parameter is unknown, of the wrong type or out of range."""


class InvalidInputError(DeadlockCBFError, ValueError):
    """A state, observation or array has the wrong shape, a non-finite entry or an impossible value."""


class ScenarioError(DeadlockCBFError, ValueError):
    """A scenario (built-in name or YAML file) is malformed."""


class SolverNotFoundError(DeadlockCBFError, ImportError):
    """The requested QP solver backend is unknown or its package is not installed."""


class ImpossibleTaskWarning(UserWarning):
    """A scenario is valid but cannot succeed (e.g. two goals closer than the two radii, a goal inside an obstacle):
    it runs, safely, and some agents will not arrive."""
