"""One run from the command line's point of view: resolve scenario and parameters, simulate, write the outputs.

Parameter precedence (lowest first): the preset (``--preset``, else the scenario's ``preset:``, else
``default``), then the scenario's ``params:``, then ``--set NAME=VALUE``.

Outputs go through :func:`deadlock_cbf.outputs.output_dir`: a temporary folder beside ``out``, moved into place only
when complete, never replacing a folder the tool did not write.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .builtins import BUILTINS, builtin
from .controller import Controller
from .errors import DeadlockCBFError, InvalidParameterError
from .faults import Faults
from .metrics import compute_metrics
from .outputs import output_dir
from .params import DEFAULT_PRESET, Params, preset
from .robots import profile
from .scenario_file import load_scenario
from .scenarios import Scenario
from .simulator import Trajectory, simulate

__all__ = ["resolve_scenario", "resolve_params", "parse_set", "run", "write_run", "output_dir"]


def resolve_scenario(name_or_path: str, agents: int | None = None, seed: int | None = None,
                     robot: str | None = None) -> Scenario:
    """A built-in scenario by name, or a YAML file by path, optionally resized and perturbed by ``seed``, with
    every agent's robot profile replaced by ``robot`` (a profile name, or "none")."""
    sc = _scenario(name_or_path, agents, seed)
    if robot is None:
        return sc
    return dataclasses.replace(sc, robot=None if robot == "none" else profile(robot))


def _scenario(name_or_path: str, agents: int | None, seed: int | None) -> Scenario:
    if name_or_path in BUILTINS:
        return builtin(name_or_path, agents, seed)
    else:
        if agents is not None:
            raise DeadlockCBFError(
                f"--agents only applies to built-in scenarios; {name_or_path!r} is a file (edit its agents list)"
            )
        if not (name_or_path.endswith((".yaml", ".yml")) or Path(name_or_path).exists()):
            raise DeadlockCBFError(
                f"unknown scenario {name_or_path!r}: not a built-in ({', '.join(BUILTINS)}) nor a YAML file"
            )
        sc = load_scenario(name_or_path)
    return sc.perturbed(seed)


def parse_faults(items: list[str] | None) -> dict[str, Any]:
    """``["loss=0.2", "dropout={1: 100}"]`` -> a ``faults:`` mapping (values parsed as YAML)."""
    out: dict[str, Any] = {}
    for item in items or []:
        name, eq, raw = item.partition("=")
        if not eq:
            raise DeadlockCBFError(f"--fault expects NAME=VALUE (e.g. loss=0.2). Got: {item!r}")
        try:
            out[name.strip()] = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise DeadlockCBFError(f"--fault {name}: cannot parse the value {raw!r}") from None
    return out


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """``["q=100", "u_max=null"]`` -> ``{"q": 100, "u_max": None}`` (values parsed as YAML scalars/lists)."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise InvalidParameterError(f"--set expects NAME=VALUE. Got: {item!r}")
        name, _, raw = item.partition("=")
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise InvalidParameterError(f"--set {name}: cannot parse the value {raw!r}") from None
        if isinstance(value, str):  # YAML 1.1 reads 1e-3 as a string; on the command line it is a number
            try:
                value = float(value)
            except ValueError:
                pass
        out[name.strip()] = value
    return out


def resolve_params(scenario: Scenario, preset_name: str | None, overrides: Mapping[str, Any]) -> tuple[Params, str]:
    """Parameters for a run and the name of the preset they start from."""
    name = preset_name or scenario.preset or DEFAULT_PRESET
    params = Params.from_mapping(scenario.params, base=preset(name))
    return Params.from_mapping(overrides, base=params), name


def run(
    scenario: Scenario, method: str, params: Params, steps: int | None = None, solver: str = "numba",
    faults: Mapping[str, Any] | None = None,
) -> Trajectory:
    """Simulate ``scenario`` with ``method`` and ``params``; ``faults`` (``--fault``) on top of the scenario's."""
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or steps < 1):
        raise DeadlockCBFError(f"--steps must be a positive integer. Got {steps!r}")
    spec = {**scenario.faults, **(faults or {})}
    return simulate(scenario, Controller(method, params, solver=solver), steps=steps,
                    faults=Faults.from_mapping(spec) if spec else None)


def write_run(traj: Trajectory, out: Path, meta: Mapping[str, Any], plot: bool = False,
              animate: bool = False) -> dict[str, Any]:
    """Write ``metrics.json``, ``trajectory.npz``, ``scenario.yaml`` (and plots) into the folder ``out``."""
    metrics = compute_metrics(traj, **meta)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    np.savez_compressed(out / "trajectory.npz", **traj.arrays())  # type: ignore[arg-type]
    (out / "scenario.yaml").write_text(yaml.safe_dump(traj.scenario.to_mapping(), sort_keys=False))
    if plot or animate:
        from . import plotting

        if plot:
            plotting.save_run_plots(traj, out)
        if animate:
            plotting.animate(traj, out / "animation.mp4", progress=True)
    return metrics
