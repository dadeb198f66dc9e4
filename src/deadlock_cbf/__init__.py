"""deadlock-cbf: decentralized multi-robot CLF-CBF control with adaptive deadlock avoidance.

The reference implementation of Zhang, Lyu, Jo, Yang, Luo, "Adaptive Deadlock Avoidance for Decentralized
Multi-agent Systems via CBF-inspired Risk Measurement" (ICRA 2025).
"""

from . import _numba_cache  # noqa: F401 - first: the cache locators must exist before any compiled function
from .controller import METHODS, Command, CommandBatch, Controller
from .errors import (
    DeadlockCBFError,
    InvalidInputError,
    InvalidParameterError,
    ScenarioError,
    SolverNotFoundError,
)
from .observation import Observation, ObservationBatch
from .params import PARAM_DOCS, PRESETS, Params, preset

__version__ = "0.1.0"

__all__ = [
    "METHODS",
    "PARAM_DOCS",
    "PRESETS",
    "Command",
    "CommandBatch",
    "Controller",
    "DeadlockCBFError",
    "InvalidInputError",
    "InvalidParameterError",
    "Observation",
    "ObservationBatch",
    "Params",
    "ScenarioError",
    "SolverNotFoundError",
    "preset",
    "__version__",
]
