"""Scenario files: YAML documents (or parsed mappings) into validated :class:`~deadlock_cbf.scenarios.Scenario` s.

The format is the one of :mod:`deadlock_cbf.scenarios` (its docstring shows a whole file).  The loader is
YAML's safe loader (libyaml's when installed), a file is UTF-8 text of at most :data:`MAX_YAML_BYTES`, a key given
twice in one mapping is an error, and every bad key or value is named with where it is.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from .errors import ScenarioError
from .movers import mover_from_mapping
from .scenarios import Scenario

__all__ = ["from_mapping", "load_scenario", "read_yaml", "MAX_YAML_BYTES"]

Array = NDArray[np.float64]
_TOP_KEYS = {"name", "description", "dt", "steps", "goal_tolerance", "dynamics", "projection_distance",
             "unicycle_mapping", "agents", "obstacles", "params", "preset", "faults", "robot", "length_unit",
             "movers", "nominal", "fleet"}
_AGENT_KEYS = {"start", "goal", "radius", "heading", "robot", "name"}  # name, fleet: the runtime's (fleet files)
_OBSTACLE_KEYS = {"center", "radius"}


def _vec(where: str, value: Any, d: int | None = None) -> Array:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"{where} must be a list of numbers. Got: {value!r}") from None
    if arr.ndim != 1 or (d is not None and arr.shape[0] != d):
        want = f"{d} numbers" if d is not None else "a flat list of numbers"
        raise ScenarioError(f"{where} must be {want}. Got: {value!r}")
    return arr


def _num(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where} must be a number. Got: {value!r}")
    return float(value)


def _check_keys(where: str, data: Mapping[str, Any], allowed: set[str]) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def from_mapping(data: Any, source: str = "scenario") -> Scenario:
    """Build a :class:`Scenario` from a parsed YAML mapping; every bad key or value is named."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{source}: a scenario must be a mapping. Got: {type(data).__name__}")
    _check_keys(source, data, _TOP_KEYS)
    name = str(data.get("name", Path(source).stem))
    agents = data.get("agents")
    if not isinstance(agents, list) or not agents:
        raise ScenarioError(f"{source}: 'agents' must be a non-empty list of {{start, goal, radius}}")
    starts, goals, radii, headings, robots = [], [], [], [], []
    d: int | None = None
    for i, a in enumerate(agents):
        where = f"{source}: agents[{i}]"
        if not isinstance(a, Mapping):
            raise ScenarioError(f"{where} must be a mapping with start, goal, radius")
        _check_keys(where, a, _AGENT_KEYS)
        for key in ("start", "goal", "radius"):
            if key not in a:
                raise ScenarioError(f"{where}: missing key {key!r}")
        s = _vec(f"{where}.start", a["start"], d)
        d = s.shape[0]
        starts.append(s)
        goals.append(_vec(f"{where}.goal", a["goal"], d))
        radii.append(_num(f"{where}.radius", a["radius"]))
        if "heading" in a:
            headings.append(_num(f"{where}.heading", a["heading"]))
        robots.append(a.get("robot", data.get("robot")))
    if headings and len(headings) != len(agents):
        raise ScenarioError(f"{source}: give a heading for every agent or for none")
    obstacles = data.get("obstacles") or []
    if not isinstance(obstacles, list):
        raise ScenarioError(f"{source}: 'obstacles' must be a list of {{center, radius}}")
    ox, orad = [], []
    for j, o in enumerate(obstacles):
        where = f"{source}: obstacles[{j}]"
        if not isinstance(o, Mapping):
            raise ScenarioError(f"{where} must be a mapping with center, radius")
        _check_keys(where, o, _OBSTACLE_KEYS)
        if "center" not in o or "radius" not in o:
            raise ScenarioError(f"{where}: needs both 'center' and 'radius'")
        ox.append(_vec(f"{where}.center", o["center"], d))
        orad.append(_num(f"{where}.radius", o["radius"]))
    params = data.get("params") or {}
    if not isinstance(params, Mapping):
        raise ScenarioError(f"{source}: 'params' must be a mapping of parameter names to values")
    steps = data.get("steps", 500)
    if isinstance(steps, bool) or not isinstance(steps, int):
        raise ScenarioError(f"{source}: steps must be a positive integer. Got: {steps!r}")
    tol = data.get("goal_tolerance")
    movers = data.get("movers") or []
    if not isinstance(movers, list):
        raise ScenarioError(f"{source}: 'movers' must be a list of {{start, radius, velocity | path, speed}}")
    if d is None:  # unreachable: agents is non-empty
        raise ScenarioError(f"{source}: no agents")
    return Scenario(
        name=name, starts=np.array(starts), goals=np.array(goals), radii=np.array(radii),
        obstacles_x=np.array(ox).reshape(-1, d), obstacles_r=np.array(orad),
        dt=_num(f"{source}: dt", data.get("dt", 0.05)), steps=steps,
        goal_tolerance=None if tol is None else _num(f"{source}: goal_tolerance", tol),
        dynamics=str(data.get("dynamics", "single_integrator")),
        projection_distance=_num(f"{source}: projection_distance", data.get("projection_distance", 0.05)),
        unicycle_mapping=str(data.get("unicycle_mapping", "exact")),
        headings=np.array(headings) if headings else None, params=dict(params),
        preset=None if data.get("preset") is None else str(data["preset"]),
        description=str(data.get("description", "")), faults=_faults(source, data.get("faults")),
        robot=robots if any(r is not None for r in robots) else None,
        length_unit=_num(f"{source}: length_unit", data.get("length_unit", 1.0)),
        movers=tuple(mover_from_mapping(f"{source}: movers[{k}]", m) for k, m in enumerate(movers)),
        nominal=data.get("nominal"),
    )


def _faults(source: str, value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ScenarioError(f"{source}: 'faults' must be a mapping (sensing_noise, delay, loss, ...)")
    return dict(value)


#: the largest scenario file read (a scenario of 100 000 agents is ≈ 10 MB of YAML)
MAX_YAML_BYTES = 64 * 1024 * 1024


class _StrictLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """YAML's safe loader (libyaml's when installed) that refuses a key given twice in one mapping."""

    def construct_mapping(self, node: Any, deep: bool = False) -> dict:
        seen: set = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if key in seen:
                raise ScenarioError(f"line {key_node.start_mark.line + 1}: the key {key!r} is given twice; keep one")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a YAML scenario file (UTF-8, at most :data:`MAX_YAML_BYTES`, no repeated keys)."""
    return from_mapping(read_yaml(path), source=str(path))


def read_yaml(path: str | Path, what: str = "scenario") -> Any:
    """The parsed YAML document of ``path`` (UTF-8, at most :data:`MAX_YAML_BYTES`, no repeated keys)."""
    p = Path(path)
    if p.is_dir():
        raise ScenarioError(f"{str(p)!r} is a folder; give a {what} file (.yaml)"
                            + (" or a built-in name" if what == "scenario" else ""))
    if not p.is_file():
        raise ScenarioError(f"{what} file not found: {str(p)!r}")
    size = p.stat().st_size
    if size > MAX_YAML_BYTES:
        raise ScenarioError(f"{p}: {size} bytes is more than the {MAX_YAML_BYTES} a {what} file may have")
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not UTF-8 text (byte {exc.start}); save the file as UTF-8") from None
    try:
        data = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a safe loader
    except ScenarioError as exc:
        raise ScenarioError(f"{p}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{p}: not valid YAML: {_one_line(exc)}") from None
    return data


def _one_line(exc: yaml.YAMLError) -> str:
    """A YAML error as one line: what is wrong and where (line, column), without the quoted source excerpt."""
    problem = getattr(exc, "problem", None) or getattr(exc, "context", None) or str(exc).splitlines()[0]
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return f"{problem}{where}"
