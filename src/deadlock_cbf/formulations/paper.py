"""The paper's formulation, exactly (Eq. 7, 11–18, 20; semantics of the core issue, see :mod:`deadlock_cbf.qp`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..certificates import auxiliary_barrier, cbf_risk, indicator
from ..qp import QPBatch, build_qp
from ..rotation import integrate_rotation
from .base import Array, Extras

if TYPE_CHECKING:
    from ..controller import Controller
    from ..observation import ObservationBatch

__all__ = ["PaperFormulation", "D_TOL"]

#: Remark 3: a present auxiliary row with D ≤ D_TOL · ½‖∇V_q‖²‖∇h‖² (sin² of the angle) triggers the fallback.
D_TOL = 1e-10


class PaperFormulation:
    """Eq. 20 with ζ from Eq. 17–18 (``adaptive``), ζ ≡ 1 (``deadlock-resolution``), or Eq. 7 (``clf-cbf``)."""

    def risk(self, ctl: Controller, obs: ObservationBatch) -> Array:
        p = ctl.params
        bar = ctl.barrier.evaluate(obs.x, obs.other_x, obs.radius[:, None] + obs.other_radius)
        return cbf_risk(bar, obs.u_last, ctl.others_u(obs), obs.mask, p.alpha, p.phi)[0]

    def build(self, ctl: Controller, obs: ObservationBatch) -> tuple[QPBatch, Extras]:
        p = ctl.params
        n, d = obs.x.shape
        bar = ctl.barrier.evaluate(obs.x, obs.other_x, obs.radius[:, None] + obs.other_radius)
        risk, count = cbf_risk(bar, obs.u_last, ctl.others_u(obs), obs.mask, p.alpha, p.phi)
        if ctl.method == "adaptive":
            zeta = indicator(risk, count, p.steepness, p.c)  # Eq. 18
        else:
            zeta = np.full(n, 1.0 if ctl.method == "deadlock-resolution" else 0.0)
        weight = ctl.weights(obs, risk)
        center = np.broadcast_to(ctl.rotation_center(d), obs.x.shape)
        clf = ctl.clf.evaluate(obs.x, obs.goal, obs.Q, center)
        aux = None
        aux_mask = np.zeros_like(obs.mask)
        degenerate = np.zeros(n, dtype=bool)
        if ctl.method != "clf-cbf":
            dead = ctl.measure.evaluate(clf, bar)
            aux = auxiliary_barrier(dead, bar, p.epsilon, p.psi_width)
            aux_mask = obs.mask & (zeta >= p.zeta_min)[:, None] & (aux.psi > p.psi_min)
            degenerate = np.asarray((aux_mask & (dead.D <= D_TOL * dead.scale)).any(axis=1))
        else:
            clf = clf._replace(dVq_domega=np.zeros_like(clf.dVq_domega))
        qp = build_qp(p, clf, bar, aux, zeta, weight, obs.mask, aux_mask)
        return qp, Extras(zeta=zeta, risk=risk, degenerate=degenerate)

    def next_rotation(self, ctl: Controller, Q: Array, omega: Array, axis: Array | None, dt: float) -> Array:
        """Q⁺ = Q exp(dt ω̂), exact for constant ω (2D: θ += dt ω); ``clf-cbf`` keeps Q."""
        return Q if ctl.method == "clf-cbf" else integrate_rotation(Q, omega, dt)

    def broadcast_velocity(self, ctl: Controller, previous: Array, u: Array, dt: float) -> Array:
        """The paper's risk uses the last applied velocity."""
        return u
