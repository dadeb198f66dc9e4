"""deadlock-cbf: decentralized multi-robot CLF-CBF control with adaptive deadlock avoidance.

The reference implementation of Zhang, Lyu, Jo, Yang, Luo, "Adaptive Deadlock Avoidance for Decentralized
Multi-agent Systems via CBF-inspired Risk Measurement" (ICRA 2025).
"""

from typing import TYPE_CHECKING, Any

# Public names load on first use (``deadlock-cbf --help`` must not import numba, scipy and every kernel).
_LAZY = {
    "Agent": "agent", "Broadcast": "agent", "BUILTINS": "builtins", "builtin": "builtins",
    "METHODS": "controller", "Command": "controller", "CommandBatch": "controller", "Controller": "controller",
    "DeadlockCBFError": "errors", "ImpossibleTaskWarning": "errors", "InvalidInputError": "errors",
    "InvalidParameterError": "errors", "ScenarioError": "errors", "SolverNotFoundError": "errors",
    "compute_metrics": "metrics", "Observation": "observation", "ObservationBatch": "observation",
    "DEFAULT_PRESET": "params", "PARAM_DOCS": "params", "PRESETS": "params", "Params": "params", "preset": "params",
    "SafetyFilter": "safety_filter", "load_scenario": "scenario_file", "Scenario": "scenarios",
    "Trajectory": "simulator", "simulate": "simulator", "simulate_many": "simulator",
}

if TYPE_CHECKING:
    from .agent import Agent, Broadcast
    from .builtins import BUILTINS, builtin
    from .controller import METHODS, Command, CommandBatch, Controller
    from .errors import (
        DeadlockCBFError,
        ImpossibleTaskWarning,
        InvalidInputError,
        InvalidParameterError,
        ScenarioError,
        SolverNotFoundError,
    )
    from .metrics import compute_metrics
    from .observation import Observation, ObservationBatch
    from .params import DEFAULT_PRESET, PARAM_DOCS, PRESETS, Params, preset
    from .safety_filter import SafetyFilter
    from .scenario_file import load_scenario
    from .scenarios import Scenario
    from .simulator import Trajectory, simulate, simulate_many


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'deadlock_cbf' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__version__ = "0.1.0"

__all__ = [
    "Agent",
    "Broadcast",
    "BUILTINS",
    "DEFAULT_PRESET",
    "METHODS",
    "PARAM_DOCS",
    "PRESETS",
    "Command",
    "CommandBatch",
    "Controller",
    "DeadlockCBFError",
    "ImpossibleTaskWarning",
    "InvalidInputError",
    "InvalidParameterError",
    "Observation",
    "ObservationBatch",
    "Params",
    "SafetyFilter",
    "Scenario",
    "ScenarioError",
    "SolverNotFoundError",
    "Trajectory",
    "builtin",
    "compute_metrics",
    "load_scenario",
    "preset",
    "simulate",
    "simulate_many",
    "__version__",
]
