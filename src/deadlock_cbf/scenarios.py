"""Scenarios: validated descriptions of a multi-agent run, built in or read from YAML (:mod:`.scenario_file`).

A YAML scenario (unknown keys are errors, the bad key named)::

    name: head-on
    dt: 0.05            # [s]
    steps: 500
    goal_tolerance: 0.5 # optional; default ¼ of the smallest radius
    dynamics: single_integrator   # or unicycle
    projection_distance: 0.05     # unicycles only: l of the near-identity diffeomorphism [length]
    unicycle_mapping: exact       # unicycles only: exact discrete-time NID (default) or paper (Eq. 21)
    agents:
      - {start: [-10, 0], goal: [10, 0], radius: 2.0}
      - {start: [10, 0], goal: [-10, 0], radius: 2.0}   # unicycles may add heading: [rad] (every agent or none)
    obstacles:
      - {center: [0, 6], radius: 1.0}
    params: {}          # overrides of controller parameters (names of deadlock_cbf.Params)
    preset: paper       # optional
    robot: rosbot2-pro  # optional robot profile (deadlock_cbf.robots), or per agent: {..., robot: NAME | {...}}
    length_unit: 0.1    # [m] per length unit of this file (profiles are in metres); default 1
    movers:             # optional agents the controller does not command (deadlock_cbf.movers)
      - {start: [-15, 3], radius: 1.0, velocity: [1.0, 0.0]}
      - {start: [0, -12], radius: 1.5, path: [[0, 12], [12, 12]], speed: 0.8, loop: true}
    nominal: {kind: proportional, gain: 1.0, speed: 2.0}   # optional: safety-filter mode (deadlock_cbf.nominal)
    faults: {sensing_noise: 0.02}                          # optional (deadlock_cbf.faults)

Trials (``perturbed(seed)``): the whole configuration (starts, goals, obstacles) is rotated about the origin by a
uniformly random rotation, then each start is jittered by a normal draw of standard deviation 1 % of the smallest
agent radius (re-drawn if it would make two discs overlap).  ``numpy.random.default_rng(seed)`` makes it
reproducible.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from .errors import ImpossibleTaskWarning, ScenarioError
from .limits import Limits
from .movers import Mover
from .params import DEFAULT_PRESET, Params, preset, scaled_params
from .robots import PROFILES, robots_of

__all__ = ["Scenario", "DYNAMICS", "MAPPINGS"]

Array = NDArray[np.float64]
DYNAMICS = ("single_integrator", "unicycle")
MAPPINGS = ("exact", "paper")


@dataclass(frozen=True)
class Scenario:
    """A multi-agent run: agents (start, goal, radius), static obstacles, time step and dynamics.

    Attributes:
        starts, goals: (N, d) [length].  radii: (N,) body radii [length].
        obstacles_x: (M, d) centres.  obstacles_r: (M,) radii.
        dt: step [s].  steps: number of steps.  goal_tolerance: arrival distance [length].
        dynamics: "single_integrator" or "unicycle" (2D only).
        projection_distance: l of the near-identity diffeomorphism (unicycles) [length].
        unicycle_mapping: "exact" (discrete-time exact NID, default) or "paper" (Eq. 21 held over dt).
        headings: (N,) initial unicycle headings [rad]; default: facing the goal.
        params: controller parameter overrides.  preset: parameter preset named by the scenario, or None.
        robot: the agents' robot profile (:mod:`deadlock_cbf.robots`; a name, a profile, or one per agent with
            None for an unlimited agent), or None.  length_unit: the scenario's unit of length [m] (profiles are
            in metres).  movers: agents the controller does not command (:mod:`deadlock_cbf.movers`).
        nominal: the nominal controller (:mod:`deadlock_cbf.nominal`): None for the CLF of the method, else a
            mapping ``{kind: proportional, gain, speed}`` or ``{kind: callable, function: "module:function"}``
            whose command the safety filter keeps safe.
    """

    name: str
    starts: Array
    goals: Array
    radii: Array
    obstacles_x: Array = field(default_factory=lambda: np.zeros((0, 2)))
    obstacles_r: Array = field(default_factory=lambda: np.zeros(0))
    dt: float = 0.05
    steps: int = 500
    goal_tolerance: float | None = None
    dynamics: str = "single_integrator"
    projection_distance: float = 0.05
    unicycle_mapping: str = "exact"
    headings: Array | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    preset: str | None = None
    description: str = ""
    faults: Mapping[str, Any] = field(default_factory=dict)  #: the fault model (:class:`deadlock_cbf.faults.Faults`)
    robot: Any = None
    length_unit: float = 1.0
    movers: tuple[Mover, ...] = ()
    nominal: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        for name in ("starts", "goals", "radii", "obstacles_x", "obstacles_r", "headings"):  # lists are welcome
            value = getattr(self, name)
            if value is None:
                continue
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise ScenarioError(f"{self.name}: {name} must be numbers. Got {value!r}") from None
            if name == "obstacles_x" and arr.size == 0:
                arr = arr.reshape(0, self.starts.shape[1] if self.starts.ndim == 2 else 2)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "movers", tuple(self.movers))
        self.validate()

    @property
    def n_agents(self) -> int:
        return int(self.starts.shape[0])

    @property
    def dim(self) -> int:
        return int(self.starts.shape[1])

    @property
    def tolerance(self) -> float:
        """Distance to goal at which an agent counts as arrived (default ¼ of the smallest radius)."""
        return self.goal_tolerance if self.goal_tolerance is not None else 0.25 * float(self.radii.min())

    def limits(self) -> Limits | None:
        """The agents' robot limits in the scenario's units, or None without a profile."""
        return None if self.robot is None else Limits.of(self.robot, self.length_unit)

    @property
    def control_radii(self) -> Array:
        """Radii the controller uses: body radius + l for unicycles (the controlled point is l ahead)."""
        return self.radii + (self.projection_distance if self.dynamics == "unicycle" else 0.0)

    def validate(self) -> None:
        """Raise :class:`ScenarioError` naming the first bad value."""
        s, g, r = self.starts, self.goals, self.radii
        if s.ndim != 2 or s.shape[0] < 1 or s.shape[1] not in (2, 3):
            raise ScenarioError(f"{self.name}: starts must be (N, d) with N >= 1 and d = 2 or 3 (planar or spatial "
                                f"agents). Got shape {s.shape}")
        n, d = s.shape
        if g.shape != (n, d) or r.shape != (n,):
            raise ScenarioError(f"{self.name}: goals must be {(n, d)} and radii {(n,)}. Got {g.shape}, {r.shape}")
        for label, arr in (("start", s), ("goal", g), ("radius", r), ("obstacle centre", self.obstacles_x),
                           ("obstacle radius", self.obstacles_r)):
            if not np.all(np.isfinite(arr)):
                raise ScenarioError(f"{self.name}: every {label} must be finite. Got {arr.tolist()}")
        if np.any(r <= 0):
            i = int(np.argmax(r <= 0))
            raise ScenarioError(f"{self.name}: agent {i} radius must be > 0. Got radius={r[i]}")
        if self.obstacles_x.ndim != 2 or (self.obstacles_x.shape[0] and self.obstacles_x.shape[1] != d):
            raise ScenarioError(f"{self.name}: obstacle centres must be (M, {d}). Got shape {self.obstacles_x.shape}")
        if self.obstacles_r.shape != (self.obstacles_x.shape[0],):
            raise ScenarioError(f"{self.name}: give one radius per obstacle centre: {self.obstacles_x.shape[0]} "
                                f"centres, radii of shape {self.obstacles_r.shape}")
        if np.any(self.obstacles_r <= 0):
            raise ScenarioError(f"{self.name}: obstacle radii must be > 0. Got {self.obstacles_r.tolist()}")
        if not (self.dt > 0 and np.isfinite(self.dt)):
            raise ScenarioError(f"{self.name}: dt must be > 0 [s]. Got dt={self.dt}")
        if isinstance(self.steps, bool) or not isinstance(self.steps, (int, np.integer)) or self.steps < 1:
            raise ScenarioError(f"{self.name}: steps must be a positive integer. Got steps={self.steps!r}")
        if self.goal_tolerance is not None and not (self.goal_tolerance > 0 and np.isfinite(self.goal_tolerance)):
            raise ScenarioError(f"{self.name}: goal_tolerance must be finite and > 0. Got {self.goal_tolerance}")
        if self.dynamics not in DYNAMICS:
            raise ScenarioError(f"{self.name}: dynamics must be one of {DYNAMICS}. Got {self.dynamics!r}")
        if self.dynamics == "unicycle" and d != 2:
            raise ScenarioError(f"{self.name}: unicycle dynamics need 2D agents. Got d={d}")
        if self.unicycle_mapping not in MAPPINGS:
            raise ScenarioError(
                f"{self.name}: unicycle_mapping must be one of {MAPPINGS}. Got {self.unicycle_mapping!r}")
        if not self.projection_distance > 0:
            raise ScenarioError(f"{self.name}: projection_distance must be > 0. Got {self.projection_distance}")
        if self.headings is not None and self.dynamics != "unicycle":
            raise ScenarioError(f"{self.name}: headings only apply to unicycle dynamics (dynamics: unicycle); "
                                f"remove them or change the dynamics")
        if self.headings is not None and self.headings.shape != (n,):
            raise ScenarioError(f"{self.name}: headings must have one entry per agent ({n})")
        if self.headings is not None and not np.all(np.isfinite(self.headings)):
            i = int(np.flatnonzero(~np.isfinite(self.headings))[0])
            raise ScenarioError(f"{self.name}: heading of agent {i} must be finite. Got {self.headings[i]!r}")
        if self.preset is not None:
            preset(self.preset)
        object.__setattr__(self, "robot", robots_of(self.name, self.robot, n, self.dynamics, self.dt,
                                                    self.length_unit))
        for k, m in enumerate(self.movers):
            if not isinstance(m, Mover) or m.start.shape != (d,):
                raise ScenarioError(f"{self.name}: movers[{k}] must be a deadlock_cbf.movers.Mover in {d}D")
        if self.nominal is not None:
            from .nominal import nominal_from

            nominal_from(self.nominal, self.name)
        if self.faults:
            from .faults import Faults

            Faults.from_mapping(self.faults)
        try:
            Params.from_mapping(self.params)
        except ValueError as exc:
            raise ScenarioError(f"{self.name}: params: {exc}") from None
        self._check_overlap(self.starts, "start")  # raises
        found = self._check_overlap(self.goals, "goal") or self._check_reachable()
        if found:
            warnings.warn(f"{self.name}: {found}, so not every agent can arrive (the run stays safe)",
                          ImpossibleTaskWarning, stacklevel=3)

    def _check_reachable(self) -> str:
        """A 2-D agent whose goal the static obstacles seal off from its start (every way narrower than its disc,
        :mod:`deadlock_cbf.reachability`), returned as text; "" if none (or the map is too large to check)."""
        if self.starts.shape[1] != 2 or len(self.obstacles_r) == 0:
            return ""
        from .reachability import unreachable_goals

        margin = float(self.params.get("margin", 0.0) or 0.0)
        bad = unreachable_goals(self.starts, self.goals, self.control_radii + margin, self.obstacles_x,
                                self.obstacles_r)
        if bad is None or len(bad) == 0:
            return ""
        i = int(bad[0])
        return (f"the obstacles seal agent {i}'s goal {self.goals[i].tolist()} off from its start — every way in is "
                f"narrower than its disc of radius {self.control_radii[i] + margin:g} ({len(bad)} "
                f"agent{'s' if len(bad) > 1 else ''} in all; move the goal or widen a gap)")

    def _check_overlap(self, points: Array, where: str) -> str:
        """Overlapping discs at ``points`` (starts: an error; goals: returned), found by the grid search: O(N·k)
        memory, not all pairs."""
        from .spatial import within_reach

        rc, s = self.control_radii, np.ascontiguousarray(points, dtype=float)
        for centres, radii, self_search in ((s, rc, True), (self.obstacles_x, self.obstacles_r, False)):
            if centres.shape[0] == 0 or (self_search and self.n_agents < 2):
                continue
            near = within_reach(s, np.ascontiguousarray(centres, dtype=float), np.asarray(radii, dtype=float),
                                float(rc.max()), self_search)  # a superset of the overlapping pairs
            i_idx = np.repeat(np.arange(s.shape[0]), near.shape[1])
            j_idx = near.ravel()
            keep = j_idx >= 0
            i_idx, j_idx = i_idx[keep], j_idx[keep]
            gap = np.linalg.norm(s[i_idx] - centres[j_idx], axis=-1) - (rc[i_idx] + radii[j_idx])
            if gap.size and gap.min() < 0:
                k = int(np.argmin(gap))
                i, j = int(i_idx[k]), int(j_idx[k])
                if self_search:
                    i, j = min(i, j), max(i, j)
                    msg = (f"agents {i} and {j} overlap at the {where} (h < 0): distance "
                           f"{np.linalg.norm(s[i] - s[j]):.6g} < r_i + r_j = {rc[i] + rc[j]:.6g}")
                else:
                    msg = f"agent {i} overlaps obstacle {j} at the {where} (h < 0)"
                if where == "start":
                    raise ScenarioError(f"{self.name}: {msg}; move them apart")
                return msg
        return ""

    def perturbed(self, seed: int | None) -> Scenario:
        """A seeded trial: random rotation of the configuration and a small jitter of each start."""
        if seed is None:
            return self
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ScenarioError(f"seed must be a non-negative integer (or None for the exact scenario). Got {seed!r}")
        rng = np.random.default_rng(seed)
        if self.dim == 2:
            a = rng.uniform(0.0, 2.0 * np.pi)
            R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        elif self.dim == 3:
            R = Rotation.random(random_state=rng).as_matrix()
        else:
            R = np.linalg.qr(rng.standard_normal((self.dim, self.dim)))[0]
        sigma = 0.01 * float(self.radii.min())
        headings = None
        if self.dim == 2 and self.headings is not None:
            headings = self.headings + np.arctan2(R[1, 0], R[0, 0])
        base = dataclasses.replace(
            self, starts=self.starts @ R.T, goals=self.goals @ R.T,
            obstacles_x=self.obstacles_x @ R.T if self.obstacles_x.shape[0] else self.obstacles_x,
            headings=headings, movers=tuple(m.transformed(R) for m in self.movers),
        )
        for _ in range(100):
            try:
                return dataclasses.replace(base, starts=base.starts + sigma * rng.standard_normal(base.starts.shape))
            except ScenarioError:
                continue
        return base

    def scaled(self, factor: float) -> Scenario:
        """The same scenario with every length multiplied by ``factor`` (e.g. 0.1: the authors' units -> metres).

        Lengths in the scenario's own settings scale too: its parameter overrides by the unit of each
        (:func:`deadlock_cbf.params.scaled_params`, for the formulation its params or its preset name, else the
        default's), the fault model's sensing noise and non-cooperative speed, a proportional nominal's speed. Not
        scaled: a preset's defaults (the roundabout's are scale-free; the paper's are the authors' ×10 units), a
        callable nominal, robot profiles (in metres: ``length_unit`` is divided by ``factor`` instead).
        """
        if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not (0 < factor < np.inf):
            raise ScenarioError(f"{self.name}: a scale factor must be a finite number > 0. Got {factor!r}")
        from .faults import Faults  # imported where used, as in validate()
        from .nominal import scaled_nominal

        factor = float(factor)
        tol = None if self.goal_tolerance is None else self.goal_tolerance * factor
        formulation = self.params.get("formulation") or self.preset or DEFAULT_PRESET
        return dataclasses.replace(
            self, starts=self.starts * factor, goals=self.goals * factor, radii=self.radii * factor,
            obstacles_x=self.obstacles_x * factor, obstacles_r=self.obstacles_r * factor, goal_tolerance=tol,
            projection_distance=self.projection_distance * factor, length_unit=self.length_unit / factor,
            movers=tuple(m.transformed(np.eye(self.dim), factor) for m in self.movers),
            params=scaled_params(self.params, factor, formulation),
            faults=Faults.scaled_mapping(self.faults, factor),
            nominal=scaled_nominal(self.nominal, factor),
        )

    def to_mapping(self) -> dict[str, Any]:
        """The scenario as a YAML-ready mapping (round-trips through :func:`from_mapping`)."""
        out: dict[str, Any] = {
            "name": self.name, "dt": self.dt, "steps": int(self.steps), "dynamics": self.dynamics,
            "agents": [
                {"start": s.tolist(), "goal": g.tolist(), "radius": float(r)}
                for s, g, r in zip(self.starts, self.goals, self.radii)
            ],
            "obstacles": [{"center": c.tolist(), "radius": float(r)}
                          for c, r in zip(self.obstacles_x, self.obstacles_r)],
            "params": dict(self.params),
        }
        if self.goal_tolerance is not None:
            out["goal_tolerance"] = self.goal_tolerance
        if self.dynamics == "unicycle":
            out["projection_distance"] = self.projection_distance
            out["unicycle_mapping"] = self.unicycle_mapping
            if self.headings is not None:
                for a, h in zip(out["agents"], self.headings):
                    a["heading"] = float(h)
        if self.preset is not None:
            out["preset"] = self.preset
        if self.faults:
            out["faults"] = dict(self.faults)
        if self.description:
            out["description"] = self.description
        if self.robot is not None:
            for a, prof in zip(out["agents"], self.robot):
                if prof is not None:
                    a["robot"] = prof.name if PROFILES.get(prof.name) == prof else prof.to_dict()
        if self.length_unit != 1.0:
            out["length_unit"] = self.length_unit
        if self.movers:
            out["movers"] = [m.to_mapping() for m in self.movers]
        if self.nominal is not None:
            out["nominal"] = dict(self.nominal)
        return out
