"""The sides of the default formulation in 2D: which way agent i turns its goal, and the side it keeps of oncoming
agents where it is confined (docs/formulation.md, rows *turning sense* and *keep right*; the roundabout kernel reads
both).

    w_ij = exp(−max(h_ij/(r_i + r_j)², 0))                      (proximity: 1 in contact, → 0 far away)
    σ_i = +1                                                    (the common sense of the roundabout: among agents)
    σ_i = sign((g_i − x_i) × (x̄_obs − x_i))   where the obstacles lead (turn the goal away from them)

The obstacles lead only where they close agent i's way (s_i its stall, routed goal g_i, e_i = (g_i − x_i)/‖·‖):
* ahead: s_i · max_{o ∈ B_i} w_io > max_{j agent} w_ij, B_i the obstacles that agent i's disc meets moving along
  e_i ((x_o − x_i)ᵀe_i > 0 and a lateral distance below r_i + r_o + m) — the wall in front of a gap, a post in
  the way;
* round a parked agent: s_i · max w_io p_j > PASSAGE_LEAD over the agents j in the way along e_i and the obstacles o
  on the side the common sense passes j by (its right seen from i) closer to j than an agent's diameter
  2(r_i + m), with p_j = (1 − waiting_j) exp(−(‖ū_j‖/(ν γ r_j))²) how much j is parked (at its goal, at rest: it
  will not make way by passing on its own right) — then i turns the other way round j.

Beside a wall with the way ahead open — two streams in a corridor, each in its lane — the common sense holds: an
agent with a wall on its right turning away from it steers into the oncoming lane (the corridor jams of
docs/liveness.md, where walls led wherever an agent stalled near one).

Keep right where confined: agent i steers to its goal ĝ_i turned clockwise about x_i by

    φ_i = KEEP_RIGHT · max_{j agent ahead} w_ij^{1/λ} o_j,   o_j = clip(−ū_jᵀe_i / (½ γ r_j), 0, 1),

over the sensed agents j ahead of it ((x_j − x_i)ᵀe_i > 0), o_j how fast j comes towards it (1 at the nominal pace
of an agent one radius from its goal, ½γr_j) — where it is confined: the surface of a sensed obstacle at rest (a
wall, a post; not a mover or a pressed neighbour) lies within CONFINED radii r_i of its own. Two streams in a
passage then take their lanes before they meet instead of at the meeting, where a block of agents abreast has no
side to turn to (the larger corridors' jam of docs/liveness.md); in the open the roundabout alone resolves
crossings — keeping right there makes crossings and crowds slower (docs/liveness.md, *keep right*).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators
from .give_way import _stall

__all__ = ["CLOSED", "SIDE_SWITCH", "PASSAGE_LEAD", "KEEP_RIGHT", "CONFINED", "approaching", "confined", "moving"]

#: |θ| [rad] below which the rotation counts as closed: its turning sense may then be chosen anew
CLOSED = 1e-3
#: an open rotation switches to the obstacles' side only when |sin ∠(g − x, x̄_obs − x)| exceeds this (hysteresis)
SIDE_SWITCH = 0.2
#: the obstacles closing the common-sense passage round a parked agent lead where s_i w_io p_j exceeds this
PASSAGE_LEAD = 0.3
#: φ_max [rad]: the largest angle by which a confined agent turns its goal to keep right of an oncoming one
KEEP_RIGHT = 0.3
#: an agent is confined where a sensed obstacle at rest lies within this many of its radii of its own (surfaces)
CONFINED = 5.0


@njit(cache=True, inline="always")
def _proximity(h, rsum):
    """w_ij = exp(−max(h_ij/(r_i + r_j)², 0)): 1 in contact, → 0 far away."""
    return np.exp(-max(h / (rsum * rsum), 0.0))


@njit(cache=True, inline="always")
def _heading(obs, i):
    """(e_x, e_y) the unit direction from agent i to its routed goal, (0, 0) at the goal."""
    ex, ey = obs.goal[i, 0] - obs.x[i, 0], obs.goal[i, 1] - obs.x[i, 1]
    en = np.sqrt(ex * ex + ey * ey)
    return (ex / en, ey / en) if en > 0.0 else (0.0, 0.0)


@njit(cache=True, inline="always")
def _in_way(obs, i, j, ex, ey, reach):
    """Whether sensed other j lies ahead of agent i along (e_x, e_y), its centre within ``reach`` of i's line."""
    dx, dy = obs.other_x[i, j, 0] - obs.x[i, 0], obs.other_x[i, j, 1] - obs.x[i, 1]
    return dx * ex + dy * ey > 0.0 and abs(dx * ey - dy * ex) < reach


@njit(cache=True, inline="always")
def moving(obs, i, j):
    """Whether sensed other j has a velocity (a mover, a robot that does not cooperate, a pressed neighbour; a wall
    or a post is at rest)."""
    for a in range(obs.other_u.shape[2]):
        if obs.other_u[i, j, a] != 0.0:
            return True
    return False


@njit(cache=True, inline="always")
def _parked(g, obs, i, j):
    """p_j = (1 − waiting_j) exp(−(‖ū_j‖/(ν γ r_j))²): how much agent j is parked — at its goal and at rest (the
    stall factor of give_way with the gate 1 − waiting_j)."""
    speed = np.sqrt(obs.other_u[i, j, 0] ** 2 + obs.other_u[i, j, 1] ** 2)
    return _stall(speed, obs.other_radius[i, j], 1.0 - obs.other_waiting[i, j], g.gamma, g.stall_speed)


@njit(cache=True, inline="always")
def _blocked(g, obs, i, hs, ex, ey):
    """max w_io over the obstacles o in agent i's way along (e_x, e_y) (0 if none)."""
    ri, best = obs.radius[i], 0.0
    for o in range(obs.other_x.shape[1]):
        if obs.mask[i, o] and obs.other_static[i, o]:
            rsum = ri + obs.other_radius[i, o] + g.margin
            if _in_way(obs, i, o, ex, ey, rsum):
                best = max(best, _proximity(hs[o], rsum))
    return best


@njit(cache=True, inline="always")
def _passage(g, obs, i, hs, ex, ey):
    """max_{j, o} w_io p_j over the parked agents j in agent i's way and the obstacles o that close the passage the
    common sense takes round j (on j's right seen from i, o's surface within 2(r_i + m) of j's)."""
    ri, K, best = obs.radius[i], obs.other_x.shape[1], 0.0
    for j in range(K):
        if not obs.mask[i, j] or obs.other_static[i, j]:
            continue
        rj = obs.other_radius[i, j]
        if not _in_way(obs, i, j, ex, ey, ri + rj + g.margin):
            continue
        pj = _parked(g, obs, i, j)
        for o in range(K):
            if not obs.mask[i, o] or not obs.other_static[i, o]:
                continue
            ox, oy = obs.other_x[i, o, 0] - obs.other_x[i, j, 0], obs.other_x[i, o, 1] - obs.other_x[i, j, 1]
            right = ox * ey - oy * ex > 0.0  # (x_o − x_j) along (e_y, −e_x), the right of e
            if right and np.sqrt(ox * ox + oy * oy) - obs.other_radius[i, o] - rj < 2.0 * (ri + g.margin):
                best = max(best, pj * _proximity(hs[o], ri + obs.other_radius[i, o] + g.margin))
    return best


@njit(cache=True, inline="always")
def obstacles_lead(g, obs, i, hs, stall, w_agents):
    """Whether the obstacles lead agent i's turning sense (module docstring); hs (K,): h_ij of every sensed other."""
    ex, ey = _heading(obs, i)
    if stall * _blocked(g, obs, i, hs, ex, ey) > w_agents:
        return True
    return stall * _passage(g, obs, i, hs, ex, ey) > PASSAGE_LEAD


@njit(cache=True, inline="always")
def _obstacle_side(obs, i, away):
    """(σ, |sin φ|) in 2D: σ = +1 or −1, the turning sense that turns agent i's goal away from the proximity-weighted
    centroid x̄_obs of the obstacles it senses (σ = sign((g − x) × (x̄_obs − x)); ``away`` ∝ x̄_obs − x), and φ the
    angle between the goal direction and the direction of x̄_obs (|sin φ| small: the goal lies straight behind the
    obstacles)."""
    xi, gi = obs.x[i], obs.goal[i]
    cx, cy = away[0], away[1]
    ex, ey = gi[0] - xi[0], gi[1] - xi[1]
    cross = ex * cy - ey * cx
    norm = np.sqrt((ex * ex + ey * ey) * (cx * cx + cy * cy))
    return (1.0 if cross >= 0.0 else -1.0), (abs(cross) / norm if norm > 0.0 else 0.0)


@njit(cache=True, inline="always")
def turning_sense(obs, i, away, theta, lead):
    """The turning sense σ_i ∈ {+1, −1} (2D): the sign of an open rotation is kept; where the obstacles lead, the
    side away from them (a held sense switches only when that side is clear, |sin φ| > SIDE_SWITCH); otherwise the
    common sense +1 of the roundabout."""
    sense = -1.0 if theta < -CLOSED else 1.0
    if lead:
        side, strength = _obstacle_side(obs, i, away)
        if strength > SIDE_SWITCH or abs(theta) <= CLOSED:
            sense = side
    return sense


@njit(cache=True, inline="always")
def confined(obs, i):
    """Whether agent i is confined: the surface of a sensed obstacle at rest (a wall, a post; not a mover or a
    pressed neighbour) lies within CONFINED radii r_i of its own (any dimension)."""
    ri = obs.radius[i]
    for j in range(obs.other_x.shape[1]):
        if obs.mask[i, j] and obs.other_static[i, j] and not moving(obs, i, j):
            dist2 = 0.0
            for a in range(obs.x.shape[1]):
                dist2 += (obs.other_x[i, j, a] - obs.x[i, a]) ** 2
            if np.sqrt(dist2) - obs.other_radius[i, j] - ri < CONFINED * ri:
                return True
    return False


@njit(cache=True, inline="always")
def _coming(g, obs, i, hs, radial):
    """max_{j agent ahead} w_ij^{1/λ} clip(v_j / (½ γ r_j), 0, 1) over the sensed agents j ahead of agent i along its
    routed goal direction e_i, v_j how fast j comes: towards i itself, ū_jᵀ(x_i − x_j)/‖x_i − x_j‖ (``radial``),
    or against e_i, −ū_jᵀe_i; 1 at the nominal pace of an agent one radius from its goal. hs (K,): h_ij."""
    ex, ey = _heading(obs, i)
    ri, most = obs.radius[i], 0.0
    for j in range(obs.other_x.shape[1]):
        if obs.mask[i, j] and not obs.other_static[i, j] and _in_way(obs, i, j, ex, ey, np.inf):  # agents ahead
            rj, rsum = obs.other_radius[i, j], ri + obs.other_radius[i, j] + g.margin
            if radial:
                dx, dy = obs.x[i, 0] - obs.other_x[i, j, 0], obs.x[i, 1] - obs.other_x[i, j, 1]
                dist = max(np.sqrt(dx * dx + dy * dy), 1e-300)
                toward = (obs.other_u[i, j, 0] * dx + obs.other_u[i, j, 1] * dy) / (dist * 0.5 * g.gamma * rj)
            else:
                toward = -(obs.other_u[i, j, 0] * ex + obs.other_u[i, j, 1] * ey) / (0.5 * g.gamma * rj)
            w = _proximity(hs[j], rsum) ** (1.0 / g.activation_range)
            most = max(most, w * min(max(toward, 0.0), 1.0))
    return most


@njit(cache=True, inline="always")
def approaching(g, obs, i, hs):
    """o_i: how fast the sensed agents ahead of agent i come towards it (:func:`_coming`, radially) — 0 for a
    queue's leader moving away or at rest; hs (K,): h_ij of every sensed other."""
    return _coming(g, obs, i, hs, True)


@njit(cache=True, inline="always")
def keep_right(g, obs, i, hs, gi):
    """Turn agent i's steered goal gi (2,) clockwise about x_i by φ_i (module docstring), in place — for an agent
    that is confined (:func:`confined`, the caller's test); hs (K,): h_ij of every sensed other."""
    oncoming = _coming(g, obs, i, hs, False)
    if oncoming > 0.0:
        c, s = np.cos(KEEP_RIGHT * oncoming), np.sin(KEEP_RIGHT * oncoming)
        dx, dy = gi[0] - obs.x[i, 0], gi[1] - obs.x[i, 1]
        gi[0] = obs.x[i, 0] + c * dx + s * dy  # R(−φ)(ĝ − x): clockwise
        gi[1] = obs.x[i, 1] - s * dx + c * dy
