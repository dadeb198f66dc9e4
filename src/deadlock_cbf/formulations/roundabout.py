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
* wedge escape: θ_cap = θ_max + s_i(θ_esc − θ_max), s_i = exp(−(‖ū_i‖/(ν γ r_i))²) · gate — an agent that stalls
  away from its goal may turn its goal further (up to θ_esc), which backs it out of a jam;
* risk, scale-free and N-free (the worst neighbour, not the mean):
      R_i = max_j −(ḣ_ij + α h_ij) / (r_i + r_j)²,  ḣ_ij = ∇h_ijᵀ(ū_i − ū_j),
  with ū the broadcast velocity low-pass filtered with time constant τ (less chatter, mechanism 3);
* ``adaptive``: ζ_i = σ(t(R_i − c)) · max_j w_j^{1/λ} · gate, with w_j as above, λ the activation range and
  gate = 1 − exp(−‖x_i − g_i‖² / (κ_g r_i)²): the risk switches the resolution on only near a neighbour, and
  agents already at a crowded goal stop circulating;
* ``deadlock-resolution`` (always on, no risk switch): ζ_i = max_j w_j · gate, the analogue of the ψ(h) that weights
  Reis's auxiliary CBF;  ``clf-cbf``: ζ = 0;
* no auxiliary D-CBF: the common turning sense clears pairwise and multi-neighbour wedges alike (mechanism 2).

In 3D the rotation is about one axis per agent, n_i = the component of e_z normal to the goal direction
(e_x when the goal direction is within ~17° of vertical), so that the turning sense is "to the left" as in 2D.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.special import expit

from ..certificates.base import BarrierTerms, CLFTerms
from ..qp import QPBatch, build_qp
from ..rotation import hat, rot2
from .base import Array, Extras

if TYPE_CHECKING:
    from ..controller import Controller
    from ..observation import ObservationBatch

__all__ = ["RoundaboutFormulation", "rotation_axis", "rotation_angle"]


def rotation_axis(x: Array, goal: Array) -> Array:
    """3D turning axis per agent (N, 3): e_z made normal to the goal direction (e_x near vertical)."""
    dirn = goal - x
    norm = np.linalg.norm(dirn, axis=1, keepdims=True)
    h = np.where(norm > 1e-12, dirn / np.where(norm > 1e-12, norm, 1.0), np.array([1.0, 0.0, 0.0]))
    ez = np.array([0.0, 0.0, 1.0])
    ref = np.where((np.abs(h @ ez) > 0.95)[:, None], np.array([1.0, 0.0, 0.0]), ez)
    n = ref - np.einsum("nd,nd->n", ref, h)[:, None] * h
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def rotation_angle(Q: Array) -> Array:
    """The angle θ ∈ [0, π] of rotations (N, d, d) (2D: signed atan2)."""
    if Q.shape[-1] == 2:
        return np.arctan2(Q[:, 1, 0], Q[:, 0, 0])
    return np.arccos(np.clip((np.trace(Q, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))


def _axis_rotation(theta: Array, axis: Array) -> Array:
    """exp(θ n̂) by Rodrigues' formula (N, 3, 3)."""
    K = hat(axis, 3)
    s, c = np.sin(theta)[:, None, None], np.cos(theta)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def _scaled(t: CLFTerms, s: Array) -> CLFTerms:
    """The CLF terms multiplied by s (N,) (every term is linear in V)."""
    s1, s2, s3 = s[:, None], s[:, None], s[:, None, None]
    return CLFTerms(t.V * s, t.grad_V * s1, t.Vq * s, t.grad_Vq * s1, t.dVq_domega * s2, t.hess_Vq * s3,
                    t.dgrad_domega * s3)


class RoundaboutFormulation:
    """The deadlock-free default formulation (module docstring; docs/formulation.md)."""

    def _risk(self, ctl: Controller, obs: ObservationBatch) -> tuple[Array, Array, BarrierTerms]:
        """Risk R_i (N,), h_ij/(r_i + r_j)² (N, K) and the barrier terms they came from."""
        p = ctl.params
        rs2 = (obs.radius[:, None] + obs.other_radius) ** 2
        bar = ctl.barrier.evaluate(obs.x, obs.other_x, obs.radius[:, None] + obs.other_radius)
        hdot = np.einsum("nkd,nkd->nk", bar.grad, obs.u_last[:, None, :] - ctl.others_u(obs))
        term = np.where(obs.mask, -(hdot + p.alpha * bar.h) / rs2, -np.inf)
        risk = term.max(axis=1, initial=-np.inf)
        return risk, bar.h / rs2, bar

    def risk(self, ctl: Controller, obs: ObservationBatch) -> Array:
        return self._risk(ctl, obs)[0]

    def build(self, ctl: Controller, obs: ObservationBatch) -> tuple[QPBatch, Extras]:
        p = ctl.params
        n, d = obs.x.shape
        risk, h_scaled, bar = self._risk(ctl, obs)
        sensed = obs.mask.any(axis=1)
        gate = 1.0 - np.exp(-np.sum((obs.x - obs.goal) ** 2, axis=1) / (p.goal_gate * obs.radius) ** 2)
        w = np.where(obs.mask, np.exp(-np.maximum(h_scaled, 0.0)), 0.0)
        if ctl.method == "adaptive":
            near = w.max(axis=1, initial=0.0) ** (1.0 / p.activation_range)
            zeta = np.where(sensed, expit(p.steepness * (risk - p.c)), 0.0) * near * gate
        elif ctl.method == "deadlock-resolution":  # always on, weighted by proximity as Reis's ψ(h)
            zeta = w.max(axis=1, initial=0.0) * gate
        else:
            zeta = np.zeros(n)
        wsum = w.sum(axis=1)
        centroid = np.where(
            (wsum > 0)[:, None], np.einsum("nk,nkd->nd", w, obs.other_x) / np.where(wsum > 0, wsum, 1.0)[:, None],
            obs.x)

        theta = np.clip(rotation_angle(obs.Q), 0.0, p.escape_angle)
        # wedge escape: an agent that stalls away from its goal may turn its goal further, up to θ_esc
        speed = np.linalg.norm(obs.u_last, axis=1)
        stall = np.exp(-((speed / (p.stall_speed * p.gamma * obs.radius)) ** 2)) * gate
        cap = p.theta_max + stall * (p.escape_angle - p.theta_max)
        if d == 2:
            Q, axis = rot2(theta), None
        else:
            axis = rotation_axis(obs.x, obs.goal)
            Q = _axis_rotation(theta, axis)
        clf = _scaled(ctl.clf.evaluate(obs.x, obs.goal, Q, centroid), 1.0 / obs.radius)
        if axis is not None:  # one scalar rate about n_i, in column 0
            rate = np.einsum("nk,nk->n", clf.dVq_domega, axis)
            dv = np.zeros_like(clf.dVq_domega)
            dv[:, 0] = rate
            clf = clf._replace(dVq_domega=dv)
        if ctl.method == "clf-cbf":
            clf = clf._replace(dVq_domega=np.zeros_like(clf.dVq_domega))

        weight = ctl.weights(obs, risk)
        k_rot = clf.dVq_domega.shape[1]
        nv = d + k_rot + 1
        A = np.zeros((n, 4 + 2 * d, nv))
        A[:, 0, d], A[:, 1, d], A[:, 2, d], A[:, 3, d] = 1.0, -1.0, 1.0, -1.0
        A[:, 4:4 + d, :d] = np.eye(d)
        A[:, 4 + d:, :d] = -np.eye(d)
        u_cap = p.speed_factor * p.gamma * np.maximum(np.linalg.norm(obs.x - obs.goal, axis=1), obs.radius)
        b = np.concatenate([np.stack([np.full(n, p.omega_max), np.full(n, p.omega_max),
                                      np.maximum(p.kappa_theta * (cap - theta), -p.omega_max),
                                      p.kappa_theta * theta], axis=1), np.repeat(u_cap[:, None], 2 * d, axis=1)],
                           axis=1)
        extra = (A, b, np.ones((n, 4 + 2 * d), dtype=bool))
        omega_nom = np.zeros((n, k_rot))
        omega_nom[:, 0] = p.k_theta * (zeta * cap - theta)
        qp = build_qp(p, clf, bar, None, zeta, weight, obs.mask, None, omega_nominal=omega_nom,
                      q_scale=obs.radius**2, extra=extra)
        return qp, Extras(zeta=zeta, risk=risk, degenerate=np.zeros(n, dtype=bool), axis=axis)

    def next_rotation(self, ctl: Controller, Q: Array, omega: Array, axis: Array | None, dt: float) -> Array:
        """θ⁺ = clip(θ + dt·ω, 0, θ_max); 3D: the rate is ω·n_i about the step's axis n_i."""
        theta_max = ctl.params.escape_angle
        if axis is None:
            return rot2(np.clip(rotation_angle(Q) + dt * omega[:, 0], 0.0, theta_max))
        rate = np.einsum("nk,nk->n", omega, axis)
        return _axis_rotation(np.clip(rotation_angle(Q) + dt * rate, 0.0, theta_max), axis)

    def broadcast_velocity(self, ctl: Controller, previous: Array, u: Array, dt: float) -> Array:
        """ū⁺ = ū + (1 − exp(−dt/τ))(u − ū): the first-order low-pass of the applied velocity."""
        return previous + (1.0 - np.exp(-dt / ctl.params.risk_tau)) * (u - previous)
