"""A fault model for the simulator: sensing noise, late and lost broadcasts, robots that die, agents that do not
cooperate.

What each agent *senses* (positions of neighbours and obstacles) and what it *receives* (its neighbours'
broadcast velocity and risk) go through a :class:`Channel`; its own state is exact.

* ``sensing_noise`` b [length]: every sensed centre is off by an error drawn uniformly in the ball of radius b,
  independently per observer, slot and step.  The controller must carry a margin of at least 2b on the radius
  sums (parameter ``margin``: observed distance ≥ r_i + r_j + 2b implies true distance ≥ r_i + r_j + b); the
  simulator refuses less.
* ``delay`` k [steps]: broadcasts arrive k steps late.  ``loss`` p: each broadcast is lost with probability p (for
  every receiver); the receivers keep the last one that arrived.  A sender silent for more than ``stale_after``
  steps counts as not broadcasting: it is sensed as an obstacle at rest — full responsibility, velocity 0, and it
  confines an agent beside it (``formulations.sense.confined``) — as the runtime's neighbour table makes a silent
  neighbour a static obstacle at its last position (its risk stays the last received).
* ``dropout`` {agent: step}: from that step on the agent stops (u = 0) and broadcasts nothing; the others still
  sense its disc.
* ``noncooperative`` {agent: behaviour}: the agent ignores the others — ``"straight"`` heads to its goal at
  ``noncooperative_speed``, ``"runaway"`` keeps its first velocity.  Controlled agents sense it as a moving
  obstacle: full responsibility (W = 1) and its true velocity in the CBF row and in the risk.

The fault model changes nothing when every field has its default (tests check it bit for bit).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ScenarioError
from .observation import ObservationBatch

__all__ = ["Faults", "Channel", "BEHAVIOURS"]

Array = NDArray[np.float64]

BEHAVIOURS = ("straight", "runaway")


@dataclass(frozen=True)
class Faults:
    """Faults of one run (see the module docstring); ``seed`` makes their random draws reproducible."""

    sensing_noise: float = 0.0
    delay: int = 0
    loss: float = 0.0
    stale_after: int = 10
    dropout: Mapping[int, int] = field(default_factory=dict)
    noncooperative: Mapping[int, str] = field(default_factory=dict)
    noncooperative_speed: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name, ok, want in (("sensing_noise", self.sensing_noise >= 0, ">= 0 [length]"),
                               ("loss", 0 <= self.loss < 1, "in [0, 1)"),
                               ("noncooperative_speed", self.noncooperative_speed > 0, "> 0 [length/s]")):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or not ok:
                raise ScenarioError(f"faults.{name} must be {want}. Got {value!r}")
        for name in ("delay", "stale_after", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ScenarioError(f"faults.{name} must be a non-negative integer. Got {value!r}")
        for agent, step in self.dropout.items():
            if not isinstance(agent, int) or not isinstance(step, int) or agent < 0 or step < 0:
                raise ScenarioError(
                    f"faults.dropout maps agent -> step (non-negative integers). Got {agent!r}: {step!r}")
        for agent, how in self.noncooperative.items():
            if not isinstance(agent, int) or agent < 0 or how not in BEHAVIOURS:
                raise ScenarioError(f"faults.noncooperative maps agent -> one of {BEHAVIOURS}. Got {agent!r}: {how!r}")

    @property
    def active(self) -> bool:
        return bool(self.sensing_noise or self.delay or self.loss or self.dropout or self.noncooperative)

    def to_dict(self) -> dict[str, Any]:
        return {"sensing_noise": self.sensing_noise, "delay": self.delay, "loss": self.loss,
                "stale_after": self.stale_after, "dropout": dict(self.dropout),
                "noncooperative": dict(self.noncooperative), "noncooperative_speed": self.noncooperative_speed,
                "seed": self.seed}

    @classmethod
    def scaled_mapping(cls, data: Mapping[str, Any], factor: float) -> dict[str, Any]:
        """A ``faults:`` mapping for lengths × ``factor``: the sensing noise [length] and the non-cooperative speed
        [length/s] — its default too, where an agent does not cooperate — scale; steps and probabilities do not."""
        out = dict(data)
        if out.get("noncooperative"):
            out.setdefault("noncooperative_speed", cls.noncooperative_speed)
        for key in ("sensing_noise", "noncooperative_speed"):
            if out.get(key) is not None:
                out[key] = out[key] * factor
        return out

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> Faults:
        """From a YAML ``faults:`` mapping (unknown keys are an error)."""
        names = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - names)
        if unknown:
            raise ScenarioError(f"faults: unknown key(s) {unknown}; allowed: {sorted(names)}")
        return cls(**dict(data))


class Channel:
    """The faults' state over a run of n agents: the broadcast history, what each receiver last got, the draws."""

    def __init__(self, faults: Faults, n: int, d: int) -> None:
        for agent in (*faults.dropout, *faults.noncooperative):
            if agent >= n:
                raise ScenarioError(f"faults name agent {agent}, but the scenario has {n} agents")
        self.f = faults
        self.rng = np.random.default_rng(faults.seed)
        self.history: list[tuple[Array, Array, NDArray[np.bool_], Array, Array]] = []  # broadcasts, oldest first
        self.received_u = np.zeros((n, d))
        self.received_risk = np.full(n, np.nan)
        self.received_waiting = np.zeros(n)  #: the senders' broadcast ``waiting``
        self.received_pressed = np.zeros(n, dtype=bool)  #: the senders' "pressed" flags (their last fallback)
        self.received_applied = np.zeros((n, d))  #: the velocities pressed senders applied
        self.age = np.zeros(n, dtype=np.int64)
        self.silent = np.zeros(n, dtype=bool)  #: senders silent for more than ``stale_after`` steps
        self.uncontrolled = np.zeros(n, dtype=bool)
        self.uncontrolled[list(faults.noncooperative)] = True
        self.first_u: Array | None = None
        self.applied = np.zeros((n, d))  #: the velocities applied at the last step (non-cooperative agents' true u)
        #: (x, what the simulator sensed at x): the observation of the state its last step made, which that step
        #: sensed for the waiting it sent — the next step reuses it instead of sensing again
        self.sensed: tuple[Array, Any] | None = None

    def dead(self, step: int) -> NDArray[np.bool_]:
        out = np.zeros(self.received_u.shape[0], dtype=bool)
        for agent, at in self.f.dropout.items():
            out[agent] = step >= at
        return out

    def receive(self, step: int) -> None:
        """What arrives at this step: the broadcast sent ``delay`` steps ago, unless lost or its sender is dead."""
        n = self.received_u.shape[0]
        arrived = np.zeros(n, dtype=bool)
        if len(self.history) > self.f.delay:
            u, risk, pressed, applied, waiting = self.history[-1 - self.f.delay]
            arrived = (self.rng.uniform(size=n) >= self.f.loss) & ~self.dead(step - self.f.delay)
            self.received_u[arrived], self.received_risk[arrived] = u[arrived], risk[arrived]
            self.received_pressed[arrived], self.received_applied[arrived] = pressed[arrived], applied[arrived]
            self.received_waiting[arrived] = waiting[arrived]
        self.age = np.where(arrived, 0, self.age + 1)
        self.silent = stale = self.age > self.f.stale_after
        self.received_u[stale], self.received_pressed[stale], self.received_waiting[stale] = 0.0, False, 0.0

    def senders(self, obs: ObservationBatch, agents: NDArray[np.int_], true_u: Array) -> ObservationBatch:
        """``obs`` with each sensed agent as the channel makes it: its received velocity, a non-cooperative one as
        a moving obstacle with its true velocity, a silent one as an obstacle at rest.  ``agents`` (N, K) the
        sensed agents' indices (−1: none), ``true_u`` (N, d) the velocities applied at the last step."""
        kn = agents.shape[1]
        slot = agents >= 0
        other_u, static = obs.other_u.copy(), obs.other_static.copy()
        idx = agents[slot]
        other_u[:, :kn][slot] = np.where(self.uncontrolled[idx, None], true_u[idx], self.received_u[idx])
        static[:, :kn][slot] = self.uncontrolled[idx] | self.silent[idx]
        return replace(obs, other_u=other_u, other_static=static)

    def observe(self, obs: ObservationBatch, agents: NDArray[np.int_], true_u: Array) -> ObservationBatch:
        """Each observation with the faults applied: noisy centres, the margin, received broadcasts, and the
        senders as :meth:`senders` makes them."""
        kn = agents.shape[1]
        slot = agents >= 0
        obs = self.senders(obs, agents, true_u)
        other_risk = obs.other_risk.copy()
        idx = agents[slot]
        other_risk[:, :kn][slot] = self.received_risk[idx]
        other_waiting = obs.waiting_array().copy()
        other_waiting[:, :kn][slot] = self.received_waiting[idx]
        other_x = obs.other_x
        b = self.f.sensing_noise
        if b > 0:
            n, k, d = other_x.shape
            e = self.rng.normal(size=(n, k, d))
            e *= (b * self.rng.uniform(size=(n, k, 1)) ** (1.0 / d)) / np.linalg.norm(e, axis=-1, keepdims=True)
            other_x = other_x + np.where(obs.mask[..., None], e, 0.0)
        return replace(obs, other_x=other_x, other_risk=other_risk, other_waiting=other_waiting)

    def override(self, u: Array, x: Array, goals: Array, step: int, dt: float) -> Array:
        """The commands actually applied: dead agents stop, non-cooperative agents follow their behaviour."""
        u = np.where(self.dead(step)[:, None], 0.0, u)  # a copy: the command record keeps what was asked
        v = self.f.noncooperative_speed
        for agent, how in self.f.noncooperative.items():
            e = goals[agent] - x[agent]
            dist = float(np.linalg.norm(e))
            straight = e / dist * min(v, dist / dt) if dist > 0 else np.zeros_like(e)
            if how == "runaway":
                if self.first_u is None:
                    self.first_u = np.zeros_like(u)
                if not self.first_u[agent].any():
                    self.first_u[agent] = e / dist * v if dist > 0 else 0.0
                straight = self.first_u[agent]
            u[agent] = straight
        self.applied = u
        return u

    def send(self, u_broadcast: Array, risk: Array, pressed: NDArray[np.bool_] | None = None,
             applied: Array | None = None, waiting: Array | None = None) -> None:
        """Every agent's broadcast of this step: velocity, risk, (with the velocity it applied) whether its
        command was a fallback (:func:`~deadlock_cbf.sensing.pressed_neighbours`), and its ``waiting``."""
        n = u_broadcast.shape[0]
        flags = np.zeros(n, dtype=bool) if pressed is None else np.asarray(pressed, dtype=bool).copy()
        applied = np.zeros_like(u_broadcast) if applied is None else np.asarray(applied, dtype=float).copy()
        wait = np.zeros(n) if waiting is None else np.asarray(waiting, dtype=float).copy()
        self.history.append((u_broadcast.copy(), np.asarray(risk, dtype=float).copy(), flags, applied, wait))
        del self.history[:-(self.f.delay + 1)]
