"""The library's default formulation: a decentralized "roundabout" built from the paper's pieces.

The exact formulation of the paper does not resolve its own benchmark (reference.md §5: the virtual goal spins onto
the agent, multi-neighbour wedges are invisible to the pairwise D_ij, ζ chatters).  This formulation keeps the
paper's structure — one CLF-CBF QP per agent over z = [u, ω, δ], a rotated CLF blended by an indicator ζ_i of a
CBF-inspired risk, hard CBF rows — and changes the pieces that fail (docs/formulation.md gives the reasons and
the evidence):

* virtual goal rotated about the proximity-weighted centroid x̄_i of what agent i senses, by an angle θ_i ≥ 0 of
  one common sense (every agent turns the same way: one roundabout, no pairwise dilemmas):
      V_q = ‖x − ĝ‖² / r_i,  ĝ = x̄ + Qᵀ(g − x̄),  x̄ = Σ_j w_j x_j / Σ_j w_j,  w_j = exp(−max(h_ij/(r_i+r_j)², 0));
  this is the paper's V(Q(x − c) + c) (Eq. 11) with c = x̄; dividing V and V_q by r_i and weighting ω by
  q r_i² makes the QP scale-free (lengths × s give the same motion × s, see the scale-invariance test);
* θ_i is a bounded angle: 0 ≤ θ ≤ θ_cap by a CBF on the rotation state (ω ≤ κ(θ_cap − θ), −ω ≤ κθ),
  |ω| ≤ ω_max, with a restoring nominal rate in the cost q r_i²(ω − ω_nom)², ω_nom = k_θ(ζ θ_cap − θ);
  the virtual goal can no longer spin onto the agent (mechanism 1);
* speed bound: ‖u‖∞ ≤ κ_u γ max(‖x_i − g_i‖, r_i) — the CLF-QP's min-norm-plus-slack trade-off otherwise commands
  bursts of several times the nominal speed when the CLF gradient is nearly tangent to an active CBF;
* wedge escape: θ_cap = θ_b + s_i(θ_esc − θ_b), s_i = exp(−(‖ū_i‖/(ν γ r_i))²) · gate — an agent that stalls
  away from its goal may turn its goal further (up to θ_esc), which backs it out of a jam; θ_b = θ_max, or with
  ``theta_queue`` (2D; θ_q = π/3, None off) θ_b = θ_q + (θ_max − θ_q) o_i where the agent is confined, o_i how fast the
  agents ahead come towards it (module ``sense``, :func:`approaching`): in a passage a queue turns its goals less;
* give way: agent i broadcasts how much it waits — makes no progress towards its goal while away from it,
      waiting_i = exp(−(max(ū_iᵀe_i, 0)/(ν γ ρ_i))²) · (1 − exp(−‖x_i − g_i‖²/(κ_w r_i)²)),
  e_i = (g_i − x_i)/‖g_i − x_i‖, ρ_i = max(r_i, κ_p min(‖x_i − g_i‖, 2u_max/γ)) its pace in the open and ρ_i = r_i
  where it is confined (an obstacle at rest within CONFINED radii: a queue at a gap advances one at a time)
  (an agent sliding to and fro along a wall or circling a jam waits as much as one standing still) — and an agent
  at its goal reopens its gate for a waiting neighbour, gate_i ← max(gate_i, max_{j agent} w_ij waiting_j): it turns
  its goal and makes room instead of holding its place while a neighbour is wedged against it (dense crowds);
  and it moves the goal it steers to away from them, ĝ_i = g_i + ROOM r_i (1 − gate_i⁰) p_i / max(1, ‖p_i‖),
  p_i = Σ_{j agent} w_ij waiting_j (x_i − x_j)/‖x_i − x_j‖, gate_i⁰ its own gate: at most ROOM radii, only near its
  goal, back as soon as they stop waiting (the CLF, the speed bound and the 3D axis read ĝ_i; not ``clf-cbf``);
* yield (a frozen pair passes one at a time): every agent orders its neighbours by one common order, π(x) = cᵀx for
  a fixed unit vector c (PRIORITY), which each computes from sensed positions alone; an agent that waits itself
  backs away from the waiting agents ahead of it, ĝ_i ← ĝ_i + Y_i (x_i + ROOM r_i q̂_i − ĝ_i),
  Y_i = (waiting_i⁰ · max_{j ahead} w_ij waiting_j)^YIELD, waiting_i⁰ its own read with ρ_i = r_i (frozen),
  q_i = Σ_{j ahead} w_ij waiting_j (x_i − x_j)/‖x_i − x_j‖:
  of two agents frozen face to face in a one-agent gap exactly one backs off, and backing away from x_j raises
  π(x_j) − π(x_i) further, so the order it acted on holds while it acts (not ``clf-cbf``);
* obstacles only where stalled: the proximity that switches the resolution on is w_i = max(max_{j agent} w_j,
  s_i · max_{j obstacle} w_j) — beside a wall an agent that moves slides towards its goal as plain CLF-CBF does
  (turning its goal along the wall drove agents away from gaps), and it turns only where it stalls;
* turning sense (2D, module ``sense``): θ is signed and σ_i θ ∈ [0, θ_cap] for a sense σ_i = ±1 — the common
  sense +1 among agents (the roundabout); where the obstacles lead, the side that turns the goal away from the
  obstacles' weighted centroid x̄_obs, σ_i = sign((g − x) × (x̄_obs − x)) — round a convex corner into a gap rather
  than along the wall.  They lead only where they close the way: stalled at an obstacle ahead (s_i max_{o ahead}
  w_o > max_agent w_j) or at a parked agent whose common-sense side an obstacle closes — never for a wall beside an
  agent whose way ahead is open (a corridor's lanes).  An open rotation keeps its sign unless that side is clear
  (|sin ∠(g − x, x̄_obs − x)| > SIDE_SWITCH).  In 3D the common sense about n_i;
* keep right where confined (2D, module ``sense``): within CONFINED radii of an obstacle at rest, ĝ_i is turned
  clockwise about x_i by φ_i = KEEP_RIGHT max_{j ahead} w_j^{1/λ} o_j, o_j how fast agent j comes towards i — two
  streams in a passage take their lanes before they meet (not ``clf-cbf``);
* risk, scale-free and N-free (the worst neighbour, not the mean):
      R_i = max_j −(ḣ_ij + α h_ij) / (r_i + r_j)²,  ḣ_ij = ∇h_ijᵀ(ū_i − ū_j),
  with ū the broadcast velocity low-pass filtered with time constant τ (less chatter, mechanism 3);
* ``adaptive``: ζ_i = σ(t(R_i − c)) · ω_i · gate, ω_i = max_j w_j^{1/λ} (3D), ω_i = max(w, waiting_i w^{1/λ}),
  w = max_j w_j (2D), with w_j as above, λ the activation range, waiting_i the agent's own broadcast (give way) and
  gate = 1 − exp(−‖x_i − g_i‖² / (κ_g r_i)²): the risk switches the resolution on only near a neighbour — from
  the wide range w^{1/λ} only for an agent that waits, at contact range otherwise — and agents already at a crowded
  goal stop circulating;
* ``deadlock-resolution`` (always on, no risk switch): ζ_i = max_j w_j · gate, the analogue of the ψ(h) that weights
  Reis's auxiliary CBF;  ``clf-cbf``: ζ = 0;
* only where it waits (3D): both ζ_i times the agent's own broadcast waiting_i (give way, above) — in 3D two agents
  that meet at speed pass each other under the CBFs alone (a circle of ways round); the rotation opened during such
  a pass drove agents off their goals (the 3D crowd up to 1.4× plain CLF-CBF's time); an agent that slows below
  its pace, as in a swap's jam, waits and turns its goal;
* no auxiliary D-CBF: the common turning sense clears pairwise and multi-neighbour wedges alike (mechanism 2);
* ``clf_mode: track`` (optional): the CLF row leaves the QP and its own optimum z* = argmin ½zᵀHz + fᵀz s.t. the
  CLF row alone (closed form) becomes a nominal command that the cost tracks, ‖u − u*‖² + q r²(ω − ω*)²: the
  barrier rows then filter a command that varies smoothly, instead of trading the CLF slack against ‖u‖ — whose
  optimum jumps for one step along a direction that an inactive barrier row opens (up to the speed bound), the
  step-scale zig-zag.  Smooth by construction; slower where agents must slide around each other.

In 3D the rotation is about one axis per agent, n_i = the component of e_z normal to the goal direction
(e_x when the goal direction is within ~17° of vertical), so that the turning sense is "to the left" as in 2D.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - before any compiled function: the cache's locators
    kernel,
)
from ..equations.barrier import barrier_rate, other_rate, pair_barrier
from ..equations.clf import goal_clf, rotated_clf
from ..equations.risk import indicator, responsibility, risk_term
from ..equations.rows import box_rows, cbf_row, cleared, clf_row, cost, track_clf
from ..equations.so import axis_rotation, rotation_angle, turn_axis
from .base import METHOD_CODE, Array, Formulation
from .give_way import ROOM, YIELD, _gate, _pace, _priority, _stall, _waits
from .sense import _proximity, approaching, confined, keep_right, moving, obstacles_lead, turning_sense

if TYPE_CHECKING:
    from ..params import Params

__all__ = ["RoundaboutGains", "FORMULATION", "rows", "risk", "waiting", "N_EXTRA"]


def N_EXTRA(d: int) -> int:  # noqa: N802 - a constant of the layout, by dimension
    """Rows after the input bounds: 4 on the rotation state (|ω| ≤ ω_max, 0 ≤ θ ≤ θ_cap), 2d on the speed."""
    return 4 + 2 * d


class RoundaboutGains(NamedTuple):
    """The values the roundabout kernel reads (symbols and units: :data:`deadlock_cbf.params.PARAM_DOCS`)."""

    method: int  #: 0 clf-cbf, 1 deadlock-resolution, 2 adaptive
    omega_c: float
    scalar_rate: bool
    u_max: float  #: ≤ 0: unbounded
    by_risk: bool
    margin: float  #: m, added to every radius sum
    gamma: float
    alpha: float
    p: float
    q: float
    c: float
    steepness: float
    theta_max: float
    theta_queue: float  #: min(θ_q, θ_max) (θ_max where the parameter is None: the rule is off)
    omega_max: float
    k_theta: float
    kappa_theta: float
    goal_gate: float
    wait_gate: float
    wait_pace: float
    escape_angle: float
    stall_speed: float
    activation_range: float
    speed_factor: float
    track: bool  #: clf_mode "track"
    alpha_robot: float  #: cap on α for an agent with robot limit rows and for its rows against moving obstacles


@njit(cache=True, inline="always")
def _neighbors(g, obs, i, alpha, hs, grads, rates, centroid, away, push, yv):
    """Barrier terms into hs (K,), grads (K, d), each sensed row's CBF rate (agent i's rate ``alpha``, or
    :func:`_pair_rate`) into rates (K,); Σ_j w_j x_j into centroid (d,), Σ_{j obstacle} w_j (x_j − x_i) into
    away (d,), Σ_{j agent} w_j waiting_j (x_i − x_j)/‖x_i − x_j‖ into push (d,) and the same sum over the agents
    ahead of i in the common order (π(x_j) > π(x_i)) into yv (d,).

    Returns (R_i = max_j −(ḣ_ij + α h_ij)/(r_i + r_j)², number sensed, max_j w_j over agents, Σ_j w_j, max_j w_j over
    obstacles, max_{j agent} w_j waiting_j, the same max over the agents ahead) with the proximity weight
    w_j = exp(−max(h_ij/(r_i + r_j)², 0)).
    """
    xi, ri = obs.x[i], obs.radius[i]
    worst = -np.inf
    count = 0
    w_agents = 0.0
    w_obstacles = 0.0
    w_waiting = 0.0
    wsum = 0.0
    centroid[:] = 0.0
    away[:] = 0.0
    push[:] = 0.0
    yv[:] = 0.0
    w_yield = 0.0
    pri = _priority(xi)
    for j in range(obs.other_x.shape[1]):
        rsum = ri + obs.other_radius[i, j] + g.margin
        hs[j] = pair_barrier(g, xi, obs.other_x[i, j], rsum, grads[j])
        if not obs.mask[i, j]:
            continue
        count += 1
        hdot = barrier_rate(grads[j], obs.u_last[i], obs.other_u[i, j])
        rates[j] = _pair_rate(g, obs, i, j, alpha)
        worst = max(worst, risk_term(hdot, hs[j], rates[j]) / (rsum * rsum))
        w = _proximity(hs[j], rsum)
        if obs.other_static[i, j]:
            w_obstacles = max(w_obstacles, w)
            for a in range(xi.shape[0]):
                away[a] += w * (obs.other_x[i, j, a] - xi[a])
        else:
            w_agents = max(w_agents, w)
            ww = w * obs.other_waiting[i, j]
            w_waiting = max(w_waiting, ww)
            dist = np.sqrt(max(hs[j] + rsum * rsum, 1e-300))  # ‖x_i − x_j‖
            ahead = _priority(obs.other_x[i, j]) > pri
            if ahead:
                w_yield = max(w_yield, ww)
            for a in range(xi.shape[0]):
                term = ww * (xi[a] - obs.other_x[i, j, a]) / dist
                push[a] += term
                if ahead:
                    yv[a] += term
        wsum += w
        for a in range(xi.shape[0]):
            centroid[a] += w * obs.other_x[i, j, a]
    return worst, count, w_agents, wsum, w_obstacles, w_waiting, w_yield


@njit(cache=True, inline="always")
def _pair_rate(g, obs, i, j, alpha):
    """The CBF rate of agent i's row against sensed other j: at most α_r against a moving obstacle (a mover, a robot
    that does not cooperate, a pressed neighbour: it makes no room), else agent i's own rate ``alpha``."""
    return min(alpha, g.alpha_robot) if obs.other_static[i, j] and moving(obs, i, j) else alpha


@njit(cache=True, inline="always")
def _alpha(g, obs, i):
    """The CBF rate of agent i: at most α_r where it has robot limit rows (a profile: it brakes within its limits),
    else α."""
    for r in range(obs.limit_A.shape[1]):
        for c in range(obs.limit_A.shape[2]):
            if obs.limit_A[i, r, c] != 0.0:
                return min(g.alpha, g.alpha_robot)
    return g.alpha


@njit(cache=True)
def risk(g, obs, i):
    """The scale-free worst-neighbour risk R_i (what agent i broadcasts)."""
    K, d = obs.other_x.shape[1], obs.x.shape[1]
    return _neighbors(g, obs, i, _alpha(g, obs, i), np.empty(K), np.empty((K, d)), np.empty(K), np.empty(d),
                      np.empty(d), np.empty(d), np.empty(d))[0]


@njit(cache=True)
def rows(g, obs, i, qp):
    """Agent i's roundabout QP into row i of ``qp`` (module docstring)."""
    d, K, k = obs.x.shape[1], obs.other_x.shape[1], qp.A.shape[2] - obs.x.shape[1] - 1
    A, b, present = cleared(qp, i)
    buf = np.empty(K * (d + 2) + d * (k + 11) + k + d * d)
    hs, grads, rates = buf[:K], buf[K:K * (d + 1)].reshape((K, d)), buf[K * (d + 1):K * (d + 2)]
    o = K * (d + 2)
    centroid, a, work = buf[o:o + d], buf[o + d:o + 2 * d], buf[o + 2 * d:o + 6 * d]
    ctr, away = buf[o + 6 * d:o + 7 * d], buf[o + 7 * d:o + 8 * d]
    dga = buf[o + 8 * d:o + d * (k + 8)].reshape((d, k))
    o += d * (k + 8)
    dvq, Qi = buf[o:o + k], buf[o + k:o + k + d * d].reshape((d, d))
    o += k + d * d
    push, gi, yv = buf[o:o + d], buf[o + d:o + 2 * d], buf[o + 2 * d:o + 3 * d]
    xi, ri = obs.x[i], obs.radius[i]
    alpha = _alpha(g, obs, i)
    R, count, w_agents, wsum, w_obstacles, w_waiting, w_yield = _neighbors(g, obs, i, alpha, hs, grads, rates,
                                                                           centroid, away, push, yv)
    own = _gate(goal_clf(xi, obs.goal[i]), ri, g.goal_gate)
    gate = max(own, w_waiting)  # give way: a waiting neighbour close by reopens the gate
    pn = 0.0
    for c in range(d):
        pn += push[c] * push[c]
    room = ROOM * ri * (1.0 - own) / max(1.0, np.sqrt(pn)) if g.method > 0 else 0.0  # clf-cbf stays plain
    for c in range(d):
        gi[c] = obs.goal[i, c] + room * push[c]
    yn = 0.0
    for c in range(d):
        yn += yv[c] * yv[c]
    if g.method > 0 and yn > 0.0:  # yield: stalled itself, back away from the stalled agents ahead (not clf-cbf)
        own_wait = _waits(xi, obs.goal[i], obs.u_last[i], ri, ri, g.gamma, g.wait_gate, g.stall_speed)  # frozen
        y = (own_wait * w_yield) ** YIELD
        for c in range(d):
            gi[c] += y * (xi[c] + ROOM * ri * yv[c] / np.sqrt(yn) - gi[c])
    conf = w_obstacles > 0.0 and confined(obs, i)  # an obstacle at rest within CONFINED radii (module ``sense``)
    if d == 2 and g.method > 0 and conf:  # keep right of oncoming agents where confined (not clf-cbf)
        keep_right(g, obs, i, hs, gi)
    dist2 = goal_clf(xi, gi)
    speed = 0.0
    for c in range(d):
        speed += obs.u_last[i, c] ** 2
    stall = _stall(np.sqrt(speed), ri, gate, g.gamma, g.stall_speed)
    # obstacles weigh in only where the agent stalls: beside a wall it slides towards its goal without the rotation
    wmax = max(w_agents, w_obstacles * stall)
    if g.method == 2:  # Eq. 20 with the proximity w^{1/λ}; in 2D the wide range only for an agent that waits
        reach = wmax ** (1.0 / g.activation_range)
        if d == 2:
            reach = max(wmax, _waiting(g, obs, i, conf) * reach)
        zeta = (indicator(R, g.c, g.steepness) if count > 0 else 0.0) * reach * gate
    elif g.method == 1:
        zeta = wmax * gate
    else:
        zeta = 0.0
    if d == 3:  # 3D: the resolution only for an agent that makes no progress (its broadcast waiting_i)
        zeta *= _waiting(g, obs, i, conf)
    for c in range(d):
        ctr[c] = centroid[c] / wsum if wsum > 0 else xi[c]
    if d == 2:  # a signed angle: σθ ∈ [0, θ_cap] with the sense σ_i
        theta = min(max(rotation_angle(obs.Q[i]), -g.escape_angle), g.escape_angle)
        lead = w_obstacles > 0.0 and obstacles_lead(g, obs, i, hs, stall, w_agents)
        sense = turning_sense(obs, i, away, theta, lead)
        # in a passage a moving agent turns its goal at most θ_q unless an agent ahead comes towards it (o_i → 1)
        bound = g.theta_max
        if g.theta_queue < g.theta_max and conf:
            bound = g.theta_queue + (g.theta_max - g.theta_queue) * approaching(g, obs, i, hs)
    else:  # 3D: the common sense about the axis n_i
        theta = min(max(rotation_angle(obs.Q[i]), 0.0), g.escape_angle)
        sense = 1.0
        bound = g.theta_max
    st = sense * theta
    axis = qp.axis[i]
    if d == 3:
        turn_axis(xi, gi, axis)
    axis_rotation(theta, axis, Qi)
    scale = 1.0 / ri
    Vq = rotated_clf(xi, gi, Qi, ctr, a, dvq, dga, work)
    if d == 3:  # one scalar rate about the axis n_i, in column 0
        rate = dvq[0] * axis[0] + dvq[1] * axis[1] + dvq[2] * axis[2]
        dvq[:] = 0.0
        dvq[0] = rate
    if g.method == 0:
        dvq[:] = 0.0
    b[0] = clf_row(A[0], xi, gi, dist2, a, dvq, Vq, zeta, g.gamma, scale)
    present[0] = True
    for j in range(K):
        if obs.mask[i, j]:
            static = obs.other_static[i, j]
            w = responsibility(R, obs.other_risk[i, j], static, g.by_risk)
            rate = other_rate(grads[j], obs.other_u[i, j], static)
            b[1 + j] = cbf_row(A[1 + j], grads[j], hs[j], w, rates[j], rate)
            present[1 + j] = True
    r = 1 + 2 * K
    if g.u_max > 0.0:
        r = box_rows(A, b, present, r, 0, d, g.u_max, g.u_max)
    # the rotation state: |ω| ≤ ω_max and the CBF keeping 0 ≤ σθ ≤ θ_cap (σω ≤ κ(θ_cap − σθ), −σω ≤ κσθ)
    cap = bound + stall * (g.escape_angle - bound)  # a stalled agent may turn further, up to θ_esc
    r = box_rows(A, b, present, r, d, 1, g.omega_max, g.omega_max)
    upper = max(g.kappa_theta * (cap - st), -g.omega_max)
    lower = max(g.kappa_theta * st, -g.omega_max)
    if sense > 0:
        r = box_rows(A, b, present, r, d, 1, upper, lower)
    else:
        r = box_rows(A, b, present, r, d, 1, lower, upper)
    u_cap = g.speed_factor * g.gamma * max(np.sqrt(dist2), ri)
    box_rows(A, b, present, r, 0, d, u_cap, u_cap)
    cost(qp.H[i], qp.f[i], d, k, g.p, g.q * ri * ri, g.k_theta * (sense * zeta * cap - theta))
    if g.track:
        track_clf(A[0], b[0], qp.H[i], qp.f[i], d + k)
        present[0] = False
    qp.zeta[i] = zeta
    qp.risk[i] = R
    qp.degenerate[i] = False


kernel.register(RoundaboutGains, rows, risk)


@njit(cache=True, inline="always")
def _waiting(g, obs, i, conf):
    """waiting_i of agent i from its own observation (module ``give_way``): progress read against its pace ρ_i in
    the open, against the stall speed (ρ_i = r_i) where it is confined (``conf``: :func:`sense.confined`)."""
    xi, goal, ri = obs.x[i], obs.goal[i], obs.radius[i]
    pace = ri if conf else _pace(xi, goal, ri, g.wait_pace, g.u_max, g.gamma)
    return _waits(xi, goal, obs.u_last[i], ri, pace, g.gamma, g.wait_gate, g.stall_speed)


@njit(cache=True)
def _waiting_all(g, obs, out):
    """waiting_i (:func:`_waiting`) of every agent."""
    for i in range(obs.x.shape[0]):
        out[i] = _waiting(g, obs, i, confined(obs, i))


def waiting(g: RoundaboutGains, obs: kernel.ObsArrays) -> Array:
    """waiting_i (N,) ∈ [0, 1] that each agent broadcasts, from its own row of ``obs`` (its position, routed goal,
    broadcast velocity ū_i and the obstacles it senses): how little progress it makes towards its goal while away
    from it (module docstring, give way)."""
    out = np.empty(obs.x.shape[0])
    _waiting_all(g, obs, out)
    return out


def _gains(p: Params, method: str, d: int) -> RoundaboutGains:
    return RoundaboutGains(
        method=METHOD_CODE[method], omega_c=p.omega_c, scalar_rate=True,
        u_max=-1.0 if p.u_max is None else p.u_max, by_risk=p.responsibility == "risk", margin=p.margin, gamma=p.gamma,
        alpha=p.alpha, p=p.p, q=p.q, c=p.c, steepness=p.steepness, theta_max=p.theta_max,
        theta_queue=p.theta_max if p.theta_queue is None else min(p.theta_queue, p.theta_max), omega_max=p.omega_max,
        k_theta=p.k_theta, kappa_theta=p.kappa_theta, goal_gate=p.goal_gate, wait_gate=p.wait_gate,
        wait_pace=p.wait_pace, escape_angle=p.escape_angle, stall_speed=p.stall_speed,
        activation_range=p.activation_range, speed_factor=p.speed_factor, track=p.clf_mode == "track",
        alpha_robot=p.alpha_robot)


@njit(cache=True)
def _rotate(Q, omega, axis, dt, top, out):
    for i in range(Q.shape[0]):
        rate = omega[i, 0]
        if Q.shape[1] == 3:
            rate = omega[i, 0] * axis[i, 0] + omega[i, 1] * axis[i, 1] + omega[i, 2] * axis[i, 2]
        theta = min(max(rotation_angle(Q[i]) + dt * rate, -top if Q.shape[1] == 2 else 0.0), top)
        axis_rotation(theta, axis[i], out[i])


def _next_rotation(p: Params, method: str, Q: Array, omega: Array, axis: Array, dt: float) -> Array:
    """θ⁺ = clip(θ + dt·ω, −θ_esc, θ_esc) in 2D (signed, the turning sense), clip(θ + dt·ω, 0, θ_esc) in 3D, where
    the rate is ω·n_i about the step's axis n_i."""
    out = np.empty_like(Q)
    _rotate(np.ascontiguousarray(Q), np.ascontiguousarray(omega), np.ascontiguousarray(axis), dt, p.escape_angle,
            out)
    return out


def _broadcast(p: Params, previous: Array, u: Array, dt: float) -> Array:
    """ū⁺ = ū + (1 − exp(−dt/τ))(u − ū): the first-order low-pass of the applied velocity."""
    return previous + (1.0 - np.exp(-dt / p.risk_tau)) * (u - previous)


FORMULATION = Formulation(
    name="roundabout",
    parameters=("theta_max", "theta_queue", "omega_max", "k_theta", "kappa_theta", "risk_tau", "goal_gate",
                "wait_gate", "wait_pace", "activation_range", "speed_factor", "escape_angle", "stall_speed", "clf_mode",
                "alpha_robot", "detour_after"),
    gains=_gains, n_extra=N_EXTRA, next_rotation=_next_rotation, broadcast_velocity=_broadcast,
    initial_angle=lambda p: 0.0, scalar_rate=True, soft_fallback=True, waiting=waiting,
)
