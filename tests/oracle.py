"""TEST ORACLE ONLY: a readable NumPy restatement of every agent's QP, vectorized over agents.

The library defines each equation once, in compiled code (``deadlock_cbf.equations``, composed by
``deadlock_cbf.formulations``).  This module restates them independently, in NumPy with general Hessians, so that
tests can compare the two: rows, costs, ζ, R and commands.  Nothing in ``src/`` imports it.

Shapes: N agents, K sensed others (padded), d ∈ {2, 3}, k = d(d−1)/2.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
from scipy.special import expit

from deadlock_cbf.params import Params
from deadlock_cbf.qp import QPBatch, RowLayout
from deadlock_cbf.rotation import hat, o_operator, rot2

ROOM = 2.0  #: how far [radii] an agent at its goal moves it for waiting neighbours (formulations.give_way.ROOM)
#: the common order of the yield rule, π(x) = cᵀx (give_way.PRIORITY), and its sharpness (give_way.YIELD)
PRIORITY = {2: np.array([0.6, 0.8]), 3: np.array([0.48, 0.64, 0.6])}
YIELD = 4.0

D_TOL = 1e-10
RISK_FLOOR = 1e-9


class CLF(NamedTuple):
    V: np.ndarray
    grad_V: np.ndarray
    Vq: np.ndarray
    grad_Vq: np.ndarray
    dVq_domega: np.ndarray
    hess_Vq: np.ndarray
    dgrad_domega: np.ndarray


def barrier(x, other_x, rsum):
    """Eq. 3: h (N, K), ∇h (N, K, d), ∂²h = 2I."""
    e = x[:, None, :] - other_x
    return np.einsum("nkd,nkd->nk", e, e) - rsum**2, 2.0 * e, 2.0 * np.eye(x.shape[1])[None, None]


def rotated_clf(x, goal, Q, center):
    """Eq. 11–12 for V = ‖x − g‖² (general-Hessian forms)."""
    e = x - goal
    rel = x - center
    ey = np.einsum("nij,nj->ni", Q, rel) + center - goal
    hess = np.broadcast_to(2.0 * np.eye(x.shape[1]), Q.shape)
    a = np.einsum("nji,nj->ni", Q, 2.0 * ey)
    O_rel = o_operator(rel)
    return CLF(np.einsum("ni,ni->n", e, e), 2.0 * e, np.einsum("ni,ni->n", ey, ey), a,
               np.einsum("nik,ni->nk", O_rel, a), hess, hess @ O_rel - o_operator(a))


def collinearity(clf, grad_h, hess_h):
    """Eq. 14, 16: D, ∇ₓD, ∂D/∂ω, and ½‖a‖²‖b‖²."""
    a = clf.grad_Vq[:, None, :]
    b = grad_h
    aa, bb, ab = (np.einsum("nkd,nkd->nk", u, v) for u, v in ((a + 0 * b, a + 0 * b), (b, b), (a + 0 * b, b)))
    Pb_a = bb[..., None] * a - ab[..., None] * b
    Pa_b = aa[..., None] * b - ab[..., None] * a
    mv = lambda M, v: (M @ v[..., None])[..., 0]  # noqa: E731
    grad_x = mv(clf.hess_Vq[:, None], Pb_a) + mv(hess_h, Pa_b)
    dadw = np.broadcast_to(clf.dgrad_domega[:, None], b.shape + clf.dgrad_domega.shape[-1:])
    grad_w = np.einsum("nkdl,nkd->nkl", dadw, Pb_a)
    return 0.5 * aa * bb - 0.5 * ab**2, grad_x, grad_w, 0.5 * aa * bb


def others_u(obs):
    """The others' broadcast velocities (obstacles: their own, zero when static)."""
    return obs.other_u


def weights(p, obs, risk):
    """Lemma 2."""
    if p.responsibility == "equal":
        w = np.full(obs.mask.shape, 0.5)
    else:
        ri = np.maximum(risk, RISK_FLOOR)[:, None]
        rj = np.maximum(np.nan_to_num(obs.other_risk, nan=1.0), RISK_FLOOR)
        w = rj / (ri + rj)
    return np.where(obs.other_static, 1.0, w)


def assemble(p, clf, h, grad_h, aux, zeta, weight, mask, aux_mask, static, u_other, n_extra=0, omega_nom=None,
             q_scale=None, extra=None, alpha=None):
    """Eq. 20a–c, bounds and extras; cost ‖u‖² + q s‖ω − ω_nom‖² + pδ²."""
    n, d = clf.grad_V.shape
    k = clf.dVq_domega.shape[1]
    K = mask.shape[1]
    lay = RowLayout(n_others=K, dim=d, n_rot=k, bounded=p.u_max is not None, n_extra=n_extra)
    nv, m = lay.n_vars, lay.n_rows
    A, b, present = np.zeros((n, m, nv)), np.zeros((n, m)), np.zeros((n, m), dtype=bool)
    z1 = zeta[:, None]
    A[:, 0, :d] = (1.0 - z1) * clf.grad_V + z1 * clf.grad_Vq
    A[:, 0, d:d + k] = z1 * clf.dVq_domega
    A[:, 0, -1] = -1.0
    b[:, 0] = -p.gamma * ((1.0 - zeta) * clf.V + zeta * clf.Vq)
    present[:, 0] = True
    A[:, lay.cbf, :d] = -grad_h
    rate = p.alpha if alpha is None else alpha
    b[:, lay.cbf] = weight * rate * h - np.where(static, np.einsum("nkd,nkd->nk", grad_h, u_other), 0.0)
    present[:, lay.cbf] = mask
    if aux is not None:
        h_D, gx, gw = aux
        A[:, lay.aux, :d] = -gx
        A[:, lay.aux, d:d + k] = -gw
        b[:, lay.aux] = p.beta * h_D
        present[:, lay.aux] = aux_mask
    if lay.bounded:
        A[:, lay.bounds, :d] = np.concatenate([np.eye(d), -np.eye(d)])
        b[:, lay.bounds] = p.u_max
        present[:, lay.bounds] = True
    if extra is not None:
        A[:, lay.extra], b[:, lay.extra] = extra
        present[:, lay.extra] = True
    q = p.q * (np.ones(n) if q_scale is None else q_scale)[:, None]
    H = np.concatenate([np.full((n, d), 2.0), np.repeat(2.0 * q, k, axis=1), np.full((n, 1), 2.0 * p.p)], axis=1)
    f = np.zeros((n, nv))
    if omega_nom is not None:
        f[:, d:d + k] = -2.0 * q * omega_nom
    return QPBatch(H_diag=H, f=f, A=A, b=b, present=present, layout=lay)


# ---------------------------------------------------------------------------------------------- paper (Eq. 7, 20)
def paper_risk(p, obs):
    """Eq. 17 and the number sensed."""
    h, gh, _ = barrier(obs.x, obs.other_x, obs.radius[:, None] + obs.other_radius + p.margin)
    hdot = np.einsum("nkd,nkd->nk", gh, obs.u_last[:, None, :] - others_u(obs))
    term = np.where(obs.mask, -hdot - p.alpha * h, 0.0)
    count = obs.mask.sum(axis=1)
    return p.phi + term.sum(axis=1) / np.maximum(count, 1), count


def paper_build(p: Params, method: str, obs):
    n, d = obs.x.shape
    h, gh, hh = barrier(obs.x, obs.other_x, obs.radius[:, None] + obs.other_radius + p.margin)
    risk, count = paper_risk(p, obs)
    if method == "adaptive":
        zeta = np.where(count > 0, expit(p.steepness * (risk - p.c)), 0.0)  # Eq. 18
    else:
        zeta = np.full(n, 1.0 if method == "deadlock-resolution" else 0.0)
    center = np.zeros(d) if p.rotation_center is None else np.asarray(p.rotation_center)
    clf = rotated_clf(obs.x, obs.goal, obs.Q, np.broadcast_to(center, obs.x.shape))
    aux, aux_mask, degenerate = None, None, np.zeros(n, dtype=bool)
    if method != "clf-cbf":
        D, gDx, gDw, scale = collinearity(clf, gh, hh)
        s = h / p.psi_width
        psi = np.exp(-(s**2))
        dpsi = -2.0 * s / p.psi_width * psi
        gap = D - p.epsilon
        aux = (psi * gap, psi[..., None] * gDx + (dpsi * gap)[..., None] * gh, psi[..., None] * gDw)
        aux_mask = obs.mask & (zeta >= p.zeta_min)[:, None] & (psi > p.psi_min)
        degenerate = (aux_mask & (D <= D_TOL * scale)).any(axis=1)
    else:
        clf = clf._replace(dVq_domega=np.zeros_like(clf.dVq_domega))
    qp = assemble(p, clf, h, gh, aux, zeta, weights(p, obs, risk), obs.mask, aux_mask, obs.other_static, obs.other_u)
    qp.zeta, qp.risk, qp.degenerate = zeta, risk, degenerate
    return qp


# ------------------------------------------------------------------------------------------------ roundabout
def _axis(x, goal):
    dirn = goal - x
    norm = np.linalg.norm(dirn, axis=1, keepdims=True)
    hd = np.where(norm > 1e-12, dirn / np.where(norm > 1e-12, norm, 1.0), np.array([1.0, 0.0, 0.0]))
    ez = np.array([0.0, 0.0, 1.0])
    ref = np.where((np.abs(hd @ ez) > 0.95)[:, None], np.array([1.0, 0.0, 0.0]), ez)
    nn = ref - np.einsum("nd,nd->n", ref, hd)[:, None] * hd
    return nn / np.linalg.norm(nn, axis=1, keepdims=True)


def angle(Q):
    if Q.shape[-1] == 2:
        return np.arctan2(Q[:, 1, 0], Q[:, 0, 0])
    return np.arccos(np.clip((np.trace(Q, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))


def roundabout_alpha(p, obs):
    """The CBF rate of each row (N, K): min(α, α_r) against a moving obstacle and for an agent with robot limit rows
    (any nonzero row), α otherwise."""
    limited = np.zeros(len(obs.x), dtype=bool) if obs.limit_A is None else np.any(obs.limit_A != 0, axis=(1, 2))
    moving = obs.other_static & np.any(others_u(obs) != 0, axis=2)
    return np.where(moving | limited[:, None], min(p.alpha, p.alpha_robot), p.alpha)


def roundabout_risk(p, obs):
    rs2 = (obs.radius[:, None] + obs.other_radius + p.margin) ** 2
    h, gh, _ = barrier(obs.x, obs.other_x, obs.radius[:, None] + obs.other_radius + p.margin)
    hdot = np.einsum("nkd,nkd->nk", gh, obs.u_last[:, None, :] - others_u(obs))
    term = np.where(obs.mask, -(hdot + roundabout_alpha(p, obs) * h) / rs2, -np.inf)
    return term.max(axis=1, initial=-np.inf), h / rs2, h, gh


def waiting(p: Params, x, goal, radius, u, pace=None):
    """exp(−(max(ū_iᵀe_i, 0)/(ν γ ρ_i))²) · (1 − exp(−‖x_i − g_i‖²/(κ_w r_i)²)), e_i the unit goal direction,
    ρ_i = ``pace`` (N,) (r_i if None: progress against the stall speed)."""
    e = goal - x
    dist = np.linalg.norm(e, axis=1)
    toward = np.where(dist > 0, np.einsum("nd,nd->n", u, e) / np.where(dist > 0, dist, 1.0), 0.0)
    gate = 1.0 - np.exp(-dist ** 2 / (p.wait_gate * radius) ** 2)
    scale = radius if pace is None else pace
    return np.exp(-((np.maximum(toward, 0.0) / (p.stall_speed * p.gamma * scale)) ** 2)) * gate


def confined(obs):
    """(N,) the surface of a sensed obstacle at rest lies within 5 r_i of agent i's."""
    gap = np.linalg.norm(obs.other_x - obs.x[:, None, :], axis=2) - obs.other_radius - obs.radius[:, None]
    rest = np.all(others_u(obs) == 0.0, axis=2)  # movers and pressed neighbours do not confine
    return np.any(obs.mask & obs.other_static & rest & (gap < 5.0 * obs.radius[:, None]), axis=1)


def broadcast_waiting(p: Params, obs):
    """(N,) what each agent broadcasts: ``waiting`` with ρ_i = max(r_i, κ_p min(‖x_i − g_i‖, 2u_max/γ)) in the
    open, r_i where confined."""
    reach = np.linalg.norm(obs.x - obs.goal, axis=1)
    if p.u_max is not None:
        reach = np.minimum(reach, 2.0 * p.u_max / p.gamma)
    pace = np.where(confined(obs), obs.radius, np.maximum(obs.radius, p.wait_pace * reach))
    return waiting(p, obs.x, obs.goal, obs.radius, obs.u_last, pace)


def roundabout_lead(p: Params, obs, w, stall, w_agents):
    """(N,) whether the obstacles lead the turning sense: stalled at an obstacle in the way along e_i (ahead, lateral
    distance < r_i + r_o + m): s_i max w_io > max_agent w_ij; or at a parked agent j in the way whose right (seen from
    i) an obstacle o closes to less than 2(r_i + m): s_i max_{j,o} p_j w_io > 0.3, with
    p_j = (1 − waiting_j) exp(−(‖ū_j‖/(νγr_j))²)."""
    eg = obs.goal - obs.x
    dist = np.linalg.norm(eg, axis=1)
    e = eg / np.where(dist > 0, dist, 1.0)[:, None]
    rel = obs.other_x - obs.x[:, None, :]
    along = np.einsum("nkd,nd->nk", rel, e)
    lateral = np.abs(rel[..., 0] * e[:, None, 1] - rel[..., 1] * e[:, None, 0])
    way = obs.mask & (along > 0) & (lateral < obs.radius[:, None] + obs.other_radius + p.margin)
    static = obs.other_static
    block = np.where(way & static, w, 0.0).max(axis=1, initial=0.0)
    speed = np.linalg.norm(others_u(obs), axis=2)
    parked = (1.0 - obs.waiting_array()) * np.exp(-((speed / (p.stall_speed * p.gamma * obs.other_radius)) ** 2))
    jo = obs.other_x[:, None, :, :] - obs.other_x[:, :, None, :]  # (N, K_j, K_o, 2): x_o − x_j
    right = jo[..., 0] * e[:, None, None, 1] - jo[..., 1] * e[:, None, None, 0] > 0
    gap = np.linalg.norm(jo, axis=-1) - obs.other_radius[:, None, :] - obs.other_radius[:, :, None]
    closes = right & (gap < 2.0 * (obs.radius + p.margin)[:, None, None]) & (obs.mask & static)[:, None, :]
    closes &= (way & ~static)[:, :, None]
    passage = np.where(closes, parked[:, :, None] * w[:, None, :], 0.0).max(axis=(1, 2), initial=0.0)
    return (stall * block > w_agents) | (stall * passage > 0.3)


def coming(p: Params, obs, w, radial):
    """(N,) max_{j agent ahead of i along e_i} w_ij^{1/λ} clip(v_ij/(½γr_j), 0, 1), v_ij how fast j comes: towards
    i, ū_jᵀ(x_i − x_j)/‖x_i − x_j‖ (``radial``), or against e_i, −ū_jᵀe_i (e_i the unit routed-goal direction)."""
    eg = obs.goal - obs.x
    dist = np.linalg.norm(eg, axis=1)
    e = eg / np.where(dist > 0, dist, 1.0)[:, None]
    back = obs.x[:, None, :] - obs.other_x
    ahead = obs.mask & ~obs.other_static & (np.einsum("nkd,nd->nk", -back, e) > 0)
    if radial:
        sep = np.linalg.norm(back, axis=2)
        v = np.einsum("nkd,nkd->nk", others_u(obs), back) / np.where(sep > 0, sep, 1.0)
    else:
        v = -np.einsum("nkd,nd->nk", others_u(obs), e)
    speed = v / (0.5 * p.gamma * np.where(ahead, obs.other_radius, 1.0))
    wl = w ** (1.0 / p.activation_range)
    return np.where(ahead, wl * np.clip(speed, 0.0, 1.0), 0.0).max(axis=1, initial=0.0)


def roundabout_keep_right(p: Params, obs, w, goal):
    """(N, 2) the steered goal turned clockwise about x_i by φ_i = 0.3 · coming (against e_i) where the surface of a
    sensed obstacle at rest lies within 5 r_i of agent i's."""
    phi = 0.3 * confined(obs) * coming(p, obs, w, radial=False)
    c, s = np.cos(phi), np.sin(phi)
    rel = goal - obs.x
    return obs.x + np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]], axis=1)


def roundabout_bound(p: Params, obs, w):
    """(N,) θ_b, the rotation's bound before the wedge escape (2D): θ_max, or with theta_queue where confined
    θ_q + (θ_max − θ_q) o_i, o_i = coming (towards i); a θ_q at or above θ_max bounds nothing further."""
    if p.theta_queue is None or p.theta_queue >= p.theta_max:
        return np.full(obs.x.shape[0], p.theta_max)
    queue = p.theta_queue + (p.theta_max - p.theta_queue) * coming(p, obs, w, radial=True)
    return np.where(confined(obs), queue, p.theta_max)


def roundabout_build(p: Params, method: str, obs):
    n, d = obs.x.shape
    risk, h_scaled, h, gh = roundabout_risk(p, obs)
    sensed = obs.mask.any(axis=1)
    gate = 1.0 - np.exp(-np.sum((obs.x - obs.goal) ** 2, axis=1) / (p.goal_gate * obs.radius) ** 2)
    w = np.where(obs.mask, np.exp(-np.maximum(h_scaled, 0.0)), 0.0)
    static = obs.other_static & obs.mask
    # give way: a waiting neighbour close by reopens the gate of an agent at its goal
    ww = np.where(static, 0.0, w * obs.waiting_array())
    own = gate
    gate = np.maximum(gate, ww.max(axis=1, initial=0.0))
    # make room: near its own goal the agent moves its goal away from the waiting neighbours, ≤ ROOM radii
    diff = obs.x[:, None, :] - obs.other_x
    dist = np.linalg.norm(diff, axis=-1)
    push = np.einsum("nk,nkd->nd", ww, diff / np.where(dist > 0, dist, 1.0)[..., None])
    room = ROOM * obs.radius * (1.0 - own) / np.maximum(1.0, np.linalg.norm(push, axis=1))
    room = room * (method != "clf-cbf")  # plain CLF-CBF does not move its goal
    goal = obs.goal + room[:, None] * push
    # yield: stalled itself, an agent backs away from stalled neighbours ahead of it in the common order π(x) = cᵀx
    c = PRIORITY[d]
    ahead = ~static & obs.mask & (obs.other_x @ c > (obs.x @ c)[:, None])
    wy = np.where(ahead, ww, 0.0)
    back = np.einsum("nk,nkd->nd", wy, diff / np.where(dist > 0, dist, 1.0)[..., None])
    norm = np.linalg.norm(back, axis=1)
    Y = (waiting(p, obs.x, obs.goal, obs.radius, obs.u_last) * wy.max(axis=1, initial=0.0)) ** YIELD
    Y = np.where((norm > 0) & (method != "clf-cbf"), Y, 0.0)
    retreat = obs.x + ROOM * obs.radius[:, None] * back / np.where(norm > 0, norm, 1.0)[:, None]
    goal = goal + Y[:, None] * (retreat - goal)
    if d == 2 and method != "clf-cbf":  # keep right of oncoming agents where confined
        goal = roundabout_keep_right(p, obs, w, goal)
    speed = np.linalg.norm(obs.u_last, axis=1)
    stall = np.exp(-((speed / (p.stall_speed * p.gamma * obs.radius)) ** 2)) * gate
    w_agents = np.where(static, 0.0, w).max(axis=1, initial=0.0)
    w_obstacles = np.where(static, w, 0.0).max(axis=1, initial=0.0)
    wmax = np.maximum(w_agents, w_obstacles * stall)  # obstacles count only where the agent stalls
    if method == "adaptive":
        reach = wmax ** (1.0 / p.activation_range)
        if d == 2:  # the wide range only for an agent that waits
            reach = np.maximum(wmax, broadcast_waiting(p, obs) * reach)
        zeta = np.where(sensed, expit(p.steepness * (risk - p.c)), 0.0) * reach * gate
    elif method == "deadlock-resolution":
        zeta = wmax * gate
    else:
        zeta = np.zeros(n)
    if d == 3:  # the resolution only for an agent that makes no progress
        zeta = zeta * broadcast_waiting(p, obs)
    wsum = w.sum(axis=1)
    centroid = np.where((wsum > 0)[:, None],
                        np.einsum("nk,nkd->nd", w, obs.other_x) / np.where(wsum > 0, wsum, 1.0)[:, None], obs.x)
    if d == 2:  # signed angle, turning sense σ: kept while open; away from the obstacles where they lead
        theta = np.clip(angle(obs.Q), -p.escape_angle, p.escape_angle)
        sense = np.where(theta < -1e-3, -1.0, 1.0)
        ws = np.where(static, w, 0.0)
        rel = np.einsum("nk,nkd->nd", ws, obs.other_x - obs.x[:, None, :])
        eg = obs.goal - obs.x
        cross = eg[:, 0] * rel[:, 1] - eg[:, 1] * rel[:, 0]
        norm = np.linalg.norm(eg, axis=1) * np.linalg.norm(rel, axis=1)
        strength = np.abs(cross) / np.where(norm > 0, norm, 1.0) * (norm > 0)
        side = np.where(cross >= 0, 1.0, -1.0)
        switch = roundabout_lead(p, obs, w, stall, w_agents) & ((strength > 0.2) | (np.abs(theta) <= 1e-3))
        sense = np.where(switch, side, sense)
    else:
        theta = np.clip(angle(obs.Q), 0.0, p.escape_angle)
        sense = np.ones(n)
    bound = roundabout_bound(p, obs, w) if d == 2 else np.full(n, p.theta_max)
    cap = bound + stall * (p.escape_angle - bound)
    if d == 2:
        Q, axis = rot2(theta), None
    else:
        axis = _axis(obs.x, goal)
        K = hat(axis, 3)
        Q = np.eye(3) + np.sin(theta)[:, None, None] * K + (1.0 - np.cos(theta))[:, None, None] * (K @ K)
    c = rotated_clf(obs.x, goal, Q, centroid)
    s = 1.0 / obs.radius
    c = CLF(c.V * s, c.grad_V * s[:, None], c.Vq * s, c.grad_Vq * s[:, None], c.dVq_domega * s[:, None],
            c.hess_Vq, c.dgrad_domega)
    if axis is not None:
        dv = np.zeros_like(c.dVq_domega)
        dv[:, 0] = np.einsum("nk,nk->n", c.dVq_domega, axis)
        c = c._replace(dVq_domega=dv)
    if method == "clf-cbf":
        c = c._replace(dVq_domega=np.zeros_like(c.dVq_domega))
    k = c.dVq_domega.shape[1]
    nv = d + k + 1
    A = np.zeros((n, 4 + 2 * d, nv))
    A[:, 0, d], A[:, 1, d], A[:, 2, d], A[:, 3, d] = 1.0, -1.0, 1.0, -1.0
    A[:, 4:4 + d, :d] = np.eye(d)
    A[:, 4 + d:, :d] = -np.eye(d)
    u_cap = p.speed_factor * p.gamma * np.maximum(np.linalg.norm(obs.x - goal, axis=1), obs.radius)
    upper = np.maximum(p.kappa_theta * (cap - sense * theta), -p.omega_max)
    lower = np.maximum(p.kappa_theta * sense * theta, -p.omega_max)
    b = np.concatenate([np.stack([np.full(n, p.omega_max), np.full(n, p.omega_max),
                                  np.where(sense > 0, upper, lower), np.where(sense > 0, lower, upper)],
                                 axis=1), np.repeat(u_cap[:, None], 2 * d, axis=1)], axis=1)
    omega_nom = np.zeros((n, k))
    omega_nom[:, 0] = p.k_theta * (sense * zeta * cap - theta)
    qp = assemble(p, c, h, gh, None, zeta, weights(p, obs, risk), obs.mask, None, obs.other_static, obs.other_u,
                  n_extra=4 + 2 * d,
                  omega_nom=omega_nom, q_scale=obs.radius**2, extra=(A, b), alpha=roundabout_alpha(p, obs))
    qp.zeta, qp.risk, qp.degenerate = zeta, risk, np.zeros(n, dtype=bool)
    qp.axis = np.zeros((n, 3)) if axis is None else axis
    if p.clf_mode == "track":  # the CLF row's own optimum z* (one inequality, closed form) becomes the nominal
        a0, b0, H = qp.A[:, 0], qp.b[:, 0], qp.H_diag
        z0 = -qp.f / H
        lam = np.maximum(np.einsum("nc,nc->n", a0, z0) - b0, 0.0) / np.einsum("nc,nc->n", a0, a0 / H)
        z = z0 - lam[:, None] * a0 / H
        qp.f = -H * z
        qp.f[:, -1] = 0.0
        qp.present[:, 0] = False
    return qp


def build(p: Params, method: str, obs) -> QPBatch:
    """The oracle's QPs of every agent of ``obs``."""
    return (paper_build if p.formulation == "paper" else roundabout_build)(p, method, obs)


def risk(p: Params, obs) -> np.ndarray:
    return (paper_risk(p, obs)[0] if p.formulation == "paper" else roundabout_risk(p, obs)[0])


def commands(p: Params, method: str, obs):
    """The oracle's commands (u, ω, ζ, R, fallback): its rows solved by daqp, then the Remark 3 fallback."""
    from deadlock_cbf.solvers import solve_batch

    qp = build(p, method, obs)
    sol = solve_batch(qp, "daqp")
    if p.formulation == "roundabout" and (sol.status == 1).any():  # infeasible by round-off only: CBF bounds
        lay = qp.layout                                            # b_j + 1e-10 ‖a_j‖² solve it, no fallback
        loose = dataclasses.replace(qp, b=qp.b.copy())
        loose.b[:, lay.cbf] += 1e-10 * (qp.A[:, lay.cbf] ** 2).sum(axis=-1)
        again = solve_batch(loose, "daqp")
        fixed = (sol.status == 1) & (again.status == 0)
        sol.z[fixed], sol.status[fixed] = again.z[fixed], 0
    n, d = obs.x.shape
    k = qp.layout.n_rot
    fb = (sol.status != 0) | qp.degenerate
    u = np.where(fb[:, None], 0.0, sol.z[:, :d])
    om = np.zeros((n, k)) if method == "clf-cbf" else np.where(fb[:, None], 0.0, sol.z[:, d:d + k])
    if method != "clf-cbf":
        om[fb, (k - 1 if d == 2 else 2)] = p.omega_c
    if p.formulation == "roundabout" and d == 3:
        rate = np.where(fb, p.omega_c if method != "clf-cbf" else 0.0, om[:, 0])
        om = rate[:, None] * qp.axis
    if p.formulation == "roundabout":  # least violation: min ‖u‖² + M σ², −n̂ᵀu ≤ b/‖a‖ + σ (σ/10 firm), σ ≥ 0
        import daqp

        lay = qp.layout
        for i in np.flatnonzero(sol.status == 1):
            rows = np.flatnonzero(qp.present[i, lay.cbf]) + lay.cbf.start
            a = qp.A[i, rows, :d]
            norm = np.linalg.norm(a, axis=1)
            # obstacles and non-cooperative agents (firm slots) are relaxed 10 times less than neighbours
            firm = (obs.other_static & obs.mask)[i, rows - lay.cbf.start]
            slack = -np.where(firm, 0.1, 1.0)[:, None]
            G = [np.hstack([a / norm[:, None], slack]), np.hstack([np.zeros((1, d)), [[-1.0]]])]
            h = [qp.b[i, rows] / norm, [0.0]]
            if lay.bounded:
                G.append(np.hstack([np.vstack([np.eye(d), -np.eye(d)]), np.zeros((2 * d, 1))]))
                h.append(np.full(2 * d, p.u_max))
            z = daqp.solve(np.diag([2.0] * d + [2e4]), np.zeros(d + 1), np.vstack(G), np.concatenate(h),
                           np.full(sum(len(x) for x in h), -1e30), np.zeros(sum(len(x) for x in h), np.int32))[0]
            u[i], om[i] = z[:d], 0.0
    return u, om, qp.zeta, qp.risk, fb
