"""Every agent's QP rows built in compiled code, for the default certificates of both formulations (d ∈ {2, 3}).

:func:`agent_rows` writes exactly the rows that the readable NumPy path (:mod:`deadlock_cbf.formulations`,
:mod:`deadlock_cbf.qp`) assembles — same rows, same layout, same order — from agent i's own row of the padded
observation arrays; tests check that both paths agree to 1e-6.  P packs the parameters (see
:func:`deadlock_cbf.fastpath.packed`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .formulations.paper import D_TOL

__all__ = ["agent_rows"]


@njit(cache=True)
def _o_apply(v: np.ndarray, lc: int, d: int, out: np.ndarray) -> None:
    """out = E_l v (column lc of O_d(v)) for the basis of :func:`deadlock_cbf.rotation.so_basis`, d ∈ {2, 3}."""
    if d == 2:
        out[0], out[1] = -v[1], v[0]
    elif lc == 0:  # e_x × v
        out[0], out[1], out[2] = 0.0, -v[2], v[1]
    elif lc == 1:
        out[0], out[1], out[2] = v[2], 0.0, -v[0]
    else:
        out[0], out[1], out[2] = -v[1], v[0], 0.0


@njit(cache=True)
def agent_rows(i, x, goal, radius, Q, u_last, ox, orad, ou, orisk, ostatic, omask, center, method, form, P, ubound,
           A, b, mask, H, f, zeta_o, risk_o, degen_o, axis_o):
    gamma, alpha, beta, p, q, eps, psi_w, psi_min, phi, c, steep, zeta_min = P[0], P[1], P[2], P[3], P[4], P[5], \
        P[6], P[7], P[8], P[9], P[10], P[11]
    resp_risk, theta_max, omega_max, k_theta, kappa, gate_k, esc, stall_v = P[12], P[13], P[14], P[15], P[16], \
        P[17], P[18], P[19]
    act_rng, speed_f = P[20], P[21]
    d = x.shape[1]
    K = ox.shape[1]
    kr = 1 if d == 2 else 3
    nv = d + kr + 1
    m = A.shape[1]
    for r_ in range(m):
        mask[i, r_] = False
        b[i, r_] = 0.0
        for cc in range(nv):
            A[i, r_, cc] = 0.0
    xi = x[i]
    ri = radius[i]
    # one scratch allocation, carved into views (small allocations dominate at this size)
    buf = np.empty(K * (d + 2) + d * (d + kr + 7) + kr + 27)
    hs, rs2 = buf[0:K], buf[K:2 * K]
    bs = buf[2 * K:K * (d + 2)].reshape((K, d))
    o = K * (d + 2)
    cen, ctr, rel, ey, av, col, col2 = buf[o:o + d], buf[o + d:o + 2 * d], buf[o + 2 * d:o + 3 * d], \
        buf[o + 3 * d:o + 4 * d], buf[o + 4 * d:o + 5 * d], buf[o + 5 * d:o + 6 * d], buf[o + 6 * d:o + 7 * d]
    o += 7 * d
    Qi = buf[o:o + d * d].reshape((d, d))
    dga = buf[o + d * d:o + d * (d + kr)].reshape((d, kr))  # ∂a/∂ω = 2 O(rel) − O(a)
    o += d * (d + kr)
    dvq, axis, hd, ref = buf[o:o + kr], buf[o + kr:o + kr + 3], buf[o + kr + 3:o + kr + 6], buf[o + kr + 6:o + kr + 9]
    Kx = buf[o + kr + 9:o + kr + 18].reshape((3, 3))
    K2 = buf[o + kr + 18:o + kr + 27].reshape((3, 3))
    # barrier terms, risk ---------------------------------------------------------------
    tsum = 0.0
    tmax = -np.inf
    cnt = 0
    wmax = 0.0
    wsum = 0.0
    cen[:] = 0.0
    for j in range(K):
        rsum = ri + orad[i, j]
        rs2[j] = rsum * rsum
        hh = -rs2[j]
        for a in range(d):
            e = xi[a] - ox[i, j, a]
            bs[j, a] = 2.0 * e
            hh += e * e
        hs[j] = hh
        if not omask[i, j]:
            continue
        cnt += 1
        hdot = 0.0
        for a in range(d):
            uj = 0.0 if ostatic[i, j] else ou[i, j, a]
            hdot += bs[j, a] * (u_last[i, a] - uj)
        tsum += -hdot - alpha * hh
        tn = -(hdot + alpha * hh) / rs2[j]
        if tn > tmax:
            tmax = tn
        w = np.exp(-max(hh / rs2[j], 0.0))
        wmax = max(wmax, w)
        wsum += w
        for a in range(d):
            cen[a] += w * ox[i, j, a]
    dist2 = 0.0
    for a in range(d):
        dist2 += (xi[a] - goal[i, a]) ** 2
    if form == 0:
        risk = phi + tsum / max(cnt, 1)
        if method == 2:
            zeta = 1.0 / (1.0 + np.exp(-steep * (risk - c))) if cnt > 0 else 0.0
        else:
            zeta = 1.0 if method == 1 else 0.0
    else:
        risk = tmax
        gate = 1.0 - np.exp(-dist2 / (gate_k * ri) ** 2)
        if method == 2:
            zeta = (1.0 / (1.0 + np.exp(-steep * (risk - c))) if cnt > 0 else 0.0) * wmax ** (1.0 / act_rng) * gate
        elif method == 1:
            zeta = wmax * gate
        else:
            zeta = 0.0
    zeta_o[i] = zeta
    risk_o[i] = risk
    # rotation and CLF terms ---------------------------------------------------------------
    scale = 1.0
    theta = 0.0
    axis[:] = 0.0
    if form == 0:
        for a in range(d):
            ctr[a] = center[a]
            for bb in range(d):
                Qi[a, bb] = Q[i, a, bb]
    else:
        scale = 1.0 / ri
        for a in range(d):
            ctr[a] = cen[a] / wsum if wsum > 0 else xi[a]
        if d == 2:
            theta = np.arctan2(Q[i, 1, 0], Q[i, 0, 0])
        else:
            tr = (Q[i, 0, 0] + Q[i, 1, 1] + Q[i, 2, 2] - 1.0) / 2.0
            theta = np.arccos(min(max(tr, -1.0), 1.0))
        theta = min(max(theta, 0.0), esc)
        if d == 2:
            cs, sn = np.cos(theta), np.sin(theta)
            Qi[0, 0], Qi[0, 1], Qi[1, 0], Qi[1, 1] = cs, -sn, sn, cs
        else:
            nrm = np.sqrt(dist2)
            for a in range(3):
                hd[a] = (goal[i, a] - xi[a]) / nrm if nrm > 1e-12 else (1.0 if a == 0 else 0.0)
            ref[:] = 0.0
            if abs(hd[2]) > 0.95:
                ref[0] = 1.0
            else:
                ref[2] = 1.0
            dot = ref[0] * hd[0] + ref[1] * hd[1] + ref[2] * hd[2]
            nn = 0.0
            for a in range(3):
                axis[a] = ref[a] - dot * hd[a]
                nn += axis[a] ** 2
            nn = np.sqrt(nn)
            for a in range(3):
                axis[a] /= nn
            Kx[:] = 0.0
            Kx[0, 1], Kx[0, 2], Kx[1, 0], Kx[1, 2], Kx[2, 0], Kx[2, 1] = -axis[2], axis[1], axis[2], -axis[0], \
                -axis[1], axis[0]
            for a in range(3):
                for bb in range(3):
                    s = 0.0
                    for cc in range(3):
                        s += Kx[a, cc] * Kx[cc, bb]
                    K2[a, bb] = s
            sn, cs = np.sin(theta), np.cos(theta)
            for a in range(3):
                for bb in range(3):
                    Qi[a, bb] = (1.0 if a == bb else 0.0) + sn * Kx[a, bb] + (1.0 - cs) * K2[a, bb]
            for a in range(3):
                axis_o[i, a] = axis[a]
    for a in range(d):
        rel[a] = xi[a] - ctr[a]
    for a in range(d):
        s = ctr[a] - goal[i, a]
        for bb in range(d):
            s += Qi[a, bb] * rel[bb]
        ey[a] = s
    V = 0.0
    Vq = 0.0
    for a in range(d):
        s = 0.0
        for bb in range(d):
            s += Qi[bb, a] * ey[bb]
        av[a] = 2.0 * s
        V += (xi[a] - goal[i, a]) ** 2
        Vq += ey[a] * ey[a]
    dvq[:] = 0.0
    for lc in range(kr):
        _o_apply(rel, lc, d, col)
        _o_apply(av, lc, d, col2)
        s = 0.0
        for a in range(d):
            s += col[a] * av[a]
            dga[a, lc] = 2.0 * col[a] - col2[a]
        dvq[lc] = s
    if form == 1 and d == 3:
        s = dvq[0] * axis[0] + dvq[1] * axis[1] + dvq[2] * axis[2]
        dvq[:] = 0.0
        dvq[0] = s
    if method == 0:
        dvq[:] = 0.0
    # CLF row
    for a in range(d):
        A[i, 0, a] = ((1.0 - zeta) * 2.0 * (xi[a] - goal[i, a]) + zeta * av[a]) * scale
    for lc in range(kr):
        A[i, 0, d + lc] = zeta * dvq[lc] * scale
    A[i, 0, nv - 1] = -1.0
    b[i, 0] = -gamma * ((1.0 - zeta) * V + zeta * Vq) * scale
    mask[i, 0] = True
    # CBF and auxiliary rows
    degen = False
    for j in range(K):
        if not omask[i, j]:
            continue
        if ostatic[i, j]:
            W = 1.0
        elif resp_risk > 0.5:
            rr = max(risk, 1e-9)
            rj = max(orisk[i, j] if np.isfinite(orisk[i, j]) else 1.0, 1e-9)
            W = rj / (rr + rj)
        else:
            W = 0.5
        for a in range(d):
            A[i, 1 + j, a] = -bs[j, a]
        b[i, 1 + j] = W * alpha * hs[j]
        mask[i, 1 + j] = True
        if form == 0 and method != 0 and zeta >= zeta_min:
            sarg = hs[j] / psi_w
            psi = np.exp(-sarg * sarg)
            if psi > psi_min:
                aa = 0.0
                bb_ = 0.0
                ab = 0.0
                for a in range(d):
                    aa += av[a] * av[a]
                    bb_ += bs[j, a] * bs[j, a]
                    ab += av[a] * bs[j, a]
                D = 0.5 * (aa * bb_ - ab * ab)
                if D <= D_TOL * 0.5 * aa * bb_:
                    degen = True
                dpsi = -2.0 * sarg / psi_w * psi
                gap = D - eps
                row = 1 + K + j
                for a in range(d):
                    pba = bb_ * av[a] - ab * bs[j, a]
                    pab = aa * bs[j, a] - ab * av[a]
                    A[i, row, a] = -(psi * (2.0 * pba + 2.0 * pab) + dpsi * gap * bs[j, a])
                for lc in range(kr):
                    s = 0.0
                    for a in range(d):
                        s += dga[a, lc] * (bb_ * av[a] - ab * bs[j, a])
                    A[i, row, d + lc] = -psi * s
                b[i, row] = beta * psi * gap
                mask[i, row] = True
    degen_o[i] = degen
    rowp = 1 + 2 * K
    if ubound > 0.0:
        for a in range(d):
            A[i, rowp + a, a] = 1.0
            A[i, rowp + d + a, a] = -1.0
            b[i, rowp + a] = ubound
            b[i, rowp + d + a] = ubound
            mask[i, rowp + a] = True
            mask[i, rowp + d + a] = True
        rowp += 2 * d
    qs = q
    for a in range(nv):
        f[i, a] = 0.0
    if form == 1:
        qs = q * ri * ri
        speed = 0.0
        for a in range(d):
            speed += u_last[i, a] ** 2
        speed = np.sqrt(speed)
        gate = 1.0 - np.exp(-dist2 / (gate_k * ri) ** 2)
        stall = np.exp(-(speed / (stall_v * gamma * ri)) ** 2) * gate
        cap = theta_max + stall * (esc - theta_max)
        A[i, rowp, d], A[i, rowp + 1, d], A[i, rowp + 2, d], A[i, rowp + 3, d] = 1.0, -1.0, 1.0, -1.0
        b[i, rowp], b[i, rowp + 1] = omega_max, omega_max
        b[i, rowp + 2] = max(kappa * (cap - theta), -omega_max)
        b[i, rowp + 3] = kappa * theta
        ucap = speed_f * gamma * max(np.sqrt(dist2), ri)
        for a in range(d):
            A[i, rowp + 4 + a, a] = 1.0
            A[i, rowp + 4 + d + a, a] = -1.0
            b[i, rowp + 4 + a] = ucap
            b[i, rowp + 4 + d + a] = ucap
        for r_ in range(4 + 2 * d):
            mask[i, rowp + r_] = True
        f[i, d] = -2.0 * qs * k_theta * (zeta * cap - theta)
    for a in range(d):
        H[i, a] = 2.0
    for lc in range(kr):
        H[i, d + lc] = 2.0 * qs
    H[i, nv - 1] = 2.0 * p
