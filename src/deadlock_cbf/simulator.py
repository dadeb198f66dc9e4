"""The multi-agent simulator: a state dataclass and a pure ``step``; :func:`simulate` records a whole run.

Every step, each agent computes its own command from its own observation (what it senses, plus the risk its
neighbours broadcast), then the dynamics are integrated:

* single integrators: x⁺ = x + dt·u (with α·dt ≤ 1 this keeps h ≥ 0 exactly, since h is convex in x_i − x_j);
* unicycles (Section V-C): the controlled point is x = p + l(cos φ, sin φ); the single-integrator command maps to
  (v, ω_r) by the near-identity diffeomorphism — by default its exact discrete-time form for commands held over
  dt (:func:`unicycle_commands`), or the paper's Eq. 21 (``unicycle_mapping: paper``) — and the unicycle is
  integrated exactly along the arc.  The controller radius is the body radius + l, so keeping the controlled
  points apart keeps the bodies apart.
* rotations: 2D θ += dt·ω; Q ← Q exp(dt ω̂) (exact for constant ω).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import detour
from .checks import check_run_size, check_step_safety
from .controller import CommandBatch, Controller
from .detour import Detour
from .errors import ScenarioError
from .faults import Channel, Faults
from .limits import limit_rows
from .movers import movers_at
from .observation import ObservationBatch
from .rotation import initial_rotation
from .routing import warm_up as route_warm_up
from .safety_filter import SafetyFilter
from .scenarios import Scenario
from .sensing import IntArray, gather, pressed_neighbours, received_waiting, sensed
from .trajectory import Trajectory
from .unicycle import controlled_points, unicycle_commands
from .unicycle import unicycle_step as _unicycle_step
from .world import World

__all__ = ["SimState", "World", "controlled_points", "initial_state", "initial_poses", "step", "advance", "simulate",
           "simulate_many", "Trajectory"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SimState:
    """Joint state of all agents (agent axis first).

    Attributes:
        t: time [s].  x: controlled points (N, d).  Q: rotations (N, d, d).  theta: unwrapped 2D angles (N,)
        (None in 3D).  u_last: broadcast velocities (N, d) — the last applied ones in the paper formulation,
        their low-pass in the roundabout.  pose: unicycle poses (N, 3) = (p_x, p_y, φ) or None.
        u_applied: the last applied commands (N, d) (zero at t = 0).  vw: unicycles' last (v, ω) (N, 2) or None.
        pressed: agents whose last command was a fallback (N,) bool or None — they broadcast it (see
        :func:`~deadlock_cbf.sensing.pressed_neighbours`).  detour_clock: each agent's net time waiting (N,) [s]
        and detours its detour's route (N entries, or none at all): :mod:`deadlock_cbf.detour`.
    """

    t: float
    x: Array
    Q: Array
    theta: Array | None
    u_last: Array
    pose: Array | None = None
    u_applied: Array | None = None
    vw: Array | None = None
    pressed: NDArray[np.bool_] | None = None
    detour_clock: Array | None = None
    detours: tuple[Detour | None, ...] = ()


def initial_state(scenario: Scenario, controller: Controller) -> SimState:
    """State at t = 0: rotations at θ₀, zero last velocities, unicycles facing their goals unless given."""
    n, d = scenario.n_agents, scenario.dim
    theta0 = controller.formulation.initial_angle(controller.params)
    x = scenario.starts.astype(float).copy()
    pose = initial_poses(scenario)
    return SimState(
        t=0.0, x=x, Q=initial_rotation(theta0, d, n), theta=np.full(n, theta0) if d == 2 else None,
        u_last=np.zeros((n, d)), pose=pose, u_applied=np.zeros((n, d)),
        vw=None if pose is None else np.zeros((n, 2)), detour_clock=np.zeros(n),
    )


def initial_poses(scenario: Scenario) -> Array | None:
    """Unicycles' body poses (N, 3) = (p_x, p_y, φ) at t = 0, facing their goals unless headings are given (the
    scenario gives the controlled points; the body centre sits l behind); None for single integrators."""
    if scenario.dynamics != "unicycle":
        return None
    heading = scenario.headings
    if heading is None:
        e = scenario.goals - scenario.starts
        heading = np.arctan2(e[:, 1], e[:, 0])
    body = scenario.starts - scenario.projection_distance * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    return np.concatenate([body, heading[:, None]], axis=1)


def step(scenario: Scenario, state: SimState, controller: Controller) -> tuple[SimState, CommandBatch]:
    """Advance all agents by one step of ``scenario.dt``; returns the new state and the commands."""
    check_step_safety(scenario, controller.params)
    return advance(World.of([scenario], controller.params.route), state, controller)


def advance(world: World, state: SimState, controller: Controller, channel: Channel | None = None,
            step: int = 0) -> tuple[SimState, CommandBatch]:
    """Advance all agents of ``world`` by one step of ``world.dt``; returns the new state and the commands.

    With a fault ``channel`` (:mod:`deadlock_cbf.faults`), what agents sense and receive and the commands applied
    go through it; ``step`` is the step's index.
    """
    p = controller.params
    ahead = channel.sensed if channel is not None else None
    if ahead is not None and ahead[0] is state.x:  # sensed at the end of the step that made this state
        obs, nb, regather = ahead[1]
    else:
        obs, nb, regather = _sense(world, p.sensing_radius, state.t, state.x, state.Q, state.u_last, state.detours)
    waiting = controller.waiting(obs, validate=False) if channel is None else None  # what each broadcasts
    if waiting is not None:
        received_waiting(obs, nb, waiting)
    if channel is not None:
        channel.receive(step)
        obs = channel.observe(obs, nb, channel.applied)
    elif p.responsibility == "risk":  # each agent broadcasts its own risk, then every agent uses its neighbours'
        obs = regather(risk=controller.risk(obs), waiting=waiting)
    if channel is not None:  # "pressed" flags travel with the broadcasts (late, lost, stale)
        obs = pressed_neighbours(obs, nb, channel.received_pressed & ~channel.uncontrolled, channel.received_applied)
    elif state.pressed is not None and state.u_applied is not None:
        obs = pressed_neighbours(obs, nb, state.pressed, state.u_applied)
    dt = world.dt
    clock, detours = state.detour_clock, state.detours
    after = controller.detour_after if world.nominal is None else 0.0
    if after > 0.0:  # each agent's own waiting (what it broadcasts, without a fault channel) runs its clock
        own = waiting if waiting is not None else controller.waiting(obs, validate=False)
        if clock is None:
            clock = np.zeros(len(world.radii))
        clock, detours = detour.step(clock, detours, obs, own, world.goals, world.static_map, dt, after, p.gamma,
                                     p.stall_speed)
    if world.limits is not None:
        obs.limit_A, obs.limit_b = limit_rows(world.limits, world.dynamics, dt, u_prev=state.u_applied,
                                              pose=state.pose, vw_prev=state.vw,
                                              projection_distance=world.projection_distance,
                                              mapping=world.unicycle_mapping)
    if world.nominal is not None:
        u_ref = world.nominal(state.t, state.x, world.goals)
        cmd = SafetyFilter(p, solver=controller.solver).commands(obs, u_ref)
    else:
        cmd = controller.command_batch(obs, validate=False)
    if channel is not None:
        cmd.u = channel.override(cmd.u, state.x, world.goals, step, dt)
    Q = controller.next_rotation(state.Q, cmd, dt)
    theta = None
    if state.theta is not None:  # unwrapped angle: θ + the signed change of angle of Q
        turn = np.arctan2(Q[:, 1, 0], Q[:, 0, 0]) - np.arctan2(state.Q[:, 1, 0], state.Q[:, 0, 0])
        theta = state.theta + (turn + np.pi) % (2 * np.pi) - np.pi
    pose = vw = None
    if world.dynamics == "unicycle":
        if state.pose is None:
            raise ValueError("a unicycle state needs its poses (use initial_state)")
        vw = unicycle_commands(state.pose, cmd.u, world.projection_distance,
                               dt if world.unicycle_mapping == "exact" else None)
        pose = _unicycle_step(state.pose, vw, dt)
        x = controlled_points(pose, world.projection_distance)
    else:
        x = state.x + dt * cmd.u
    u_broadcast = controller.broadcast_velocity(state.u_last, cmd.u, dt)
    if channel is not None:
        soft = controller.formulation.soft_fallback
        sensed = _sense(world, p.sensing_radius, state.t + dt, x, Q, u_broadcast, detours)  # what each senses at t + dt
        channel.send(u_broadcast, cmd.risk, cmd.fallback if soft else None, cmd.u,  # waiting: silent senders confine
                     controller.waiting(channel.senders(sensed[0], sensed[1], cmd.u), validate=False))
        channel.sensed = (x, sensed)  # the next step's observation: sensed once
    return SimState(t=state.t + dt, x=x, Q=Q, theta=theta, u_last=u_broadcast, pose=pose, u_applied=cmd.u,
                    vw=vw, pressed=cmd.fallback.copy() if controller.formulation.soft_fallback else None,
                    detour_clock=clock, detours=detours), cmd


def _sense(world: World, sensing_radius: float | None, t: float, x: Array, Q: Array, u_last: Array,
           detours: tuple[Detour | None, ...] = ()
           ) -> tuple[ObservationBatch, IntArray, Callable[..., ObservationBatch]]:
    """Every agent's observation at time ``t`` [s] (no broadcast risk or waiting yet), the sensed neighbours'
    indices (N, K), and a function that gathers it anew with the broadcasts (``risk``, ``waiting``) it is given."""
    ox, orad, ou, ogroups = world.obstacles_at(t)
    nb, ob = sensed(x, world.radii, sensing_radius, ox, orad, world.groups, ogroups)
    args = (x, world.routed_goals(x, detours), world.radii, Q, u_last, nb, ob, ox, orad)

    def again(risk: Array | None = None, waiting: Array | None = None) -> ObservationBatch:
        return gather(*args, obstacle_u=ou, risk=risk, waiting=waiting)

    return again(), nb, again


def _settled(scenario: Scenario, xs: Array, k: int) -> bool:
    if k % 20:
        return False
    if np.all(np.linalg.norm(xs[k] - scenario.goals, axis=1) <= scenario.tolerance):
        return True
    if k < 100:
        return False
    moved = np.linalg.norm(xs[k - 100: k + 1] - xs[k], axis=-1).max(axis=0)
    return bool(np.all(moved <= 1e-3 * scenario.radii))


def simulate(
    scenario: Scenario,
    controller: Controller,
    steps: int | None = None,
    progress: Callable[[int], None] | None = None,
    stop_when_settled: bool = False,
    faults: Faults | None = None,
) -> Trajectory:
    """Run ``scenario`` for ``steps`` (default ``scenario.steps``) with ``controller`` and record everything.

    With ``stop_when_settled`` the run ends early once every agent is within the goal tolerance, or once no agent
    has moved more than 0.1 % of its radius over the last 100 steps (frozen); the record is then shorter.
    ``faults``: sensing noise, late or lost broadcasts, dropouts, non-cooperative agents (:mod:`deadlock_cbf.faults`).
    """
    settled = (lambda xs, k: _settled(scenario, xs, k)) if stop_when_settled else None
    return _record([scenario], controller, scenario.steps if steps is None else steps, progress, settled,
                   faults)[0]


def simulate_many(
    scenarios: Sequence[Scenario],
    controller: Controller,
    steps: int | None = None,
    progress: Callable[[int], None] | None = None,
    stop_when_settled: bool = False,
) -> list[Trajectory]:
    """Run independent scenarios together, as one batch of agents, with one ``controller``.

    Each scenario's agents sense only their own scenario, so every trajectory equals ``simulate(scenario)``
    exactly (tests check bit-for-bit equality); what the batch shares is the per-step overhead, which dominates
    small scenarios — e.g. the seeded trials of a sweep.  The scenarios must share dt, dimension and dynamics,
    and, without ``steps``, their number of steps.  Each trajectory's ``wall_time_s`` is its share (by agents)
    of the batch's wall time.  With ``stop_when_settled`` the batch ends once every one of its scenarios has
    settled (as in :func:`simulate`), so a trajectory may run on past its own settling.
    """
    if not scenarios:
        raise ScenarioError("simulate_many needs at least one scenario")
    if steps is None:
        counts = {sc.steps for sc in scenarios}
        if len(counts) > 1:
            raise ScenarioError(f"scenarios simulated together need one number of steps (got {sorted(counts)}); "
                                f"pass steps=")
        steps = scenarios[0].steps
    settled = None
    if stop_when_settled:
        ends = np.cumsum([0, *(sc.n_agents for sc in scenarios)])
        settled = lambda xs, k: all(_settled(sc, xs[:, a:b], k)  # noqa: E731
                                    for sc, a, b in zip(scenarios, ends[:-1], ends[1:]))
    return _record(list(scenarios), controller, steps, progress, settled)


def _record(scenarios: list[Scenario], controller: Controller, k: int, progress: Callable[[int], None] | None,
            settled: Callable[[Array, int], bool] | None, faults: Faults | None = None) -> list[Trajectory]:
    k = check_run_size(sum(sc.n_agents for sc in scenarios), scenarios[0].dim, k,
                       controller.params.sensing_radius)
    for sc in scenarios:
        check_step_safety(sc, controller.params)
    world = World.of(scenarios, controller.params.route)
    states = [initial_state(sc, controller) for sc in scenarios]
    state = states[0] if len(states) == 1 else SimState(
        t=0.0, x=np.concatenate([s.x for s in states]), Q=np.concatenate([s.Q for s in states]),
        theta=None if states[0].theta is None else np.concatenate([s.theta for s in states]),
        u_last=np.concatenate([s.u_last for s in states]),
        pose=None if states[0].pose is None else np.concatenate([s.pose for s in states]),
        u_applied=np.concatenate([s.u_applied for s in states]),
        vw=None if states[0].vw is None else np.concatenate([s.vw for s in states]),
        detour_clock=np.zeros(sum(sc.n_agents for sc in scenarios)))
    n, d = state.x.shape
    kr = d * (d - 1) // 2
    xs, Qs = np.empty((k + 1, n, d)), np.empty((k + 1, n, d, d))
    us, ub, om = np.empty((k, n, d)), np.empty((k, n, d)), np.empty((k, n, kr))
    delta, zeta, risk = np.empty((k, n)), np.empty((k, n)), np.empty((k, n))
    fb = np.zeros((k, n), dtype=bool)
    th = np.empty((k + 1, n)) if d == 2 else None
    pose = np.empty((k + 1, n, 3)) if world.dynamics == "unicycle" else None
    vw = np.empty((k, n, 2)) if pose is not None else None
    mx = np.empty((k + 1, len(world.movers), d)) if world.movers else None
    if mx is not None:
        mx[0] = movers_at(world.movers, 0.0, d)[0]
    xs[0], Qs[0] = state.x, state.Q
    if th is not None and state.theta is not None:
        th[0] = state.theta
    if pose is not None and state.pose is not None:
        pose[0] = state.pose
    if faults is not None and controller.params.margin < 2.0 * faults.sensing_noise:
        raise ScenarioError(
            f"faults.sensing_noise = {faults.sensing_noise:g} needs the barrier margin >= 2 × that bound; set params "
            f"margin = {2.0 * faults.sensing_noise:g} (it is {controller.params.margin:g})")
    channel = Channel(faults, n, d) if faults is not None and faults.active else None
    warm = time.perf_counter()
    if world.nominal is None:  # a user's nominal controller may keep state: never call it an extra time
        advance(world, state, controller)  # untimed warm-up: compiles the kernels on a cold cache (advance is pure)
    if controller.detour_after > 0.0:
        route_warm_up()  # and a detour's route query, which no first step calls
    warmup = time.perf_counter() - warm
    start = time.perf_counter()
    for i in range(k):
        ub[i] = state.u_last
        state, cmd = advance(world, state, controller, channel, i)
        xs[i + 1], Qs[i + 1], us[i], om[i] = state.x, state.Q, cmd.u, cmd.omega
        delta[i], zeta[i], risk[i], fb[i] = cmd.delta, cmd.zeta, cmd.risk, cmd.fallback
        if th is not None and state.theta is not None:
            th[i + 1] = state.theta
        if pose is not None and vw is not None and state.pose is not None and state.vw is not None:
            pose[i + 1], vw[i] = state.pose, state.vw
        if mx is not None:
            mx[i + 1] = movers_at(world.movers, state.t, d)[0]
        if progress is not None:
            progress(1)
        if settled is not None and settled(xs, i + 1):
            k = i + 1
            break
    wall = time.perf_counter() - start
    out = []
    lo = mlo = 0
    own = (lambda a: a) if len(scenarios) == 1 else np.ascontiguousarray  # a trajectory owns its arrays
    for sc in scenarios:
        g, mg = slice(lo, lo + sc.n_agents), slice(mlo, mlo + len(sc.movers))
        lo, mlo = lo + sc.n_agents, mlo + len(sc.movers)
        out.append(Trajectory(
            scenario=sc, method=controller.method, params=controller.params.to_dict(),
            t=world.dt * np.arange(k + 1, dtype=float), x=own(xs[: k + 1, g]), u=own(us[:k, g]),
            u_broadcast=own(ub[:k, g]), Q=own(Qs[: k + 1, g]), theta=None if th is None else own(th[: k + 1, g]),
            omega=own(om[:k, g]), delta=own(delta[:k, g]), zeta=own(zeta[:k, g]), risk=own(risk[:k, g]),
            fallback=own(fb[:k, g]), pose=None if pose is None else own(pose[: k + 1, g]),
            vw=None if vw is None else own(vw[:k, g]), wall_time_s=wall * sc.n_agents / n, warmup_s=warmup,
            faults=None if faults is None else faults.to_dict(),
            movers_x=None if mx is None else own(mx[: k + 1, mg]),
        ))
    return out
