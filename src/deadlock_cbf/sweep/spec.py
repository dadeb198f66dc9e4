"""Sweep files: scenarios × methods × presets × parameter grids × seeded trials, expanded into pure tasks.

A sweep file (YAML) is one block or a list of blocks under ``runs:``; each block is a cross product::

    name: circles                       # optional, shown in the summary
    seed: 2026                          # root entropy of the seeded trials (default 0)
    save_trajectories: false            # also write each task's trajectory (trajectories/<id>.npz)
    runs:
      - scenarios:                      # built-ins (a class's N and density), files, with an optional scale
          - {builtin: circle-swap, agents: [4, 8, 12]}
          - {builtin: dense-crowd, agents: [20, 40], density: [0.1, 0.2]}
          - {file: examples/bounded_crowd.yaml, label: bounded crowd}
        methods: [adaptive, deadlock-resolution, clf-cbf, orca]   # orca: 2-D single integrators only
        presets: [roundabout]           # default: the library's default preset
        params: {clf_mode: track}       # fixed overrides on top of the preset (and the scenario's params:)
        grid: {gamma: [0.5, 1.0]}       # every combination of these values
        trials: 10                      # seeds drawn per task key from numpy's SeedSequence(seed) ...
        seeds: [1, 2, 3]                # ... or these seeds (those of `deadlock-cbf run --seed`); not both
        symmetric: true                 # also the unperturbed instance (seed none)
        steps: 1500                     # step budget (default the scenario's)
        stop_when_settled: true         # end a run once everyone is home or nothing moves (default true)
        free_flight: false              # also time each agent alone, for a delay ratio (default false)
        batch: 1                        # seeded trials of one case simulated together (simulate_many)

A task's seed depends only on what it is (scenario, size, density, scale, trial index and the root seed), never on
its place in the sweep or on the method, so every method meets the same instances and a task gives the same result
on any worker.  Every task can be rerun alone with ``deadlock-cbf run NAME --agents N --seed SEED``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DeadlockCBFError

__all__ = ["SweepError", "Task", "Sweep", "load_sweep", "parse_sweep"]

_TOP = {"name", "seed", "save_trajectories", "runs"}
_BLOCK = {"scenarios", "methods", "presets", "params", "grid", "trials", "seeds", "symmetric", "steps",
          "stop_when_settled", "free_flight", "batch"}
_SCENARIO = {"builtin", "file", "agents", "density", "scale", "dynamics", "label", "steps"}
#: the classes whose density (area or volume fraction) a sweep may set
DENSITY_CLASSES = ("dense-crowd",)


class SweepError(DeadlockCBFError):
    """A sweep file that cannot be run (the message names the entry and the fix)."""


@dataclass(frozen=True)
class Task:
    """One run: pure data, the same result wherever it runs.

    ``scenario``: the scenario entry (``builtin`` or ``file``, ``agents``, ``density``, ``scale``, ``dynamics``);
    ``seed``: None for the unperturbed instance; ``steps``: the budget (None: the scenario's); ``params``: the
    overrides on top of ``preset`` (None for a peer such as ORCA).
    """

    label: str
    scenario: Mapping[str, Any]
    method: str
    preset: str | None
    params: Mapping[str, Any]
    seed: int | None
    trial: int
    steps: int | None
    stop_when_settled: bool = True
    free_flight: bool = False
    batch: int = field(default=1, compare=False)
    base: str = field(default=".", compare=False)  # the folder a relative scenario file is read from
    family: str = field(default="", compare=False)  # the label without N: what a plot against N groups by

    @property
    def key(self) -> str:
        """Canonical JSON of everything that determines the result."""
        return json.dumps({"scenario": dict(self.scenario), "method": self.method, "preset": self.preset,
                           "params": dict(self.params), "seed": self.seed, "steps": self.steps,
                           "stop_when_settled": self.stop_when_settled, "free_flight": self.free_flight},
                          sort_keys=True, default=str)

    @property
    def id(self) -> str:
        """16 hex digits of the SHA-256 of :attr:`key` (the name of the task's result file)."""
        return hashlib.sha256(self.key.encode()).hexdigest()[:16]

    @property
    def case(self) -> tuple[Any, ...]:
        """What the seeded trials of one case share (they may run as one batch)."""
        return (self.label, json.dumps(dict(self.scenario), sort_keys=True), self.method, self.preset,
                json.dumps(dict(self.params), sort_keys=True, default=str), self.steps, self.stop_when_settled,
                self.free_flight)

    @property
    def variant(self) -> str:
        """The preset with its overrides, e.g. ``roundabout clf_mode=track`` (``peer`` for ORCA)."""
        if self.preset is None:
            return "peer"
        return " ".join([self.preset, *(f"{k}={v}" for k, v in sorted(self.params.items()))])


@dataclass(frozen=True)
class Sweep:
    name: str
    root_seed: int
    save_trajectories: bool
    tasks: tuple[Task, ...]
    text: str  # the file as read (kept beside the results: a rerun must be the same sweep)


def load_sweep(path: str | Path) -> Sweep:
    """Read and expand a sweep file (YAML); :class:`SweepError` with the file and entry on anything wrong."""
    import yaml

    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise SweepError(f"cannot read sweep file {str(p)!r}: {e.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark else ""
        raise SweepError(f"{p}{where}: not valid YAML ({getattr(e, 'problem', None) or e})") from None
    return parse_sweep(data, text=text, base=p.parent, where=str(p))


def parse_sweep(data: Any, text: str = "", base: Path | None = None, where: str = "sweep") -> Sweep:
    """Expand a parsed sweep mapping into tasks (``base``: the folder relative scenario files are read from)."""
    if not isinstance(data, dict):
        raise SweepError(f"{where}: a sweep file is a mapping (name, seed, runs: [...]). Got {type(data).__name__}")
    blocks = data.get("runs")
    top = {k: v for k, v in data.items() if k != "runs"}
    if blocks is None:  # one block written at the top level
        blocks = [{k: v for k, v in top.items() if k in _BLOCK}]
        top = {k: v for k, v in top.items() if k not in _BLOCK}
    _unknown(top, _TOP, where)
    if not isinstance(blocks, list) or not blocks:
        raise SweepError(f"{where}: runs must be a non-empty list of blocks")
    seed = _int(top.get("seed", 0), f"{where}: seed", lo=0)
    tasks: list[Task] = []
    for b, block in enumerate(blocks):
        tasks += _expand(block, seed, base or Path("."), f"{where}: runs[{b}]")
    ids: dict[str, Task] = {}
    for t in tasks:  # a task listed twice (overlapping blocks) runs once
        ids.setdefault(t.id, t)
    if not ids:
        raise SweepError(f"{where}: the sweep has no tasks (no scenario, method or trial)")
    save = top.get("save_trajectories", False)
    if not isinstance(save, bool):
        raise SweepError(f"{where}: save_trajectories must be true or false. Got {save!r}")
    return Sweep(name=str(top.get("name", "sweep")), root_seed=seed, save_trajectories=save,
                 tasks=tuple(ids.values()), text=text)


def _expand(block: Any, root: int, base: Path, where: str) -> list[Task]:
    from ..params import DEFAULT_PRESET, METHODS, PRESETS, Params

    if not isinstance(block, dict):
        raise SweepError(f"{where}: a block is a mapping (scenarios, methods, ...). Got {block!r}")
    _unknown(block, _BLOCK, where)
    methods = _list(block.get("methods", ["adaptive"]), f"{where}: methods")
    for m in methods:
        if m not in (*METHODS, "orca"):
            raise SweepError(f"{where}: unknown method {m!r}; choose from {[*METHODS, 'orca']}")
    presets = _list(block.get("presets", [DEFAULT_PRESET]), f"{where}: presets")
    for p in presets:
        if p not in PRESETS:
            raise SweepError(f"{where}: unknown preset {p!r}; choose from {sorted(PRESETS)}")
    fixed = block.get("params", {}) or {}
    grid = block.get("grid", {}) or {}
    if not isinstance(fixed, dict) or not isinstance(grid, dict):
        raise SweepError(f"{where}: params and grid are mappings of parameter names")
    names, values = list(grid), [_list(grid[k], f"{where}: grid.{k}") for k in grid]
    combos = [{**fixed, **dict(zip(names, vals))} for vals in itertools.product(*values)]
    for p in presets:  # every combination must be valid parameters now, not after hours of running
        for c in combos:
            try:
                Params.from_mapping(c, base=PRESETS[p])
            except DeadlockCBFError as e:
                raise SweepError(f"{where}: preset {p!r} with {c}: {e}") from None
    if "trials" in block and "seeds" in block:
        raise SweepError(f"{where}: give trials (seeds drawn from the sweep's seed) or seeds (a list), not both")
    trials = _int(block.get("trials", 0), f"{where}: trials", lo=0) if "seeds" not in block else 0
    seeds = [_int(s, f"{where}: seeds", lo=0) for s in _list(block.get("seeds", []), f"{where}: seeds")]
    symmetric = block.get("symmetric", not trials and not seeds)
    steps = None if block.get("steps") is None else _int(block["steps"], f"{where}: steps", lo=1)
    flags = {k: block.get(k, d) for k, d in (("stop_when_settled", True), ("free_flight", False))}
    for k, v in [*flags.items(), ("symmetric", symmetric)]:
        if not isinstance(v, bool):
            raise SweepError(f"{where}: {k} must be true or false. Got {v!r}")
    batch = _int(block.get("batch", 1), f"{where}: batch", lo=1)
    tasks = []
    for entry in _list(block.get("scenarios"), f"{where}: scenarios"):
        for sc in _scenario_entries(entry, base, where):
            label, family = sc.pop("label"), sc.pop("family")
            budget = sc.pop("steps", None) or steps
            dim_ok = _checked_orca(sc, base, where)  # builds the scenario once: a bad entry fails here, not in a worker
            trial_seeds: list[tuple[int | None, int]] = [(None, 0)] if symmetric else []
            trial_seeds += [(s, k + 1) for k, s in enumerate(seeds)]
            trial_seeds += [(_drawn_seed(root, sc, k), k + 1) for k in range(trials)]
            for method in methods:
                for preset_name, combo in (((None, {}),) if method == "orca" else
                                           [(p, c) for p in presets for c in combos]):
                    if method == "orca" and not dim_ok:
                        continue  # ORCA (RVO2) is 2-D single integrators only
                    tasks += [Task(label, sc, method, preset_name, combo, s, k, budget, batch=batch,
                                   base=str(base.resolve()), family=family, **flags)
                              for s, k in trial_seeds]
    return tasks


def _scenario_entries(entry: Any, base: Path, where: str) -> list[dict[str, Any]]:
    """One entry expanded over its lists of agents and densities, each with its label."""
    from ..builtins import BUILTINS

    if isinstance(entry, str):
        entry = {"builtin": entry} if entry in BUILTINS else {"file": entry}
    if not isinstance(entry, dict) or ("builtin" in entry) == ("file" in entry):
        raise SweepError(f"{where}: a scenario is {{builtin: NAME}} or {{file: PATH}} with optional agents, density, "
                         f"scale, dynamics, label, steps. Got {entry!r}")
    _unknown(entry, _SCENARIO, where)
    if "builtin" in entry and entry["builtin"] not in BUILTINS:
        raise SweepError(f"{where}: unknown built-in {entry['builtin']!r}; built-ins are: {', '.join(BUILTINS)}")
    if "file" in entry:
        path = Path(entry["file"])
        path = path if path.is_absolute() else base / path
        if not path.is_file():
            raise SweepError(f"{where}: scenario file {str(path)!r} does not exist")
        if "agents" in entry or "density" in entry:
            raise SweepError(f"{where}: agents and density apply to built-ins only ({entry['file']!r} is a file)")
    if "density" in entry and entry.get("builtin") not in DENSITY_CLASSES:
        raise SweepError(f"{where}: density applies to {', '.join(DENSITY_CLASSES)} only. Got it for "
                         f"{entry.get('builtin')!r}")
    agents = _list(entry.get("agents", [None]), f"{where}: agents")
    densities = _list(entry.get("density", [None]), f"{where}: density")
    out = []
    for n, rho in itertools.product(agents, densities):
        sc = {k: v for k, v in entry.items() if k not in ("agents", "density", "label")}
        if n is not None:
            sc["agents"] = _int(n, f"{where}: agents", lo=1)
        if rho is not None:
            if isinstance(rho, bool) or not isinstance(rho, (int, float)) or not 0 < rho < 0.6:
                raise SweepError(f"{where}: density must be an area fraction in (0, 0.6). Got {rho!r}")
            sc["density"] = float(rho)
        if "scale" in sc and (isinstance(sc["scale"], bool) or not isinstance(sc["scale"], (int, float))
                              or not sc["scale"] > 0):
            raise SweepError(f"{where}: scale must be a positive number. Got {sc['scale']!r}")
        if sc.get("dynamics") not in (None, "single_integrator", "unicycle"):
            raise SweepError(f"{where}: dynamics must be single_integrator or unicycle. Got {sc['dynamics']!r}")
        name = entry.get("label") or entry.get("builtin") or Path(entry["file"]).stem
        sc["family"] = name + (f" ({100 * rho:.0f} %)" if rho is not None else "")
        sc["label"] = name + (f" N={n}" if n is not None and ("label" not in entry or len(agents) > 1) else "") + (
            f" ({100 * rho:.0f} %)" if rho is not None else "")
        out.append(sc)
    return out


def _drawn_seed(root: int, scenario: Mapping[str, Any], trial: int) -> int:
    """The seed of trial ``trial`` of ``scenario``: SeedSequence(root) spawned on a hash of the scenario and the trial,
    independent of the method, the preset and the task's place in the sweep."""
    words = np.frombuffer(hashlib.sha256(json.dumps(dict(scenario), sort_keys=True).encode()).digest()[:8],
                          dtype=np.uint32)
    seq = np.random.SeedSequence(root, spawn_key=(*(int(w) for w in words), trial))
    return int(seq.generate_state(1, dtype=np.uint32)[0])


def _checked_orca(sc: Mapping[str, Any], base: Path, where: str) -> bool:
    """Build the entry once — which checks it (size, file, class) — and say whether ORCA can run it (2-D single
    integrators)."""
    from .tasks import build_scenario

    try:
        built = build_scenario(sc, None, base)
    except DeadlockCBFError as e:
        raise SweepError(f"{where}: scenario {dict(sc)}: {e}") from None
    return built.dim == 2 and built.dynamics == "single_integrator"


def _unknown(d: Mapping[str, Any], known: set[str], where: str) -> None:
    extra = sorted(set(d) - known)
    if extra:
        raise SweepError(f"{where}: unknown key(s) {extra}; known: {sorted(known)}")


def _list(v: Any, where: str) -> list[Any]:
    if v is None:
        raise SweepError(f"{where} is missing")
    return list(v) if isinstance(v, (list, tuple)) else [v]


def _int(v: Any, where: str, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
        raise SweepError(f"{where} must be an integer >= {lo}. Got {v!r}")
    return int(v)
